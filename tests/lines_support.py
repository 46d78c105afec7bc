"""Surfaces and measures shared by the contour-line tests (server renderer and browser).

Small generated surfaces for issue 9's line defects (a ramp, a sawtooth and a
cone whose triangles are steeper than their normals, a basin whose floor lies
on a level, an irregular plane) and the exact contours of a tier's own levels
in a picture's pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

import picture_metrics as pm
from isohypse.render.renderer import Scene, camera_for
from isohypse.shading.tiers import resolve_tiers
from isohypse.surface import Surface

ORIGIN = (780000.0, 3260000.0)
WHITE = (255, 255, 255)
#: One colour per tier, so that each tier's ink is told apart.
COLOURS = ["#e01010", "#141414", "#1030e0", "#109010", "#a010a0"]
ZOOMS = (1, 4, 16, 64)


def grid_surface(n: int, size: float, fz: Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], Any],
                 name: str) -> Surface:
    """An n x n grid of ``size`` metres, two triangles per cell, z = fz(x, y) (x, y from the corner)."""
    xs = np.linspace(0.0, size, n)
    X, Y = np.meshgrid(xs, xs)
    Z = np.asarray(fz(X, Y), dtype=np.float64)
    verts = np.c_[X.ravel() + ORIGIN[0], Y.ravel() + ORIGIN[1], Z.ravel()]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return Surface(vertices=verts, faces=faces.astype(np.int64), name=name, crs={"kind": "projected"}).validate()


def ramp(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """0..220 m over 1 km, mostly eastwards (oblique, so that a line's pixel phase varies along
    it): B = 100, tier 5 lines 5 m apart."""
    return 0.2 * x + 0.02 * y


def sawtooth(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Ridges 20 m high every 250 m on a gentle ramp: each vertex's smooth normal averages two
    opposite steep faces into nearly vertical, so the normals say "flat" where every triangle is steep."""
    i = np.rint(x / 125.0).astype(int)
    return np.asarray(20.0 * (i % 2) + 0.02 * x + 0.01 * y, dtype=np.float64)


def cone(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A coarse cone (5 x 5 vertices): the apex's normal is vertical, its triangles rise 0.6."""
    return np.asarray(290.0 - 0.6 * np.hypot(x - 500.0, y - 500.0), dtype=np.float64)


BASIN_N, BASIN_SIZE = 41, 600.0


def basin(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Hills up to 50 m around a floor at exactly 0 m (a level of tier 1 with sea level 0)."""
    return np.maximum(0.0, 40.0 * np.sin(x / 150.0) * np.cos(y / 190.0) + x / 20.0 - 10.0)


def rough_ramp(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The ramp with 2 m of vertex noise (65 x 65 vertices over 1 km): the local slope of each
    triangle swings by a factor of two or more about the ramp's, as on a rough LiDAR DEM."""
    rng = np.random.default_rng(11)
    return np.asarray(ramp(x, y) + rng.normal(0.0, 2.0, x.shape), dtype=np.float64)


def irregular_plane() -> Surface:
    """z = 10 + 0.02 x + 0.011 y on jittered Delaunay points, 1 km square, far from the origin."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(3)
    g = np.linspace(0.0, 1000.0, 80)
    U, V = np.meshgrid(g, g)
    u, v = U.ravel(), V.ravel()
    inner = (u > 0) & (u < 1000) & (v > 0) & (v < 1000)
    u[inner] += rng.uniform(-0.4, 0.4, inner.sum()) * (g[1] - g[0])
    v[inner] += rng.uniform(-0.4, 0.4, inner.sum()) * (g[1] - g[0])
    faces = Delaunay(np.c_[u, v]).simplices.astype(np.int64)
    z = 10.0 + 0.02 * u + 0.011 * v
    return Surface(vertices=np.c_[u + ORIGIN[0], v + ORIGIN[1], z], faces=faces, name="plane",
                   crs={"kind": "projected"}).validate()


SURFACES: dict[str, Callable[[], Surface]] = {
    "ramp": lambda: grid_surface(33, 1000.0, ramp, "ramp"),
    "sawtooth": lambda: grid_surface(9, 1000.0, sawtooth, "sawtooth"),
    "cone": lambda: grid_surface(5, 1000.0, cone, "cone"),
    "basin": lambda: grid_surface(BASIN_N, BASIN_SIZE, basin, "basin"),
    "plane": irregular_plane,
    "rough": lambda: grid_surface(65, 1000.0, rough_ramp, "rough"),
}


def contours_px(scene: Scene, surface: Surface, levels: npt.NDArray[np.float64]) -> list[npt.NDArray[np.float64]]:
    """Exact contours of ``levels`` projected to the picture's pixels."""
    cam, group = camera_for(scene)
    project = pm.pixel_mapping(cam.projection @ cam.view @ group, scene.width, scene.height)
    return [project(p) for ls in pm.exact_contours(surface.vertices, surface.faces, levels).values() for p in ls]


def own_levels(scene: Scene, i: int, lo: float, hi: float) -> npt.NDArray[np.float64]:
    """Levels of tier ``i`` in [lo, hi] that no coarser tier draws over."""
    tiers = resolve_tiers(scene.params, scene.tileset.meta)
    t = tiers[i]
    lv = pm.tier_levels(t["interval"], t["offset"], lo, hi, float(scene.params["seaLevel"]))
    for u in tiers[:i]:
        q = (lv - float(scene.params["seaLevel"]) - u["offset"]) / u["interval"]
        lv = lv[np.abs(q - np.round(q)) > 1e-6]
    return lv
