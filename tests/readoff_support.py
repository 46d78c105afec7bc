"""Meshes with analytic answers for the read-off tests and vectors: planes, pyramids, cones."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

UTM = {"kind": "projected", "epsg": 32615}
ORIGIN = (780000.123, 3260000.456)


def grid_mesh(n: int, size: float, fz, origin: tuple[float, float] = (0.0, 0.0),
              centre_diagonals: bool = False) -> tuple[F64, I64]:
    """(n+1)^2 grid over [0, size]^2 + origin, two CCW triangles a cell, z = fz(u, v) on local u, v.

    ``centre_diagonals`` cuts each cell along the diagonal pointing at the
    grid's centre, so a pyramid with its apex there is piecewise linear on it.
    """
    s = np.linspace(0.0, size, n + 1)
    u, v = np.meshgrid(s, s)
    pos = np.c_[u.ravel() + origin[0], v.ravel() + origin[1], fz(u, v).ravel()]
    tris = []
    half = size / 2
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i
            same = ((s[i] + s[i + 1]) / 2 > half) == ((s[j] + s[j + 1]) / 2 > half)
            if not centre_diagonals or same:
                tris += [[a, b, c], [a, c, d]]
            else:
                tris += [[a, b, d], [b, c, d]]
    return pos, np.array(tris, dtype=np.int64)


def pyramid(n: int, half: float, height: float, origin: tuple[float, float] = (0.0, 0.0)) -> tuple[F64, I64]:
    """Square pyramid z = height * (1 - max(|x|, |y|) / half) around origin + (half, half); n even."""
    def fz(u: F64, v: F64) -> F64:
        return height * (1 - np.maximum(np.abs(u - half), np.abs(v - half)) / half)
    return grid_mesh(n, 2 * half, fz, (origin[0] - half, origin[1] - half), centre_diagonals=True)


def cone(sides: int, radius: float, height: float, origin: tuple[float, float] = (0.0, 0.0)) -> tuple[F64, I64]:
    """A fan: apex at origin, height ``height``; rim of ``sides`` vertices at z = 0, one on the +x axis."""
    t = 2 * math.pi * np.arange(sides) / sides
    pos = np.r_[[[origin[0], origin[1], height]], np.c_[origin[0] + radius * np.cos(t), origin[1] + radius * np.sin(t),
                                                        np.zeros(sides)]]
    tri = np.array([[0, 1 + k, 1 + (k + 1) % sides] for k in range(sides)], dtype=np.int64)
    return pos, tri


def polygon_area(sides: int, radius: float) -> float:
    """Area of the regular polygon inscribed in a circle."""
    return 0.5 * sides * radius * radius * math.sin(2 * math.pi / sides)


def steep_surface(n: int = 64, cell: float = 0.5, seed: int = 3) -> Any:
    """A 1.5:1 slope with ridges and hollows on an irregular 0.5 m grid (swissALTI3D spacing), off the origin.

    The 6.9 cm quantisation grid moves every vertex, so heights read from
    the tiles differ from the source by up to 4.9 cm times the slope.
    """
    from isohypse.surface import Surface

    rng = np.random.default_rng(seed)
    s = np.arange(n) * cell
    u, v = np.meshgrid(s, s)
    u = u + rng.uniform(-0.1, 0.1, u.shape)
    v = v + rng.uniform(-0.1, 0.1, v.shape)
    z = 1.5 * u + 6 * np.sin(u / 2.1) * np.cos(v / 1.7) + 500.0037
    verts = np.c_[u.ravel() + ORIGIN[0], v.ravel() + ORIGIN[1], z.ravel()]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]].astype(np.int64)
    return Surface(vertices=verts, faces=faces, name="steep", crs=UTM).validate()
