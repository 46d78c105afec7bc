"""NetCDF grids (netCDF4): GMT/COARDS/CF, GEBCO, ETOPO; NetCDF-4 and classic.

The height variable is found by name (``z``, ``elevation``, ``Band1``, ...)
or as the only 2-D variable; its last two dimensions are y and x with 1-D
coordinate variables, or the old GMT layout (``x_range``, ``y_range``,
``dimension``, flat ``z``). ``_FillValue``/``missing_value`` cells are left
out and ``scale_factor``/``add_offset`` applied (netCDF4 does both).
Coordinates are node positions, so pixel-registered grids (GMT
``node_offset = 1``) already give cell centres.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..surface import Surface
from ._base import default_name, finish
from .grid import axis, check_grid_size, grid_mesh

Z_NAMES = ["z", "elevation", "elev", "height", "topo", "topography", "bathymetry", "bathy",
           "depth", "altitude", "band1", "dem", "zb", "h", "data"]  # fmt: skip
X_NAMES = ["x", "lon", "longitude", "long", "easting", "nav_lon", "xc"]
Y_NAMES = ["y", "lat", "latitude", "northing", "nav_lat", "yc"]
DEPTH_STANDARD = {"sea_floor_depth_below_geoid", "sea_floor_depth", "depth",
                  "sea_floor_depth_below_sea_surface", "sea_floor_depth_below_mean_sea_level"}  # fmt: skip


def _attr(var: Any, name: str, default: Any = None) -> Any:
    try:
        return var.getncattr(name)
    except (AttributeError, KeyError):
        return default


def _is_degrees(var: Any, name: str) -> bool:
    units = str(_attr(var, "units", "") or "").lower()
    std = str(_attr(var, "standard_name", "") or "").lower()
    return "degree" in units or std in ("longitude", "latitude") or name.lower() in (
        "lon", "longitude", "lat", "latitude", "nav_lon", "nav_lat",
    )  # fmt: skip


def _pick_height(ds: Any) -> tuple[str, Any]:
    candidates = []
    for vname, var in ds.variables.items():
        dims = [d for d, n in zip(var.dimensions, var.shape, strict=False) if n != 1]
        if var.dtype.kind not in "iuf":
            continue
        if len(dims) == 2 or (vname.lower() == "z" and var.ndim == 1 and "x_range" in ds.variables):
            candidates.append((vname, var))
    if not candidates:
        raise InputError("NetCDF file has no 2-D numeric variable to read as heights")
    coords = set(ds.dimensions)

    def rank(item: tuple[str, Any]) -> tuple[int, int]:
        vname, var = item
        low = vname.lower()
        std = str(_attr(var, "standard_name", "") or "").lower()
        if low in Z_NAMES:
            r = Z_NAMES.index(low)
        elif std in ("height", "altitude", "surface_altitude") or std in DEPTH_STANDARD:
            r = len(Z_NAMES)
        elif vname in coords:
            r = 10_000
        else:
            r = 1000
        return (r, -int(np.prod(var.shape)))

    return min(candidates, key=rank)


def _coord(ds: Any, dim: str, names: list[str]) -> tuple[np.ndarray | None, str]:
    if dim in ds.variables and ds.variables[dim].ndim == 1:
        return np.asarray(ds.variables[dim][:], dtype=np.float64), dim
    for n in names:
        for vname, var in ds.variables.items():
            if vname.lower() == n and var.ndim == 1 and var.dimensions == (dim,):
                return np.asarray(var[:], dtype=np.float64), vname
    return None, dim


def _grid_mapping(ds: Any, var: Any) -> dict[str, Any] | None:
    """A projected CRS from a CF ``grid_mapping`` (``crs_wkt``/``spatial_ref``), or None."""
    gm = _attr(var, "grid_mapping")
    if not gm or str(gm) not in ds.variables:
        return None
    gvar = ds.variables[str(gm)]
    wkt = _attr(gvar, "crs_wkt") or _attr(gvar, "spatial_ref")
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


def read_netcdf(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read a NetCDF elevation grid.

    Parameters
    ----------
    path : Path
    elevation_up : bool
        For variables that store depth (named ``depth`` or ``positive =
        "down"``): take values as elevation instead of negating them.
    name : str, optional

    Returns
    -------
    Surface
        One vertex per valid node, two triangles per valid cell; lon/lat
        grids projected.
    """
    import netCDF4

    meta: dict[str, Any] = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = netCDF4.Dataset(str(path), "r")
    except OSError as exc:
        reason = exc.strerror or (str(exc).splitlines()[0] if str(exc) else "unreadable")
        raise InputError(
            f"cannot open NetCDF ({str(reason)[:120]}): corrupt or truncated"
        ) from None
    try:
        meta["data_model"] = ds.data_model
        vname, var = _pick_height(ds)
        meta["variable"] = vname
        gattrs = {a: _attr(ds, a) for a in ds.ncattrs()}
        title = str(gattrs.get("title", "") or "")
        node_offset = _attr(var, "node_offset", gattrs.get("node_offset", 0))
        try:
            pixel = int(np.ravel(node_offset)[0]) == 1
        except (TypeError, ValueError):
            pixel = False
        meta["registration"] = "pixel" if pixel else "gridline"
        if var.ndim == 1:
            # Old GMT layout: flat z, row 0 at the top (north).
            nx, ny = (int(v) for v in np.ravel(ds.variables["dimension"][:])[:2])
            check_grid_size(ny, nx)
            if var.shape[0] != nx * ny:
                raise InputError(f"GMT grid: z has {var.shape[0]} values for {nx} x {ny} nodes")
            xr = np.asarray(ds.variables["x_range"][:], dtype=np.float64)
            yr = np.asarray(ds.variables["y_range"][:], dtype=np.float64)
            dx = (xr[1] - xr[0]) / (nx if pixel else max(nx - 1, 1))
            dy = (yr[1] - yr[0]) / (ny if pixel else max(ny - 1, 1))
            off = 0.5 if pixel else 0.0
            x = axis(xr[0] + off * dx, dx, nx)
            y = axis(yr[1] - off * dy, -dy, ny)
            zm = np.ma.masked_invalid(var[:]).reshape(ny, nx)
            degrees = "deg" in str(_attr(ds.variables["x_range"], "units", "")).lower()
            xname = "x"
        else:
            dims = [d for d, n in zip(var.dimensions, var.shape, strict=False) if n != 1]
            ydim, xdim = dims[-2], dims[-1]
            ny, nx = ds.dimensions[ydim].size, ds.dimensions[xdim].size
            check_grid_size(ny, nx)
            xc, xname = _coord(ds, xdim, X_NAMES)
            yc, yname = _coord(ds, ydim, Y_NAMES)
            if xc is None or yc is None or xc.size != nx or yc.size != ny:
                meta["georeferencing"] = "none (node indices)"
                xc = np.arange(nx, dtype=np.float64)
                yc = np.arange(ny, dtype=np.float64)
                degrees = False
            else:
                degrees = _is_degrees(ds.variables[xname], xname) or _is_degrees(
                    ds.variables[yname], yname
                )
            x, y = xc, yc
            index = tuple(slice(None) if n != 1 else 0 for n in var.shape)
            raw = var[index]
            zm = np.ma.masked_invalid(raw)
            if [d for d in var.dimensions if d in (ydim, xdim)] == [xdim, ydim]:
                zm = zm.T
        projected = _grid_mapping(ds, var)
        units = str(_attr(var, "units", "") or "")
        positive = str(_attr(var, "positive", "") or "").lower()
        std = str(_attr(var, "standard_name", "") or "").lower()
        is_depth = vname.lower() == "depth" or positive == "down" or std in DEPTH_STANDARD
    except InputError:
        raise
    except (KeyError, IndexError, ValueError, TypeError, RuntimeError, OSError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot read NetCDF grid: {text[:160]}") from None
    finally:
        ds.close()
    z = np.ma.filled(zm.astype(np.float64), np.nan)
    valid = np.isfinite(z)
    meta["nodata_nodes"] = int(valid.size - valid.sum())
    meta["rows"], meta["cols"] = int(z.shape[0]), int(z.shape[1])
    if units:
        meta["z_units"] = units
    if is_depth:
        meta["value"] = "elevation (as stored)" if elevation_up else "elevation = -depth"
        if not elevation_up:
            z = -z
    vertices, faces = grid_mesh(z, x, y, valid)
    crs: dict[str, Any] = {"kind": "geographic"} if degrees else {"kind": "local"}
    if not degrees and projected is not None:
        crs = projected
    return finish(
        vertices,
        faces,
        name=name or default_name(path, title if "grdreformat" not in title else None),
        fmt="netcdf",
        crs=crs,
        meta=meta,
        maybe_geographic=degrees or (projected is None and xname.lower() in ("x", "lon")),
    )
