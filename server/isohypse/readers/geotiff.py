"""GeoTIFF rasters, read through tifffile and its decoded GeoTIFF metadata.

tifffile decodes the GeoKey directory (``TiffPage.geotiff_tags``: key names,
EPSG codes as enums, tiepoint, pixel scale, transformation); this module
turns that into pixel positions, a CRS and units. Pixel positions come from
ModelTiepoint + ModelPixelScale (or ModelTransformation); PixelIsArea
rasters place values at pixel centres. Units: ProjLinearUnitsGeoKey for x, y,
VerticalUnitsGeoKey (else GDAL's band ``UNITTYPE``, else the horizontal
unit) for z; everything is converted to metres. GDAL's band scale/offset and
its ``GDAL_NODATA`` tag are honoured. Colour images (RGB, palette, JPEG) are
refused: their 0-255 values are not elevations.
"""

from __future__ import annotations

import logging
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..limits import Estimate, grid_estimate
from ..surface import Surface
from ._base import default_name, file_size, finish
from .grid import MAX_GRID_NODES, check_grid_size, floor_hint, grid_mesh
from .projected import axis_unit, metric_crs
from .units import METRE, US_FOOT, Length, epsg_length, parse_length, units_note

# Photometric interpretations that mean a picture, not one band of numbers.
_COLOUR = {2: "RGB", 3: "palette (colour-mapped)", 5: "CMYK", 6: "RGB (as YCbCr)", 8: "CIELab",
           9: "ICCLab", 10: "ITULab"}  # fmt: skip
_JPEG = {6, 7, 33007, 34892}  # old JPEG, JPEG, alternative JPEG, lossy JPEG (DNG)
_USER_DEFINED = 32767
#: Samples (rows x cols x bands x planes) a page may decode: four bands of the largest grid.
MAX_SAMPLES = 4 * MAX_GRID_NODES


def _refuse_pictures(page: Any) -> None:
    """Refuse an image that holds colours rather than elevations.

    Parameters
    ----------
    page : tifffile.TiffPage

    Raises
    ------
    InputError
        For RGB/YCbCr/palette/CMYK photometry, JPEG compression, 3-4 bands
        of 8-bit samples or 1-bit images, with a one-line reason.
    """
    photometric = int(page.photometric)
    compression = int(page.compression)
    samples = int(page.samplesperpixel)
    kind = _COLOUR.get(photometric)
    if kind is None and samples in (3, 4) and np.dtype(page.dtype).itemsize == 1:
        kind = f"{samples}-band 8-bit"
    if kind is None and int(page.bitspersample) == 1:
        kind = "1-bit black-and-white"
    jpeg = compression in _JPEG
    if kind is None and not jpeg:
        return
    what = f"{kind} image" if kind else "image"
    if samples > 1:
        what += f" ({samples} bands of {np.dtype(page.dtype).name}"
        what += ", JPEG-compressed)" if jpeg else ")"
    elif jpeg:
        what += " (JPEG-compressed, lossy)"
    raise InputError(
        f"{what} is a picture, not an elevation raster: give a single-band DEM "
        "(elevations as numbers, e.g. float32 or int16, losslessly compressed)"
    )


def check_geotiff(path: Path) -> None:
    """Refuse a colour image from its first page's tags alone, before any pixel is decoded.

    Called by :func:`isohypse.readers.detect`, so an upload is answered at
    once; other problems are left to :func:`read_geotiff`, which reports them.

    Raises
    ------
    InputError
        The image is a picture (see :func:`_refuse_pictures`).
    """
    import tifffile

    try:
        with _quiet(), tifffile.TiffFile(path) as tif:
            page = tif.pages.first if tif.pages else None
            if isinstance(page, tifffile.TiffPage):
                _refuse_pictures(page)
    except InputError:
        raise
    except Exception:  # unreadable: read_geotiff says why
        return


def estimate_geotiff(path: Path) -> Estimate | None:
    """Cost of the first page's grid from its tags (no tile or strip is decoded)."""
    import tifffile

    with _quiet(), tifffile.TiffFile(path) as tif:
        page = tif.pages.first if tif.pages else None
        if not isinstance(page, tifffile.TiffPage):
            return None
        rows, cols = int(page.imagelength), int(page.imagewidth)
        # Other bands are decoded too, then dropped.
        bands = max(1, int(page.samplesperpixel)) - 1
        itemsize = np.dtype(page.dtype).itemsize if page.dtype is not None else 1
    return grid_estimate(rows, cols, extra_bytes=bands * itemsize * rows * cols)


@contextmanager
def _quiet() -> Iterator[None]:
    """Silence tifffile's log and warnings: this reader reports in its own one-line errors.

    tifffile logs tags it cannot parse (GDAL_NODATA "-3.4e+038" in float32
    rasters); this reader parses that tag itself.
    """
    log = logging.getLogger("tifffile")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        log.setLevel(level)


def _nodata(page: Any) -> float | None:
    # tifffile casts GDAL_NODATA to the raster's dtype and gives 0 when that
    # fails ("-3.4e+038" in float32 rasters): parse the tag's text instead.
    text = page.tags.valueof(42113)
    if text is None:
        return None
    try:
        return float(str(text).strip().strip("\x00"))
    except ValueError:
        return None


def _gdal_band(page: Any) -> dict[str, str]:
    """Band-1 items of GDAL's metadata (``UNITTYPE``, ``scale``, ``offset`` roles)."""
    text = page.tags.valueof(42112)
    out: dict[str, str] = {}
    if not text:
        return out
    try:
        root = ET.fromstring(str(text)[:100_000])
    except ET.ParseError:
        return out
    for item in root.iter("Item"):
        # Band items carry sample="N"; dataset items (DataType, ...) have none.
        if item.get("sample") != "0" or item.text is None:
            continue
        key = item.get("role") or item.get("name") or ""
        out[key.lower()] = item.text.strip()
    return out


def _geo_tags(page: Any) -> dict[str, Any]:
    """tifffile's decoded GeoKeys and model tags.

    tifffile decodes them only when a GeoKeyDirectory is present; a raster
    with a tiepoint and pixel scale but no keys is still placed by them.
    """
    geo = dict(page.geotiff_tags or {})
    for code, key in ((33550, "ModelPixelScale"), (33922, "ModelTiepoint"),
                      (34264, "ModelTransformation")):  # fmt: skip
        value = page.tags.valueof(code)
        if key not in geo and value is not None:
            geo[key] = list(np.ravel(np.asarray(value, dtype=np.float64)))
    return geo


def _tiepoint(geo: dict[str, Any]) -> list[float] | None:
    tie = geo.get("ModelTiepoint")
    if tie is None:
        return None
    arr = np.asarray(tie, dtype=np.float64).reshape(-1)
    return [float(v) for v in arr[:6]] if arr.size >= 6 else None


def _pixel_axes(
    geo: dict[str, Any], rows: int, cols: int, half: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Node coordinates in the raster's own units.

    Returns
    -------
    x, y : (cols,) and (rows,) float64, or both (rows, cols) for rotated rasters
    georeferenced : bool
        False when the file places its pixels nowhere (pixel indices returned).
    """
    col_idx = np.arange(cols, dtype=np.float64) + half
    row_idx = np.arange(rows, dtype=np.float64) + half
    trans = geo.get("ModelTransformation")
    scale = geo.get("ModelPixelScale")
    tie = _tiepoint(geo)
    if trans is not None and np.asarray(trans).size >= 16:
        m = np.asarray(trans, dtype=np.float64).reshape(-1)[:16].reshape(4, 4)
        if m[0, 1] == 0.0 and m[1, 0] == 0.0:
            return m[0, 3] + m[0, 0] * col_idx, m[1, 3] + m[1, 1] * row_idx, True
        cc, rr = np.meshgrid(col_idx, row_idx)
        return m[0, 3] + m[0, 0] * cc + m[0, 1] * rr, m[1, 3] + m[1, 0] * cc + m[1, 1] * rr, True
    if scale is not None and len(scale) >= 2 and tie is not None:
        sx, sy = float(scale[0]), float(scale[1])
        ti, tj, _, tx, ty, _ = tie
        return tx + (col_idx - ti) * sx, ty - (row_idx - tj) * sy, True
    return col_idx - half, -(row_idx - half), False


def _feet_hint(epsg: int, x: float, y: float) -> bool:
    """Whether a point lies outside the CRS's area of use in metres but inside in US feet.

    Some writers tag a state-plane grid in feet with the metric EPSG code
    (the Pennsylvania sample does); the area of use tells which reading fits.
    """
    try:
        from pyproj import CRS

        from ..crs import to_lonlat

        area = CRS.from_epsg(epsg).area_of_use
        if area is None:
            return False
        crs = {"kind": "projected", "epsg": epsg}

        def inside(px: float, py: float) -> bool:
            lon, lat = to_lonlat(np.array([px]), np.array([py]), crs)
            pad = 1.0
            return bool(
                area.west - pad <= lon[0] <= area.east + pad
                and area.south - pad <= lat[0] <= area.north + pad
            )

        return (not inside(x, y)) and inside(x * US_FOOT, y * US_FOOT)
    except Exception:  # no CRS database entry: no hint
        return False


def _code(geo: dict[str, Any], key: str) -> int | None:
    value = geo.get(key)
    if value is None:
        return None
    try:
        return int(value)
    except (TypeError, ValueError):
        return None


def _crs(
    geo: dict[str, Any], x0: float, y0: float, meta: dict[str, Any]
) -> tuple[dict[str, Any], Length | None, dict[str, Any]]:
    """The CRS the GeoKeys state and the unit of x, y.

    Returns
    -------
    crs : dict
        ``{"kind": "geographic", "epsg"}``, ``{"kind": "projected", ...}``
        or ``{"kind": "local"}``.
    unit : Length or None
        Unit of x, y of a projected raster (None: degrees, or unknown).
    note : dict
        The x, y units note (:func:`~isohypse.readers.units.units_note`).
    """
    model = _code(geo, "GTModelTypeGeoKey") or 0  # 1 projected, 2 geographic
    pcs = _code(geo, "ProjectedCSTypeGeoKey")
    gcs = _code(geo, "GeographicTypeGeoKey")
    if model == 2 or (model == 0 and gcs and not pcs):
        epsg = gcs if gcs and gcs != _USER_DEFINED else 4326
        note = {"unit": "degrees", "source": "GeoTIFF GTModelTypeGeoKey", "to_metres": 1.0,
                "text": "degrees (geographic CRS), projected to metres"}  # fmt: skip
        return {"kind": "geographic", "epsg": epsg}, None, note
    if not (model == 1 or pcs):
        return {"kind": "local"}, None, units_note(None, None)
    crs: dict[str, Any] = {"kind": "projected"}
    if pcs and pcs != _USER_DEFINED:
        crs["epsg"] = pcs
    if "PCSCitationGeoKey" in geo:
        crs["citation"] = str(geo["PCSCitationGeoKey"])
    code = _code(geo, "ProjLinearUnitsGeoKey")
    if code is not None and code != _USER_DEFINED:
        unit, source = epsg_length(code), f"GeoTIFF ProjLinearUnitsGeoKey {code}"
        if unit is None:
            return crs, None, units_note(None, source, stated=f"EPSG unit {code}")
    elif "epsg" in crs:
        unit, source = axis_unit(crs), f"the axes of EPSG:{crs['epsg']}"
    else:
        unit, source = METRE, "the default of projected GeoTIFFs"
    if (
        (unit is None or unit.metres == 1.0)
        and "epsg" in crs
        and _feet_hint(int(crs["epsg"]), x0, y0)
    ):
        unit = Length("US survey ft", US_FOOT)
        source = f"coordinates that fit EPSG:{crs['epsg']}'s area only in feet"
        meta["units_note"] = (
            f"EPSG:{crs['epsg']} says metres but the coordinates fit its area only in "
            "US survey feet; x, y, z read as US survey feet"
        )
    return crs, unit, units_note(unit, source)


def _vertical_unit(
    geo: dict[str, Any], band: dict[str, str], horizontal: Length | None
) -> dict[str, Any]:
    """Units note for z: VerticalUnitsGeoKey, else GDAL UNITTYPE, else the x, y unit."""
    code = _code(geo, "VerticalUnitsGeoKey")
    if code is not None and code != _USER_DEFINED:
        unit = epsg_length(code)
        if unit is not None:
            return units_note(unit, f"GeoTIFF VerticalUnitsGeoKey {code}")
        return units_note(None, "GeoTIFF VerticalUnitsGeoKey", stated=f"EPSG unit {code}")
    unittype = band.get("unittype")
    if unittype:
        return units_note(parse_length(unittype), "GDAL band UNITTYPE", stated=unittype)
    if horizontal is not None and horizontal.metres != 1.0:
        return units_note(horizontal, "the x, y unit; no vertical unit stated")
    return units_note(None, None)


@dataclass
class _Raster:
    """What the first page of a GeoTIFF holds, read while the file is open."""

    data: np.ndarray  # (rows, cols) or with a band axis
    rows: int
    cols: int
    shape: tuple[int, ...]
    compression: str
    geo: dict[str, Any]  # tifffile's GeoKeys and model tags
    nodata: float | None  # GDAL_NODATA
    band: dict[str, str]  # GDAL band-1 metadata
    mask: np.ndarray | None  # (rows, cols) bool, GDAL's internal mask: True where valid


def _internal_mask(pages: Any, rows: int, cols: int) -> np.ndarray | None:
    """GDAL's internal mask band: the IFD with NewSubfileType = mask (4), PHOTOMETRIC = MASK."""
    # GDAL writes it right after the image (or after its overviews); look no further than 16 IFDs.
    for index in range(1, 16):
        try:
            page = pages[index]
        except IndexError:
            return None
        if (
            getattr(page, "subfiletype", 0) == 4
            and int(getattr(page, "photometric", -1)) == 4
            and (int(page.imagelength), int(page.imagewidth)) == (rows, cols)
        ):
            out: np.ndarray = np.asarray(page.asarray()).reshape(rows, cols) != 0
            return out
    return None


def _read_page(path: Path) -> _Raster:
    import tifffile

    size = file_size(path)
    try:
        with _quiet(), tifffile.TiffFile(path) as tif:
            if not tif.pages:
                raise InputError("TIFF has no image")
            page = tif.pages.first
            if not isinstance(page, tifffile.TiffPage):
                raise InputError("TIFF first page is not an image")
            _refuse_pictures(page)
            rows, cols = int(page.imagelength), int(page.imagewidth)
            check_grid_size(rows, cols)
            # Every band and plane is decoded before band 0 is kept: 374 bytes
            # claiming 7721 samples per pixel asked for 60 GB (found by tests/fuzz).
            samples = int(np.prod(page.shape, dtype=np.float64))
            if samples > MAX_SAMPLES:
                raise InputError(
                    f"TIFF image of shape {tuple(page.shape)} holds {samples:,} samples, "
                    f"over the {MAX_SAMPLES:,} read (a DEM is one band)"
                )
            # tifffile reads a strip with fh.read(count), which allocates the
            # count first: 4 GB claimed by a 168-byte file (found by tests/fuzz).
            largest = max(page.databytecounts, default=0)
            if largest > size:
                raise InputError(
                    f"TIFF claims a strip or tile of {largest:,} bytes in a file of {size:,}: "
                    "corrupt or truncated"
                )
            # An uncompressed raster cannot be larger than the file.
            itemsize = np.dtype(page.dtype).itemsize if page.dtype is not None else 1
            if page.compression == 1 and samples * itemsize > size:
                raise InputError(
                    f"TIFF claims {cols} x {rows} uncompressed pixels but the file has {size} bytes"
                )
            return _Raster(
                data=page.asarray(),
                rows=rows,
                cols=cols,
                shape=tuple(page.shape),
                compression=str(getattr(page.compression, "name", page.compression)),
                geo=_geo_tags(page),
                nodata=_nodata(page),
                band=_gdal_band(page),
                mask=_internal_mask(tif.pages, rows, cols),
            )
    except InputError:
        raise
    except MemoryError:
        raise
    except Exception as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot read TIFF: {text[:160]}") from None


def read_geotiff(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read band 1 of a GeoTIFF as a grid surface.

    Returns
    -------
    Surface
        One vertex per valid pixel (its centre for PixelIsArea), triangles
        between valid pixels (:func:`~isohypse.readers.grid.grid_mesh`);
        ``crs`` from the GeoKeys; x, y, z in metres.

    Raises
    ------
    InputError
        Colour images (RGB, palette, JPEG-compressed), unreadable files.
    """
    raster = _read_page(path)
    data, geo, nodata, band = raster.data, raster.geo, raster.nodata, raster.band
    rows, cols = raster.rows, raster.cols
    meta: dict[str, Any] = {}
    if data.ndim == 3:
        # (samples, rows, cols) or (rows, cols, samples): keep the first band.
        meta["bands"] = int(data.shape[0] if data.shape[0] != rows else data.shape[-1])
        data = data[0] if data.shape[0] != rows else data[:, :, 0]
    if data.ndim != 2:
        raise InputError(f"TIFF image has shape {raster.shape}, expected one 2-D band")
    z = data.astype(np.float64)
    valid = np.isfinite(z)
    if nodata is not None and np.isfinite(nodata):
        # GDAL writes the nodata value as text; compare at the raster's precision.
        if data.dtype.kind == "f":
            valid &= data != np.asarray(nodata).astype(data.dtype)
        valid &= z != nodata
    if nodata is not None:
        meta["nodata"] = nodata
    if raster.mask is not None:
        valid &= raster.mask
        meta["nodata_mask"] = f"GDAL internal mask, {int((~raster.mask).sum())} pixels masked"
    # Values near -3.4e38 (float32 minimum) are nodata however they are tagged.
    valid &= np.abs(z) < 1e30
    meta["nodata_pixels"] = int(valid.size - valid.sum())
    scale, offset = _band_affine(band, meta)
    if scale != 1.0 or offset != 0.0:
        z = z * scale + offset
    area = _code(geo, "GTRasterTypeGeoKey") != 2  # 1 PixelIsArea, 2 PixelIsPoint
    meta["raster_type"] = "PixelIsArea" if area else "PixelIsPoint"
    x, y, georef = _pixel_axes(geo, rows, cols, 0.5 if area else 0.0)
    if not georef:
        meta["georeferencing"] = "none (pixel units)"
        crs: dict[str, Any] = {"kind": "local"}
        unit, xy_note = None, units_note(None, None, assumed="pixel units")
    else:
        crs, unit, xy_note = _crs(geo, float(np.ravel(x)[0]), float(np.ravel(y)[0]), meta)
    z_note = _vertical_unit(geo, band, unit)
    meta["units"] = {"xy": xy_note, "z": z_note}
    factor = float(xy_note["to_metres"])
    if factor != 1.0:
        x, y = x * factor, y * factor
        if "epsg" in crs:
            crs = metric_crs(crs)
    if z_note["to_metres"] != 1.0:
        z = z * float(z_note["to_metres"])
    if crs["kind"] == "geographic":
        meta["geographic_crs"] = crs.get("epsg")
        crs = {"kind": "geographic"}
    hint = floor_hint(z, valid)
    if hint:
        meta["hint"] = hint
    vertices, faces = grid_mesh(z, x, y, valid)
    meta.update({"rows": rows, "cols": cols, "compression": raster.compression})
    del raster, data, z, valid  # the grid's own arrays: not held through finish()
    return finish(
        vertices,
        faces,
        name=name or default_name(path),
        fmt="geotiff",
        crs=crs,
        meta=meta,
        maybe_geographic=crs["kind"] == "geographic",
    )


def _band_affine(band: dict[str, str], meta: dict[str, Any]) -> tuple[float, float]:
    """GDAL's band scale and offset (value = raw * scale + offset), (1, 0) if absent."""
    try:
        scale = float(band.get("scale", 1.0))
        offset = float(band.get("offset", 0.0))
    except ValueError:
        return 1.0, 0.0
    if not (np.isfinite(scale) and np.isfinite(offset)) or scale == 0.0:
        return 1.0, 0.0
    if scale != 1.0 or offset != 0.0:
        meta["band_scale_offset"] = [scale, offset]
    return scale, offset
