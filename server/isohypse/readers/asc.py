"""ESRI ASCII grids (``.asc``): a keyword header, then rows from north to south."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..limits import Estimate, grid_estimate
from ..surface import Surface
from ._base import check_count, default_name, file_size, finish, floats
from .grid import axis, check_grid_size, floor_hint, grid_mesh

KEYS = {"ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter", "cellsize",
        "dx", "dy", "nodata_value", "xllcentre", "yllcentre"}  # fmt: skip


def _header(data: bytes) -> tuple[dict[str, float], int]:
    """The keyword header (lower-case keys) and the offset of the first value."""
    header: dict[str, float] = {}
    pos = 0
    while True:
        end = data.find(b"\n", pos)
        line = data[pos : end if end >= 0 else len(data)]
        parts = line.split()
        if len(parts) != 2 or parts[0].decode("latin-1").lower() not in KEYS:
            break
        try:
            header[parts[0].decode("latin-1").lower()] = float(parts[1])
        except ValueError:
            raise InputError(f"ASC header value {parts[1][:20]!r} is not a number") from None
        if end < 0:
            pos = len(data)
            break
        pos = end + 1
    return header, pos


def _cells(header: dict[str, float], key: str) -> int:
    """``ncols`` or ``nrows`` as a count: float() took "6e036008" as infinity (found by tests/fuzz)."""
    if key not in header:
        raise InputError(f"ASC header lacks {key}")
    value = header[key]
    if not math.isfinite(value) or value < 0 or value != math.floor(value):
        raise InputError(f"ASC header {key} {value:g} is not a whole number of cells")
    return int(value)


def estimate_asc(path: Path) -> Estimate | None:
    """Cost of the grid its header declares (the values are not parsed)."""
    with open(path, "rb") as fh:
        header, _ = _header(fh.read(4096))
    if "ncols" not in header or "nrows" not in header:
        return None
    rows, cols = _cells(header, "nrows"), _cells(header, "ncols")
    # The text is held while its values are parsed into float64.
    return grid_estimate(rows, cols, extra_bytes=file_size(path) + 8 * rows * cols)


def read_asc(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read an ESRI ASCII grid.

    Returns
    -------
    Surface
        Vertices at cell centres (``xllcorner`` + half a cell, or
        ``xllcenter``), NODATA cells left out; ``crs`` local (a ``.prj``
        beside the file is not read: no other file is opened).
    """
    size = file_size(path)
    with open(path, "rb") as fh:
        data = fh.read()
    header, pos = _header(data)
    cols, rows = _cells(header, "ncols"), _cells(header, "nrows")
    check_grid_size(rows, cols)
    check_count(rows * cols, 2, size - pos, "grid values")
    dx = header.get("dx", header.get("cellsize"))
    dy = header.get("dy", header.get("cellsize"))
    if dx is None or dy is None or dx <= 0 or dy <= 0:
        raise InputError("ASC header lacks a positive cellsize")
    if "xllcorner" in header:
        x0 = header["xllcorner"] + 0.5 * dx
    else:
        x0 = header.get("xllcenter", header.get("xllcentre", 0.0))
    if "yllcorner" in header:
        y0 = header["yllcorner"] + 0.5 * dy
    else:
        y0 = header.get("yllcenter", header.get("yllcentre", 0.0))
    values = floats(data[pos:], "ASC values")
    del data  # the text: not held while the grid is made
    if values.size < rows * cols:
        raise InputError(f"ASC truncated: {values.size} values for {cols} x {rows} cells")
    z = values[: rows * cols].reshape(rows, cols)
    valid = np.isfinite(z)
    meta: dict[str, Any] = {"rows": rows, "cols": cols, "cellsize": [dx, dy]}
    if "nodata_value" in header:
        valid &= z != header["nodata_value"]
        meta["nodata"] = header["nodata_value"]
    meta["nodata_cells"] = int(valid.size - valid.sum())
    x = axis(x0, dx, cols)
    y = axis(y0 + (rows - 1) * dy, -dy, rows)  # first row is the northernmost
    hint = floor_hint(z, valid)
    if hint:
        meta["hint"] = hint
    vertices, faces = grid_mesh(z, x, y, valid)
    del values, z, valid
    return finish(vertices, faces, name=name or default_name(path), fmt="asc", meta=meta,
                  maybe_geographic=dx < 1.0 and dy < 1.0)  # fmt: skip
