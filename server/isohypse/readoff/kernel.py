"""Exact measurement on a triangle mesh (TypeScript twin: ``web/src/core/measure.ts``).

Along a straight segment a piecewise-linear surface is linear inside each
triangle, so a profile is exact when the segment is split at every triangle
edge it crosses: each piece is a straight 3D segment. Inside a triangle the
height is a plane, so the volume between it and a level is the integral of a
linear function over the part of the polygon in that triangle, on either side
of the line where the plane meets the level: closed forms from the clipped
polygon's area and first moments (Green's theorem).

Clipping is Sutherland–Hodgman, the polygon clipped by each triangle's three
edge half-planes. On a chain that is not convex the result may hold
degenerate bridges along the clip line, but its winding number is the input's
inside the half-plane and 0 outside, so the area integrals are exact.

The loops are compiled with numba; coordinates arrive relative to the
geometry's first vertex (projected frames reach 10^7 m).
"""

from __future__ import annotations

import numba
import numpy as np

#: Parameter slack below which pieces of a path join (a crossing computed twice).
T_EPS = 1e-12


@numba.njit(cache=True, nogil=True)
def _plane(c: np.ndarray) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    ux, uy, uz = c[1, 0] - c[0, 0], c[1, 1] - c[0, 1], c[1, 2] - c[0, 2]
    vx, vy, vz = c[2, 0] - c[0, 0], c[2, 1] - c[0, 1], c[2, 2] - c[0, 2]
    det = ux * vy - vx * uy
    if det == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    a = (uz * vy - vz * uy) / det
    b = (ux * vz - vx * uz) / det
    return a, b, c[0, 2] - a * c[0, 0] - b * c[0, 1], 1.0 if det > 0 else -1.0


@numba.njit(cache=True, nogil=True)
def _after(c: np.ndarray, p: int, q: int) -> bool:  # pragma: no cover - compiled
    return bool(c[p, 0] > c[q, 0] or (c[p, 0] == c[q, 0] and c[p, 1] > c[q, 1]))


@numba.njit(cache=True, nogil=True)
def _edge(c: np.ndarray, p: int, q: int, x: float, y: float) -> float:  # pragma: no cover - compiled
    # From the edge's lower vertex (x, then y): both triangles of an edge, in
    # one tile or two, get the same number with opposite signs, so a path
    # crosses it at one parameter.
    flip = _after(c, p, q)
    i, j = (q, p) if flip else (p, q)
    ex = c[j, 0] - c[i, 0]
    ey = c[j, 1] - c[i, 1]
    v = ex * (y - c[i, 1]) - ey * (x - c[i, 0])
    return float(-v if flip else v)


@numba.njit(cache=True, nogil=True)
def _corners(pos: np.ndarray, tri: np.ndarray, f: int, ox: float, oy: float,
             c: np.ndarray) -> None:  # pragma: no cover - compiled
    for k in range(3):
        v = tri[f, k]
        c[k, 0] = pos[v, 0] - ox
        c[k, 1] = pos[v, 1] - oy
        c[k, 2] = pos[v, 2]


@numba.njit(cache=True, nogil=True)
def segment_pieces(pos: np.ndarray, tri: np.ndarray, cand: np.ndarray, ox: float, oy: float,
                   x0: float, y0: float, x1: float, y1: float) -> np.ndarray:  # pragma: no cover - compiled
    """Pieces of segment (x0, y0)-(x1, y1) (relative to ox, oy) inside candidate triangles.

    Returns
    -------
    (k, 5) float64
        ``t0, t1, a, b, c``: parameter interval and the plane z = a x + b y + c
        (relative x, y), in candidate order.
    """
    out = np.empty((cand.shape[0], 5))
    n = 0
    c = np.empty((3, 3))
    for g in cand:
        _corners(pos, tri, g, ox, oy, c)
        a, b, cc, sign = _plane(c)
        if sign == 0.0:
            continue
        lo, hi = 0.0, 1.0
        empty = False
        for e in range(3):
            p, q = e, (e + 1) % 3
            f0 = sign * _edge(c, p, q, x0, y0)
            f1 = sign * _edge(c, p, q, x1, y1)
            if f0 < 0 and f1 < 0:
                empty = True
                break
            if f0 < 0:
                lo = max(lo, f0 / (f0 - f1))
            elif f1 < 0:
                hi = min(hi, f0 / (f0 - f1))
        if empty or hi - lo <= T_EPS:
            continue
        out[n, 0], out[n, 1], out[n, 2], out[n, 3], out[n, 4] = lo, hi, a, b, cc
        n += 1
    return out[:n]


@numba.njit(cache=True, nogil=True)
def _moments(p: np.ndarray, n: int) -> tuple[float, float, float]:  # pragma: no cover - compiled
    a = 0.0
    mx = 0.0
    my = 0.0
    for i in range(n):
        j = (i + 1) % n
        xi, yi, xj, yj = p[i, 0], p[i, 1], p[j, 0], p[j, 1]
        cr = xi * yj - xj * yi
        a += cr
        mx += (xi + xj) * cr
        my += (yi + yj) * cr
    return a / 2.0, mx / 6.0, my / 6.0


@numba.njit(cache=True, nogil=True)
def _integral(p: np.ndarray, n: int, a: float, b: float, c: float) -> float:  # pragma: no cover - compiled
    # Integral of a x + b y + c over a closed chain, as a fan of triangles from
    # its first point, each its signed area times the mean of the three values:
    # exact for a linear function, and free of the cancellation between large
    # moments that a nearly flat piece near the level would suffer.
    if n < 3:
        return 0.0
    x0, y0 = p[0, 0], p[0, 1]
    h0 = a * x0 + b * y0 + c
    hp = a * p[1, 0] + b * p[1, 1] + c
    total = 0.0
    for i in range(1, n - 1):
        hq = a * p[i + 1, 0] + b * p[i + 1, 1] + c
        cr = (p[i, 0] - x0) * (p[i + 1, 1] - y0) - (p[i + 1, 0] - x0) * (p[i, 1] - y0)
        total += cr * (h0 + hp + hq)
        hp = hq
    return total / 6.0


@numba.njit(cache=True, nogil=True)
def _clip(p: np.ndarray, n: int, ga: float, gb: float, gc: float, out: np.ndarray) -> int:  # pragma: no cover - compiled
    # The part where ga * x + gb * y + gc >= 0 (Sutherland–Hodgman, one half-plane).
    m = 0
    if n == 0:
        return 0
    px, py = p[n - 1, 0], p[n - 1, 1]
    gp = ga * px + gb * py + gc
    for i in range(n):
        qx, qy = p[i, 0], p[i, 1]
        gq = ga * qx + gb * qy + gc
        if (gp >= 0) != (gq >= 0):
            t = gp / (gp - gq)
            out[m, 0] = px + t * (qx - px)
            out[m, 1] = py + t * (qy - py)
            m += 1
        if gq >= 0:
            out[m, 0] = qx
            out[m, 1] = qy
            m += 1
        px, py, gp = qx, qy, gq
    return m


@numba.njit(cache=True, nogil=True)
def _edge_affine(c: np.ndarray, p: int, q: int, sign: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    # sign * _edge(..., x, y) as ga * x + gb * y + gc, from the same vertex order.
    flip = _after(c, p, q)
    i, j = (q, p) if flip else (p, q)
    ex = c[j, 0] - c[i, 0]
    ey = c[j, 1] - c[i, 1]
    s = -sign if flip else sign
    return -ey * s, ex * s, (ey * c[i, 0] - ex * c[i, 1]) * s


@numba.njit(cache=True, nogil=True)
def polygon_integrals(pos: np.ndarray, tri: np.ndarray, cand: np.ndarray, ox: float, oy: float,
                      chain: np.ndarray, level: float) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """Covered area, surface area, volume above and below ``level`` of a CCW chain over candidate triangles.

    Parameters
    ----------
    pos : (n, 3) float64
    tri : (m, 3) int64
    cand : (k,) int64
        Triangles to visit.
    ox, oy : float
        Origin the chain is relative to.
    chain : (r, 2) float64
        Counter-clockwise polygon ring, relative to (ox, oy), not repeating its first vertex.
    level : float
    """
    r = chain.shape[0]
    # Each half-plane pass yields at most 4/3 of its input (inside vertices
    # plus crossings, at most two per outside vertex): four passes fit in 4r.
    cap = 8 * r + 16
    buf_a = np.empty((cap, 2))
    buf_b = np.empty((cap, 2))
    up = np.empty((cap, 2))
    c = np.empty((3, 3))
    covered = 0.0
    surface = 0.0
    above = 0.0
    below = 0.0
    for g in cand:
        _corners(pos, tri, g, ox, oy, c)
        a, b, cc, sign = _plane(c)
        if sign == 0.0:
            continue
        buf_a[:r] = chain
        n = r
        src, dst = buf_a, buf_b
        for e in range(3):
            ga, gb, gc = _edge_affine(c, e, (e + 1) % 3, sign)
            n = _clip(src, n, ga, gb, gc, dst)
            src, dst = dst, src
            if n < 3:
                break
        if n < 3:
            continue
        pa, _, _ = _moments(src, n)
        if pa <= 0:
            continue
        covered += pa
        surface += pa * np.sqrt(1.0 + a * a + b * b)
        k = _clip(src, n, a, b, cc - level, up)
        above += _integral(up, k, a, b, cc - level)
        k = _clip(src, n, -a, -b, level - cc, up)
        below += _integral(up, k, -a, -b, level - cc)
    return covered, surface, above, below
