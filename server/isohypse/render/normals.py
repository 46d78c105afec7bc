"""Smooth vertex normals and incident slopes in data space, as the browser viewer rebuilds them.

Transcriptions of ``smoothNormals`` and ``maxIncidentSlope`` in
``web/src/three/quantised.ts``, pinned by ``tests/vectors/normals.json``
(written by vitest with the TypeScript code). The renderer uses them for
tiles that store no ``NORMAL`` / ``_SLOPE`` (contract 3); the pipeline runs
them over a whole level's mesh (``isohypse.tiling.shading``), so that what a
tile stores is what this fallback computes with every triangle around the
vertex present.

Normals: from the dequantised positions in metres (node scale and
translation applied, tileset frame, before vertical exaggeration) each
face's cross product (twice its area, so area-weighted) is summed, with its
sign, over the face's three vertices; the sums are normalised, and a vertex
with a zero sum gets (0, 0, 1). Sums in float64, result float32, as in the
browser. Triangles are counter-clockwise seen from outside (from above for a
height field: ``Surface`` guarantees it), so the sum is the vertex's
one-ring vector area: a triangle folded over by quantisation or
simplification subtracts its plan area, and a closed surface gets outward
normals (docs/contracts.md, section 3).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: Faces per block of the per-face arithmetic (elementwise, so the result is
#: the same to the bit whatever the block).
_BLOCK = 1 << 20


def face_cross(
    positions: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Cross products ``(b - a) x (c - a)`` of the faces (twice their area), in float64.

    Parameters
    ----------
    positions : (n, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    nx, ny, nz : (m,) float64
        Components (a whole level's mesh goes through here: gathers from
        contiguous coordinate columns and the products written out are
        several times faster than row gathers and ``np.cross``).
    """
    x, y, z = (np.ascontiguousarray(positions[:, k]) for k in range(3))
    m = len(faces)
    out = (np.empty(m), np.empty(m), np.empty(m))
    # In blocks of faces: the twelve per-face temporaries of a whole level
    # at once were the build's largest peak (about 200 bytes a node).
    for lo in range(0, m, _BLOCK):
        f = faces[lo : lo + _BLOCK]
        i0, i1, i2 = (np.ascontiguousarray(f[:, k]) for k in range(3))
        ax, ay, az = x.take(i0), y.take(i0), z.take(i0)
        bx, by, bz = x.take(i1) - ax, y.take(i1) - ay, z.take(i1) - az
        cx, cy, cz = x.take(i2) - ax, y.take(i2) - ay, z.take(i2) - az
        out[0][lo : lo + _BLOCK] = by * cz - bz * cy
        out[1][lo : lo + _BLOCK] = bz * cx - bx * cz
        out[2][lo : lo + _BLOCK] = bx * cy - by * cx
    return out


def smooth_normals(
    positions: npt.NDArray[np.float64], faces: npt.NDArray[np.uint32]
) -> npt.NDArray[np.float32]:
    """Area-weighted smooth normals.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions in metres (tileset frame, z up).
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
        for d in range(3):  # each face's normal goes to its three corners
            acc[:, d] = sum(np.bincount(f[:, k], weights=fn[d], minlength=len(p)) for k in range(3))
    length = np.linalg.norm(acc, axis=1)
    ok = length > 0
    out = np.zeros_like(p)
    out[ok] = acc[ok] / length[ok, None]
    out[~ok] = (0.0, 0.0, 1.0)
    return out.astype(np.float32)


#: Slope given to vertical faces (rise over run): steep enough that every tier
#: fades there, finite so that interpolation stays finite.
MAX_SLOPE = 1e4
#: A face counts for a vertex's slope only if its map area is at least this
#: share of the vertex's largest incident face's: simplified levels hold
#: slivers standing on edge, which cover no pixel seen from above but would
#: fade every line around their corners.
SLIVER_SHARE = 0.05


def face_slopes(p: npt.NDArray[np.float64], f: npt.NDArray[np.integer]) -> tuple[np.ndarray, np.ndarray]:
    """Per face of a block: twice its map area and its slope (rise over run), (b,) float64 each.

    The one formula behind every per-vertex slope (this module's reference,
    the tiling's stored ``_SLOPE``): the two must agree to the bit.
    """
    a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    fn = np.cross(b - a, c - a)
    del a, b, c
    r = np.abs(fn[:, 2])
    rise = np.hypot(fn[:, 0], fn[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        sb = np.where(rise < MAX_SLOPE * r, rise / r, MAX_SLOPE)
    return r, np.where(rise > 0, sb, 0.0)


def max_incident_slope(
    positions: npt.NDArray[np.float64], faces: npt.NDArray[np.uint32]
) -> npt.NDArray[np.float32]:
    """Per vertex, the largest slope of its triangles (``maxIncidentSlope`` in quantised.ts).

    The density-fading measure of the contour lines: interpolated over a
    triangle it is never below the triangle's own slope (which places the
    lines), and it is continuous across the triangle's edges. Slivers (map
    area under ``SLIVER_SHARE`` of the vertex's largest face) are left out.
    Computed from one tile's triangles, a vertex on the tile's border misses
    its neighbours' faces: a tileset's ``_SLOPE`` attribute, where stored, is
    the seam-consistent value (this function over the whole level's mesh).

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions in metres (tileset frame, z up, unexaggerated).
    faces : (m, 3) integer

    Returns
    -------
    (n,) float32
        Rise over run, 0 for vertices of no face, at most ``MAX_SLOPE``.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    out = np.zeros(len(p), dtype=np.float64)
    if f.size:
        run = np.empty(len(f))  # twice the map area
        s = np.empty(len(f))
        for lo in range(0, len(f), _BLOCK):  # per-face temporaries a block at a time
            run[lo : lo + _BLOCK], s[lo : lo + _BLOCK] = face_slopes(p, f[lo : lo + _BLOCK])
        largest = np.zeros(len(p), dtype=np.float64)
        for k in range(3):
            np.maximum.at(largest, f[:, k], run)
        for k in range(3):
            keep = run >= SLIVER_SHARE * largest[f[:, k]]
            np.maximum.at(out, f[keep, k], s[keep])
    return np.minimum(out, MAX_SLOPE).astype(np.float32)
