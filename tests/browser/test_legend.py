"""The viewer's legend, panel labels and north arrow in Chromium: what a reader of the map sees.

The terrain (-60..40 m over 20 km, small tiles so that zooming refines) has
sea and land; the legend's label boxes come from the page itself (the
colour bar's ``data-ticks``, measured with the canvas's own font).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from .conftest import terrain_surface

pytestmark = pytest.mark.browser

LEGEND_JS = """() => {
  const c = document.querySelector('#legend canvas');
  const text = (sel) => [...document.querySelectorAll(sel)].map((d) => d.textContent);
  return {
    ticks: JSON.parse(c.dataset.ticks), unit: JSON.parse(c.dataset.unit), width: c.clientWidth,
    label: c.getAttribute('aria-label'),
    caption: text('#legend .caption div'), base: document.querySelector('#legend .base').textContent,
    tiers: text('#legend .tiers div:not(.swatch)'), heads: text('#panel table.tiers th'),
  };
}"""


@pytest.fixture(scope="module")
def terrain(tileset) -> str:
    from isohypse.tiling import TilingOptions

    # the same id and options as test_viewer.py's fixture: built once per session
    return tileset("terrain", lambda: terrain_surface(24000), options=TilingOptions(tile_triangles=1024))


@pytest.fixture(scope="module")
def relief(tileset) -> str:
    """-120..80 m: the dataset's base interval is 100 m, a corner's is 10 m."""
    from isohypse.tiling import TilingOptions

    return tileset("relief200", lambda: terrain_surface(24000, zmin=-120.0, zmax=80.0), options=TilingOptions(tile_triangles=1024))


def legend(viewer: Any) -> dict[str, Any]:
    viewer.ready()
    out: dict[str, Any] = viewer.js(LEGEND_JS)
    return out


def assert_readable(state: dict[str, Any]) -> None:
    """Labels inside the bar, apart from each other and from the unit, each over its tick."""
    ticks = state["ticks"]
    boxes = [(t["left"], t["right"]) for t in ticks] + ([(state["unit"]["left"], state["unit"]["right"])] if state["unit"] else [])
    boxes.sort()
    for (_, r0), (l1, _) in zip(boxes, boxes[1:], strict=False):
        assert l1 >= r0 + 6 - 1e-6, f"labels overlap or touch: {ticks}"
    for t in ticks:
        assert 0 <= t["left"] <= t["x"] <= t["right"] <= state["width"], t


def is_round(text: str) -> bool:
    """1, 2 or 5 times a power of ten, or a multiple of one (no -48 after a sea-level change)."""
    v = abs(float(text))
    return v == 0 or any(abs(v / s - round(v / s)) < 1e-9 for s in (1, 2, 5, 10, 20, 50, 100))


def test_legend_ticks_are_round_apart_and_with_units(viewer, terrain):
    viewer.open(f"/view/{terrain}")
    s = legend(viewer)
    assert len(s["ticks"]) >= 4, s["ticks"]
    assert_readable(s)
    texts = [t["text"] for t in s["ticks"]]
    assert "0" in texts and all(is_round(t) for t in texts), texts
    assert s["unit"]["text"] == "m" and s["label"].endswith(" m")
    assert s["caption"] == ["Height (m) above sea level"]
    assert all(re.search(r"every [\d.]+ m", t) for t in s["tiers"]), s["tiers"]
    assert [h for h in s["heads"] if "(" in h] == ["interval (m)", "offset (m)", "half-width (m)"]
    assert "from the heights in view" in s["base"]


def test_a_sea_level_change_is_stated_and_ticks_stay_round(viewer, terrain):
    viewer.open(f"/view/{terrain}")
    viewer.set_params({"seaLevel": 2})
    s = legend(viewer)
    assert s["caption"] == ["Height (m) above sea level", "heights from sea level at +2 m"]
    assert_readable(s)
    assert all(is_round(t["text"]) for t in s["ticks"]), s["ticks"]


def test_other_mappings_keep_labels_apart(viewer, terrain):
    viewer.open(f"/view/{terrain}")
    for kind in ("histogram", "atan", "linear"):
        viewer.set_params({"mapping": {"kind": kind}})
        s = legend(viewer)
        assert len(s["ticks"]) >= 3, (kind, s["ticks"])
        assert_readable(s)


def flattest_leaf(path: Path) -> tuple[list[float], list[float]]:
    """The box of the leaf tile with the least height range, and the root's translation."""
    doc = json.loads(path.read_text())
    leaves: list[list[float]] = []

    def walk(t: dict[str, Any]) -> None:
        if t.get("children"):
            for c in t["children"]:
                walk(c)
        else:
            leaves.append(t["boundingVolume"]["box"])

    walk(doc["root"])
    m = doc["root"]["transform"]
    return min(leaves, key=lambda b: b[11]), [m[12], m[13], m[14]]


def test_the_base_interval_follows_the_view_and_the_legend_says_so(viewer, relief, tiles_root):
    viewer.open(f"/view/{relief}")
    meta = viewer.js("() => window.isohypse.meta")
    paper = meta["baseInterval"]
    assert paper == 100
    whole = legend(viewer)["base"]
    assert whole.startswith(f"Base interval {paper:g} m")
    lo, hi = meta["bounds"]
    # zoomed into the flattest leaf tile: the heights in view span far less than the dataset's
    box, origin = flattest_leaf(tiles_root / relief / "tileset.json")
    assert 2 * box[11] < paper / 1.5
    target = [origin[0] + box[0], origin[1] + box[1], 0]
    view = viewer.js("() => window.isohypse.getView()")
    viewer.set_view({"target": target, "distance": view["distance"] * 0.5 * box[3] / (hi[0] - lo[0])})
    near = legend(viewer)
    value = float(re.match(r"Base interval ([\d.e+-]+) m", near["base"]).group(1))
    assert value < paper and "from the heights in view" in near["base"], (near["base"], paper)
    assert f"every {value:g} m" in near["tiers"][0]
    # a small pan does not flicker the interval (hysteresis)
    for dx in (0.003, -0.006, 0.003):
        viewer.set_view({"target": [target[0] + dx * (hi[0] - lo[0]), target[1], 0]})
        assert legend(viewer)["base"] == near["base"]
    # the paper's interval, from the whole range, is one choice away
    viewer.set_params({"baseInterval": None})
    assert legend(viewer)["base"] == f"Base interval {paper:g} m (automatic, from the whole dataset)"
    viewer.set_params({"baseInterval": 5})
    assert legend(viewer)["base"] == "Base interval 5 m (fixed)"


def test_width_column_has_its_unit_and_is_not_cut_off(viewer, terrain):
    viewer.open(f"/view/{terrain}")
    fits = viewer.js("""() => {
      const ctx = document.createElement('canvas').getContext('2d');
      const table = document.querySelector('#panel table.tiers');
      const out = [];
      for (const el of table.querySelectorAll('input[type=number]')) {
        const cs = getComputedStyle(el);
        ctx.font = cs.font;
        const room = el.clientWidth - parseFloat(cs.paddingLeft) - parseFloat(cs.paddingRight);
        out.push([el.name, el.placeholder, ctx.measureText(el.placeholder).width, room]);
      }
      return {inputs: out, table: table.scrollWidth, panel: document.querySelector('#panel').clientWidth};
    }""")
    assert fits["table"] <= fits["panel"], fits
    for name, text, need, room in fits["inputs"]:
        assert text, name
        assert need <= room, f"{name}: '{text}' needs {need:.1f} px, has {room:.1f}"


def test_north_arrow_is_a_needle_with_an_n(viewer, terrain):
    viewer.open(f"/view/{terrain}")
    viewer.set_view({"projection": "3d", "tilt": 50, "heading": 90})
    arrow = viewer.js("""() => {
      const el = document.querySelector('#north');
      const box = (sel) => { const b = el.querySelector(sel).getBBox(); return [b.x, b.y, b.width, b.height]; };
      return {n: el.querySelector('text').textContent, north: box('.needle-n'), south: box('.needle-s'),
              label: box('text'), transform: el.style.transform};
    }""")
    assert arrow["n"] == "N"
    nx, ny, nw, nh = arrow["north"]
    sx, sy, sw, sh = arrow["south"]
    # two halves of one needle, mirror images about its centre: not an arrowhead or a pointer
    assert (nx, nw, nh) == (sx, sw, sh) and abs((ny + nh) - sy) < 1e-6
    assert nh >= 2.5 * nw / 2
    lx, ly, lw, lh = arrow["label"]
    assert ly + lh <= ny + 1 and abs(lx + lw / 2 - (nx + nw / 2)) < 1  # the N stands beyond the north tip
    assert arrow["transform"] == "rotate(-90deg)"


def test_legend_data_matches_the_drawn_mapping(viewer, terrain):
    """The tick labels are what the bar shows: every one parses and lies within the dataset's range."""
    viewer.open(f"/view/{terrain}")
    meta = viewer.js("() => window.isohypse.meta")
    s = legend(viewer)
    lo, hi = meta["elevation"]["min"], meta["elevation"]["max"]
    for t in s["ticks"]:
        assert lo - 1e-6 <= float(t["text"]) <= hi + 1e-6, t


def terrace():
    """One tile (4 km, 81 x 81 vertices): a flat 2 m terrace (x < 1 km) under a 180 m slope."""
    import numpy as np

    from isohypse.surface import Surface

    xs = np.linspace(0.0, 4000.0, 81)
    X, Y = np.meshgrid(xs, xs)
    Z = np.where(X < 1000.0, 10.0 + 0.002 * X, 12.0 + 0.06 * (X - 1000.0))
    idx = np.arange(81 * 81).reshape(81, 81)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]].astype(np.int64)
    verts = np.c_[X.ravel() + 500000.0, Y.ravel() + 4000000.0, Z.ravel()]
    return Surface(vertices=verts, faces=faces, name="terrace", crs={"kind": "projected"}).validate()


def test_the_heights_in_view_of_one_tile_decide_alike_in_browser_and_server(viewer, tileset, tiles_root):
    """The tile's box spans the whole range; its height grid inside the view says 2 m: base interval 1 m,
    in the viewer and in the server renderer's picture of the same view state."""
    from isohypse.render.renderer import Scene, TerrainRenderer
    from isohypse.render.service import RenderService
    from isohypse.render.tileset import TileStore

    tid = tileset("terrace", terrace)
    viewer.open(f"/view/{tid}")
    assert legend(viewer)["base"] == "Base interval 100 m (automatic, from the heights in view)"
    view = viewer.js("() => window.isohypse.getView()")
    for projection, tilt in (("map", 0), ("3d", 40)):
        viewer.set_view({"projection": projection, "tilt": tilt, "target": [500500, 4002000, 11], "distance": view["distance"] / 16})
        assert legend(viewer)["base"] == "Base interval 1 m (automatic, from the heights in view)", projection
        state = viewer.js("() => window.isohypse.getState()")
        svc, renderer = RenderService(workers=1), TerrainRenderer(TileStore())
        try:
            job = svc.job(tiles_root / tid, 640, 400, state, None)
            renderer.render(Scene(job.tileset, job.view, job.params, 640, 400))
            assert renderer.last.base_interval == 1.0, projection
        finally:
            renderer.close()
            svc.close()
