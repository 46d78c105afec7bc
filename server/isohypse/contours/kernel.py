"""The contour kernel: marching triangles over every level at once, compiled with numba.

A vertex is *above* level ``L`` when ``z >= L`` (a symbolic perturbation: a
vertex exactly on the level counts as lifted by an infinitesimal), so a
triangle is crossed exactly when ``min z < L <= max z``, and then by one
segment between two of its edges. A flat triangle on the level is above it
and never crossed: the line runs round its lower border instead of along
each of its edges from both sides.

The crossing point of an edge is interpolated from its lower vertex to its
upper one, and is the upper vertex itself when that vertex is on the level,
so the two triangles beside an edge (and every edge meeting at a vertex on
the level) give the same point bit for bit. Lines are traced by walking
from triangle to triangle across the crossed edges (a neighbour table made
by a counting sort of the edges, no comparison sort), with higher ground on
the left for counter-clockwise triangles. While a line is written, repeated
points (the steps through a vertex on the level) and immediate returns
(``A, B, A``: a ridge edge exactly on the level, walked out and back) are
dropped, and lines left with no length are not written.

Work is proportional to the triangles plus the segments, not to triangles
times levels: each triangle finds the range of levels that cross it by
binary search. Triangle passes run in parallel over blocks of triangles,
the tracing in parallel over levels.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

I32 = npt.NDArray[np.int32]
I64 = npt.NDArray[np.int64]
F64 = npt.NDArray[np.float64]


@numba.njit(cache=True, nogil=True)
def _bins(levels: F64) -> tuple[I32, float]:
    """A table that starts the count of levels at or below a height near its answer.

    Bin ``b`` covers heights from ``levels[0] + b / scale``; ``table[b]`` is the
    number of levels at or below that height. A binary search per triangle
    mispredicts a branch at each of its ~log2(k) steps; a bin lookup and a
    step or two do not.
    """
    k = levels.shape[0]
    nbins = max(64, 4 * k)
    span = levels[k - 1] - levels[0]
    scale = nbins / span if span > 0 else 0.0
    table = np.empty(nbins + 1, np.int32)
    for b in range(nbins + 1):
        edge = levels[0] + b / scale if scale > 0 else levels[0]
        table[b] = np.searchsorted(levels, edge, side="right")
    return table, scale


@numba.njit(cache=True, nogil=True, inline="always")
def _count_at_or_below(levels: F64, table: I32, scale: float, v: float) -> int:
    k = levels.shape[0]
    if v < levels[0]:
        return 0
    if v >= levels[k - 1]:
        return int(k)
    b = min(int((v - levels[0]) * scale), table.shape[0] - 1)
    i = table[b]
    # exact whatever the rounding of the bin edges
    while i > 0 and levels[i - 1] > v:
        i -= 1
    while i < k and levels[i] <= v:
        i += 1
    return int(i)


@numba.njit(cache=True, nogil=True, parallel=True)
def level_ranges(z: F64, faces: I32, levels: F64) -> tuple[I32, I32]:
    """The first level index crossing each triangle and how many cross it.

    Parameters
    ----------
    z : (n,) float64
    faces : (m, 3) int32
    levels : (k,) float64, sorted ascending, distinct

    Returns
    -------
    first, count : (m,) int32
        Levels ``first .. first + count - 1`` cross the triangle.
    """
    m = faces.shape[0]
    first = np.empty(m, np.int32)
    count = np.empty(m, np.int32)
    table, scale = _bins(levels)
    for t in numba.prange(m):
        z0 = z[faces[t, 0]]
        z1 = z[faces[t, 1]]
        z2 = z[faces[t, 2]]
        # crossed by L when min z < L <= max z
        a = _count_at_or_below(levels, table, scale, min(z0, z1, z2))
        b = _count_at_or_below(levels, table, scale, max(z0, z1, z2))
        first[t] = a
        count[t] = b - a
    return first, count


@numba.njit(cache=True, nogil=True)
def edge_buckets(faces: I32, n: int) -> tuple[I64, I32]:
    """Half-edges bucketed by their lower vertex (a counting sort, no comparisons).

    Parameters
    ----------
    faces : (m, 3) int32
    n : int
        Number of vertices.

    Returns
    -------
    start : (n + 1,) int64
        Bucket ``v`` is ``start[v]:start[v + 1]``.
    entries : (3m, 2) int32
        Per bucketed half-edge: its higher vertex, and its id ``3 * t + j``
        (edge ``j`` of triangle ``t`` runs from corner ``j`` to ``j + 1``).
    """
    m = faces.shape[0]
    start = np.zeros(n + 1, np.int64)
    for t in range(m):
        for j in range(3):
            a = faces[t, j]
            b = faces[t, (j + 1) % 3]
            start[min(a, b) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    entries = np.empty((3 * m, 2), np.int32)
    for t in range(m):
        for j in range(3):
            a = faces[t, j]
            b = faces[t, (j + 1) % 3]
            lo = min(a, b)
            s = fill[lo]
            fill[lo] += 1
            entries[s, 0] = max(a, b)
            entries[s, 1] = 3 * t + j
    return start, entries


@numba.njit(cache=True, nogil=True, parallel=True)
def twins(start: I64, entries: I32, m: int) -> I32:
    """The half-edge across each half-edge, or -1 on the border.

    Parameters
    ----------
    nb : (3m,) int32
        From :func:`twins`.
    m : int
        Number of triangles.

    Returns
    -------
    (3m,) int32
        ``3 * t' + j'`` of the other triangle's side of edge ``j`` of
        triangle ``t`` (at ``3 * t + j``). An edge of one triangle, or of
        more than two (not a manifold there), is a border: lines end on it.
        Bucket by bucket, so the entries are read in memory order.
    """
    nb = np.empty(3 * m, np.int32)
    n = start.shape[0] - 1
    for v in numba.prange(n):
        for s in range(start[v], start[v + 1]):
            hi = entries[s, 0]
            found = -1
            matches = 0
            for r in range(start[v], start[v + 1]):
                if r != s and entries[r, 0] == hi:
                    found = entries[r, 1]
                    matches += 1
            nb[entries[s, 1]] = found if matches == 1 else -1
    return nb


@numba.njit(cache=True, nogil=True, inline="always")
def _crossed(z: F64, faces: I32, t: int, j: int, level: float) -> bool:
    return bool((z[faces[t, j]] >= level) != (z[faces[t, (j + 1) % 3]] >= level))


@numba.njit(cache=True, nogil=True, inline="always")
def _other_edge(z: F64, faces: I32, t: int, j: int, level: float) -> int:
    """The crossed edge of triangle ``t`` that is not edge ``j``."""
    for e in range(3):
        if e != j and _crossed(z, faces, t, e, level):
            return e
    return -1


@numba.njit(cache=True, nogil=True, inline="always")
def _down_edge(z: F64, faces: I32, t: int, level: float) -> int:
    """The crossed edge running from above to below (counter-clockwise): a line's entry."""
    for e in range(3):
        if z[faces[t, e]] >= level and not z[faces[t, (e + 1) % 3]] >= level:
            return e
    return -1


@numba.njit(cache=True, nogil=True)
def _emit(
    x: F64, y: F64, z: F64, faces: I32, t: int, j: int, level: float,
    px: F64, py: F64, head: int, top: int,
) -> int:
    """Push the crossing point of edge ``j`` of ``t`` onto the line ``px[head:top]``.

    Returns the new ``top``: unchanged for a repeated point, one less for an
    immediate return to the point before the last.
    """
    a = faces[t, j]
    b = faces[t, (j + 1) % 3]
    if z[a] >= level:
        a, b = b, a
    if z[b] == level:
        qx = x[b]
        qy = y[b]
    else:
        s = (level - z[a]) / (z[b] - z[a])
        qx = x[a] + s * (x[b] - x[a])
        qy = y[a] + s * (y[b] - y[a])
    if top > head and px[top - 1] == qx and py[top - 1] == qy:
        return top
    if top - 1 > head and px[top - 2] == qx and py[top - 2] == qy:
        return top - 1
    px[top] = qx
    py[top] = qy
    return top + 1


@numba.njit(cache=True, nogil=True, inline="always")
def _seg(seg_of: I64, first: I32, t: int, k: int) -> int:
    return int(seg_of[t] + k - first[t])


@numba.njit(cache=True, nogil=True)
def _walk(
    x: F64, y: F64, z: F64, faces: I32, nb: I32, level: float, k: int,
    first: I32, seg_of: I64, seen: npt.NDArray[np.bool_],
    t: int, j: int, px: F64, py: F64, head: int,
) -> tuple[int, bool]:
    """Write the line that enters triangle ``t`` by edge ``j`` from ``px[head]`` on.

    Returns the end of what was written and whether the walk came back to ``t``.
    """
    tstart = t
    top = _emit(x, y, z, faces, t, j, level, px, py, head, head)
    while True:
        seen[_seg(seg_of, first, t, k)] = True
        j = _other_edge(z, faces, t, j, level)
        top = _emit(x, y, z, faces, t, j, level, px, py, head, top)
        h = nb[3 * t + j]
        if h < 0:
            return top, False
        tn = h // 3
        if tn == tstart:
            return top, True
        if seen[_seg(seg_of, first, tn, k)]:  # a non-manifold pinch: end here
            return top, False
        t = tn
        j = h % 3


@numba.njit(cache=True, nogil=True)
def _close_ring(px: F64, py: F64, head: int, top: int) -> int:
    """End a ring on its first point; drop returns across the seam (its first point a tip)."""
    if px[top - 1] != px[head] or py[top - 1] != py[head]:
        px[top] = px[head]
        py[top] = py[head]
        top += 1
    while top - head >= 4 and px[head + 1] == px[top - 2] and py[head + 1] == py[top - 2]:
        for q in range(head, top - 2):
            px[q] = px[q + 1]
            py[q] = py[q + 1]
        top -= 2
        px[top - 1] = px[head]
        py[top - 1] = py[head]
    return top


@numba.njit(cache=True, nogil=True)
def _trace_level(
    x: F64, y: F64, z: F64, faces: I32, nb: I32, level: float, k: int,
    tris: I32, first: I32, seg_of: I64, seen: npt.NDArray[np.bool_],
    border: npt.NDArray[np.bool_], turned: bool, px: F64, py: F64, p0: int, line_start: I64, line_closed: npt.NDArray[np.bool_], l0: int,
) -> tuple[int, int]:
    """Every line of one level, written from ``px[p0]`` and ``line_start[l0]`` on.

    Open lines first, from the triangle whose entry edge is on the border
    (so no line is started in its middle and walked twice), then, where
    neighbours are ``turned`` against each other, from any border edge;
    what is left are rings. Returns the number of lines and of points written.
    """
    top = p0
    lines = l0
    for phase in range(3):
        if phase == 1 and not turned:
            continue
        for i in range(tris.shape[0]):
            t = tris[i]
            if seen[_seg(seg_of, first, t, k)] or (phase < 2 and not border[t]):
                continue
            j = _down_edge(z, faces, t, level)
            if phase == 1:
                j = _other_edge(z, faces, t, j, level)
            if phase < 2 and nb[3 * t + j] >= 0:
                continue
            head = top
            top, closed = _walk(x, y, z, faces, nb, level, k, first, seg_of, seen,
                                t, j, px, py, head)
            if closed:
                top = _close_ring(px, py, head, top)
                if top - head < 4:
                    top = head
            elif top - head < 2:
                top = head
            if top > head:
                line_start[lines] = head
                line_closed[lines] = closed
                lines += 1
    return lines - l0, top - p0


@numba.njit(cache=True, nogil=True, parallel=True)
def trace(
    x: F64, y: F64, z: F64, faces: I32, nb: I32, levels: F64,
    first: I32, count: I32, order: I64,
) -> tuple[F64, F64, I64, I64, npt.NDArray[np.bool_]]:
    """Every line of every level.

    Parameters
    ----------
    x, y, z : (n,) float64
    faces : (m, 3) int32
    nb : (3m,) int32
        From :func:`twins`.
    levels : (k,) float64, sorted ascending, distinct
    first, count : (m,) int32
        From :func:`level_ranges`.
    order : (k,) int64
        The order levels are handed to threads in (a balanced interleaving).

    Returns
    -------
    px, py : (p,) float64
        Points of all lines, one line after the other, a ring's first point repeated at its end.
    offsets : (l + 1,) int64
        Line ``i`` is ``px[offsets[i]:offsets[i + 1]]``.
    level_of : (l,) int64
        Its level index; lines are in level order.
    closed : (l,) bool
    """
    m = faces.shape[0]
    nlev = levels.shape[0]
    seg_of = np.empty(m, np.int64)
    per_level = np.zeros(nlev + 1, np.int64)
    total = 0
    for t in range(m):
        seg_of[t] = total
        total += count[t]
        if count[t] > 0:
            per_level[first[t]] += 1
            per_level[first[t] + count[t]] -= 1
    # triangles of each level, as a CSR table
    lev_start = np.zeros(nlev + 1, np.int64)
    run = 0
    for k in range(nlev):
        run += per_level[k]
        lev_start[k + 1] = lev_start[k] + run
    fill = lev_start[:-1].copy()
    tris = np.empty(total, np.int32)
    for t in range(m):
        for k in range(first[t], first[t] + count[t]):
            tris[fill[k]] = t
            fill[k] += 1
    seen = np.zeros(total, np.bool_)
    # Neighbours turned against each other (an edge walked the same way by
    # both) can make a line's border end its exit: then a pass looks for those.
    border = np.zeros(m, np.bool_)  # has an edge on the border: only these start open lines
    for t in range(m):
        border[t] = nb[3 * t] < 0 or nb[3 * t + 1] < 0 or nb[3 * t + 2] < 0
    turned = False
    for h in range(3 * m):
        o = nb[h]
        if o >= 0 and faces[o // 3, o % 3] != faces[h // 3, (h % 3 + 1) % 3]:
            turned = True
            break
    # A level of s segments writes at most 2s points and s lines (each line
    # has at least one segment and at most one point more than segments,
    # plus the ring's closing point).
    bx = np.empty(2 * total, np.float64)
    by = np.empty(2 * total, np.float64)
    bstart = np.empty(total, np.int64)
    bclosed = np.empty(total, np.bool_)
    nlines = np.zeros(nlev, np.int64)
    npts = np.zeros(nlev, np.int64)
    for i in numba.prange(nlev):
        k = order[i]
        a = lev_start[k]
        b = lev_start[k + 1]
        nl, npt_ = _trace_level(x, y, z, faces, nb, levels[k], k, tris[a:b], first, seg_of, seen,
                                border, turned,
                                bx, by, 2 * a, bstart, bclosed, a)
        nlines[k] = nl
        npts[k] = npt_
    # compact, in level order
    line_base = np.zeros(nlev + 1, np.int64)
    pt_base = np.zeros(nlev + 1, np.int64)
    for k in range(nlev):
        line_base[k + 1] = line_base[k] + nlines[k]
        pt_base[k + 1] = pt_base[k] + npts[k]
    nl_all = line_base[nlev]
    px = np.empty(pt_base[nlev], np.float64)
    py = np.empty(pt_base[nlev], np.float64)
    offsets = np.empty(nl_all + 1, np.int64)
    level_of = np.empty(nl_all, np.int64)
    closed = np.empty(nl_all, np.bool_)
    offsets[nl_all] = pt_base[nlev]
    for k in numba.prange(nlev):
        src = 2 * lev_start[k]
        dst = pt_base[k]
        for q in range(npts[k]):
            px[dst + q] = bx[src + q]
            py[dst + q] = by[src + q]
        for i in range(nlines[k]):
            li = line_base[k] + i
            offsets[li] = bstart[lev_start[k] + i] - src + dst
            level_of[li] = k
            closed[li] = bclosed[lev_start[k] + i]
    return px, py, offsets, level_of, closed
