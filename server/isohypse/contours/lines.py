"""Contour lines of a mesh as flat arrays (:class:`Contours`), from :func:`contour`."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from ..errors import InputError, InvalidParameter, LimitExceeded
from . import kernel

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


#: Below this many triangles one thread does it: waking a busy machine's
#: other threads costs more than it saves.
SMALL = 50_000


class ContourTooLarge(LimitExceeded):
    """The levels cross more triangles than the caller allows (answered 413)."""


@dataclass(frozen=True)
class Contours:
    """Every contour line of a mesh at some levels.

    Attributes
    ----------
    levels : (k,) float64
        The levels asked for, sorted.
    x, y : (p,) float64
        Points of all lines one after the other, in the mesh's frame; a
        ring's first point is repeated at its end.
    offsets : (l + 1,) int64
        Line ``i`` is points ``offsets[i]:offsets[i + 1]`` (at least 2).
    level_index : (l,) int64
        Each line's level, an index into ``levels``; lines are in level order.
    closed : (l,) bool
        Whether the line is a ring.
    segments : int
        Triangles crossed, summed over the levels (the work done).
    """

    levels: F64
    x: F64
    y: F64
    offsets: I64
    level_index: I64
    closed: npt.NDArray[np.bool_]
    segments: int

    def __len__(self) -> int:
        return int(len(self.level_index))

    def elevation(self, i: int) -> float:
        """The level (m) of line ``i``."""
        return float(self.levels[self.level_index[i]])

    def points(self, i: int) -> F64:
        """Line ``i``, (q, 2) float64."""
        a, b = int(self.offsets[i]), int(self.offsets[i + 1])
        return np.column_stack([self.x[a:b], self.y[a:b]])

    def __iter__(self) -> Iterator[F64]:
        return (self.points(i) for i in range(len(self)))

    def lengths(self) -> F64:
        """The horizontal length (m) of each line, (l,) float64."""
        step = np.hypot(np.diff(self.x), np.diff(self.y))
        # differences across a line boundary are not steps: cut them out per line
        cum = np.concatenate([[0.0], np.cumsum(step)])
        out: F64 = cum[self.offsets[1:] - 1] - cum[self.offsets[:-1]]
        return out


@contextlib.contextmanager
def _threads(n: int | None) -> Iterator[None]:
    if n is None:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS))))  # type: ignore[attr-defined]
    try:
        yield
    finally:
        numba.set_num_threads(before)


def _balanced(k: int, threads: int) -> I64:
    """Level indices interleaved so that each thread's contiguous share of the
    loop gets low and high levels alike (contour work is uneven over heights)."""
    idx = np.arange(k, dtype=np.int64)
    return np.concatenate([idx[r::threads] for r in range(threads)]) if threads > 1 else idx


def contour(
    vertices: F64,
    faces: npt.NDArray[np.integer],
    levels: npt.ArrayLike,
    *,
    threads: int | None = None,
    max_segments: int | None = None,
) -> Contours:
    """Contour lines of a triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float64
        x, y and height z.
    faces : (m, 3) int
        Vertex indices; counter-clockwise from above puts higher ground on
        each line's left (any orientation gives the same lines).
    levels : (k,) float
        Heights to contour; sorted and made distinct here.
    threads : int, optional
        Threads to run on (default: numba's, all cores; one below
        :data:`SMALL` triangles).
    max_segments : int, optional
        Refuse (:class:`ContourTooLarge`) before tracing when the levels cross
        more triangles than this in all: it bounds the answer's size.

    Returns
    -------
    Contours
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] < 3 or f.ndim != 2 or f.shape[1] != 3:
        raise InputError("contours need (n, 3) vertices and (m, 3) faces")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise InputError("faces refer to vertices that do not exist")
    if 3 * len(f) >= 2**31 or len(v) >= 2**31:
        raise InputError(f"{len(f)} triangles are more than the contour kernel indexes")
    lv = np.unique(np.asarray(levels, dtype=np.float64).ravel())
    if not np.isfinite(lv).all():
        raise InvalidParameter("levels must be finite numbers (metres)")
    x = np.ascontiguousarray(v[:, 0])
    y = np.ascontiguousarray(v[:, 1])
    z = np.ascontiguousarray(v[:, 2])
    f32 = np.ascontiguousarray(f, dtype=np.int32)
    if threads is None and len(f32) < SMALL:
        threads = 1
    if len(lv) == 0:
        empty = np.empty(0, np.float64)
        return Contours(lv, empty, empty.copy(), np.zeros(1, np.int64), np.empty(0, np.int64),
                        np.empty(0, np.bool_), 0)
    with _threads(threads):
        first, count = kernel.level_ranges(z, f32, lv)
        segments = int(count.sum(dtype=np.int64))
        if max_segments is not None and segments > max_segments:
            raise ContourTooLarge(
                f"these levels cross {segments} triangles; at most {max_segments} per answer "
                "(ask for fewer levels or a smaller area)")
        if segments == 0:
            empty = np.empty(0, np.float64)
            return Contours(lv, empty, empty.copy(), np.zeros(1, np.int64), np.empty(0, np.int64),
                            np.empty(0, np.bool_), 0)
        nb = kernel.twins(*kernel.edge_buckets(f32, len(v)), len(f32))
        order = _balanced(len(lv), numba.get_num_threads())
        px, py, offsets, level_of, closed = kernel.trace(x, y, z, f32, nb, lv, first, count, order)
    return _without_reversed_twins(Contours(lv, px, py, offsets, level_of, closed, segments))


def _without_reversed_twins(c: Contours) -> Contours:
    """Drop an open line that is another's exact reverse at the same level.

    A ridge exactly on a level, from border to border, is a band of zero
    width above it: both its sides are traced, the same points in opposite
    orders. One of them is kept.
    """
    open_ = np.flatnonzero(~c.closed)
    a, b = c.offsets[open_], c.offsets[open_ + 1] - 1
    ends: dict[tuple[int, float, float, float, float], int] = {}
    drop: list[int] = []
    for i, s, e in zip(open_.tolist(), a.tolist(), b.tolist(), strict=True):
        k = int(c.level_index[i])
        twin = ends.get((k, c.x[e], c.y[e], c.x[s], c.y[s]))
        if twin is not None and e - s == c.offsets[twin + 1] - 1 - c.offsets[twin]:
            t0 = int(c.offsets[twin])
            if (np.array_equal(c.x[s:e + 1][::-1], c.x[t0:t0 + e - s + 1])
                    and np.array_equal(c.y[s:e + 1][::-1], c.y[t0:t0 + e - s + 1])):
                drop.append(i)
                continue
        ends[(k, c.x[s], c.y[s], c.x[e], c.y[e])] = i
    if not drop:
        return c
    keep = np.ones(len(c), bool)
    keep[drop] = False
    n = np.diff(c.offsets)
    point_keep = np.repeat(keep, n)
    offsets = np.concatenate([[0], np.cumsum(n[keep])]).astype(np.int64)
    return Contours(c.levels, c.x[point_keep], c.y[point_keep], offsets, c.level_index[keep],
                    c.closed[keep], c.segments)


def warm_up() -> None:
    """Compile, or load from numba's cache, the kernels (a few seconds the first time)."""
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 2.0]])
    contour(v, np.array([[0, 1, 2], [1, 3, 2]]), [0.5, 1.5])
