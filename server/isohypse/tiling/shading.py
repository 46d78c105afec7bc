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

import numpy as np

from ..render.normals import max_incident_slope, smooth_normals
from . import meshopt
from .simplify import compact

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
        ids, faces = compact(faces)
        pos = decoded[ids]
    normals = smooth_normals(pos, faces)
    slopes = max_incident_slope(pos, faces)
    rows = meshopt.encode_filter_oct(attribute_normals(normals, step), bits)
    return VertexShading(ids, rows, encode_slopes(slopes))
