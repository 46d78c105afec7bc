"""What both NetCDF layouts share: attributes, the height variable, unit strings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import InputError
from ..units import bracketed_unit, parse_length, units_note

Z_NAMES = ["z", "elevation", "elev", "height", "topo", "topography", "bathymetry", "bathy",
           "depth", "altitude", "band1", "dem", "zb", "h", "data"]  # fmt: skip
DEPTH_STANDARD = {"sea_floor_depth_below_geoid", "sea_floor_depth", "depth",
                  "sea_floor_depth_below_sea_surface", "sea_floor_depth_below_mean_sea_level"}  # fmt: skip


@dataclass
class Layout:
    """A height grid as one layout module found it, before units and signs.

    Parameters
    ----------
    z : (ny, nx) masked float array
        Values as stored (scale/offset applied), masked where nodata.
    x, y : (nx,) and (ny,) float64
        Node coordinates in the file's units.
    degrees : bool
        x, y are longitude/latitude.
    xy_note : dict
        Units note of x, y (:func:`~isohypse.readers.units.units_note`).
    z_note : dict
        Units note of z.
    xname : str
        Name of the x coordinate (``"x"``/``"lon"`` hint a lon/lat grid).
    meta : dict
        What the layout found (registration, georeferencing).
    """

    z: np.ma.MaskedArray
    x: np.ndarray
    y: np.ndarray
    degrees: bool
    xy_note: dict[str, Any]
    z_note: dict[str, Any]
    xname: str = "x"
    meta: dict[str, Any] = field(default_factory=dict)


def attr(var: Any, name: str, default: Any = None) -> Any:
    """An attribute of a netCDF4 variable or dataset, or ``default``."""
    try:
        return var.getncattr(name)
    except (AttributeError, KeyError):
        return default


def text_attr(var: Any, name: str) -> str:
    """A string attribute, stripped ('' when absent)."""
    value = attr(var, name, "")
    if isinstance(value, bytes):
        value = value.decode("latin-1")
    return str(value if value is not None else "").strip()


def is_degrees(var: Any, name: str) -> bool:
    """Whether a coordinate variable holds longitude or latitude degrees."""
    units = text_attr(var, "units").lower()
    std = text_attr(var, "standard_name").lower()
    return "degree" in units or std in ("longitude", "latitude") or name.lower() in (
        "lon", "longitude", "lat", "latitude", "nav_lon", "nav_lat",
    )  # fmt: skip


def pick_height(ds: Any) -> tuple[str, Any]:
    """The variable to read as heights: by name, standard name, else the largest 2-D one.

    Returns
    -------
    name : str
    variable : netCDF4.Variable
        2-D (after dropping length-1 dimensions), or the old GMT layout's flat ``z``.
    """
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
        std = text_attr(var, "standard_name").lower()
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


def length_note(*sources: tuple[Any, str]) -> dict[str, Any]:
    """Units note from the first variable that states a unit.

    Parameters
    ----------
    *sources : (variable, label)
        Variables to ask in turn (``units``, then a GMT ``long_name`` holding
        ``"... [km]"`` or only a unit name) and how to name each in the note.

    Returns
    -------
    dict
        :func:`~isohypse.readers.units.units_note` of the unit applied.
    """
    for var, label in sources:
        if var is None:
            continue
        units = text_attr(var, "units")
        # GMT writes "user_z_unit" (and the like) when nobody said.
        if units and not units.lower().startswith("user_"):
            unit = parse_length(units)
            return units_note(unit, f"NetCDF 'units' of {label}", stated=units)
        long_name = text_attr(var, "long_name")
        unit = bracketed_unit(long_name) or parse_length(long_name)
        if unit is not None:
            return units_note(unit, f"GMT long_name {long_name!r} of {label}")
    return units_note(None, None)


def declared_nodata(var: Any) -> dict[str, Any]:
    """The nodata conventions a variable declares (netCDF4 masks all of them when reading).

    Returns
    -------
    dict
        Any of ``_FillValue``, ``missing_value``, ``valid_min``, ``valid_max``,
        ``valid_range`` as plain numbers or lists.
    """
    out: dict[str, Any] = {}
    for key in ("_FillValue", "missing_value", "valid_min", "valid_max", "valid_range"):
        value = attr(var, key)
        if value is None:
            continue
        arr = np.ravel(np.asarray(value, dtype=np.float64))
        out[key] = float(arr[0]) if arr.size == 1 else [float(v) for v in arr]
    return out
