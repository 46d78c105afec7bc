"""Surfaces and measures shared by the contour-line tests (server renderer and browser).

Small generated surfaces for issue 9's line defects (a ramp, a sawtooth and a
cone whose triangles are steeper than their normals, a basin whose floor lies
on a level, an irregular plane) and the exact contours of a tier's own levels
in a picture's pixels.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

import picture_metrics as pm
from isohypse.render.renderer import Scene, camera_for, scene_defaults
from isohypse.shading.params import merge_params
from isohypse.shading.tiers import resolve_tiers
from isohypse.surface import Surface

F64 = npt.NDArray[np.float64]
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


# ------------------------------------------------------------------ planes (issue 9 item 5)

UTM = (500000.0, 4000000.0)


def plane_grid(n: int, step: float, fz: Callable[[F64, F64], F64], origin: tuple[float, float] = UTM,
               flip: bool = False) -> tuple[F64, npt.NDArray[np.int64]]:
    """An n x n grid of ``step`` metres, two triangles per cell (diagonal a-c, or b-d with ``flip``)."""
    xs = np.arange(n, dtype=np.float64) * step
    X, Y = np.meshgrid(xs, xs)
    Z = np.asarray(fz(X, Y), dtype=np.float64)
    v = np.c_[X.ravel() + origin[0], Y.ravel() + origin[1], Z.ravel()]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.r_[np.c_[a, b, d], np.c_[b, c, d]] if flip else np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return v, f.astype(np.int64)


def plane_delaunay(n: int, size: float, fz: Callable[[F64, F64], F64], seed: int = 5) -> tuple[F64, npt.NDArray[np.int64]]:
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, size, n)
    U, V = np.meshgrid(g, g)
    u, v = U.ravel(), V.ravel()
    inner = (u > 0) & (u < size) & (v > 0) & (v < size)
    u[inner] += rng.uniform(-0.45, 0.45, inner.sum()) * (g[1] - g[0])
    v[inner] += rng.uniform(-0.45, 0.45, inner.sum()) * (g[1] - g[0])
    f = Delaunay(np.c_[u, v]).simplices.astype(np.int64)
    return np.c_[u + UTM[0], v + UTM[1], fz(u, v)], f


def directional(deg: float, slope: float, z0: float) -> Callable[[F64, F64], F64]:
    gx, gy = slope * math.cos(math.radians(deg)), slope * math.sin(math.radians(deg))
    return lambda x, y: z0 + gx * x + gy * y


#: name -> (vertices, faces) of a plane; every one lies exactly on z = a x + b y + c.
PLANES: dict[str, Callable[[], tuple[F64, npt.NDArray[np.int64]]]] = {
    "east-0.2": lambda: plane_grid(33, 31.25, directional(0.0, 0.2, 10.0)),
    "ne45-0.2": lambda: plane_grid(33, 31.25, directional(45.0, 0.2, 10.0)),
    "ne45-flip": lambda: plane_grid(33, 31.25, directional(45.0, 0.2, 10.0), flip=True),
    "30deg-0.05": lambda: plane_grid(65, 15.625, directional(30.0, 0.05, 3.0)),
    "101deg-3": lambda: plane_grid(33, 31.25, directional(101.0, 3.0, 100.0)),
    "tiny-1e-4": lambda: plane_grid(33, 31.25, directional(20.0, 1e-4, 0.03)),
    "wall-20": lambda: plane_grid(33, 1.0, directional(60.0, 20.0, 0.0)),
    # z = x - y on a 1 m grid: every 1 m level passes through vertices and runs along diagonals
    "diagonal": lambda: plane_grid(41, 1.0, lambda x, y: x - y + 20.0),
    "diagonal-flip": lambda: plane_grid(41, 1.0, lambda x, y: x + y, flip=True),
    # heights across the float32 exponent steps at 1024 and 2048 m, 1 m lines (B = 1000 ... 1)
    "float-1024": lambda: plane_grid(65, 20.0, directional(10.0, 1.0, 1000.0)),
    "float-2048": lambda: plane_grid(33, 2.0, directional(80.0, 1.0, 2030.0)),
    # simplified: the coarse levels of a large grid are a few big triangles
    "big-257": lambda: plane_grid(257, 20.0, directional(37.0, 0.03, 50.0)),
    "delaunay": lambda: plane_delaunay(60, 1000.0, directional(61.0, 0.1, 5.0)),
}


def build_plane(name: str, root: Path, stored: bool) -> tuple[Any, F64, npt.NDArray[np.int64]]:
    from isohypse.build import build
    from isohypse.render.tileset import Tileset
    from isohypse.tiling.options import TilingOptions

    v, f = PLANES[name]()
    s = Surface(vertices=v, faces=f, name=name, crs={"kind": "projected"}).validate()
    out = root / f"{name}-{'stored' if stored else 'old'}"
    build(s, out, options=TilingOptions(vertex_shading=stored))
    return Tileset(out), v, f


def plane_view(v0: dict[str, Any], centre: F64, span: float, projection: str, zoom: float) -> dict[str, Any]:
    """The default view zoomed about a point off the centre (so that tile borders are in view);
    3D: tilt 50, heading 30."""
    t = centre + np.array([0.07 * span, -0.04 * span, 0.0]) * (1 - 1 / zoom)
    three = projection == "3d"
    return {**v0, "target": [float(x) for x in t], "distance": float(v0["distance"]) / zoom,
            "projection": projection, "tilt": 50.0 if three else 0.0, "heading": 30.0 if three else 0.0}


def drawn_geometry(meshes: list[Any]) -> tuple[F64, npt.NDArray[np.int64]]:
    """The drawn tiles as one mesh in the data frame, (n, 3) and (m, 3): what the shader contours.

    The tiles hold the plane to the build's tolerances (5 cm across, 1 mm up
    by default), which at 64x of a 40 m plane is tens of pixels: the lines
    are measured against the exact contours of the geometry as drawn.
    """
    verts, faces, base = [], [], 0
    for m in meshes:
        p = np.c_[np.asarray(m.position, dtype=np.float64), np.ones(len(m.position))] @ m.model.T
        verts.append(p[:, :3])
        faces.append(np.asarray(m.indices, dtype=np.int64).reshape(-1, 3) + base)
        base += len(p)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(verts), np.concatenate(faces)


def densify(line: F64, project: Callable[[F64], F64], px: float = 8.0) -> F64:
    """A polyline projected with each segment cut in the data frame into pieces of at most about
    ``px`` pixels (a perspective bends a long straight segment), (k, 3)."""
    q = project(line)
    seg = np.hypot(*(q[1:, :2] - q[:-1, :2]).T)
    pieces = np.where(np.isfinite(seg), np.clip(np.ceil(seg / px), 1, 256), 64).astype(np.int64)
    a, b = line[:-1], line[1:]
    t = np.concatenate([np.arange(k) / k for k in pieces])
    i = np.repeat(np.arange(len(a)), pieces)
    pts = a[i] + (b - a)[i] * t[:, None]
    return project(np.concatenate([pts, line[-1:]]))


def clip_to_window(q: F64, hi: float, lo: float) -> list[F64]:
    """The segments of a projected polyline clipped to the square [lo, hi]^2 (Liang-Barsky), each
    a (2, 3) piece; segments with a point behind the camera (NaN) are left out."""
    a, b = q[:-1], q[1:]
    ok = np.all(np.isfinite(a[:, :2]), axis=1) & np.all(np.isfinite(b[:, :2]), axis=1)
    a, b = a[ok], b[ok]
    d = b[:, :2] - a[:, :2]
    t0, t1 = np.zeros(len(a)), np.ones(len(a))
    for k in (0, 1):
        for p_, q_ in ((-d[:, k], a[:, k] - lo), (d[:, k], hi - a[:, k])):
            with np.errstate(divide="ignore", invalid="ignore"):
                r = q_ / p_
            t0 = np.where(p_ < 0, np.maximum(t0, r), t0)
            t1 = np.where(p_ > 0, np.minimum(t1, r), t1)
            t1 = np.where((p_ == 0) & (q_ < 0), -1.0, t1)
    keep = t0 <= t1
    a, b, t0, t1 = a[keep], b[keep], t0[keep], t1[keep]
    start = a + (b - a) * t0[:, None]
    end = a + (b - a) * t1[:, None]
    return [np.stack([u, w]) for u, w in zip(start, end, strict=True)]


#: Pixels along the surface's outline left out of the stray count (see :func:`count_strays`).
OUTLINE_PX = 3


def count_strays(r: Any, ts: Any, view: dict[str, Any], tints: bool, size: int, distance: float,
                 patch: dict[str, Any] | None = None) -> tuple[int, int, npt.NDArray[np.uint8] | None]:
    """(stray pixels, ink pixels, the picture when there are strays) of one view.

    A stray is ink farther than ``distance`` px from every exact contour of
    every level of the tiers on the drawn geometry (where density fading
    hides a tier, its levels still count: a check with tiers sparse on
    screen, as zoomed in with a fixed base interval, is the strict one), at
    least ``OUTLINE_PX`` px inside the drawn
    surface: where a level leaves the surface at a glancing angle (or just
    touches a corner), its band still covers the border pixels over a few
    times its width beyond the last point of the exact contour, ink within
    a half-width of the level, which no fragment can tell from a line.
    """
    _, p = scene_defaults(ts)
    p = merge_params(p, {"opacity": 1.0 if tints else 0.0, "tiers": [{"color": c} for c in COLOURS]})
    p = merge_params(p, patch or {})
    scene = Scene(ts, view, p, size, size, WHITE)
    drawn: list[Any] = []
    slope_in_view = r._slope_in_view

    def spy(meshes: list[Any], *rest: Any) -> float:
        drawn[:] = meshes
        return float(slope_in_view(meshes, *rest))

    r._slope_in_view = spy
    try:
        img = r.render(scene)
    finally:
        r._slope_in_view = slope_in_view
    base = r.last.base_interval
    ground: Any = WHITE
    if tints:
        ground = r.render(Scene(ts, view, merge_params(p, {"contours": False}), size, size, WHITE))
    cam, group = camera_for(scene)
    project = pm.pixel_mapping(cam.projection @ cam.view @ group, size, size)
    v, f = drawn_geometry(drawn)
    lo, hi = float(v[:, 2].min()), float(v[:, 2].max())
    # every level of every tier as the picture resolves them (the visible base interval included)
    tiers = resolve_tiers(merge_params(p, {"baseInterval": base}), ts.meta)
    solid = r._draw(Scene(ts, view, merge_params(p, {"opacity": 1.0}), size, size, WHITE), WHITE, read_depth=True)
    inside = ndimage.binary_erosion(solid.depth < 1.0, iterations=OUTLINE_PX)
    # every level of every tier as the picture resolves them (the visible base interval included)
    sea = float(p["seaLevel"])
    levels = np.unique(np.concatenate([pm.tier_levels(t["interval"], t["offset"], lo, hi, sea)
                                       for t in tiers if t["enabled"]]))
    lines = [c for ls in pm.exact_contours(v, f, levels).values() for q in ls
             for c in clip_to_window(densify(q, project), size + pm.PAD, -pm.PAD)]
    ink = np.max([pm.ink_strength(img, c, background=ground) for c in COLOURS], axis=0)
    mask = pm.ink_mask(ink, 0.25) & inside
    count, inked = pm.stray_pixels(mask, lines, distance=distance).count, int(mask.sum())
    return count, inked, (img if count else None)


