"""Stray marks on planes (issue 9 item 5): ink that lies on no exact contour.

A plane must show its lines and nothing else. This builds planar ramps the
ways a plane can go wrong and draws each with the server renderer, counting
ink pixels farther than ``--distance`` px (a line's half-width plus
placement slack) from every exact contour of every drawn level:

- orientations and gradients: east, north-east, 30 and 101 degrees; slopes
  from 1e-4 (a 10 cm ramp over a kilometre) to 20 (a wall);
- levels through vertices and along triangle diagonals (z = x - y on a unit
  grid: every level runs exactly along a row of diagonals), levels at exact
  float boundaries (heights crossing 1024 and 2048 m with 1 m lines);
- large coordinates (UTM, x ~ 500,000 m, y ~ 4,000,000 m) and quantisation
  (a 257 x 257 grid, whose coarse levels the build simplifies into a few
  large triangles);
- an irregular (jittered Delaunay) triangulation;
- tiles with the stored normals and slopes, and old tiles without them;
- map and 3D (tilt 50, heading 30), 1x to 64x, contours only and with tints
  (with tints, the ink is told from the same view drawn with contours off).

    .venv/bin/python bench/bench_strays.py [--size 800] [--quick] [--shaders DIR]

``--shaders DIR`` draws with another copy of ``shaders/`` (a broken variant,
or an older commit's) to show the count can fail. Prints one row per surface
and storage with the worst case's count and where it was.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "server"))
sys.path.insert(0, str(REPO / "tests"))

F64 = npt.NDArray[np.float64]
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

ZOOMS = (1, 4, 16, 64)
WHITE = (255, 255, 255)
#: One colour per tier (as tests/lines_support.py), so that every tier's ink is found.
COLOURS = ["#e01010", "#141414", "#1030e0", "#109010", "#a010a0"]


def build_plane(name: str, root: Path, stored: bool) -> tuple[Any, F64, npt.NDArray[np.int64]]:
    from isohypse.build import build
    from isohypse.render.tileset import Tileset
    from isohypse.surface import Surface
    from isohypse.tiling.options import TilingOptions

    v, f = PLANES[name]()
    s = Surface(vertices=v, faces=f, name=name, crs={"kind": "projected"}).validate()
    out = root / f"{name}-{'stored' if stored else 'old'}"
    build(s, out, options=TilingOptions(vertex_shading=stored))
    return Tileset(out), v, f


def views(v0: dict[str, Any], centre: F64, span: float) -> list[tuple[str, dict[str, Any]]]:
    """Map and 3D views at each zoom, about a point off the centre (so that tile borders are in view)."""
    out = []
    for proj in ("map", "3d"):
        for z in ZOOMS:
            t = centre + np.array([0.07 * span, -0.04 * span, 0.0]) * (1 - 1 / z)
            v = {**v0, "target": [float(x) for x in t], "distance": float(v0["distance"]) / z,
                 "projection": proj, "tilt": 50.0 if proj == "3d" else 0.0, "heading": 30.0 if proj == "3d" else 0.0}
            out.append((f"{proj} {z}x", v))
    return out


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


def densify(line: F64, pieces: int = 64) -> F64:
    """Each segment of a polyline cut into ``pieces``: straight in the data frame, nearly so on screen."""
    t = np.linspace(0.0, 1.0, pieces, endpoint=False)
    a, b = line[:-1], line[1:]
    pts = (a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]).reshape(-1, 3)
    return np.concatenate([pts, line[-1:]])


def count_strays(r: Any, ts: Any, view: dict[str, Any], tints: bool, size: int,
                 distance: float) -> tuple[int, int, npt.NDArray[np.uint8] | None]:
    """(stray pixels, ink pixels, the picture when there are strays) of one view."""
    import picture_metrics as pm
    from isohypse.render.renderer import Scene, camera_for, scene_defaults
    from isohypse.shading.params import merge_params
    from isohypse.shading.tiers import resolve_tiers

    _, p = scene_defaults(ts)
    p = merge_params(p, {"opacity": 1.0 if tints else 0.0, "tiers": [{"color": c} for c in COLOURS]})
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
    levels = np.unique(np.concatenate([pm.tier_levels(t["interval"], t["offset"], lo, hi, float(p["seaLevel"]))
                                       for t in tiers if t["enabled"]]))
    lines = [project(densify(q)) for ls in pm.exact_contours(v, f, levels).values() for q in ls]
    for q in lines:  # far off the picture (towards the horizon, beside the camera): split there
        q[np.any(~((q[:, :2] > -size) & (q[:, :2] < 2 * size)), axis=1)] = np.nan
    ink = np.max([pm.ink_strength(img, c, background=ground) for c in COLOURS], axis=0)
    mask = pm.ink_mask(ink, 0.25)
    st = pm.stray_pixels(mask, lines, distance=distance)
    return st.count, int(mask.sum()), (img if st.count else None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=800, help="picture side, px (default 800, a thumbnail's)")
    ap.add_argument("--distance", type=float, default=3.0, help="px from an exact contour beyond which ink is stray")
    ap.add_argument("--quick", action="store_true", help="stored tiles only, contours only")
    ap.add_argument("--only", action="append", default=[], help="plane name (part of it); repeatable")
    ap.add_argument("--shaders", type=Path, help="draw with this shaders/ folder instead of the repository's")
    ap.add_argument("--save", type=Path, help="folder for the pictures that have strays")
    a = ap.parse_args()

    from isohypse.render.renderer import TerrainRenderer, scene_defaults
    from isohypse.render.tileset import TileStore
    from isohypse.shading.includes import SHADERS_DIR

    names = [n for n in PLANES if not a.only or any(s in n for s in a.only)]
    storages = (True,) if a.quick else (True, False)
    r = TerrainRenderer(TileStore(), shaders_dir=(a.shaders or SHADERS_DIR).resolve())
    total = 0
    rows = []
    t_all = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for name in names:
                for stored in storages:
                    ts, v, _ = build_plane(name, Path(tmp), stored)
                    v0, _ = scene_defaults(ts)
                    centre = np.asarray(v0["target"], dtype=np.float64)
                    span = float(np.ptp(v[:, :2], axis=0).max())
                    worst = (0, "", 0)
                    count = 0
                    for label, view in views(v0, centre, span):
                        for tints in ((False,) if a.quick else (False, True)):
                            n, ink, img = count_strays(r, ts, view, tints, a.size, a.distance)
                            count += n
                            if n > worst[0]:
                                worst = (n, f"{label}{' tints' if tints else ''}", ink)
                            if img is not None and a.save is not None:
                                from isohypse.render.renderer import encode_png

                                a.save.mkdir(parents=True, exist_ok=True)
                                tag = f"{name}-{'stored' if stored else 'old'}-{label.replace(' ', '-')}{'-tints' if tints else ''}"
                                (a.save / f"{tag}.png").write_bytes(encode_png(img))
                    total += count
                    rows.append((name, "stored" if stored else "old", count, worst))
                    print(f"{name} ({'stored' if stored else 'old'}): {count} strays", file=sys.stderr)
    finally:
        r.close()
    print(f"pictures {a.size}x{a.size}; stray = ink (>= 0.25) farther than {a.distance} px from every exact contour")
    print()
    print("| plane | tiles | strays, all views | worst view (strays / ink px) |\n|---|---|---|---|")
    for name, st, count, (n, where, ink) in rows:
        print(f"| {name} | {st} | {count} | {where + f' ({n} / {ink})' if n else '-'} |")
    print(f"\ntotal strays {total}; wall time {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
