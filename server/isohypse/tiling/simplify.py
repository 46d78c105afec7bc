"""Simplification of a quadtree node from its children's triangles.

Measured on one 125k-triangle node of the 2M terrain (BENCHMARKS.md):
meshoptimizer's ``meshopt_simplify`` with ``LOCK_BORDER`` takes 0.08 s to a
quarter, fast-simplification with ``preserve_border`` 0.38 s, and meshopt's
collapses keep a subset of the source vertices, so every vertex of every level
stays on the shared quantisation grid (no seam can open between levels) and
the error measurement compares source elevations with surviving source
vertices. We use meshopt.
"""

from __future__ import annotations

import numpy as np

from . import meshopt


def index_dtype(n: int) -> type[np.signedinteger]:
    """The narrowest face index type for ``n`` vertices: int32 below 2**31, else int64.

    The build holds every face (and a per-vertex scratch) in it: int32 halves
    the largest arrays of a build (bench/bench_jobres.py).
    """
    return np.int32 if n < 2**31 else np.int64


def compact(faces: np.ndarray, scratch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Local numbering of the vertices a set of faces uses.

    Parameters
    ----------
    faces : (t, 3) int32 or int64
        Global vertex indices.
    scratch : (n,) int32 or int64, optional
        All zeros, at least as long as the vertex count; left all zeros. With
        it a large set is numbered by scatters instead of a sort.

    Returns
    -------
    used : (v,) int64
        Global index of each local vertex (sorted).
    local : (t, 3) int64, or the scratch's type
        The faces in local numbering.
    """
    if scratch is None or faces.size * 16 < len(scratch):
        used, inverse = np.unique(faces.ravel(), return_inverse=True)
        return used, inverse.reshape(-1, 3)
    mark = np.zeros(len(scratch), dtype=np.bool_)
    mark[faces.ravel()] = True
    used = np.flatnonzero(mark)
    scratch[used] = np.arange(len(used))
    local = scratch[faces]
    scratch[used] = 0
    return used, local


def simplify_node(
    positions: np.ndarray, faces: np.ndarray, target_triangles: int, scratch: np.ndarray | None = None
) -> np.ndarray:
    """Simplify a node's triangles, its outer border locked.

    Parameters
    ----------
    positions : (n, 3) float64
        Tileset-local positions of all vertices (decoded grid positions).
    faces : (t, 3) int32 or int64
        The node's input triangles (its children's), global indices.
    target_triangles : int
    scratch : (n,) int32 or int64, optional
        See :func:`compact`.

    Returns
    -------
    (t', 3) faces' type
        Surviving triangles, global indices; the node's border edges are
        those of the input, so the neighbours' borders still match.
    """
    if len(faces) <= target_triangles:
        return faces
    used, local = compact(faces, scratch)
    p = positions[used]
    p = (p - p.min(axis=0)).astype(np.float32)
    kept = meshopt.simplify(local, p, target_triangles)
    out: np.ndarray = used.astype(faces.dtype, copy=False)[kept]
    return out
