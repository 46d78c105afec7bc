"""The viewer page in Chromium/SwiftShader: golden images and behaviour.

Scenes are small (tens of thousands of triangles, a 640x400 canvas). Golden
images: ``ISOHYPSE_UPDATE_GOLDEN=1`` rewrites them; on failure actual and diff
images go to tests/output/. Every test also fails on console errors and
WebGL warnings (fixture ``viewer``).
"""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import (
    REPO,
    compare_golden,
    icosahedron_surface,
    real_sample,
    save_png,
    terrain_surface,
)

pytestmark = pytest.mark.browser

TERRAIN_ORIGIN = (780000.0, 3260000.0)


def _fine():
    from isohypse.tiling import TilingOptions

    # The icosahedron is 3.2 m across: the default 5 cm horizontal grid would facet it.
    return TilingOptions(horizontal_tolerance=0.0005, vertical_tolerance=0.0005)


@pytest.fixture(scope="module")
def ico(tileset) -> str:
    return tileset("ico", lambda: icosahedron_surface(5), options=_fine())


@pytest.fixture(scope="module")
def terrain_source():
    return terrain_surface(24000, origin=TERRAIN_ORIGIN)


@pytest.fixture(scope="module")
def terrain(tileset, terrain_source) -> str:
    """Several levels (small tiles), far from the origin: float32 traps."""
    from isohypse.tiling import TilingOptions

    return tileset("terrain", lambda: terrain_source, options=TilingOptions(tile_triangles=1024))


@pytest.fixture(scope="module")
def shediac(tileset) -> str:
    path = real_sample("shediac-nb-topobathy-geotiff/TopoBathy.tif")
    return tileset("shediac", lambda: path)


def colour_mask(img: np.ndarray, rgb, tol: float) -> np.ndarray:
    d = np.abs(img.astype(np.int32) - np.array(rgb, np.int32)).max(axis=2)
    return d <= tol


def blue_mask(img: np.ndarray) -> np.ndarray:
    """Bathymetric tints, lit or not: blue clearly above red, not below green."""
    r, g, b = (img[..., i].astype(np.float64) for i in range(3))
    return (b > 1.12 * r + 4) & (b > 1.02 * g)


# ------------------------------------------------------------------ golden images


def test_icosahedron_map_golden(viewer, ico):
    viewer.open(f"/view/{ico}")
    img = viewer.canvas_image()
    compare_golden("icosahedron_map", img)
    # the thick red tier-1 lines (h = 0 at the outline, h = 1 around the top) are there; counted over
    # the linear tints this check was made for (thin lines blend with the absolute tints' dark green)
    viewer.set_params({"mapping": {"kind": "linear"}})
    assert colour_mask(viewer.canvas_image(), (0xE0, 0x10, 0x10), 60).sum() > 300


def test_icosahedron_3d_three_red_lines(viewer, ico):
    """Seen from the side: the thick red lines at -1, 0 and +1, nothing else red."""
    viewer.open(f"/view/{ico}")
    off = [None] + [{"enabled": False}] * 4
    # linear tints, as the golden was made: the thin red lines over deep blue and white, not pale blue
    viewer.set_params({"tiers": off, "light": {"ambient": 1.0}, "water": {"specular": 0}, "land": {"specular": 0},
                       "mapping": {"kind": "linear"}})
    viewer.set_view({"projection": "3d", "tilt": 90, "heading": 0, "distance": 6.0})
    img = viewer.canvas_image()
    compare_golden("icosahedron_3d", img)
    red = colour_mask(img, (0xE0, 0x10, 0x10), 40)
    rows = np.flatnonzero(red[:, img.shape[1] // 2 - 3: img.shape[1] // 2 + 3].any(axis=1))
    # group red rows in the centre column into separate lines
    lines = np.split(rows, np.flatnonzero(np.diff(rows) > 3) + 1) if rows.size else []
    assert len(lines) == 3, f"expected three red lines in the centre column, got rows {rows}"
    centres = [float(np.mean(line)) for line in lines]
    # the middle one (h = 0) halfway between the others: equal spacing in height
    assert abs((centres[0] + centres[2]) / 2 - centres[1]) < 3


def test_contours_only_golden(viewer, ico):
    viewer.open(f"/view/{ico}")
    viewer.set_params({"opacity": 0})
    img = viewer.canvas_image()
    compare_golden("icosahedron_contours_only", img)
    background = colour_mask(img, (0xF4, 0xF2, 0xEE), 6)
    # the surface is gone: mostly page background, but the lines are there
    assert background.mean() > 0.7
    assert (~background).sum() > 2000


def test_real_dataset_golden(viewer, shediac):
    viewer.open(f"/view/{shediac}")
    img = viewer.canvas_image()
    compare_golden("shediac_map", img)
    assert blue_mask(img).mean() > 0.1  # the bay
    assert colour_mask(img, (0xE0, 0x10, 0x10), 70).sum() > 100  # the shore line (h = 0, tier 1)


# ------------------------------------------------------------------ behaviour


def test_toggling_a_tier_removes_its_colour(viewer, ico):
    viewer.open(f"/view/{ico}")
    viewer.set_params({"tiers": [None, None, {"color": "#00ffff", "halfThickness": 0.02}]})
    before = colour_mask(viewer.canvas_image(), (0, 255, 255), 60).sum()
    viewer.set_params({"tiers": [None, None, {"enabled": False}]})
    after = colour_mask(viewer.canvas_image(), (0, 255, 255), 60).sum()
    assert before > 500, "tier 3 in cyan should be visible"
    assert after == 0
    assert viewer.js("() => window.isohypse.getParams().tiers[2].enabled") is False


def test_sea_level_moves_the_blue_green_boundary(viewer, ico):
    viewer.open(f"/view/{ico}")
    viewer.set_params({"water": {"specular": 0}, "land": {"specular": 0}})
    fractions = []
    for sea in (0.2, 0.8, 1.4):
        viewer.set_params({"seaLevel": sea})
        fractions.append(blue_mask(viewer.canvas_image()).mean())
    assert fractions[0] < fractions[1] < fractions[2]
    assert fractions[2] - fractions[0] > 0.15
    # and the read-off follows: h = z - sea level
    r = viewer.js("() => window.isohypse.pick(320, 200)")
    assert r is not None and abs(r["h"] - (r["z"] - 1.4)) < 1e-9


def test_pick_returns_a_known_vertex_within_a_millimetre(viewer, terrain, terrain_source):
    viewer.open(f"/view/{terrain}")
    v = terrain_source.vertices
    centre = v[:, :2].mean(axis=0)
    i = int(np.argmin(np.hypot(*(v[:, :2] - centre).T)))
    # Where the tiles put that vertex: the pipeline's one shared grid (5 cm
    # horizontally by default); picking there reads the vertex itself.
    from isohypse.tiling import TilingOptions
    from isohypse.tiling.quantise import make_grid

    opts = TilingOptions()
    grid = make_grid(v, opts.horizontal_step, opts.vertical_step)
    xd, yd, zd = (float(c) for c in grid.origin + grid.quantise(v[i : i + 1])[0] * grid.step)
    z = float(v[i, 2])
    viewer.set_view({"projection": "map", "target": [xd, yd, zd], "distance": 60.0})
    px = viewer.js("(p) => window.isohypse.project(...p)", [xd, yd, zd])
    r = viewer.js("([a, b]) => window.isohypse.pick(a, b)", px)
    assert r is not None
    vertical = r["readoff"]["vertical"]
    assert vertical < 0.002, f"picked a coarse tile (level {r['level']}, vertical error {vertical} m)"
    # the stated bound adds the horizontal quantisation times the slope there
    assert r["error"] >= vertical and abs(r["z"] - z) <= r["error"]
    assert abs(r["x"] - xd) < 1e-4 and abs(r["y"] - yd) < 1e-4
    # float64 all the way: the decoded vertex to 0.1 mm (float32 of 3,260,000 m: 0.25 m)
    assert abs(r["z"] - zd) < 1e-4, f"read {r['z']!r}, decoded vertex {zd!r}"
    assert abs(r["z"] - z) < 0.001, f"read {r['z']!r}, source vertex {z!r}"
    # the whole view: off the surface there is nothing to read
    viewer.set_view({"target": [xd + 1e5, yd, zd]})
    assert viewer.js("() => window.isohypse.pick(320, 200)") is None


def test_url_hash_round_trips(viewer, browser, server, ico):
    viewer.open(f"/view/{ico}")
    viewer.set_params({"seaLevel": 0.35, "mapping": {"kind": "atan", "power": 0.7},
                       "tiers": [None, {"color": "#2040c0"}, None, None, {"enabled": False}], "opacity": 0.8})
    viewer.set_view({"projection": "3d", "tilt": 50, "heading": 30, "distance": 7.5})
    viewer.page.wait_for_function("() => location.hash === '#' + window.isohypse.getState()")
    url = viewer.page.url
    state = viewer.js("() => window.isohypse.getState()")
    assert "p:3" in state and "s:0.35" in state
    first = viewer.canvas_image()

    ctx = browser.new_context(viewport=viewer.page.viewport_size, device_scale_factor=1)
    try:
        page = ctx.new_page()
        page.goto(url)
        page.wait_for_function("() => window.isohypse !== undefined")
        page.evaluate("() => window.isohypse.ready")
        assert page.evaluate("() => window.isohypse.getState()") == state
        assert page.evaluate("() => window.isohypse.getParams()") == viewer.js("() => window.isohypse.getParams()")
        import io

        from PIL import Image

        second = np.asarray(Image.open(io.BytesIO(page.locator("canvas#map").screenshot())).convert("RGB"))
    finally:
        ctx.close()
    diff = np.abs(first.astype(int) - second.astype(int)).max(axis=2)
    assert (diff > 40).mean() < 0.002, "the copied link shows another picture"


def test_bad_hash_keeps_defaults(viewer, ico):
    viewer.open(f"/view/{ico}#v9;p:3")
    assert viewer.js("() => window.isohypse.getView().projection") == "map"


def test_mixed_levels_show_no_cracks(viewer, terrain):
    """Over a magenta background, no magenta may show inside the surface."""
    viewer.open(f"/view/{terrain}")
    # magenta behind the canvas; map furniture hidden (the N of the arrow encloses background)
    viewer.js("""() => {
        document.querySelector('#view').style.background = '#ff00ff';
        for (const s of ['#north', '#scalebar', '#readout']) document.querySelector(s).style.visibility = 'hidden';
    }""")
    meta = viewer.js("() => window.isohypse.meta")
    (x0, y0, z0), (x1, y1, _) = meta["bounds"]
    # coarse tiers only, so that far tiles may stay coarse (fine tiers refine to leaves)
    viewer.set_params({"baseInterval": 100, "tiers": [None, None, {"enabled": False}, {"enabled": False}, {"enabled": False}]})
    viewer.set_view({"projection": "3d", "tilt": 62, "heading": 20,
                     "target": [x0 + 0.45 * (x1 - x0), y0 + 0.5 * (y1 - y0), z0], "distance": 0.35 * (x1 - x0)})
    levels = viewer.js("() => [...new Set([...window.isohypseViewer.tiles.visibleTiles].map(t => t.internal.depth))]")
    assert len(levels) >= 2, f"view should mix levels, got depths {levels}"
    img = viewer.canvas_image()
    magenta = colour_mask(img, (255, 0, 255), 40)
    holes = _enclosed(magenta)
    if holes.sum():
        save_png(REPO / "tests" / "output" / "cracks.actual.png", img)
    assert holes.sum() == 0, f"{int(holes.sum())} magenta pixels inside the surface (tests/output/cracks.actual.png)"


def _enclosed(mask: np.ndarray) -> np.ndarray:
    """Pixels of mask not connected (4-neighbourhood) to the image border."""
    from scipy import ndimage

    labels, _ = ndimage.label(mask)
    border = set(np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))) - {0}
    return mask & ~np.isin(labels, list(border))


def test_navigation_pointer_and_keys(viewer, terrain):
    viewer.open(f"/view/{terrain}")
    page = viewer.page
    box = page.locator("canvas#map").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    v0 = viewer.js("() => window.isohypse.getView()")
    # read-off under the cursor (once per frame), same as pick()
    page.mouse.move(cx, cy)
    page.wait_for_function("() => document.querySelector('#readout').textContent.includes('z ')")
    # drag pans: the ground point under the cursor follows it (map: 1 px = mpp metres)
    page.mouse.down()
    page.mouse.move(cx + 100, cy, steps=4)
    page.mouse.up()
    v1 = viewer.js("() => window.isohypse.getView()")
    mpp = 2 * v0["distance"] * np.tan(np.radians(45 / 2)) / box["height"]
    assert v1["target"][0] == pytest.approx(v0["target"][0] - 100 * mpp, rel=0.02)
    # wheel zooms in towards the cursor
    page.mouse.wheel(0, -300)
    viewer.ready()
    v2 = viewer.js("() => window.isohypse.getView()")
    assert v2["distance"] < 0.7 * v1["distance"]
    # keyboard: m switches to 3D, q rotates, click pins a read-off
    page.keyboard.press("m")
    page.keyboard.press("q")
    v3 = viewer.js("() => window.isohypse.getView()")
    assert v3["projection"] == "3d" and v3["heading"] != v2["heading"]
    viewer.ready()
    page.mouse.click(cx, cy)
    page.wait_for_selector(".pin span")
    assert " m" in page.inner_text(".pin span")
    assert page.locator("#progress").is_hidden()


def test_panel_applies_at_once(viewer, ico):
    viewer.open(f"/view/{ico}")
    page = viewer.page
    page.fill("input[name=seaLevel]", "0.5")
    page.wait_for_function("() => window.isohypse.getParams().seaLevel === 0.5")
    page.uncheck("input[name=tier1-enabled]")
    page.wait_for_function("() => window.isohypse.getParams().tiers[0].enabled === false")
    page.select_option("select[name=mapping]", "histogram")
    page.wait_for_function("() => window.isohypse.getParams().mapping.kind === 'histogram'")
    # the legend follows (on its next update): tier 1 greyed out, swatch and label
    page.wait_for_function("() => document.querySelectorAll('#legend .tiers .off').length === 2", timeout=10_000)


def test_lut_editor_recolours_one_band_and_keeps_it_in_the_link(viewer, ico):
    viewer.open(f"/view/{ico}")
    page = viewer.page
    # linear: the icosahedron's top reaches the last land band (absolute heights would keep 1.6 m in the first)
    viewer.set_params({"contours": False, "lut": {"stepped": True}, "land": {"specular": 0}, "water": {"specular": 0},
                       "mapping": {"kind": "linear"}})
    magenta = (255, 0, 255)
    assert colour_mask(viewer.canvas_image(), magenta, 60).sum() == 0
    # the top land band (index 19: the peaks) becomes magenta
    page.locator("input[name=lut-color-19]").evaluate(
        "(el) => { el.value = '#ff00ff'; el.dispatchEvent(new Event('input', {bubbles: true})); }")
    page.wait_for_function("() => (window.isohypse.getParams().lut.colors || [])[19] === '#ff00ff'")
    viewer.ready()
    assert colour_mask(viewer.canvas_image(), magenta, 60).sum() > 200
    colors = viewer.js("() => window.isohypse.getParams().lut.colors")
    assert len(colors) == 20 and colors[18] != "#ff00ff"
    # the link carries the custom LUT: a fresh page opened from it shows the same colours
    state = viewer.js("() => window.isohypse.getState()")
    assert "ff00ff" in state
    viewer.open(f"/view/{ico}#{state}")
    assert viewer.js("() => window.isohypse.getParams().lut.colors[19]") == "#ff00ff"
    # and "Preset colours" goes back
    page.click("button[name=lut-reset]")
    page.wait_for_function("() => window.isohypse.getParams().lut.colors === null")


def test_missing_tileset_shows_a_clear_error(viewer):
    viewer.allow("Failed to load resource")
    viewer.open("/view/no-such-dataset", wait=False)
    page = viewer.page
    err = page.evaluate("() => window.isohypse.ready.then(() => 'resolved', (e) => e.message)")
    # a dataset of the service: 404 is what a private one answers without a key, too
    assert err == "This dataset is private (or does not exist): open it with its share link."
    assert page.locator("#error").is_visible()
    assert page.inner_text("#error") == err
    # any other tileset URL: the HTTP status
    viewer.open("/view/?tileset=/tiles/nope/tileset.json", wait=False)
    err = page.evaluate("() => window.isohypse.ready.then(() => 'resolved', (e) => e.message)")
    assert "Cannot load the tileset" in err and "404" in err
    assert "404" in page.inner_text("#error")
