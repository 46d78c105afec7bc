"""Contour lines as a printed map draws them, measured on the server renderer's pictures.

Issue 9, items 1, 2, 3 and 5, on small generated surfaces:

- map fading mode: each tier keeps its pixel weight at 1x, 4x, 16x and 64x
  (index 2-3 px, intermediate 1-1.5 px, the finest thinner), while the
  paper's mode still grows lines with zoom;
- a coarse sawtooth and a coarse cone, whose triangles are much steeper than
  their smooth vertex normals say: lines fade there instead of merging into
  filled blobs;
- a basin whose floor lies exactly on a level: its outline is drawn, its
  floor is not painted, in the map and in 3D;
- a plane triangulated irregularly far from the origin, and planar ramps
  whose levels pass through vertices and along diagonals, cross float32
  exponent steps or lie on a simplified UTM grid, with stored normals and
  without: their lines and nothing else (no stray pixels), a count shown
  to fail on a deliberately broken shader;
- a rough ramp: a tier near the density threshold shows or fades as a
  whole, with no dashes (judged per fragment from the smooth normal, the
  same tiers come and go along their lines).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import picture_metrics as pm
from conftest import OUTPUT
from isohypse.render.renderer import Scene, TerrainRenderer, encode_png, scene_defaults
from isohypse.render.tileset import Tileset, TileStore
from isohypse.shading.params import merge_params
from isohypse.shading.tiers import resolve_tiers
from isohypse.surface import Surface
from lines_support import (
    BASIN_N,
    BASIN_SIZE,
    COLOURS,
    ORIGIN,
    SURFACES,
    WHITE,
    ZOOMS,
    basin,
    build_plane,
    contours_px,
    count_strays,
    own_levels,
    plane_view,
)
from test_render_fixtures import build_tileset


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], tuple[Tileset, Surface]]:
    cache: dict[str, tuple[Tileset, Surface]] = {}
    root = tmp_path_factory.mktemp("lines")

    def get(name: str) -> tuple[Tileset, Surface]:
        if name not in cache:
            s = SURFACES[name]()
            cache[name] = (Tileset(build_tileset(s, root / name)), s)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def renderer() -> Iterator[TerrainRenderer]:
    r = TerrainRenderer(TileStore())
    yield r
    r.close()


def scene_for(ts: Tileset, patch: dict[str, Any], view: dict[str, Any] | None = None, zoom: float = 1.0,
              size: int = 400) -> Scene:
    """Contours only over white, each tier in its own colour, ``patch`` merged over that.

    The base interval is the paper's (the dataset's range): these tests
    measure each tier's weight, so the tiers must not change with the view.
    """
    v, p = scene_defaults(ts)
    v = {**v, "distance": v["distance"] / zoom, **(view or {})}
    p = merge_params(p, {"opacity": 0.0, "baseInterval": None, "tiers": [{"color": c} for c in COLOURS]})
    p = merge_params(p, patch)
    return Scene(ts, v, p, size, size, WHITE)


def save(name: str, img: npt.NDArray[np.uint8]) -> None:
    OUTPUT.mkdir(parents=True, exist_ok=True)
    (OUTPUT / f"lines-{name}.png").write_bytes(encode_png(img))


def tier_width(renderer: TerrainRenderer, ts: Tileset, surface: Surface, mode: str, i: int, zoom: float) -> float:
    """Median width in pixels of tier ``i``'s lines on the ramp, seen about one of its own levels."""
    probe = scene_for(ts, {"fading": {"mode": mode}})
    level = own_levels(probe, i, 1.0, 219.0)
    level = level[np.argmin(np.abs(level - 97.0))]  # a level near the middle
    target = [ORIGIN[0] + (level - 10.0) / 0.2 + 0.3 * 1000.0 / (20 * zoom), ORIGIN[1] + 500.0, level]
    scene = scene_for(ts, {"fading": {"mode": mode}}, {"target": target}, zoom)
    img = renderer.render(scene)
    lines = contours_px(scene, surface, own_levels(scene, i, 1.0, 219.0))  # not the half-lines on the edges
    strength = pm.ink_strength(img, COLOURS[i], background=WHITE)
    w = pm.line_width_across(strength, pm.walk(lines, img.shape[:2]))
    if math.isnan(w):
        save(f"width-{mode}-t{i + 1}-{zoom}x", img)
    return w


def test_map_mode_keeps_each_tier_s_weight_at_every_zoom(renderer: TerrainRenderer, built: Any) -> None:
    ts, surface = built("ramp")
    widths = {(i, z): tier_width(renderer, ts, surface, "map", i, z) for i in (0, 2, 4) for z in ZOOMS}
    for z in ZOOMS:
        major, minor = widths[(0, z)], widths[(2, z)]
        assert 2.0 <= major <= 3.0, (z, widths)
        assert 1.0 <= minor <= 1.5, (z, widths)
        assert major / minor >= 1.7, (z, widths)  # the index tier reads heavier at every zoom
    # the finest tier's lines lie 5 m (1.8 px) apart at 1x: (nearly) faded out there, thinner than tier 3 once in
    assert math.isnan(widths[(4, 1)]) or widths[(4, 1)] < 0.5, widths
    for z in ZOOMS[1:]:
        assert 0.9 <= widths[(4, z)] < widths[(2, z)], (z, widths)
    spread = [widths[(i, 64)] / widths[(i, 1)] for i in (0, 2)]
    assert all(0.9 < s < 1.1 for s in spread), widths


def test_paper_mode_still_grows_lines_with_zoom(renderer: TerrainRenderer, built: Any) -> None:
    ts, surface = built("ramp")
    w1, w64 = (tier_width(renderer, ts, surface, "paper", 0, z) for z in (1, 64))
    # V^k with k = 0.6: a line grows as zoom^0.4 (64^0.4 = 5.3)
    assert w64 / w1 > 3.5, (w1, w64)


@pytest.mark.parametrize("name", ["sawtooth", "cone"])
@pytest.mark.parametrize("mode", ["map", "paper"])
def test_steep_triangles_fade_their_lines_instead_of_filling(renderer: TerrainRenderer, built: Any,
                                                              name: str, mode: str) -> None:
    ts, _ = built(name)
    for zoom in (1, 4):
        scene = scene_for(ts, {"fading": {"mode": mode}, "tiers": [{"color": "#000000"}] * 5}, zoom=zoom)
        img = renderer.render(scene)
        mask = pm.ink_mask(pm.ink_strength(img, "#000000", background=WHITE))
        blob = pm.blob_fraction(mask, 1.5 if mode == "map" else 2.5)
        if blob > 0.005:
            save(f"blob-{name}-{mode}-{zoom}x", img)
        # before the conservative slope: 54 % (1x) and 99 % (4x) of the sawtooth's ink was fill
        assert blob <= 0.005, (zoom, blob)  # (lines of a level meet in a V on each ridge)
        assert 0.0 < mask.mean() < 0.4, (zoom, mask.mean())


def tier_ends(renderer: TerrainRenderer, ts: Tileset, surface: Surface, zoom: float) -> list[tuple[float, float]]:
    """(abrupt ends per 1000 px, coverage) of each tier along its own exact contours."""
    scene = scene_for(ts, {}, zoom=zoom)
    img = renderer.render(scene)
    lo, hi = float(surface.vertices[:, 2].min()), float(surface.vertices[:, 2].max())
    out = []
    for i in range(5):
        w = pm.walk(contours_px(scene, surface, own_levels(scene, i, lo, hi)), img.shape[:2])
        e = pm.abrupt_ends(pm.ink_strength(img, COLOURS[i], background=WHITE), w, reach=2.0)
        out.append((e.per_1000, e.coverage))
    return out


@pytest.mark.parametrize("zoom", [0.5, 0.7])
def test_a_tier_shows_or_fades_as_a_whole_on_rough_ground(renderer: TerrainRenderer, built: Any,
                                                          monkeypatch: pytest.MonkeyPatch, zoom: float) -> None:
    # the ramp with 2 m of vertex noise, zoomed out until tiers 3 and 4 sit at the density threshold
    ts, surface = built("rough")
    ends = tier_ends(renderer, ts, surface, zoom)
    for i, (per_1000, cov) in enumerate(ends):
        if cov > 0.02:  # a tier that draws shows whole lines, not dashes
            assert per_1000 <= 1.5, (zoom, i, ends)
    assert ends[0][1] > 0.95 and ends[1][1] > 0.95, ends  # the index lines stay
    # judged from each fragment's own smooth normal (the view's slope unknown), the same tiers
    # come and go along their lines with the local slope: the measure sees it
    monkeypatch.setattr(renderer, "_slope_in_view", lambda *_: -1.0)
    local = tier_ends(renderer, ts, surface, zoom)
    assert max(e for e, c in local if c > 0.02) >= 3.0, local


def basin_floor(scene: Scene, depth: npt.NDArray[np.float32], cam: Any, group: npt.NDArray[np.float64]) -> tuple[
        npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Pixels on the basin's floor, at least one grid cell from any slope, and pixels near its rim (h, w)."""
    n, size = BASIN_N, BASIN_SIZE
    xs = np.linspace(0.0, size, n)
    Z = basin(*np.meshgrid(xs, xs))
    floor_cell = np.zeros((n - 1, n - 1), dtype=bool)
    rim_cell = np.zeros((n - 1, n - 1), dtype=bool)
    for i in range(n - 1):
        for j in range(n - 1):
            block = Z[max(i - 1, 0):i + 3, max(j - 1, 0):j + 3]
            corners = Z[i:i + 2, j:j + 2]
            floor_cell[i, j] = i > 0 and j > 0 and i < n - 2 and j < n - 2 and block.max() == 0.0
            rim_cell[i, j] = corners.max() > 0.0 and corners.min() == 0.0
    h, w = depth.shape
    jj, ii = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    ndc = np.stack([jj / w * 2 - 1, 1 - ii / h * 2, depth.astype(np.float64) * 2 - 1, np.ones_like(jj)], axis=-1)
    p = ndc @ np.linalg.inv(cam.projection @ cam.view @ group).T
    p = p[..., :3] / p[..., 3:4]
    cx = np.floor((p[..., 0] - ORIGIN[0]) / (size / (n - 1))).astype(int)
    cy = np.floor((p[..., 1] - ORIGIN[1]) / (size / (n - 1))).astype(int)
    ok = (depth < 1.0) & (cx >= 0) & (cx < n - 1) & (cy >= 0) & (cy < n - 1)
    on_floor = np.zeros((h, w), dtype=bool)
    on_rim = np.zeros((h, w), dtype=bool)
    on_floor[ok] = floor_cell[cy[ok], cx[ok]]
    on_rim[ok] = rim_cell[cy[ok], cx[ok]]
    return on_floor, on_rim


@pytest.mark.parametrize("projection", ["map", "3d"])
@pytest.mark.parametrize("mode", ["map", "paper"])
def test_a_flat_on_a_level_shows_its_outline_not_a_fill(renderer: TerrainRenderer, built: Any,
                                                       projection: str, mode: str) -> None:
    ts, _ = built("basin")
    patch = {"fading": {"mode": mode}, "density": {"enabled": False},
             "tiers": [{"color": "#000000"}] + [{"enabled": False}] * 4}
    view = {"projection": projection, "tilt": 55.0 if projection == "3d" else 0.0}
    scene = scene_for(ts, patch, view, size=500)
    img = renderer.render(scene)
    # the drawn surface's depth, opaque (contours only discards what carries no line)
    solid = Scene(ts, scene.view, merge_params(scene.params, {"opacity": 1.0}), scene.width, scene.height, WHITE)
    drawn = renderer._draw(solid, WHITE, read_depth=True)
    assert drawn.depth is not None
    floor, rim = basin_floor(scene, drawn.depth, drawn.camera, drawn.group)
    assert floor.sum() > 2000 and rim.sum() > 500
    ink = pm.ink_strength(img, "#000000", background=WHITE)
    painted = int((floor & (ink > 0.1)).sum())
    if painted:
        save(f"flat-{projection}-{mode}", img)
    assert painted == 0  # before: the whole floor in screen mode, a grey wash and black wedges in paper mode
    # the level's outline runs along the rim triangles (in paper mode thinned by gradient compensation)
    outline = int((rim & (ink > 0.25)).sum())
    assert outline > (0.08 if mode == "map" else 0.04) * rim.sum(), (rim.sum(), outline)  # a rim cell is 11 px wide


@pytest.mark.parametrize(("projection", "tilt"), [("map", 0.0), ("3d", 50.0)])
def test_a_plane_shows_its_lines_and_nothing_else(renderer: TerrainRenderer, built: Any,
                                                 projection: str, tilt: float) -> None:
    ts, surface = built("plane")
    for zoom in (1, 4, 16):
        scene = scene_for(ts, {}, {"projection": projection, "tilt": tilt}, zoom, size=800)
        img = renderer.render(scene)
        lo, hi = float(surface.vertices[:, 2].min()), float(surface.vertices[:, 2].max())
        tiers = resolve_tiers(scene.params, ts.meta)
        levels = np.concatenate([pm.tier_levels(t["interval"], t["offset"], lo, hi, 0.0) for t in tiers])
        lines = contours_px(scene, surface, np.unique(levels))
        for p in lines:  # points near the camera plane project far off the picture
            p[np.any(np.abs(p[:, :2] - 400.0) > 1200.0, axis=1)] = np.nan
        ink = np.max([pm.ink_strength(img, c, background=WHITE) for c in COLOURS], axis=0)
        mask = pm.ink_mask(ink, 0.25)
        strays = pm.stray_pixels(mask, lines, distance=3.0)
        if strays.count:
            save(f"plane-{projection}-{zoom}x", img)
        assert mask.sum() > 1000
        assert strays.count == 0, (zoom, np.argwhere(strays.mask)[:10].tolist())


@pytest.fixture(scope="module")
def planes(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, bool], tuple[Tileset, npt.NDArray[np.float64]]]:
    cache: dict[tuple[str, bool], tuple[Tileset, npt.NDArray[np.float64]]] = {}
    root = tmp_path_factory.mktemp("planes")

    def get(name: str, stored: bool) -> tuple[Tileset, npt.NDArray[np.float64]]:
        if (name, stored) not in cache:
            ts, v, _ = build_plane(name, root, stored)
            cache[(name, stored)] = (ts, v)
        return cache[(name, stored)]

    return get


#: (projection, zoom, tints) of the views each plane is drawn in.
PLANE_VIEWS = [("map", 1, True), ("map", 64, False), ("3d", 4, False)]


@pytest.mark.parametrize("stored", [True, False], ids=["stored-normals", "old-tiles"])
@pytest.mark.parametrize("name", ["diagonal", "float-1024", "big-257"])
def test_planar_ramps_show_their_lines_and_nothing_else(renderer: TerrainRenderer, planes: Any, name: str,
                                                       stored: bool) -> None:
    # levels through vertices and along every diagonal (z = x - y on a 1 m grid), across the float32
    # exponent step at 1024 m, a 257 x 257 UTM grid whose coarse levels are a few large triangles;
    # tiles with the stored normals and slopes and without; each against the drawn geometry's exact
    # contours (bench/bench_strays.py sweeps more planes and views)
    ts, v = planes(name, stored)
    v0, _ = scene_defaults(ts)
    centre = np.asarray(v0["target"], dtype=np.float64)
    span = float(np.ptp(v[:, :2], axis=0).max())
    for projection, zoom, tints in PLANE_VIEWS:
        n, ink, img = count_strays(renderer, ts, plane_view(v0, centre, span, projection, zoom), tints, 800, 3.0)
        if img is not None:
            save(f"plane-{name}-{'stored' if stored else 'old'}-{projection}-{zoom}x", img)
        assert ink > 1000, (projection, zoom, ink)
        assert n == 0, (projection, zoom, n, ink)


def test_the_stray_count_sees_ink_off_the_lines(planes: Any, tmp_path: Any) -> None:
    # the same count on a deliberately broken shader (lines drawn ten times their width) fails
    import shutil

    from isohypse.shading.includes import SHADERS_DIR

    broken = tmp_path / "shaders"
    shutil.copytree(SHADERS_DIR, broken)
    chunk = broken / "chunks" / "contours.glsl"
    text = chunk.read_text()
    assert "abs(r) * invMeasure))" in text
    chunk.write_text(text.replace("abs(r) * invMeasure))", "abs(r) * invMeasure * 0.1))"))
    ts, v = planes("diagonal", True)
    v0, _ = scene_defaults(ts)
    r = TerrainRenderer(TileStore(), shaders_dir=broken)
    try:
        # 64x with the paper's base interval (10 m): the lines of every tier lie tens of pixels apart
        n, ink, _ = count_strays(r, ts, plane_view(v0, np.asarray(v0["target"], dtype=np.float64), 40.0, "map", 64),
                                 False, 800, 3.0, {"baseInterval": None})
    finally:
        r.close()
    assert n > 500, (n, ink)


def test_map_weights_follow_the_tiers_half_thickness() -> None:
    from isohypse.shading.params import default_params
    from isohypse.shading.uniforms import frame_uniforms

    meta = {"bounds": [[0, 0, 0], [1000, 1000, 200]], "elevation": {"min": 0, "max": 200}, "seaLevel": 0}
    eye = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
    p = default_params(meta)
    assert p["fading"]["mode"] == "map"  # the default view is the printed map's
    half = frame_uniforms(p, meta, eye, eye, (800, 800))["u_tierLinePx"]
    assert half == pytest.approx([1.25, 1.25, 0.6287, 0.6287, 0.5658], abs=1e-3)
    # doubling tier 1's half-thickness makes it heavier (2^0.75), and V0 scales every weight
    p2 = merge_params(p, {"tiers": [{"halfThickness": 5.0}], "fading": {"v0": 2.0}})
    half2 = frame_uniforms(p2, meta, eye, eye, (800, 800))["u_tierLinePx"]
    assert isinstance(half2, list)
    assert half2[0] == pytest.approx(2 * 1.25 * 2**0.75, rel=1e-6)
    assert half2[2] == pytest.approx(2 * 0.6287, abs=1e-3)
    # without a finer tier, the finest enabled one is not thinned
    p3 = merge_params(p, {"tiers": [None, None, None, None, {"enabled": False}]})
    assert frame_uniforms(p3, meta, eye, eye, (800, 800))["u_tierLinePx"][2] == pytest.approx(0.5658, abs=1e-3)


def test_max_incident_slope() -> None:
    from isohypse.render.normals import MAX_SLOPE, max_incident_slope

    # a square pyramid (apex 0.5 m over a 2 x 2 m base: faces rise 0.5), a vertical sliver on one
    # side, a lone vertex
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 0.5],
                  [1, -1, 3.0], [5, 5, 5]], dtype=np.float64)
    f = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4], [1, 5, 2]], dtype=np.uint32)
    s = max_incident_slope(v, f)
    assert s[:5] == pytest.approx([0.5] * 5, rel=1e-6)  # the sliver stands on edge: not counted at 1 and 2
    assert s[5] == pytest.approx(MAX_SLOPE)  # its own corner has no other face
    assert s[6] == 0.0
    # a steep face beside a gentle one: both shared corners take the steep one's slope
    v2 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 3.0]], dtype=np.float64)
    s2 = max_incident_slope(v2, np.array([[0, 1, 2], [1, 3, 2]], dtype=np.uint32))
    assert s2[0] == 0.0
    assert s2[1] == pytest.approx(3.0 * math.sqrt(2), rel=1e-6)
    assert s2[2] == s2[1] == s2[3]

