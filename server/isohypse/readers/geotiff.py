"""GeoTIFF rasters (tifffile) with their georeferencing tags.

Pixel positions come from ModelTiepoint + ModelPixelScale (or
ModelTransformation); PixelIsArea rasters place values at pixel centres.
The CRS comes from the GeoKeys (ProjectedCSType / GeographicType); geographic
rasters are projected, rasters in feet are scaled to metres.
"""

from __future__ import annotations

import logging
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..surface import Surface
from ._base import default_name, file_size, finish
from .grid import check_grid_size, grid_mesh

US_FOOT = 1200.0 / 3937.0
LINEAR_UNITS = {9001: ("m", 1.0), 9002: ("ft", 0.3048), 9003: ("US survey ft", US_FOOT)}


def _geokeys(tags: Any) -> dict[int, Any]:
    """Decode GeoKeyDirectory into key id -> value (ints, doubles or strings)."""
    out: dict[int, Any] = {}
    gkd = tags.get("GeoKeyDirectoryTag")
    if gkd is None:
        return out
    d = [int(v) for v in gkd.value]
    if len(d) < 4:
        return out
    n = d[3]
    doubles = tags.get("GeoDoubleParamsTag")
    ascii_ = tags.get("GeoAsciiParamsTag")
    for i in range(min(n, (len(d) - 4) // 4)):
        key, loc, count, off = d[4 + 4 * i : 8 + 4 * i]
        if loc == 0:
            out[key] = off
        elif loc == 34736 and doubles is not None:
            vals = doubles.value[off : off + count]
            out[key] = vals[0] if count == 1 else tuple(vals)
        elif loc == 34737 and ascii_ is not None:
            out[key] = str(ascii_.value)[off : off + count].rstrip("|")
    return out


def _tag_values(tags: Any, name: str) -> tuple[float, ...] | None:
    tag = tags.get(name)
    if tag is None:
        return None
    try:
        return tuple(float(v) for v in np.ravel(tag.value))
    except (TypeError, ValueError):
        return None


def _nodata(tags: Any) -> float | None:
    tag = tags.get("GDAL_NODATA")
    if tag is None:
        return None
    try:
        return float(str(tag.value).strip().strip("\x00"))
    except ValueError:
        return None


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


def _metric_crs(crs: dict[str, Any]) -> dict[str, Any]:
    """The CRS of coordinates scaled from feet to metres.

    A CRS whose own unit is the metre (a mis-tagged one) is kept; one defined
    in feet is rewritten as a PROJ string in metres so read-off inverts the
    scaled coordinates correctly.
    """
    try:
        from pyproj import CRS

        c = CRS.from_epsg(int(crs["epsg"]))
        unit = c.axis_info[0].unit_conversion_factor if c.axis_info else 1.0
        if abs(unit - 1.0) < 1e-12:
            return crs
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            proj4 = c.to_proj4()
    except Exception:  # unknown code: keep what the file says
        return crs
    proj4 = re.sub(r"\+(units|to_meter|vunits)=\S+", "", proj4)
    out = {k: v for k, v in crs.items() if k != "epsg"}
    out.update({"proj": " ".join(proj4.split()) + " +units=m", "source_epsg": int(crs["epsg"])})
    return out


def read_geotiff(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read band 1 of a GeoTIFF as a grid surface.

    Returns
    -------
    Surface
        One vertex per valid pixel (its centre for PixelIsArea), two
        triangles per cell of four valid pixels; ``crs`` from the GeoKeys.
    """
    import tifffile

    size = file_size(path)
    meta: dict[str, Any] = {}
    log = logging.getLogger("tifffile")
    level = log.level
    try:
        # tifffile logs tags it cannot parse (GDAL_NODATA "-3.4e+038" in float32
        # rasters); this reader parses that tag itself.
        log.setLevel(logging.CRITICAL)
        with warnings.catch_warnings(), tifffile.TiffFile(path) as tif:
            warnings.simplefilter("ignore")
            if not tif.pages:
                raise InputError("TIFF has no image")
            page = tif.pages.first
            if not isinstance(page, tifffile.TiffPage):
                raise InputError("TIFF first page is not an image")
            shape = page.shape
            rows, cols = int(page.imagelength), int(page.imagewidth)
            check_grid_size(rows, cols)
            # An uncompressed raster cannot be larger than the file.
            itemsize = np.dtype(page.dtype).itemsize if page.dtype is not None else 1
            if page.compression == 1 and rows * cols * itemsize > size:
                raise InputError(
                    f"TIFF claims {cols} x {rows} uncompressed pixels but the file has {size} bytes"
                )
            tags = page.tags
            keys = _geokeys(tags)
            nodata = _nodata(tags)
            scale = _tag_values(tags, "ModelPixelScaleTag")
            tie = _tag_values(tags, "ModelTiepointTag")
            trans = _tag_values(tags, "ModelTransformationTag")
            compression = str(getattr(page.compression, "name", page.compression))
            data = page.asarray()
    except InputError:
        raise
    except MemoryError:
        raise
    except Exception as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot read TIFF: {text[:160]}") from None
    finally:
        log.setLevel(level)
    if data.ndim == 3:
        # (samples, rows, cols) or (rows, cols, samples): keep the first band.
        data = data[0] if data.shape[0] != rows else data[:, :, 0]
        meta["bands"] = int(shape[0] if shape[0] != rows else shape[-1])
    if data.ndim != 2:
        raise InputError(f"TIFF image has shape {tuple(shape)}, expected one 2-D band")
    z = data.astype(np.float64)
    valid = np.isfinite(z)
    if nodata is not None and np.isfinite(nodata):
        # GDAL writes the nodata value as text; compare at the raster's precision.
        if data.dtype.kind == "f":
            valid &= data != np.asarray(nodata).astype(data.dtype)
        valid &= z != nodata
        meta["nodata"] = nodata
    # Values near -3.4e38 (float32 minimum) are nodata however they are tagged.
    valid &= np.abs(z) < 1e30
    meta["nodata_pixels"] = int(valid.size - valid.sum())
    area = int(keys.get(1025, 1)) != 2  # GTRasterTypeGeoKey: 1 PixelIsArea, 2 PixelIsPoint
    half = 0.5 if area else 0.0
    meta["raster_type"] = "PixelIsArea" if area else "PixelIsPoint"
    col_idx = np.arange(cols, dtype=np.float64) + half
    row_idx = np.arange(rows, dtype=np.float64) + half
    georef = True
    if trans is not None and len(trans) >= 16:
        m = np.asarray(trans[:16], dtype=np.float64).reshape(4, 4)
        if m[0, 1] == 0.0 and m[1, 0] == 0.0:
            x: np.ndarray = m[0, 3] + m[0, 0] * col_idx
            y: np.ndarray = m[1, 3] + m[1, 1] * row_idx
        else:
            cc, rr = np.meshgrid(col_idx, row_idx)
            x = m[0, 3] + m[0, 0] * cc + m[0, 1] * rr
            y = m[1, 3] + m[1, 0] * cc + m[1, 1] * rr
    elif scale is not None and tie is not None and len(scale) >= 2 and len(tie) >= 6:
        sx, sy = scale[0], scale[1]
        ti, tj, _, tx, ty, _ = tie[:6]
        x = tx + (col_idx - ti) * sx
        y = ty - (row_idx - tj) * sy
    else:
        georef = False
        x, y = col_idx - half, -(row_idx - half)
        meta["georeferencing"] = "none (pixel units)"
    crs: dict[str, Any] = {"kind": "local"}
    units = "m"
    model = int(keys.get(1024, 0))  # GTModelTypeGeoKey: 1 projected, 2 geographic
    pcs = keys.get(3072)
    gcs = keys.get(2048)
    factor = 1.0
    if georef and model == 2 or (georef and model == 0 and gcs and not pcs):
        crs = {"kind": "geographic", "epsg": int(gcs) if gcs and gcs != 32767 else 4326}
    elif georef and (model == 1 or pcs):
        crs = {"kind": "projected"}
        if pcs and int(pcs) != 32767:
            crs["epsg"] = int(pcs)
        unit_code = int(keys.get(3076, 9001))
        unit_name, factor = LINEAR_UNITS.get(unit_code, ("m", 1.0))
        if unit_code == 9001 and "epsg" in crs:
            x0 = float(np.ravel(x)[0])
            y0 = float(np.ravel(y)[0])
            if _feet_hint(int(crs["epsg"]), x0, y0):
                unit_name, factor = "US survey ft", US_FOOT
                meta["units_note"] = (
                    f"EPSG:{crs['epsg']} says metres but the coordinates fit its area only in "
                    "US survey feet; x, y, z read as US survey feet"
                )
        if factor != 1.0:
            meta["source_units"] = unit_name
        if 3073 in keys:
            crs["citation"] = str(keys[3073])
    # Elevation units: VerticalUnitsGeoKey when given, else those of x, y.
    vfactor = factor
    vunit = keys.get(4099)
    if vunit is not None and int(vunit) in LINEAR_UNITS:
        vfactor = LINEAR_UNITS[int(vunit)][1]
        if vfactor != 1.0:
            meta["source_vertical_units"] = LINEAR_UNITS[int(vunit)][0]
    if factor != 1.0 or vfactor != 1.0:
        x, y, z = x * factor, y * factor, z * vfactor
    if factor != 1.0 and "epsg" in crs:
        crs = _metric_crs(crs)
    if crs["kind"] == "geographic":
        meta["geographic_crs"] = crs.get("epsg")
        crs = {"kind": "geographic"}
    vertices, faces = grid_mesh(z, x, y, valid)
    meta.update({"rows": rows, "cols": cols, "compression": compression})
    return finish(
        vertices,
        faces,
        name=name or default_name(path),
        fmt="geotiff",
        crs=crs,
        units=units,
        meta=meta,
        maybe_geographic=crs["kind"] == "geographic",
    )
