"""Measured vertical error of a simplified node against full resolution.

The error of a node is the largest ``|z_source(p) - z_node(p)|`` over the
full-resolution vertices ``p`` in its footprint, where ``z_node`` is the
node's (decoded, quantised) surface interpolated at ``p``'s x, y. Between
those vertices both surfaces are planar pieces, so the maximum sits at a
source vertex, a node vertex (a source vertex too: simplification keeps a
subset) or an edge crossing; crossings are not visited.

Point location is a uniform bucket grid in numpy: each node triangle is
entered in every cell its bounding box touches; each source vertex is tested
against the triangles of its cell only. That is a few barycentric tests per
vertex, instead of the all-pairs tests that took the prototype 8.4 s.
"""

from __future__ import annotations

import numpy as np

CHUNK = 131072
EPS = 1e-9


def _planes(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Affine maps of barycentric weights and height over each triangle.

    Parameters
    ----------
    tri : (k, 3, 3) float64
        Triangle corners (x, y, z).

    Returns
    -------
    coef : (k, 9) float64
        (a, b, c) with value = a x + b y + c, for weight 1, weight 2, z.
    ok : (k,) bool
        Triangles with non-zero area in x, y.
    """
    x0, y0, z0 = tri[:, 0, 0], tri[:, 0, 1], tri[:, 0, 2]
    dx1, dy1, dz1 = tri[:, 1, 0] - x0, tri[:, 1, 1] - y0, tri[:, 1, 2] - z0
    dx2, dy2, dz2 = tri[:, 2, 0] - x0, tri[:, 2, 1] - y0, tri[:, 2, 2] - z0
    det = dx1 * dy2 - dx2 * dy1
    scale = np.maximum(np.abs(dx1 * dy2), np.abs(dx2 * dy1))
    ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    a1, b1 = dy2 * inv, -dx2 * inv
    a2, b2 = -dy1 * inv, dx1 * inv
    c1 = -(a1 * x0 + b1 * y0)
    c2 = -(a2 * x0 + b2 * y0)
    az = a1 * dz1 + a2 * dz2
    bz = b1 * dz1 + b2 * dz2
    cz = z0 + c1 * dz1 + c2 * dz2
    return np.column_stack([a1, b1, c1, a2, b2, c2, az, bz, cz]), ok


def vertical_error(node_xyz: np.ndarray, node_faces: np.ndarray, points: np.ndarray) -> float:
    """Largest vertical distance of points from a triangulated surface.

    Parameters
    ----------
    node_xyz : (v, 3) float64
        Vertices of the node's surface (small, tile-local coordinates).
    node_faces : (k, 3) int64
        Its triangles.
    points : (n, 3) float64
        Full-resolution vertices inside the node's footprint, same frame.

    Returns
    -------
    float
        max over points of |z_point - z_surface(x, y)|; a point that falls in
        no triangle (float rounding on the outer boundary) is measured against
        the triangle it is least outside of.
    """
    if len(points) == 0 or len(node_faces) == 0:
        return 0.0
    tri = node_xyz[node_faces]
    coef, ok = _planes(tri)
    keep = np.flatnonzero(ok)
    tri, coef = tri[keep], coef[keep]
    k = len(tri)
    if k == 0:
        return 0.0
    lo = np.minimum(tri[:, :, :2].min(axis=1), points[:, :2].min(axis=0))
    xmin, ymin = lo.min(axis=0)
    hi = np.maximum(tri[:, :, :2].max(axis=1).max(axis=0), points[:, :2].max(axis=0))
    w, h = max(hi[0] - xmin, 1e-9), max(hi[1] - ymin, 1e-9)
    # About as many cells as triangles, more when many points share them.
    cells = k * float(np.clip(np.sqrt(len(points) / k), 1.0, 8.0))
    cs = np.sqrt(w * h / cells)
    gx = max(1, int(np.ceil(w / cs)))
    gy = max(1, int(np.ceil(h / cs)))
    tmin = tri[:, :, :2].min(axis=1)
    tmax = tri[:, :, :2].max(axis=1)
    ix0 = np.clip(((tmin[:, 0] - xmin) / cs).astype(np.int64), 0, gx - 1)
    iy0 = np.clip(((tmin[:, 1] - ymin) / cs).astype(np.int64), 0, gy - 1)
    ix1 = np.clip(((tmax[:, 0] - xmin) / cs).astype(np.int64), 0, gx - 1)
    iy1 = np.clip(((tmax[:, 1] - ymin) / cs).astype(np.int64), 0, gy - 1)
    nx = ix1 - ix0 + 1
    ny = iy1 - iy0 + 1
    cnt = nx * ny
    tid = np.repeat(np.arange(k), cnt)
    off = np.arange(len(tid)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    cell = (iy0[tid] + off // nx[tid]) * gx + ix0[tid] + off % nx[tid]
    order = np.argsort(cell, kind="stable")
    cell_tri = tid[order]
    cell_start = np.concatenate([[0], np.cumsum(np.bincount(cell, minlength=gx * gy))])

    worst = 0.0
    for s in range(0, len(points), CHUNK):
        p = points[s : s + CHUNK]
        px = np.clip(((p[:, 0] - xmin) / cs).astype(np.int64), 0, gx - 1)
        py = np.clip(((p[:, 1] - ymin) / cs).astype(np.int64), 0, gy - 1)
        pc = py * gx + px
        first = cell_start[pc]
        n_c = cell_start[pc + 1] - first
        pid = np.repeat(np.arange(len(p)), n_c)
        if len(pid) == 0:
            continue
        group = np.cumsum(n_c) - n_c
        t = cell_tri[np.repeat(first - group, n_c) + np.arange(len(pid))]
        c = coef[t]
        x, y = p[pid, 0], p[pid, 1]
        l1 = c[:, 0] * x + c[:, 1] * y + c[:, 2]
        l2 = c[:, 3] * x + c[:, 4] * y + c[:, 5]
        inside = np.minimum(np.minimum(l1, l2), 1.0 - l1 - l2)
        dz = np.abs(c[:, 6] * x + c[:, 7] * y + c[:, 8] - p[pid, 2])
        has = n_c > 0
        starts = group[has]
        score = np.where(inside >= -EPS, dz, -1.0)
        best = np.maximum.reduceat(score, starts)
        worst = max(worst, float(best.max()))
        miss = best < 0
        if miss.any():
            # Least-outside candidate for points on the boundary's rounding edge.
            key = np.maximum.reduceat(inside, starts)
            hit = inside == np.repeat(key, n_c[has])
            dz_least = np.maximum.reduceat(np.where(hit, dz, -1.0), starts)
            worst = max(worst, float(dz_least[miss].max()))
        empty = ~has
        if empty.any():
            worst = max(worst, _brute(tri, coef, p[empty]))
    return worst


def _brute(tri: np.ndarray, coef: np.ndarray, points: np.ndarray) -> float:
    """Least-outside triangle of each point by testing all; for rare strays."""
    worst = 0.0
    for q in points:
        l1 = coef[:, 0] * q[0] + coef[:, 1] * q[1] + coef[:, 2]
        l2 = coef[:, 3] * q[0] + coef[:, 4] * q[1] + coef[:, 5]
        inside = np.minimum(np.minimum(l1, l2), 1.0 - l1 - l2)
        j = int(np.argmax(inside))
        z = coef[j, 6] * q[0] + coef[j, 7] * q[1] + coef[j, 8]
        worst = max(worst, abs(z - q[2]))
    return worst
