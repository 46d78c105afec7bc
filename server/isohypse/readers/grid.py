"""Regular grids to triangles: two per cell of valid nodes, one where a corner is nodata."""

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
    """Triangulate a regular (or affine) grid, leaving nodata nodes out.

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
        The valid nodes, row-major (nodes no triangle uses are still here:
        :func:`~isohypse.readers._base.finish` drops them).
    faces : (m, 3) int64
        Two triangles for every cell whose four corners are valid, split
        along the same diagonal everywhere, then one triangle for every cell
        with exactly three valid corners (so an edge of nodata is cut
        diagonally through the cell instead of in steps of whole cells). A
        valid node with no valid cell around it (a lone pixel, or a line of
        pixels one wide) makes no triangle. Wound counter-clockwise in x, y.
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
    # Corners of every cell in order around it: a (r, c), b (r, c+1), c (r+1, c+1), d (r+1, c).
    corners = [index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]]
    has = [ok[:-1, :-1], ok[:-1, 1:], ok[1:, 1:], ok[1:, :-1]]
    full = has[0] & has[1] & has[2] & has[3]
    # Exactly three corners: the one missing is i; the other three, kept in cyclic
    # order, make one triangle wound like the cell's pair.
    missing = [has[(i + 1) % 4] & has[(i + 2) % 4] & has[(i + 3) % 4] & ~has[i] for i in range(4)]
    n_three = [int(np.count_nonzero(m)) for m in missing]
    # Wind counter-clockwise seen from above: which way round a-b-c-d runs
    # depends on which way the axes run.
    dx = (xx[0, 1] - xx[0, 0], yy[0, 1] - yy[0, 0])
    dy = (xx[1, 0] - xx[0, 0], yy[1, 0] - yy[0, 0])
    with np.errstate(over="ignore", invalid="ignore"):
        flip = bool(dx[0] * dy[1] - dx[1] * dy[0] < 0)
    a, b, c, d = corners
    if flip:
        b, d = d, b
    n_full = 2 * int(np.count_nonzero(full))
    faces = np.empty((n_full + sum(n_three), 3), dtype=np.int64)
    # One corner array at a time: the largest temporary is one index per cell.
    faces[0:n_full:2, 0] = faces[1:n_full:2, 0] = a[full]
    faces[0:n_full:2, 1] = b[full]
    faces[0:n_full:2, 2] = faces[1:n_full:2, 1] = c[full]
    faces[1:n_full:2, 2] = d[full]
    row = n_full
    for i in range(4):
        if not n_three[i]:
            continue
        order = [(i + k) % 4 for k in (1, 2, 3)]
        for col, j in enumerate(order[::-1] if flip else order):
            faces[row : row + n_three[i], col] = corners[j][missing[i]]
        row += n_three[i]
    if faces.shape[0] == 0:
        raise InputError("grid has no cell with three or more corners holding data")
    return vertices, faces


def floor_hint(z: np.ndarray, valid: np.ndarray, *, share: float = 0.1) -> str | None:
    """A note when many valid nodes sit exactly on the lowest value, as undeclared nodata does.

    A sea or gap masked to a constant (0 from multiplying by a land mask,
    -9999, -32768) without a nodata declaration reads as a flat floor; the
    reader keeps it (it may be a real flat) and says so.

    Parameters
    ----------
    z : (rows, cols) float64
    valid : (rows, cols) bool
    share : float
        Smallest fraction of the valid nodes that makes the note.

    Returns
    -------
    str or None
    """
    values = z[valid]
    if values.size < 100:
        return None
    low = float(values.min()) + 0.0  # -0.0 (negated depths) prints as 0
    count = int(np.count_nonzero(values == low))
    if count < share * values.size:
        return None
    return (
        f"{100 * count / values.size:.1f} % of the valid nodes are exactly {low:g}, the lowest "
        "value, and no nodata value covers them: if they mark a masked sea or a gap, declare "
        "them nodata (GDAL_NODATA, _FillValue, NODATA_value)"
    )


def axis(start: float, step: float, count: int) -> np.ndarray:
    """(count,) float64 coordinates ``start + i * step``."""
    return start + step * np.arange(count, dtype=np.float64)
