"""Profiles, lengths, areas and cut/fill volumes on triangle meshes (exact to the mesh).

The same algorithm and results as ``web/src/core/measure.ts`` (shared vectors
``tests/vectors/readoff.json``); the compiled loops are in :mod:`.kernel`.
Results are plain dicts with the TypeScript names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .kernel import T_EPS, polygon_integrals, segment_pieces

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


class MeshSet:
    """Triangles of one or more meshes (tiles) joined, with their boxes for candidate search.

    Parameters
    ----------
    meshes : sequence of ((n, 3) float64, (m, 3) int)
        Vertex positions (x, y, z tileset frame) and triangle indices of each mesh.
    """

    def __init__(self, meshes: Sequence[tuple[F64, npt.NDArray[Any]]]) -> None:
        pos: list[F64] = []
        tri: list[I64] = []
        offset = 0
        for p, t in meshes:
            p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
            t = np.asarray(t, dtype=np.int64).reshape(-1, 3)
            pos.append(p)
            tri.append(t + offset)
            offset += len(p)
        self.positions: F64 = np.concatenate(pos) if pos else np.zeros((0, 3))
        self.triangles: I64 = np.concatenate(tri) if tri else np.zeros((0, 3), dtype=np.int64)
        corners = self.positions[self.triangles][:, :, :2] if len(self.triangles) else np.zeros((0, 3, 2))
        self.lo: F64 = corners.min(axis=1) if len(self.triangles) else np.zeros((0, 2))
        self.hi: F64 = corners.max(axis=1) if len(self.triangles) else np.zeros((0, 2))

    def candidates(self, x0: float, y0: float, x1: float, y1: float) -> I64:
        """Triangles whose box meets [x0, x1] x [y0, y1], (k,) int64."""
        m = (self.lo[:, 0] <= x1) & (self.hi[:, 0] >= x0) & (self.lo[:, 1] <= y1) & (self.hi[:, 1] >= y0)
        return np.flatnonzero(m).astype(np.int64)


def measure_line(mesh: MeshSet, path: F64) -> dict[str, Any]:
    """Profile and lengths along a path, exact on the mesh.

    Parameters
    ----------
    mesh : MeshSet
    path : (k, 2) float64
        Path vertices, tileset frame.

    Returns
    -------
    dict
        ``horizontal``, ``covered``, ``surface`` (m) and ``runs``: a list of
        profiles, one per stretch over the surface, each a list of
        ``{"d", "x", "y", "z", "s"}`` (horizontal distance, position, height,
        distance along the surface) at the path's vertices and every triangle
        edge it crosses.
    """
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    runs: list[list[dict[str, float]]] = []
    horizontal = covered = surface = 0.0
    if len(path) == 0:
        return {"horizontal": 0.0, "covered": 0.0, "surface": 0.0, "runs": runs}
    ox, oy = float(path[0, 0]), float(path[0, 1])
    run: list[dict[str, float]] | None = None
    end = -math.inf
    for s in range(len(path) - 1):
        x0, y0 = float(path[s, 0]) - ox, float(path[s, 1]) - oy
        x1, y1 = float(path[s + 1, 0]) - ox, float(path[s + 1, 1]) - oy
        length = math.hypot(x1 - x0, y1 - y0)
        if length == 0.0:
            continue  # a repeated vertex: nothing to read between
        cand = mesh.candidates(min(x0, x1) + ox, min(y0, y1) + oy, max(x0, x1) + ox, max(y0, y1) + oy)
        pieces = segment_pieces(mesh.positions, mesh.triangles, cand, ox, oy, x0, y0, x1, y1)
        pieces = pieces[np.lexsort((pieces[:, 1], pieces[:, 0]))]
        slack = T_EPS * max(length, 1.0)
        for lo0, hi, a, b, c in pieces:
            dhi = horizontal + hi * length
            if run is not None and dhi <= end + slack:
                continue  # already read (folded or overlapping triangles)
            joins = run is not None and horizontal + lo0 * length <= end + slack
            lo = max(lo0, (end - horizontal) / length) if joins else lo0
            xa, ya = x0 + lo * (x1 - x0), y0 + lo * (y1 - y0)
            xb, yb = x0 + hi * (x1 - x0), y0 + hi * (y1 - y0)
            za, zb = a * xa + b * ya + c, a * xb + b * yb + c
            if not joins or run is None:
                run = [{"d": horizontal + lo * length, "x": xa + ox, "y": ya + oy, "z": za, "s": surface}]
                runs.append(run)
            dh = (hi - lo) * length
            covered += dh
            surface += math.hypot(dh, zb - za)
            run.append({"d": dhi, "x": xb + ox, "y": yb + oy, "z": zb, "s": surface})
            end = dhi
        horizontal += length
    return {"horizontal": horizontal, "covered": covered, "surface": surface,
            "runs": [[{k: float(v) for k, v in p.items()} for p in r] for r in runs]}


def _ring_chain(ring: F64) -> tuple[F64, float, float]:
    """Counter-clockwise chain relative to its first vertex (a repeated last vertex dropped)."""
    ring = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
    if len(ring) > 1 and ring[0, 0] == ring[-1, 0] and ring[0, 1] == ring[-1, 1]:
        ring = ring[:-1]
    if len(ring) == 0:
        return np.zeros((0, 2)), 0.0, 0.0
    ox, oy = float(ring[0, 0]), float(ring[0, 1])
    chain = ring - (ox, oy)
    if _signed_area(chain) < 0:
        chain = chain[::-1]
    return np.ascontiguousarray(chain), ox, oy


def _signed_area(chain: F64) -> float:
    x, y = chain[:, 0], chain[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    return float(np.sum(x * yn - xn * y) / 2.0)


def measure_polygon(mesh: MeshSet, ring: F64, level: float) -> dict[str, float]:
    """Area, surface area and cut/fill volumes against ``level`` inside a polygon, exact on the mesh.

    Parameters
    ----------
    mesh : MeshSet
    ring : (k, 2) float64
        Simple polygon, tileset frame, either orientation.
    level : float
        Reference height (m).

    Returns
    -------
    dict
        ``area`` (horizontal, m²), ``covered`` (the part over the surface),
        ``surfaceArea``, ``above`` (cut, m³), ``below`` (fill, m³), ``level``.
    """
    chain, ox, oy = _ring_chain(ring)
    area = abs(_signed_area(chain)) if len(chain) else 0.0
    covered = surface = above = below = 0.0
    if len(chain) >= 3:
        lo = chain.min(axis=0) + (ox, oy)
        hi = chain.max(axis=0) + (ox, oy)
        cand = mesh.candidates(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        covered, surface, above, below = polygon_integrals(mesh.positions, mesh.triangles, cand, ox, oy,
                                                           chain, float(level))
    return {"area": float(area), "covered": float(covered), "surfaceArea": float(surface),
            "above": max(float(above), 0.0), "below": max(float(below), 0.0), "level": float(level)}
