"""Small tilesets for the renderer's tests (no tests here: helpers shared by test_render_*.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from isohypse.surface import Surface

PHI = (1 + math.sqrt(5)) / 2


def icosahedron() -> Surface:
    """The regular icosahedron (0, ±1, ±φ) and cyclic: heights -1.618..1.618, base interval 1."""
    v = []
    for a in (-1.0, 1.0):
        for b in (-PHI, PHI):
            v += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    verts = np.array(v, dtype=np.float64)
    # faces = triples of mutually adjacent vertices (edge length 2)
    n = len(verts)
    d = np.linalg.norm(verts[:, None] - verts[None], axis=2)
    adj = np.isclose(d, 2.0)
    faces = []
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                if adj[i, j] and adj[j, k] and adj[i, k]:
                    a, b, c = verts[i], verts[j], verts[k]
                    # outward winding
                    if np.dot(np.cross(b - a, c - a), a + b + c) < 0:
                        j2, k2 = k, j
                    else:
                        j2, k2 = j, k
                    faces.append((i, j2, k2))
    assert len(faces) == 20
    return Surface(vertices=verts, faces=np.array(faces, dtype=np.int64), name="icosahedron").validate()


def hill_height(X: np.ndarray, Y: np.ndarray, size: float = 1000.0) -> np.ndarray:
    """Elevation of :func:`hill` at (X, Y) metres from its origin corner."""
    r2 = ((X - size * 0.45) ** 2 + (Y - size * 0.55) ** 2) / (size * 0.25) ** 2
    return np.asarray(100 * np.exp(-r2) - 20 + 5 * np.sin(X / size * 7) * np.cos(Y / size * 5))


def hill(n: int = 65, size: float = 1000.0, origin: tuple[float, float] = (780000.0, 3260000.0)) -> Surface:
    """A gridded Gaussian hill with a sea below zero: z from about -20 to 80 m."""
    xs = np.linspace(0, size, n)
    X, Y = np.meshgrid(xs, xs)
    Z = hill_height(X, Y, size)
    verts = np.c_[X.ravel() + origin[0], Y.ravel() + origin[1], Z.ravel()]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    fields = {"slope": np.hypot(*np.gradient(Z)).ravel()}
    return Surface(vertices=verts, faces=faces.astype(np.int64), fields=fields, name="hill",
                   crs={"kind": "projected"}).validate()


def build_tileset(surface: Surface, out: Path) -> Path:
    from isohypse.build import build

    build(surface, out)
    assert (out / "tileset.json").is_file()
    return out


def icosahedron_subdivided(subdivisions: int = 3) -> Surface:
    """The same icosahedron with each face split into 4^subdivisions flat triangles (as the viewer's golden case)."""
    import trimesh

    base = icosahedron()
    v, f = base.vertices, base.faces
    for _ in range(subdivisions):
        v, f = trimesh.remesh.subdivide(v, f)
    return Surface(vertices=np.asarray(v, float), faces=np.asarray(f, np.int64), name="icosahedron").validate()
