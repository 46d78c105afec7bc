"""Per-vertex shading data in data space: smooth normals and the steepest incident slope.

Twins of ``smoothNormals`` and ``vertexSlopes`` in ``web/src/three/quantised.ts``,
pinned by the vectors ``tests/vectors/normals.json`` that vitest writes with
the TypeScript code. The renderer uses them for tiles that store no
``NORMAL`` / ``_SLOPE`` (tilesets built before contract 3 stored them); the
pipeline runs the same functions over a whole level mesh, so that what a
tile stores is exactly what this fallback would compute had the tile held
every triangle around its vertices.

Orientation: triangles are counter-clockwise seen from outside (from above
for a height field: ``Surface`` guarantees it). Each face's cross product
(twice its area, so area-weighted) is summed with its sign, so a vertex
normal is the vector area of its one-ring, whatever the triangulation
inside it: a triangle folded over by quantisation or simplification
subtracts its plan area instead of adding it, and a closed surface gets
outward normals.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: Slope given to a vertical face (89.99994 degrees): finite in float32 and
#: squarable without overflow, far beyond any slope a line weight depends on.
MAX_SLOPE = 1.0e6


def face_cross(positions: npt.NDArray[np.float64], faces: npt.NDArray[np.integer]) -> npt.NDArray[np.float64]:
    """Cross products of the faces' edges (length twice the area), in float64.

    Parameters
    ----------
    positions : (n, 3) float64
    faces : (m, 3) integer

    Returns
    -------
    (m, 3) float64
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    a = p[f[:, 0]]
    return np.cross(p[f[:, 1]] - a, p[f[:, 2]] - a)


def smooth_normals(
    positions: npt.NDArray[np.float64], faces: npt.NDArray[np.integer]
) -> npt.NDArray[np.float32]:
    """Area-weighted smooth normals.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions in metres (tileset frame, z up), before exaggeration.
    faces : (m, 3) integer
        Counter-clockwise triangles.

    Returns
    -------
    (n, 3) float32
        Unit normals; vertices of no (or only degenerate) faces get (0, 0, 1).

    Notes
    -----
    The browser adds the three corners' contributions face by face; the sum
    here runs per vertex in another order, so float64 sums may differ in the
    last bits, far below float32 resolution.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    acc = np.zeros_like(p)
    if f.size:
        fn = face_cross(p, f)
        idx = f.reshape(-1)  # each face's normal goes to its three corners
        for d in range(3):
            acc[:, d] = np.bincount(idx, weights=np.repeat(fn[:, d], 3), minlength=len(p))
    length = np.linalg.norm(acc, axis=1)
    ok = length > 0
    out = np.zeros_like(p)
    out[ok] = acc[ok] / length[ok, None]
    out[~ok] = (0.0, 0.0, 1.0)
    return out.astype(np.float32)


def vertex_slopes(
    positions: npt.NDArray[np.float64], faces: npt.NDArray[np.integer]
) -> npt.NDArray[np.float32]:
    """Largest slope (rise over run) of the faces around each vertex.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions in metres (tileset frame, z up), before exaggeration.
    faces : (m, 3) integer

    Returns
    -------
    (n,) float32
        ``max |grad z|`` over the vertex's non-degenerate faces, 0 for a vertex
        of none; a vertical face counts as :data:`MAX_SLOPE`.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    out = np.zeros(len(p), dtype=np.float64)
    if f.size:
        fn = face_cross(p, f)
        run = np.abs(fn[:, 2])
        rise = np.hypot(fn[:, 0], fn[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(run > 0, rise / run, np.where(rise > 0, MAX_SLOPE, 0.0))
        s = np.minimum(s, MAX_SLOPE)
        for k in range(3):
            np.maximum.at(out, f[:, k], s)
    return out.astype(np.float32)
