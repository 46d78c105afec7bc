"""Per-vertex shading data of a whole level: what every tile stores as ``NORMAL`` and ``_SLOPE``.

A renderer that rebuilds normals from one tile gets them wrong on the tile's
border, where the neighbour's triangles are missing: the hill shading steps
along the quadtree's split lines. The pipeline knows the whole level, so it
computes, over the level's mesh, the smooth area-weighted normal and the
largest slope of the incident triangles of every vertex, with the very
functions the renderers fall back to (:mod:`isohypse.render.normals`), and
encodes them once per level: a vertex on a border then stores the same bits
in every tile that holds it (docs/contracts.md, section 3).

Encoding (the same for every tile, so it is done once per level):

- ``NORMAL``: the normal in the space of the stored positions, where glTF
  applies the node's dequantisation scale ``S`` through the inverse
  transpose. ``S`` is the grid step per glTF axis times a factor common to
  all axes (65535 or 1), so the direction ``normalize(S * n_gltf)`` is one
  for the dataset. Octahedral, meshopt's OCTAHEDRAL filter, signed 16-bit
  (``normal_bits`` of them) in 8-byte elements.
- ``_SLOPE``: the slope angle ``atan(slope)`` in ``[0, pi/2]`` as unsigned
  short normalized, ``angle = (pi/2) * _SLOPE``: even precision in angle,
  from flats to cliffs, with no per-dataset range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..render.normals import MAX_SLOPE, SLIVER_SHARE, face_slopes
from . import meshopt
from .simplify import compact, index_dtype

#: Faces, and vertices, per block of the numpy arithmetic: its temporaries
#: are a few tens of bytes an element, so a block keeps them at some 20 MiB.
_BLOCK = 1 << 16

#: ``angle = SLOPE_ANGLE[0] * _SLOPE + SLOPE_ANGLE[1]`` (radians, ``_SLOPE`` normalized to 0..1).
SLOPE_ANGLE = (math.pi / 2.0, 0.0)


@dataclass(frozen=True)
class VertexShading:
    """Encoded shading rows of some vertices.

    Attributes
    ----------
    ids : (k,) int64 sorted, or None
        Global vertex index of each row; None: row ``i`` is vertex ``i``.
    normal : (k, 4) or (k, 8) uint8
        OCTAHEDRAL-filtered normal, one element per row.
    slope : (k,) uint16
        ``_SLOPE`` values.
    """

    ids: np.ndarray | None
    normal: np.ndarray
    slope: np.ndarray

    def take(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows of the given global vertices, in their order: ((v, stride) uint8, (v,) uint16)."""
        rows = vertices if self.ids is None else np.searchsorted(self.ids, vertices)
        return self.normal[rows], self.slope[rows]

    def subset(self, vertices: np.ndarray) -> VertexShading:
        """The rows of a sorted subset of the vertices (what one tile's task needs)."""
        normal, slope = self.take(vertices)
        return VertexShading(vertices, normal, slope)


def attribute_normals(normals: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Data-frame unit normals to the stored positions' space, glTF axes.

    Parameters
    ----------
    normals : (n, 3) float
        Unit normals, tileset frame (x east, y north, z up).
    step : (3,) float64
        Grid step per tileset axis (x, y, z).

    Returns
    -------
    (n, 3) float64
        Unit vectors ``normalize(S * (x, z, -y))`` with ``S`` = (step_x, step_z, step_y).
    """
    n = np.asarray(normals, dtype=np.float64)
    g = np.empty_like(n)
    g[:, 0] = n[:, 0] * step[0]
    g[:, 1] = n[:, 2] * step[2]
    g[:, 2] = n[:, 1] * -step[1]
    length = np.sqrt(np.einsum("ij,ij->i", g, g))
    ok = length > 0
    g[ok] /= length[ok, None]
    g[~ok] = (0.0, 1.0, 0.0)
    return g


def encode_slopes(slopes: np.ndarray) -> np.ndarray:
    """Slopes (rise over run) to ``_SLOPE`` values, (n,) float -> (n,) uint16."""
    angle = np.arctan(np.maximum(np.asarray(slopes, dtype=np.float64), 0.0))
    return np.rint((angle - SLOPE_ANGLE[1]) / SLOPE_ANGLE[0] * 65535.0).clip(0, 65535).astype(np.uint16)


def level_shading(
    decoded: np.ndarray, faces: np.ndarray, step: np.ndarray, bits: int, every_vertex: bool = False
) -> VertexShading:
    """Encoded normals and slopes of every vertex over one level's mesh.

    Parameters
    ----------
    decoded : (n, 3) float64
        Tileset-local positions of all vertices, as the tiles decode them.
    faces : (m, 3) int64
        Every triangle of the level (all its tiles).
    step : (3,) float64
        The grid step (x, y, z).
    bits : int
        Bits per octahedral component (2..16).
    every_vertex : bool
        Rows for all ``n`` vertices (``ids`` None), for the leaves, which use
        them all; otherwise rows for the level's vertices only (a coarse
        level uses few).

    Returns
    -------
    VertexShading
    """
    ids = None
    pos = decoded
    if not every_vertex:
        # numbered by scatters (4 bytes a vertex of scratch), not by np.unique's sorts of every corner
        ids, faces = compact(faces, np.zeros(len(decoded), dtype=index_dtype(len(decoded))))
        pos = decoded[ids]
    faces = np.ascontiguousarray(faces)
    n = len(pos)
    # What smooth_normals and max_incident_slope (isohypse.render.normals)
    # give, to the bit (tests/test_tiling_shading.py), in a pass that holds
    # only per-vertex sums: those functions' per-face and per-vertex float64
    # temporaries of a whole leaf level were the build's largest peak.
    acc = _normal_sums(pos, faces)
    rows = np.empty((n, 4 if bits <= 8 else 8), dtype=np.uint8)
    for lo in range(0, n, _BLOCK):
        rows[lo : lo + _BLOCK] = meshopt.encode_filter_oct(
            attribute_normals(_unit(acc[lo : lo + _BLOCK]), step), bits
        )
    del acc
    slope = _incident_slopes(pos, faces)
    codes = np.empty(n, dtype=np.uint16)
    for lo in range(0, n, _BLOCK):
        codes[lo : lo + _BLOCK] = encode_slopes(np.minimum(slope[lo : lo + _BLOCK], MAX_SLOPE).astype(np.float32))
    return VertexShading(ids, rows, codes)


@numba.njit(cache=True, nogil=True)
def _corner_sum(p: np.ndarray, faces: np.ndarray, k: int, d: int, out: np.ndarray) -> None:  # pragma: no cover - compiled
    # out[faces[t, k]] += component d of face t's cross product, t in order:
    # numpy.bincount's loop (weights summed from 0.0 in face order), with
    # face_cross's products (b - a) x (c - a) computed as it does.
    for t in range(faces.shape[0]):
        i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
        ax, ay, az = p[i0, 0], p[i0, 1], p[i0, 2]
        bx, by, bz = p[i1, 0] - ax, p[i1, 1] - ay, p[i1, 2] - az
        cx, cy, cz = p[i2, 0] - ax, p[i2, 1] - ay, p[i2, 2] - az
        if d == 0:
            w = by * cz - bz * cy
        elif d == 1:
            w = bz * cx - bx * cz
        else:
            w = bx * cy - by * cx
        out[faces[t, k]] += w


@numba.njit(cache=True, nogil=True)
def _normal_sums(p: np.ndarray, faces: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    # smooth_normals' acc[:, d] = 0 + bincount(corner 0) + bincount(corner 1)
    # + bincount(corner 2): the same sums in the same order, 8 bytes a vertex
    # of scratch instead of three components of every face.
    n = p.shape[0]
    acc = np.zeros((n, 3))
    part = np.empty(n)
    for d in range(3):
        for k in range(3):
            part[:] = 0.0
            _corner_sum(p, faces, k, d, part)
            for i in range(n):
                acc[i, d] += part[i]
    return acc


def _unit(acc: np.ndarray) -> np.ndarray:
    """smooth_normals' normalisation of some vertices' sums: (v, 3) float64 -> (v, 3) float32."""
    length = np.linalg.norm(acc, axis=1)
    ok = length > 0
    out = np.zeros_like(acc)
    out[ok] = acc[ok] / length[ok, None]
    out[~ok] = (0.0, 0.0, 1.0)
    return out.astype(np.float32)


def _incident_slopes(p: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """max_incident_slope before its clip and float32 cast: (n,) float64.

    Two passes over blocks of faces (the largest incident map area, then the
    slopes of the faces that are not slivers) recompute the per-face values
    rather than holding two float64 per face: a maximum does not depend on
    the order it is taken in, so blocks give the same result to the bit.
    """
    largest = np.zeros(len(p))
    for lo in range(0, len(faces), _BLOCK):
        f = faces[lo : lo + _BLOCK]
        run, _ = face_slopes(p, f)
        for k in range(3):
            np.maximum.at(largest, f[:, k], run)
    out = np.zeros(len(p))
    for lo in range(0, len(faces), _BLOCK):
        f = faces[lo : lo + _BLOCK]
        run, s = face_slopes(p, f)
        for k in range(3):
            keep = run >= SLIVER_SHARE * largest[f[:, k]]
            np.maximum.at(out, f[keep, k], s[keep])
    return out
