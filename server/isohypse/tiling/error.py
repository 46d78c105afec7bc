"""Measured vertical error of a simplified node against full resolution.

The error of a node is the largest ``|z_source(p) - z_node(p)|`` over the
full-resolution vertices ``p`` in its footprint, where ``z_node`` is the
node's decoded (quantised) surface interpolated at ``p``'s x, y. Between
those vertices both surfaces are planar pieces, so the maximum sits at a
source vertex, at a node vertex (a source vertex too: simplification keeps a
subset) or where edges of the two cross; crossings are not visited, as in
every vertex-sampled error metric.

Point location is a uniform bucket grid, compiled with numba: each node
triangle is entered in every cell its bounding box touches, and each source
vertex is tested against its cell's few triangles. A node of 31k triangles
over 1M vertices costs well under a second; the prototype's all-pairs
measurement took 8.4 s for the whole 2M build.
"""

from __future__ import annotations

import numba
import numpy as np

EPS = 1e-9


@numba.njit(cache=True, nogil=True)
def _planes(v: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    k = faces.shape[0]
    coef = np.zeros((k, 9))
    ok = np.zeros(k, dtype=np.bool_)
    for t in range(k):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        x0, y0, z0 = v[a, 0], v[a, 1], v[a, 2]
        dx1, dy1, dz1 = v[b, 0] - x0, v[b, 1] - y0, v[b, 2] - z0
        dx2, dy2, dz2 = v[c, 0] - x0, v[c, 1] - y0, v[c, 2] - z0
        det = dx1 * dy2 - dx2 * dy1
        scale = max(abs(dx1 * dy2), abs(dx2 * dy1))
        if not abs(det) > 1e-12 * scale or scale == 0.0:
            continue
        ok[t] = True
        inv = 1.0 / det
        a1, b1 = dy2 * inv, -dx2 * inv
        a2, b2 = -dy1 * inv, dx1 * inv
        c1 = -(a1 * x0 + b1 * y0)
        c2 = -(a2 * x0 + b2 * y0)
        coef[t, 0], coef[t, 1], coef[t, 2] = a1, b1, c1
        coef[t, 3], coef[t, 4], coef[t, 5] = a2, b2, c2
        coef[t, 6] = a1 * dz1 + a2 * dz2
        coef[t, 7] = b1 * dz1 + b2 * dz2
        coef[t, 8] = z0 + c1 * dz1 + c2 * dz2
    return coef, ok


@numba.njit(cache=True, nogil=True)
def _vertical_error(v: np.ndarray, faces: np.ndarray, pts: np.ndarray, eps: float) -> float:  # pragma: no cover - compiled
    k = faces.shape[0]
    n = pts.shape[0]
    coef, ok = _planes(v, faces)
    tminx = np.empty(k)
    tminy = np.empty(k)
    tmaxx = np.empty(k)
    tmaxy = np.empty(k)
    xmin, ymin, xmax, ymax = np.inf, np.inf, -np.inf, -np.inf
    nok = 0
    for t in range(k):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        tminx[t] = min(v[a, 0], v[b, 0], v[c, 0])
        tmaxx[t] = max(v[a, 0], v[b, 0], v[c, 0])
        tminy[t] = min(v[a, 1], v[b, 1], v[c, 1])
        tmaxy[t] = max(v[a, 1], v[b, 1], v[c, 1])
        if ok[t]:
            nok += 1
            xmin = min(xmin, tminx[t])
            ymin = min(ymin, tminy[t])
            xmax = max(xmax, tmaxx[t])
            ymax = max(ymax, tmaxy[t])
    if nok == 0 or n == 0:
        return 0.0
    w = max(xmax - xmin, 1e-9)
    h = max(ymax - ymin, 1e-9)
    # About two cells per triangle: two or three candidates per point.
    cs = np.sqrt(w * h / (2.0 * nok))
    gx = max(1, int(np.ceil(w / cs)))
    gy = max(1, int(np.ceil(h / cs)))
    start = np.zeros(gx * gy + 1, dtype=np.int64)
    for t in range(k):
        if not ok[t]:
            continue
        ix0 = min(gx - 1, int((tminx[t] - xmin) / cs))
        ix1 = min(gx - 1, int((tmaxx[t] - xmin) / cs))
        iy0 = min(gy - 1, int((tminy[t] - ymin) / cs))
        iy1 = min(gy - 1, int((tmaxy[t] - ymin) / cs))
        for iy in range(iy0, iy1 + 1):
            for ix in range(ix0, ix1 + 1):
                start[iy * gx + ix + 1] += 1
    for i in range(gx * gy):
        start[i + 1] += start[i]
    fill = start[:-1].copy()
    cell_tri = np.empty(start[-1], dtype=np.int64)
    for t in range(k):
        if not ok[t]:
            continue
        ix0 = min(gx - 1, int((tminx[t] - xmin) / cs))
        ix1 = min(gx - 1, int((tmaxx[t] - xmin) / cs))
        iy0 = min(gy - 1, int((tminy[t] - ymin) / cs))
        iy1 = min(gy - 1, int((tmaxy[t] - ymin) / cs))
        for iy in range(iy0, iy1 + 1):
            for ix in range(ix0, ix1 + 1):
                c = iy * gx + ix
                cell_tri[fill[c]] = t
                fill[c] += 1

    worst = 0.0
    for i in range(n):
        x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
        ix = min(gx - 1, max(0, int((x - xmin) / cs)))
        iy = min(gy - 1, max(0, int((y - ymin) / cs)))
        c = iy * gx + ix
        found = -1.0
        best_in = -np.inf
        best_dz = 0.0
        for j in range(start[c], start[c + 1]):
            t = cell_tri[j]
            l1 = coef[t, 0] * x + coef[t, 1] * y + coef[t, 2]
            l2 = coef[t, 3] * x + coef[t, 4] * y + coef[t, 5]
            inside = min(l1, l2, 1.0 - l1 - l2)
            dz = abs(coef[t, 6] * x + coef[t, 7] * y + coef[t, 8] - z)
            if inside >= -eps:
                # Overlapping (folded) triangles: the worst of them counts.
                found = max(found, dz)
            elif inside > best_in:
                best_in = inside
                best_dz = dz
        if found < 0.0:
            if start[c] == start[c + 1]:
                # Empty cell (outside the node's outline by rounding): all triangles.
                for t in range(k):
                    if not ok[t]:
                        continue
                    l1 = coef[t, 0] * x + coef[t, 1] * y + coef[t, 2]
                    l2 = coef[t, 3] * x + coef[t, 4] * y + coef[t, 5]
                    inside = min(l1, l2, 1.0 - l1 - l2)
                    if inside > best_in:
                        best_in = inside
                        best_dz = abs(coef[t, 6] * x + coef[t, 7] * y + coef[t, 8] - z)
            found = best_dz
        if found > worst:
            worst = found
    return worst


def vertical_error(node_xyz: np.ndarray, node_faces: np.ndarray, points: np.ndarray) -> float:
    """Largest vertical distance of points from a triangulated surface.

    Parameters
    ----------
    node_xyz : (v, 3) float64
        Vertices the node's faces index (may be a larger shared array).
    node_faces : (k, 3) int
        The node's triangles.
    points : (n, 3) float64
        Full-resolution vertices inside the node's footprint, same frame.

    Returns
    -------
    float
        max over points of |z_point - z_surface(x, y)|; a point in no
        triangle (float rounding on the outer boundary) is measured against
        the triangle it is least outside of.
    """
    if len(points) == 0 or len(node_faces) == 0:
        return 0.0
    return float(
        _vertical_error(
            np.ascontiguousarray(node_xyz, dtype=np.float64),
            np.ascontiguousarray(node_faces, dtype=np.int64),
            np.ascontiguousarray(points, dtype=np.float64),
            EPS,
        )
    )


def warm_up() -> None:
    """Compile (or load from numba's cache) before worker processes fork."""
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    vertical_error(v, np.array([[0, 1, 2]]), np.array([[0.2, 0.2, 0.0]]))
