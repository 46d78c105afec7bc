"""The old GMT NetCDF layout: flat ``z``, ``x_range``/``y_range``/``z_range``, ``dimension``.

GMT 3 and 4 wrote grids this way (``grdreformat ... =cf``); row 0 is the
top (north) and the extent is given by ranges instead of coordinate
variables. Units are the ``units`` attributes of the range variables.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import InputError
from ..grid import axis, check_grid_size
from .common import Layout, length_note


def is_gmt_layout(ds: Any, var: Any) -> bool:
    """Whether the height variable is the old layout's flat ``z``."""
    return bool(var.ndim == 1 and "x_range" in ds.variables and "dimension" in ds.variables)


def read_gmt(ds: Any, var: Any, *, pixel: bool) -> Layout:
    """Read the old GMT layout.

    Parameters
    ----------
    ds : netCDF4.Dataset
    var : netCDF4.Variable
        The flat ``z``.
    pixel : bool
        Pixel registration (``node_offset = 1``): the ranges are cell edges.

    Returns
    -------
    Layout
    """
    nx, ny = (int(v) for v in np.ravel(ds.variables["dimension"][:])[:2])
    check_grid_size(ny, nx)
    if var.shape[0] != nx * ny:
        raise InputError(f"GMT grid: z has {var.shape[0]} values for {nx} x {ny} nodes")
    if "y_range" not in ds.variables:
        raise InputError("GMT grid: has x_range but no y_range")
    xrange_var, yrange_var = ds.variables["x_range"], ds.variables["y_range"]
    xr = np.asarray(xrange_var[:], dtype=np.float64)
    yr = np.asarray(yrange_var[:], dtype=np.float64)
    if xr.size < 2 or yr.size < 2:
        raise InputError("GMT grid: x_range and y_range need two values each")
    dx = (xr[1] - xr[0]) / (nx if pixel else max(nx - 1, 1))
    dy = (yr[1] - yr[0]) / (ny if pixel else max(ny - 1, 1))
    off = 0.5 if pixel else 0.0
    x = axis(xr[0] + off * dx, dx, nx)
    y = axis(yr[1] - off * dy, -dy, ny)  # row 0 is the north edge
    z = np.ma.masked_invalid(var[:]).reshape(ny, nx)
    degrees = "deg" in str(getattr(xrange_var, "units", "")).lower()
    z_range = ds.variables.get("z_range")
    return Layout(
        z=z,
        x=x,
        y=y,
        degrees=degrees,
        xy_note=length_note((xrange_var, "x_range")) if not degrees else {},
        z_note=length_note((z_range, "z_range"), (var, "z")),
        xname="x",
        meta={"layout": "GMT (x_range, y_range, flat z)"},
    )
