"""The server renderer's tints and base interval: absolute colours, water shine, the visible range.

Small generated surfaces: a prairie at 120-180 m, an alp at 3,200-3,400 m
(both gentle hills, so lighting stays mild), a steep pit under the sea, and
a hill built into many small tiles, zoomed into.
"""

from __future__ import annotations

from io import BytesIO
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from isohypse.build import build
from isohypse.render.renderer import Scene, TerrainRenderer, camera_for
from isohypse.render.select import select_for_view
from isohypse.render.service import RenderService
from isohypse.render.tileset import TileStore
from isohypse.shading import lut, tiers
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions
from test_render_fixtures import hill

FLAT_LIGHT = "c:0;a:315,45,1;w:60,0;e:8,0"  # contours off, ambient light only: the tint as it is


def grid(n: int, size: float, z: npt.NDArray[np.float64] | float, name: str) -> Surface:
    xs = np.linspace(0, size, n)
    X, Y = np.meshgrid(xs, xs)
    Z = np.broadcast_to(np.asarray(z, float), X.shape) if np.ndim(z) == 0 else np.asarray(z, float)
    verts = np.c_[X.ravel() + 500000.0, Y.ravel() + 4000000.0, Z.ravel()]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]].astype(np.int64)
    return Surface(vertices=verts, faces=faces, name=name, crs={"kind": "projected"}).validate()


def dome(n: int, size: float, lo: float, hi: float) -> npt.NDArray[np.float64]:
    xs = np.linspace(0, size, n)
    X, Y = np.meshgrid(xs, xs)
    r2 = ((X - size / 2) ** 2 + (Y - size / 2) ** 2) / (size / 3) ** 2
    return lo + (hi - lo) * np.exp(-r2)


@pytest.fixture(scope="module")
def service() -> RenderService:
    svc = RenderService(workers=1)
    yield svc  # type: ignore[misc]
    svc.close()


def picture(service: RenderService, folder: Path, state: str, w: int = 120, h: int = 120) -> npt.NDArray[np.uint8]:
    from PIL import Image

    job = service.job(folder, w, h, state, (255, 0, 255))
    return np.asarray(Image.open(BytesIO(service.render(job))).convert("RGB"))


def surface_pixels(img: npt.NDArray[np.uint8]) -> npt.NDArray[np.int64]:
    px = img.reshape(-1, 3).astype(np.int64)
    return px[~np.all(px == (255, 0, 255), axis=1)]


def lut_rgb(entry: int) -> npt.NDArray[np.int64]:
    return np.array([round(255 * c) for c in lut.hex_to_rgb(lut.LUT_PRESETS["classic"][entry])])


@pytest.fixture(scope="module")
def prairie(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("prairie") / "tileset"
    build(grid(33, 5000.0, dome(33, 5000.0, 120.0, 180.0), "prairie"), out)
    return out


@pytest.fixture(scope="module")
def alp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("alp") / "tileset"
    build(grid(33, 5000.0, dome(33, 5000.0, 3200.0, 3400.0), "alp"), out)
    return out


def test_a_prairie_is_lowland_green_and_an_alp_gray_rock(service: RenderService, prairie: Path, alp: Path) -> None:
    low = surface_pixels(picture(service, prairie, f"v1;{FLAT_LIGHT}"))
    high = surface_pixels(picture(service, alp, f"v1;{FLAT_LIGHT}"))
    assert len(low) > 5000 and len(high) > 5000
    # 120-180 m: all in the 100-200 m band (entry 12)
    assert np.abs(low - lut_rgb(12)).max(axis=1).mean() < 3
    # 3,200-3,400 m: the 3000-5000 m band (entry 18), gray, never green
    assert np.abs(high - lut_rgb(18)).max(axis=1).mean() < 3
    r, g, b = high.T
    assert ((g > r + 10) & (g > b + 10)).mean() == 0.0
    # the two pictures share no colour: 150 m and 3,300 m never look alike
    assert np.abs(np.median(low, axis=0) - np.median(high, axis=0)).max() > 40


def test_histogram_tints_stretch_a_prairie_to_snow_one_click_away(service: RenderService, prairie: Path) -> None:
    """The old default stretched 60 m of prairie over the whole ramp, white tops included;
    histogram is still one parameter away, and does exactly that."""
    stretched = surface_pixels(picture(service, prairie, f"v1;{FLAT_LIGHT};m:h,1,0.25"))
    white = np.all(stretched >= 245, axis=1).mean()
    assert white > 0.01
    absolute = surface_pixels(picture(service, prairie, f"v1;{FLAT_LIGHT}"))
    assert np.all(absolute >= 245, axis=1).mean() == 0.0


def test_water_shine_on_a_steep_sea_floor_is_never_white(service: RenderService, tmp_path: Path) -> None:
    """A pit 5-90 m under the sea with every slope up to 45 degrees, full water specular:
    the highlights stay blue, nowhere near the white of the highest land."""
    xs = np.linspace(-200.0, 200.0, 65)
    X, Y = np.meshgrid(xs, xs)
    z = np.maximum(-90.0, -5.0 - np.maximum(0.0, 170.0 - np.hypot(X, Y)))
    folder = tmp_path / "pit"
    build(grid(65, 400.0, z, "pit"), folder)
    for view in ("v1;p:m", "v1;p:3;i:60;h:135"):
        img = picture(service, folder, f"{view};x:1;c:0;w:1,1", 160, 160)
        sea = surface_pixels(img)
        assert len(sea) > 3000
        assert (sea[:, 2] >= sea[:, 0] + 20).all(), sea[np.argmin(sea[:, 2] - sea[:, 0])]
        assert np.abs(sea - 255).sum(axis=1).min() > 40


@pytest.fixture(scope="module")
def small_tiles(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("hill") / "tileset"
    # a 160 m-relief hill (-20..140 m): the dataset's base interval is 100 m
    s = hill(129)
    s.vertices[:, 2] = s.vertices[:, 2] * 1.6 + 12
    build(s, out, options=TilingOptions(tile_triangles=512))
    return out


def test_the_visible_base_interval_follows_the_zoom(service: RenderService, small_tiles: Path) -> None:
    job = service.job(small_tiles, 200, 200, "v1", None)
    meta = job.tileset.meta
    assert meta["baseInterval"] == 100
    far = Scene(job.tileset, job.view, job.params, 200, 200)
    cam, group = camera_for(far)
    nodes, resolved, visible = select_for_view(job.tileset.root, cam, group, job.params, meta)
    assert visible == 100 and resolved[0]["interval"] == 100
    # zoomed 32 times into the hill's flank: the tiles in view span some 10-20 m
    lo, hi = np.asarray(meta["bounds"])
    near_view = {**job.view, "target": [lo[0] + 0.2 * (hi[0] - lo[0]), lo[1] + 0.2 * (hi[1] - lo[1]), 0.0],
                 "distance": job.view["distance"] / 32}
    cam, group = camera_for(Scene(job.tileset, near_view, job.params, 200, 200))
    nodes, resolved, visible = select_for_view(job.tileset.root, cam, group, job.params, meta)
    heights = [z for n in nodes for z in (n.box[2] - abs(n.box[11]), n.box[2] + abs(n.box[11]))]
    assert visible == tiers.visible_base_interval(min(heights), max(heights), visible)
    assert visible is not None and visible < 100 and resolved[0]["interval"] == visible
    # the paper's interval stays with the whole range
    paper = {**job.params, "baseInterval": None}
    _, resolved, _ = select_for_view(job.tileset.root, cam, group, paper, meta)
    assert resolved[0]["interval"] == 100


def test_pictures_follow_the_visible_interval(service: RenderService, small_tiles: Path) -> None:
    """Zoomed in, 'visible' draws other (finer) lines than the paper's interval; at the whole view, the same."""
    job = service.job(small_tiles, 10, 10, "v1", None)
    lo, hi = np.asarray(job.tileset.meta["bounds"])
    d = job.view["distance"] / 32
    t = f"t:{lo[0] + 0.2 * (hi[0] - lo[0])},{lo[1] + 0.2 * (hi[1] - lo[1])},0;d:{d}"
    visible = picture(service, small_tiles, f"v1;{t};b:v", 160, 160)
    paper = picture(service, small_tiles, f"v1;{t};b:a", 160, 160)
    assert (np.abs(visible.astype(int) - paper.astype(int)).max(axis=2) > 40).mean() > 0.01
    whole_v = picture(service, small_tiles, "v1;b:v", 160, 160)
    whole_p = picture(service, small_tiles, "v1;b:a", 160, 160)
    assert np.array_equal(whole_v, whole_p)


def test_one_tile_zoomed_in_takes_the_interval_of_the_heights_in_view(tmp_path: Path) -> None:
    """A single-tile surface (its box is the whole range): the height grid inside the view decides.
    A 180 m slope with a flat 2 m terrace; zoomed into the terrace, 'visible' gives 1 m, the paper 100 m."""
    xs = np.linspace(0.0, 4000.0, 81)
    X, _ = np.meshgrid(xs, xs)
    z = np.where(X < 1000.0, 10.0 + 0.002 * X, 12.0 + 0.06 * (X - 1000.0))
    folder = tmp_path / "terrace"
    build(grid(81, 4000.0, z, "terrace"), folder)
    store = TileStore()
    renderer = TerrainRenderer(store)
    svc = RenderService(workers=1)
    try:
        def interval(state: str) -> float:
            job = svc.job(folder, 200, 200, state, None)
            assert len(job.tileset.root.walk()) == 1
            renderer.render(Scene(job.tileset, job.view, job.params, 200, 200))
            return renderer.last.base_interval

        whole = interval("v1")
        # the terrace: x 0..1000 m of 4000, centred at 500 m; 1/16 of the extent across
        t = "t:500500,4002000,11;d:{}"
        d = svc.job(folder, 8, 8, "v1", None).view["distance"] / 16
        near = interval("v1;" + t.format(d))
        paper = interval("v1;b:a;" + t.format(d))
    finally:
        renderer.close()
        svc.close()
    assert whole == 100.0 and paper == 100.0
    assert near == 1.0
