"""NetCDF grids (netCDF4): GMT, COARDS/CF, GEBCO, ETOPO; NetCDF-4 and classic.

The height variable is found by name (``z``, ``elevation``, ``Band1``, ...)
or as the only 2-D variable (:func:`.common.pick_height`); its layout module
reads the grid: :mod:`.cf` for coordinate variables (GMT 5+, CF, COARDS),
:mod:`.gmt` for the old GMT layout (``x_range``, ``y_range``,
``dimension``, flat ``z``). Nodata: netCDF4 masks ``_FillValue``,
``missing_value`` and ``valid_*`` cells, NaN cells are masked too; no vertex
is made for any of them. ``scale_factor``/``add_offset`` are applied.
Units stated by the file (``units``, or a GMT ``long_name`` like
``"z [km]"``) are converted to metres. Coordinates are node positions, so
pixel-registered grids (GMT ``node_offset = 1``) already give cell centres.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InputError
from ...limits import Estimate, grid_estimate
from ...surface import Surface
from .._base import default_name, finish
from ..grid import floor_hint, grid_mesh
from ..projected import axis_unit, metric_crs
from ..units import units_note
from .cf import grid_mapping, read_cf
from .classic import check_classic_header
from .common import DEPTH_STANDARD, Layout, attr, declared_nodata, pick_height, text_attr
from .gmt import is_gmt_layout, read_gmt


def _open(path: Path) -> Any:
    import netCDF4

    with open(path, "rb") as fh:
        classic = fh.read(3) == b"CDF"
    if classic:  # netCDF-C trusts a classic header's counts: see .classic
        check_classic_header(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return netCDF4.Dataset(str(path), "r")
    except OSError as exc:
        reason = exc.strerror or (str(exc).splitlines()[0] if str(exc) else "unreadable")
        raise InputError(
            f"cannot open NetCDF ({str(reason)[:120]}): corrupt or truncated"
        ) from None
    except UnicodeDecodeError:
        # Found by tests/fuzz: netCDF4 decodes dimension and variable names as UTF-8.
        raise InputError("cannot open NetCDF (a name is not UTF-8): corrupt") from None


def _pixel_registered(ds: Any, var: Any) -> bool:
    node_offset = attr(var, "node_offset", attr(ds, "node_offset", 0))
    try:
        return int(np.ravel(node_offset)[0]) == 1
    except (TypeError, ValueError, IndexError):
        return False


def _read_layout(ds: Any, meta: dict[str, Any]) -> tuple[Layout, dict[str, Any] | None, bool]:
    """The grid, a projected CRS if stated, and whether the values are depths."""
    meta["data_model"] = ds.data_model
    vname, var = pick_height(ds)
    meta["variable"] = vname
    pixel = _pixel_registered(ds, var)
    meta["registration"] = "pixel" if pixel else "gridline"
    nodata = declared_nodata(var)
    if nodata:
        meta["nodata"] = nodata
    layout = read_gmt(ds, var, pixel=pixel) if is_gmt_layout(ds, var) else read_cf(ds, var)
    positive = text_attr(var, "positive").lower()
    std = text_attr(var, "standard_name").lower()
    is_depth = vname.lower() == "depth" or positive == "down" or std in DEPTH_STANDARD
    return layout, grid_mapping(ds, var), is_depth


def estimate_netcdf(path: Path) -> Estimate | None:
    """Cost of the height variable's grid from its dimensions (no value is read)."""
    ds = _open(path)
    try:
        _, var = pick_height(ds)
        if is_gmt_layout(ds, var):
            nx, ny = (int(v) for v in np.ravel(ds.variables["dimension"][:])[:2])
        else:
            shape = [n for n in var.shape if n != 1]
            if len(shape) < 2:
                return None
            ny, nx = int(shape[-2]), int(shape[-1])
    except (KeyError, IndexError, ValueError, TypeError, RuntimeError):
        return None
    finally:
        ds.close()
    return grid_estimate(ny, nx)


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
        One vertex per valid node, triangles between valid nodes
        (:func:`~isohypse.readers.grid.grid_mesh`); lon/lat grids
        projected; x, y, z in metres.
    """
    meta: dict[str, Any] = {}
    ds = _open(path)
    try:
        layout, projected, is_depth = _read_layout(ds, meta)
        title = text_attr(ds, "title")
    except InputError:
        raise
    except (KeyError, IndexError, ValueError, TypeError, RuntimeError, OSError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot read NetCDF grid: {text[:160]}") from None
    finally:
        ds.close()
    meta.update(layout.meta)
    z = np.ma.filled(layout.z.astype(np.float64), np.nan)
    valid = np.isfinite(z)
    meta["nodata_nodes"] = int(valid.size - valid.sum())
    meta["rows"], meta["cols"] = int(z.shape[0]), int(z.shape[1])
    if is_depth:
        meta["value"] = "elevation (as stored)" if elevation_up else "elevation = -depth"
        if not elevation_up:
            z = -z
    x, y = layout.x, layout.y
    xy_note = layout.xy_note
    if projected is not None and not layout.degrees and not (xy_note or {}).get("unit"):
        # No 'units' on x, y: they are in the unit of the CRS the grid_mapping names.
        unit = axis_unit(projected)
        if unit is not None:
            xy_note = units_note(unit, "the CRS of the grid_mapping")
    meta["units"] = {"z": layout.z_note}
    if xy_note:
        meta["units"]["xy"] = xy_note
        factor = float(xy_note["to_metres"])
        if factor != 1.0:
            x, y = x * factor, y * factor
            if projected is not None:
                projected = metric_crs(projected)
    zf = float(layout.z_note["to_metres"])
    if zf != 1.0:
        z = z * zf
    hint = floor_hint(z, valid)
    if hint:
        meta["hint"] = hint
    vertices, faces = grid_mesh(z, x, y, valid)
    degrees = layout.degrees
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
        # An x named "x" or "lon" with no unit may hold degrees; one in metres never does.
        maybe_geographic=degrees
        or (
            projected is None
            and layout.xname.lower() in ("x", "lon")
            and not (xy_note or {}).get("unit")
        ),
    )
