"""Read-off in the viewer: the pick's error bound on a steep surface, the profile and the area tool on a pyramid.

Numbers are asserted against the source and the analytic surface, not only
pictures: a pyramid's faces are planes, so every level of its tiles is the
pyramid itself within the quantisation, and the profile, its CSV, the
area and the volumes have closed forms.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

from isohypse.annotations.heights import sample_mesh
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions
from readoff_support import ORIGIN, UTM, pyramid, steep_surface

from .conftest import OUTPUT

HALF, HEIGHT = 500.0, 300.0
APEX = (ORIGIN[0] + 1000.0, ORIGIN[1] + 1000.0)


def pyramid_surface() -> Surface:
    pos, tri = pyramid(40, HALF, HEIGHT, APEX)
    return Surface(vertices=pos, faces=tri, name="pyramid", crs=UTM).validate()


def pyramid_z(x: float, y: float) -> float:
    return HEIGHT * (1 - max(abs(x - APEX[0]), abs(y - APEX[1])) / HALF)


@pytest.fixture(scope="module")
def steep(tileset):
    return tileset("readoff-steep", steep_surface)


@pytest.fixture(scope="module")
def pyr(tileset):
    return tileset("readoff-pyramid", pyramid_surface, options=TilingOptions(tile_triangles=1024))


def test_pick_error_bound_holds_on_a_steep_surface(viewer, steep) -> None:
    source = steep_surface()
    viewer.open(f"/view/{steep}")
    lo, hi = source.vertices[:, :2].min(axis=0), source.vertices[:, :2].max(axis=0)
    c = (lo + hi) / 2
    viewer.set_view({"projection": "map", "target": [float(c[0]), float(c[1]), 530.0], "distance": 25.0})
    rows = viewer.js("""() => { const out = [];
        for (let i = 0; i < 24; i++) for (let j = 0; j < 16; j++) {
          const r = window.isohypse.pick(20 + i * 25.3, 15 + j * 23.7); if (r) out.push(r); }
        return out; }""")
    assert len(rows) > 300
    xy = np.array([[r["x"], r["y"]] for r in rows])
    truth = sample_mesh(source.vertices, source.faces, xy)
    z = np.array([r["z"] for r in rows])
    err = np.array([r["error"] for r in rows])
    vertical = np.array([r["readoff"]["vertical"] for r in rows])
    ok = np.isfinite(truth)
    diff = np.abs(z - truth)[ok]
    ratio = diff / err[ok]
    print(f"viewer steep: max |pick - source| {diff.max() * 100:.2f} cm over {ok.sum()} picks; "
          f"vertical error {vertical.max() * 1000:.2f} mm broken at {np.mean(diff > vertical[ok]):.0%}; "
          f"bound used at most {ratio.max():.3f} (median {np.median(ratio):.3f})")
    assert np.mean(diff > vertical[ok]) > 0.5, "the vertical error alone is not a bound here"
    assert ratio.max() <= 1.0, f"pick bound broken: {ratio.max():.3f}"
    assert ratio.max() > 0.3, f"pick bound loose: {ratio.max():.3f}"
    assert all(r["error"] == pytest.approx(r["readoff"]["vertical"] + r["readoff"]["horizontal"] * r["readoff"]["slope"])
               for r in rows)
    assert all(0.045 < r["readoff"]["horizontal"] < 0.05 for r in rows)


def _open_pyramid(viewer, pyr) -> None:
    viewer.open(f"/view/{pyr}")
    viewer.set_view({"projection": "map", "target": [APEX[0], APEX[1], 0.0], "distance": 2600.0})


def test_profile_over_the_pyramid(viewer, pyr) -> None:
    _open_pyramid(viewer, pyr)
    viewer.set_params({"seaLevel": 100.0})  # its line then runs apart from the axis
    x0, y0 = APEX[0] - 700.0, APEX[1] + 0.0
    x1, y1 = APEX[0] + 700.0, APEX[1] + 0.0
    r = viewer.js("(p) => window.isohypse.readoff.profile(p)", [[x0, y0], [x1, y1]])
    assert r is not None
    bound = r["error"]["bound"]
    assert 0 < bound < 0.5 and r["error"]["horizontal"] > 0
    assert r["horizontal"] == pytest.approx(1400.0, rel=1e-12)
    assert r["covered"] == pytest.approx(2 * HALF, abs=0.2)
    assert r["surface"] == pytest.approx(2 * math.hypot(HALF, HEIGHT), rel=1e-4)
    assert len(r["runs"]) == 1
    pts = r["runs"][0]
    assert len(pts) > 20, "split at every triangle edge crossed"
    for p in pts:
        assert abs(p["z"] - pyramid_z(p["x"], p["y"])) <= bound + 1e-9
    assert max(p["z"] for p in pts) == pytest.approx(HEIGHT, abs=bound)

    # the chart is drawn: the profile's brown line and the sea level's blue
    viewer.page.wait_for_function("() => !document.querySelector('#profile').hidden")
    from PIL import Image

    shot = Image.open(io.BytesIO(viewer.page.locator("#profile canvas").screenshot())).convert("RGB")
    OUTPUT.mkdir(exist_ok=True)
    shot.save(OUTPUT / "readoff_profile_chart.png")
    img = np.asarray(shot).astype(int)
    brown = (np.abs(img - (90, 61, 30)).sum(axis=2) < 60).sum()
    blue = (np.abs(img - (42, 111, 219)).sum(axis=2) < 60).sum()
    assert brown > 300 and blue > 40, (brown, blue)
    sea_px = viewer.js("() => window.isohypse.readoff.chartPixel(0, 100)")
    row = img[int(round(sea_px[1]))]
    assert (np.abs(row - (42, 111, 219)).sum(axis=1) < 90).sum() > 100, "the dashed sea level runs across"
    # the apex on the chart is where the profile peaks
    apex_px = viewer.js("([d, z]) => window.isohypse.readoff.chartPixel(d, z)", [700.0, HEIGHT])
    col = img[:, int(round(apex_px[0]))]
    rows_brown = np.flatnonzero(np.abs(col - (90, 61, 30)).sum(axis=1) < 90)
    assert rows_brown.size and abs(rows_brown.min() - apex_px[1]) <= 3

    # hover on the chart moves the marker on the map to that point ...
    box = viewer.page.locator("#profile canvas").bounding_box()
    viewer.page.mouse.move(box["x"] + apex_px[0], box["y"] + box["height"] / 2)
    m = viewer.js("() => window.isohypse.readoff.markers()")
    want = viewer.js("(p) => window.isohypse.project(...p)", [APEX[0], APEX[1], HEIGHT])
    assert m["chart"] == pytest.approx(700.0, abs=1400 / 500)
    assert m["map"] is not None and math.dist(m["map"], want) < 4
    # ... and hover on the map over the path moves the chart's marker back
    px = viewer.js("(p) => window.isohypse.project(...p)", [APEX[0] - 250.0, APEX[1], pyramid_z(APEX[0] - 250.0, APEX[1])])
    canvas = viewer.page.locator("canvas#map").bounding_box()
    viewer.page.mouse.move(canvas["x"] + px[0], canvas["y"] + px[1])
    m = viewer.js("() => window.isohypse.readoff.markers()")
    assert m["chart"] == pytest.approx(450.0, abs=15.0)
    viewer.page.screenshot(path=str(OUTPUT / "readoff_profile_page.png"))

    # CSV: every profile point, the bound stated
    text = viewer.js("() => window.isohypse.readoff.csv()")
    lines = text.splitlines()
    assert lines[0].startswith("# heights within") and "level" in lines[0]
    table = list(csv.DictReader(io.StringIO("\n".join(line for line in lines if not line.startswith("#")))))
    assert len(table) == len(pts)
    assert float(table[0]["distance"]) == pytest.approx(pts[0]["d"], abs=1e-4)
    assert float(table[-1]["distance"]) == pytest.approx(pts[-1]["d"], abs=1e-4)
    for row in table:
        z = float(row["z"])
        assert abs(z - pyramid_z(float(row["x"]), float(row["y"]))) <= bound + 1e-3
        assert float(row["h"]) == pytest.approx(z - 100.0, abs=1e-4)


def test_profile_drawn_with_clicks(viewer, pyr) -> None:
    _open_pyramid(viewer, pyr)
    viewer.page.click("#measure-tools button[data-kind=profile]")
    canvas = viewer.page.locator("canvas#map").bounding_box()
    corners = [(APEX[0] - 300.0, APEX[1] - 200.0), (APEX[0] + 100.0, APEX[1] + 50.0), (APEX[0] + 350.0, APEX[1] - 100.0)]
    for x, y in corners:
        p = viewer.js("(p) => window.isohypse.project(...p)", [x, y, pyramid_z(x, y)])
        viewer.page.mouse.click(canvas["x"] + p[0], canvas["y"] + p[1])
    viewer.page.keyboard.press("Enter")
    path = viewer.js("() => window.isohypse.readoff.path()")
    assert path is not None and len(path) == 3
    for (x, y), (cx, cy) in zip(path, corners, strict=True):
        assert math.hypot(x - cx, y - cy) < 5.0  # a pixel is about 4 m here
    assert viewer.js("() => document.querySelectorAll('#pins .pin').length") == 0, "drawing does not pin read-offs"
    assert not viewer.js("() => document.querySelector('#profile').hidden")


def test_area_and_volumes_of_the_pyramid(viewer, pyr) -> None:
    _open_pyramid(viewer, pyr)
    s = 700.0
    ring = [[APEX[0] - s, APEX[1] - s], [APEX[0] + s, APEX[1] - s], [APEX[0] + s, APEX[1] + s], [APEX[0] - s, APEX[1] + s]]
    for level in (0.0, 100.0):
        m = viewer.js("([r, l]) => window.isohypse.readoff.polygon(r, l)", [ring, level])
        assert m["area"] == pytest.approx((2 * s) ** 2, rel=1e-12)
        # the base's edges moved with the quantisation grid: at most its perimeter x the horizontal error
        assert abs(m["covered"] - (2 * HALF) ** 2) <= 8 * HALF * m["error"]["horizontal"]
        above = 4 / 3 * (HEIGHT - level) * HALF**2 * (1 - level / HEIGHT) ** 2
        assert abs(m["above"] - above) <= m["volumeBound"], (m, above)
        below = level * (2 * HALF) ** 2 - (4 / 3 * HEIGHT * HALF**2 - above)
        assert abs(m["below"] - below) <= m["volumeBound"] + 1e-6 * above
    text = viewer.js("() => document.querySelector('#measure-result').textContent")
    assert "above (cut)" in text and "below (fill)" in text and "±" in text
