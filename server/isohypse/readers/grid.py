"""Regular grids to triangles: two per cell, cells touching nodata left out."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

# 25M nodes make 50M triangles (about 2.5 GB while reading), ten times the
# largest benchmark mesh; past that a grid should be cropped or decimated
# first, and a compressed raster claiming more is refused before decoding.
MAX_GRID_NODES = 25_000_000


def check_grid_size(rows: int, cols: int) -> None:
    """Refuse grids too big to triangulate, before reading their values."""
    if rows < 2 or cols < 2:
        raise InputError(f"grid of {rows} x {cols} nodes has no cells")
    if rows * cols > MAX_GRID_NODES:
        raise InputError(f"grid of {rows} x {cols} nodes exceeds the {MAX_GRID_NODES:,} node limit")


def grid_mesh(
    z: np.ndarray, x: np.ndarray, y: np.ndarray, valid: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate a regular (or affine) grid.

    Parameters
    ----------
    z : (rows, cols) float
        Node values.
    x, y : (cols,) and (rows,) float64, or both (rows, cols) float64
        Node coordinates: 1-D axes, or full 2-D arrays for rotated grids.
    valid : (rows, cols) bool, optional
        False at nodata nodes; defaults to ``isfinite(z)``.

    Returns
    -------
    vertices : (n, 3) float64
        The valid nodes, row-major.
    faces : (m, 3) int64
        Two triangles for every cell whose four corners are valid, split
        along the same diagonal everywhere; winding not yet normalised.
    """
    z = np.asarray(z)
    rows, cols = z.shape
    ok = np.isfinite(z) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(z))
    if x.ndim == 1:
        xx = np.broadcast_to(np.asarray(x, dtype=np.float64)[None, :], (rows, cols))
        yy = np.broadcast_to(np.asarray(y, dtype=np.float64)[:, None], (rows, cols))
    else:
        xx, yy = x, y
    index = np.full((rows, cols), -1, dtype=np.int64)
    n = int(ok.sum())
    if n < 3:
        raise InputError(f"grid has {n} valid nodes, needs at least 3")
    index[ok] = np.arange(n, dtype=np.int64)
    vertices = np.empty((n, 3), dtype=np.float64)
    vertices[:, 0] = xx[ok]
    vertices[:, 1] = yy[ok]
    vertices[:, 2] = z[ok]
    cell = ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, :-1] & ok[1:, 1:]
    a = index[:-1, :-1][cell]
    b = index[:-1, 1:][cell]
    c = index[1:, 1:][cell]
    d = index[1:, :-1][cell]
    if a.size == 0:
        raise InputError("grid has no cell whose four corners all hold data")
    # Wind counter-clockwise seen from above: the diagonal is the same, the
    # corner order depends on which way the axes run.
    if rows > 1 and cols > 1:
        dx = (xx[0, 1] - xx[0, 0], yy[0, 1] - yy[0, 0])
        dy = (xx[1, 0] - xx[0, 0], yy[1, 0] - yy[0, 0])
        with np.errstate(over="ignore", invalid="ignore"):
            flip = dx[0] * dy[1] - dx[1] * dy[0] < 0
        if flip:
            b, d = d, b
    faces = np.empty((2 * a.size, 3), dtype=np.int64)
    faces[0::2, 0], faces[0::2, 1], faces[0::2, 2] = a, b, c
    faces[1::2, 0], faces[1::2, 1], faces[1::2, 2] = a, c, d
    return vertices, faces


def axis(start: float, step: float, count: int) -> np.ndarray:
    """(count,) float64 coordinates ``start + i * step``."""
    return start + step * np.arange(count, dtype=np.float64)
