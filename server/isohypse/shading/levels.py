"""Level-of-detail rule: screen-space error AND vertical error vs the finest tier.

Twin of ``web/src/core/levels.ts``; the server renderer picks tiles with it
exactly as the viewer does. ``camera`` is a dict ``{projection,
viewportHeight, orthoHeight?, fovDeg?, exaggeration}``, ``tile`` a dict
``{geometricError, distance, slope}``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .params import FOV_DEG, Params
from .tiers import LOD_FADE_START, finest_interval_in_view

MAX_SCREEN_ERROR_PX = 2.0


def slope_from_box(dx: float, dy: float, dz: float) -> float:
    """Height of a box over its larger side (errs low, so towards refining)."""
    return max(1e-3, dz / max(dx, dy, 1e-9))


def box_height_range(box: Sequence[float]) -> tuple[float, float]:
    """Lowest and highest z of a 3D Tiles ``boundingVolume.box`` (``boxHeightRange``)."""
    half = abs(box[5]) + abs(box[8]) + abs(box[11])
    return float(box[2] - half), float(box[2] + half)


def visible_height_range(boxes: Iterable[Sequence[float]]) -> tuple[float, float] | None:
    """Union of the boxes' height ranges: the visible range of the drawn tiles (None if none)."""
    lo, hi = math.inf, -math.inf
    for b in boxes:
        a, c = box_height_range(b)
        lo, hi = min(lo, a), max(hi, c)
    return (lo, hi) if lo <= hi else None


def pixels_per_metre(camera: dict[str, Any], distance: float) -> float:
    """Pixels per metre at ``distance`` (3d) or anywhere (map)."""
    if camera["projection"] == "map":
        return float(camera["viewportHeight"]) / max(camera.get("orthoHeight") or 1.0, 1e-12)
    fov = (camera.get("fovDeg") or FOV_DEG) * math.pi / 180
    return float(camera["viewportHeight"]) / (2 * max(distance, 1e-9) * math.tan(fov / 2))


def screen_space_error(camera: dict[str, Any], tile: dict[str, Any]) -> float:
    """Screen-space error of a tile, pixels, exaggeration included."""
    return float(tile["geometricError"]) * float(camera["exaggeration"]) * pixels_per_metre(camera, tile["distance"])


def allowed_vertical_error(
    camera: dict[str, Any], tile: dict[str, Any], tiers: list[dict[str, Any]], params: Params
) -> float:
    """A quarter of the finest tier interval that shows on the tile (inf if none)."""
    if not params["contours"]:
        return math.inf
    D = finest_interval_in_view(
        tiers, pixels_per_metre(camera, tile["distance"]), tile["slope"], params["density"]
    )
    return math.inf if D is None else LOD_FADE_START * D


def refinement_error(
    camera: dict[str, Any],
    tile: dict[str, Any],
    tiers: list[dict[str, Any]],
    params: Params,
    max_screen_error: float = MAX_SCREEN_ERROR_PX,
) -> float:
    """One pixel figure, above ``max_screen_error`` exactly when refining is needed."""
    sse = screen_space_error(camera, tile)
    allowed = allowed_vertical_error(camera, tile, tiers, params)
    vertical = (
        (max_screen_error * tile["geometricError"]) / max(allowed, 1e-30) if math.isfinite(allowed) else 0.0
    )
    return max(sse, vertical)


def needs_refinement(
    camera: dict[str, Any],
    tile: dict[str, Any],
    tiers: list[dict[str, Any]],
    params: Params,
    max_screen_error: float = MAX_SCREEN_ERROR_PX,
) -> bool:
    """Whether a tile with children must be replaced by them."""
    return refinement_error(camera, tile, tiers, params, max_screen_error) > max_screen_error


#: Cells per side of a tile's height grid (``height_cells``).
HEIGHT_CELLS = 8
#: Steepest slope (stored units) a triangle adds to its cell's mean (a vertical sliver would add infinity).
MAX_CELL_SLOPE = 1e3


@dataclass
class HeightCells:
    """Lowest and highest stored height per cell of an n x n grid over a tile (``HeightCells``).

    Attributes
    ----------
    n : int
    x0, z0, dx, dz : float
        Stored x and z of the grid's corner and the cell sizes (glTF frame, y up).
    ymin, ymax : (n * n,) float64
        Per cell, row-major over (z, x); +inf / -inf where no triangle lies.
    rise, area : (n * n,) float64
        Per cell, over the triangles whose centroid lies in it: the sum of
        slope times horizontal area, and of horizontal area (stored units;
        ``rise / area`` is the cell's area-weighted mean slope).
    """

    n: int
    x0: float
    z0: float
    dx: float
    dz: float
    ymin: npt.NDArray[np.float64]
    ymax: npt.NDArray[np.float64]
    rise: npt.NDArray[np.float64]
    area: npt.NDArray[np.float64]


def height_cells(pos: npt.ArrayLike, index: npt.ArrayLike | None, n: int = HEIGHT_CELLS) -> HeightCells:
    """The height grid of a tile (``heightCells``): each triangle in every cell its box touches.

    Parameters
    ----------
    pos : (count, 3) float
        Stored positions as the shader receives them, glTF frame (y up).
    index : (triangles, 3) int or None
        Vertex indices; None for a triangle soup.
    """
    p = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
    tri = np.arange(len(p) - len(p) % 3).reshape(-1, 3) if index is None else np.asarray(index, np.int64).reshape(-1, 3)
    x0, x1 = float(p[:, 0].min()), float(p[:, 0].max())
    z0, z1 = float(p[:, 2].min()), float(p[:, 2].max())
    dx, dz = max(x1 - x0, 1e-30) / n, max(z1 - z0, 1e-30) / n
    t = p[tri]  # (m, 3 vertices, 3)

    def cell(v: npt.NDArray[np.float64], v0: float, d: float) -> npt.NDArray[np.int64]:
        return np.clip(np.floor((v - v0) / d), 0, n - 1).astype(np.int64)

    i0, i1 = cell(t[:, :, 0].min(axis=1), x0, dx), cell(t[:, :, 0].max(axis=1), x0, dx)
    j0, j1 = cell(t[:, :, 2].min(axis=1), z0, dz), cell(t[:, :, 2].max(axis=1), z0, dz)
    lo, hi = t[:, :, 1].min(axis=1), t[:, :, 1].max(axis=1)
    ymin = np.full(n * n, np.inf)
    ymax = np.full(n * n, -np.inf)
    for dj in range(int((j1 - j0).max(initial=0)) + 1):
        for di in range(int((i1 - i0).max(initial=0)) + 1):
            ok = (j0 + dj <= j1) & (i0 + di <= i1)
            k = (j0[ok] + dj) * n + (i0[ok] + di)
            np.minimum.at(ymin, k, lo[ok])
            np.maximum.at(ymax, k, hi[ok])
    # slope times horizontal area of a triangle is half the horizontal part of its normal
    # (a vertical sliver counts at most MAX_CELL_SLOPE times its area)
    nrm = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    flat = 0.5 * np.abs(nrm[:, 1])
    steep = np.minimum(0.5 * np.hypot(nrm[:, 0], nrm[:, 2]), MAX_CELL_SLOPE * flat)
    cen = t.mean(axis=1)
    k = cell(cen[:, 2], z0, dz) * n + cell(cen[:, 0], x0, dx)
    rise = np.bincount(k, steep, n * n).astype(np.float64)
    area = np.bincount(k, flat, n * n).astype(np.float64)
    return HeightCells(n, x0, z0, dx, dz, ymin, ymax, rise, area)


def visible_cell_range(
    cells: HeightCells, clip: npt.ArrayLike, h_scale: float, h_offset: float
) -> tuple[float, float] | None:
    """Elevation range of the cells in view (``visibleCellRange``).

    Parameters
    ----------
    clip : (4, 4) float
        Stored position -> clip space (column vectors), projection, view and model composed.
    """
    y0, y1, _ = _cells_in_view(cells, clip)
    if len(y0) == 0:
        return None
    a, b = h_scale * y0 + h_offset, h_scale * y1 + h_offset
    return float(min(a.min(), b.min())), float(max(a.max(), b.max()))


def _cells_in_view(cells: HeightCells, clip: npt.ArrayLike) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                                                                     npt.NDArray[np.int64]]:
    """Stored lowest and highest height and index of each cell in view, (k,) each, row-major order kept."""
    m = np.asarray(clip, dtype=np.float64)
    n = cells.n
    j, i = np.divmod(np.arange(n * n), n)
    ok = cells.ymin <= cells.ymax
    index = np.flatnonzero(ok)
    j, i, y0, y1 = j[ok], i[ok], cells.ymin[ok], cells.ymax[ok]
    outside = np.zeros((len(j), 6), np.int64)
    for c in range(8):
        x = cells.x0 + (i + (c & 1)) * cells.dx
        y = np.where(c & 2, y1, y0)
        z = cells.z0 + (j + (1 if c & 4 else 0)) * cells.dz
        q = np.stack([x, y, z, np.ones_like(x)]).T @ m.T
        cx, cy, cz, cw = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        for plane, out in enumerate((cx < -cw, cx > cw, cy < -cw, cy > cw, cz < -cw, cz > cw)):
            outside[:, plane] += out
    inside = ~(outside == 8).any(axis=1)
    return y0[inside], y1[inside], index[inside]


def visible_cell_slopes(
    cells: HeightCells, clip: npt.ArrayLike, h_scale: float, run_x: float, run_z: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Mean slope of each cell in view, and its ground area (``visibleCellSlopes``).

    Parameters
    ----------
    clip : (4, 4) float
        Stored position -> clip space, as :func:`visible_cell_range`.
    h_scale : float
        Metres of height per stored y.
    run_x, run_z : float
        Metres per stored x and per stored z (their geometric mean scales
        the stored slopes).

    Returns
    -------
    slopes, weights : (k,) float64
        Rise over run (metres per metre) and ground area (square metres) of
        the k cells in view that hold a triangle's centroid.
    """
    _, _, k = _cells_in_view(cells, clip)
    k = k[cells.area[k] > 0]
    run = math.sqrt(max(abs(run_x * run_z), 1e-300))
    return cells.rise[k] / cells.area[k] * abs(h_scale) / run, cells.area[k] * run * run


def view_slope(slopes: npt.ArrayLike, weights: npt.ArrayLike) -> float:
    """The median slope of the ground in view (``viewSlope``).

    The area-weighted median of the cells' slopes (:func:`visible_cell_slopes`
    of every drawn tile together): what density fading judges a tier's
    spacing from, once for the whole view, as a printed map sheet has one
    set of intervals, so that a tier shows or fades over the whole map
    instead of coming and going with the local slope (on ground steeper
    than the median, the anti-merge fade keeps lines from merging). 0 where
    nothing in view has relief; -1 without cells (the shader then judges
    from the local smooth normal).
    """
    s = np.asarray(slopes, dtype=np.float64).ravel()
    w = np.asarray(weights, dtype=np.float64).ravel()
    if len(s) == 0:
        return -1.0
    order = np.argsort(s, kind="stable")
    cum = np.cumsum(w[order])  # summed in order, as the TypeScript twin sums
    total = float(cum[-1])
    if not total > 0:
        return 0.0
    k = int(np.searchsorted(cum, 0.5 * total))
    return float(s[order][min(k, len(s) - 1)])
