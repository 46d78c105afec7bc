"""The COARDS/CF NetCDF layout: a 2-D height variable over 1-D coordinate variables.

GMT 5 and later, GEBCO, ETOPO and GDAL write grids this way. The last two
non-unit dimensions of the height variable are y and x; their coordinate
variables give node positions (cell centres for pixel-registered grids) and
units; a CF ``grid_mapping`` may name a projected CRS.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..grid import check_grid_size
from .common import Layout, attr, is_degrees, length_note

X_NAMES = ["x", "lon", "longitude", "long", "easting", "nav_lon", "xc"]
Y_NAMES = ["y", "lat", "latitude", "northing", "nav_lat", "yc"]


def _coord(ds: Any, dim: str, names: list[str]) -> tuple[np.ndarray | None, str]:
    if dim in ds.variables and ds.variables[dim].ndim == 1:
        return np.asarray(ds.variables[dim][:], dtype=np.float64), dim
    for n in names:
        for vname, var in ds.variables.items():
            if vname.lower() == n and var.ndim == 1 and var.dimensions == (dim,):
                return np.asarray(var[:], dtype=np.float64), vname
    return None, dim


def grid_mapping(ds: Any, var: Any) -> dict[str, Any] | None:
    """A projected CRS from a CF ``grid_mapping`` (``crs_wkt``/``spatial_ref``), or None."""
    gm = attr(var, "grid_mapping")
    if not gm or str(gm) not in ds.variables:
        return None
    gvar = ds.variables[str(gm)]
    wkt = attr(gvar, "crs_wkt") or attr(gvar, "spatial_ref")
    if not wkt:
        return None
    try:
        from pyproj import CRS

        parsed = CRS.from_wkt(str(wkt))
    except Exception:  # unparseable WKT: keep the frame local
        return None
    if parsed.is_geographic:
        return None
    out: dict[str, Any] = {"kind": "projected", "wkt": str(wkt)}
    epsg = parsed.to_epsg()
    if epsg:
        out["epsg"] = int(epsg)
    return out


def read_cf(ds: Any, var: Any) -> Layout:
    """Read a COARDS/CF grid.

    Parameters
    ----------
    ds : netCDF4.Dataset
    var : netCDF4.Variable
        The height variable (other dimensions of length 1 are dropped).

    Returns
    -------
    Layout
        Rows along y as stored (ascending or descending); grids stored
        ``(x, y)`` are transposed.
    """
    dims = [d for d, n in zip(var.dimensions, var.shape, strict=False) if n != 1]
    ydim, xdim = dims[-2], dims[-1]
    ny, nx = ds.dimensions[ydim].size, ds.dimensions[xdim].size
    check_grid_size(ny, nx)
    xc, xname = _coord(ds, xdim, X_NAMES)
    yc, yname = _coord(ds, ydim, Y_NAMES)
    meta: dict[str, Any] = {"layout": "COARDS/CF (coordinate variables)"}
    xvar = yvar = None
    if xc is None or yc is None or xc.size != nx or yc.size != ny:
        meta["georeferencing"] = "none (node indices)"
        xc = np.arange(nx, dtype=np.float64)
        yc = np.arange(ny, dtype=np.float64)
        degrees = False
    else:
        xvar, yvar = ds.variables[xname], ds.variables[yname]
        degrees = is_degrees(xvar, xname) or is_degrees(yvar, yname)
    index = tuple(slice(None) if n != 1 else 0 for n in var.shape)
    z = np.ma.masked_invalid(var[index])
    if [d for d in var.dimensions if d in (ydim, xdim)] == [xdim, ydim]:
        z = z.T
    return Layout(
        z=z,
        x=xc,
        y=yc,
        degrees=degrees,
        xy_note={} if degrees else length_note((xvar, xname), (yvar, yname)),
        z_note=length_note((var, var.name)),
        xname=xname,
        meta=meta,
    )
