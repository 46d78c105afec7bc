"""Small generated grid files for the reader tests: GeoTIFFs with GeoKeys, GMT/CF NetCDF."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def write_geotiff(path: Path, z: np.ndarray, *, epsg: int = 32615,
                  origin: tuple[float, float] = (500000.0, 4000000.0),
                  scale: tuple[float, float] = (2.0, 3.0), nodata: str | None = None,
                  geographic: bool = False, point: bool = False, compression: Any = None,
                  linear_units: int | None = None, vertical_units: int | None = None,
                  dtype: Any = np.float32, gdal_metadata: str | None = None,
                  photometric: str | None = None, **tiff_kwargs: Any) -> None:  # fmt: skip
    """Write ``z`` (rows, cols) or (rows, cols, bands) as a GeoTIFF with GeoKeys.

    Parameters
    ----------
    z : (rows, cols) or (rows, cols, bands) array
    epsg : int
        ProjectedCSTypeGeoKey (or GeographicTypeGeoKey when ``geographic``).
    linear_units, vertical_units : int, optional
        ProjLinearUnitsGeoKey (3076), VerticalUnitsGeoKey (4099), EPSG unit codes.
    nodata : str, optional
        The GDAL_NODATA tag's text.
    gdal_metadata : str, optional
        The GDAL_METADATA tag's XML.
    **tiff_kwargs
        Passed to ``tifffile.imwrite`` (``planarconfig``).
    """
    import tifffile

    model = 2 if geographic else 1
    keys = [1, 1, 0, 3, 1024, 0, 1, model, 1025, 0, 1, 2 if point else 1]
    keys += [2048, 0, 1, epsg] if geographic else [3072, 0, 1, epsg]
    if linear_units is not None:
        keys += [3076, 0, 1, linear_units]
    if vertical_units is not None:
        keys += [4099, 0, 1, vertical_units]
    keys[3] = (len(keys) - 4) // 4
    extratags: list[tuple[int, int, int, Any, bool]] = [
        (33550, 12, 3, (scale[0], scale[1], 0.0), False),
        (33922, 12, 6, (0.0, 0.0, 0.0, origin[0], origin[1], 0.0), False),
        (34735, 3, len(keys), tuple(keys), False),
    ]
    if gdal_metadata is not None:
        extratags.append((42112, 2, 0, gdal_metadata, False))
    if nodata is not None:
        extratags.append((42113, 2, 0, nodata, False))
    tifffile.imwrite(path, np.asarray(z).astype(dtype), extratags=extratags,
                     compression=compression, photometric=photometric, **tiff_kwargs)  # fmt: skip


def write_cf(path: Path, z: Any, x: np.ndarray, y: np.ndarray, *, xname: str = "lon",
             yname: str = "lat", xy_units: str | None = "degrees_east", zname: str = "z",
             dtype: str = "f4", fmt: str = "NETCDF4", **zattrs: Any) -> None:  # fmt: skip
    """Write ``z`` (ny, nx) as a COARDS/CF grid over coordinate variables (GMT 5 layout).

    ``zattrs`` become attributes of the height variable; ``_FillValue`` is
    passed at creation as netCDF4 requires. Masked cells of ``z`` are written
    as the fill value.
    """
    import netCDF4

    with netCDF4.Dataset(path, "w", format=fmt) as ds:
        ds.createDimension(yname, len(y))
        ds.createDimension(xname, len(x))
        vx = ds.createVariable(xname, "f8", (xname,))
        vy = ds.createVariable(yname, "f8", (yname,))
        if xy_units is not None:
            vx.units = xy_units
            vy.units = xy_units.replace("east", "north")
        vx[:], vy[:] = x, y
        fill = zattrs.pop("_FillValue", None)
        v = ds.createVariable(zname, dtype, (yname, xname), fill_value=fill)
        v.set_auto_mask(False)  # write the raw codes, fill and missing values included
        for key, value in zattrs.items():
            v.setncattr(key, value)
        v[:] = np.ma.filled(z, fill if fill is not None else np.nan)


def write_gmt_old(path: Path, z: np.ndarray, x_range: tuple[float, float],
                  y_range: tuple[float, float], *, x_units: str, z_units: str) -> None:  # fmt: skip
    """Write ``z`` (ny, nx) in the old GMT layout (x_range, y_range, z_range, dimension, flat z)."""
    import netCDF4

    ny, nx = z.shape
    with netCDF4.Dataset(path, "w", format="NETCDF3_CLASSIC") as ds:
        ds.createDimension("side", 2)
        ds.createDimension("xysize", nx * ny)
        xr = ds.createVariable("x_range", "f8", ("side",))
        xr.units = x_units
        xr[:] = x_range
        yr = ds.createVariable("y_range", "f8", ("side",))
        yr.units = x_units
        yr[:] = y_range
        zr = ds.createVariable("z_range", "f8", ("side",))
        zr.units = z_units
        zr[:] = [float(np.nanmin(z)), float(np.nanmax(z))]
        ds.createVariable("spacing", "f8", ("side",))[:] = [
            (x_range[1] - x_range[0]) / (nx - 1), (y_range[1] - y_range[0]) / (ny - 1)]  # fmt: skip
        ds.createVariable("dimension", "i4", ("side",))[:] = [nx, ny]
        vz = ds.createVariable("z", "f4", ("xysize",))
        vz.node_offset = np.int32(0)
        vz[:] = z.ravel()  # row 0 is the north edge
