"""Marks drawn over the map and the annotate mode, in Chromium/SwiftShader.

No API needed: ``window.isohypse.marksLayer.setMarks`` takes plain marks
(docs/collaboration.md "Marks"). Screenshots of every scene go to
``tests/output/marks_*.png`` (light and dark tints, map and 3D) to be looked at.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from .conftest import OUTPUT, REPO, save_png, terrain_surface
from .marks_support import frames, pick

pytestmark = pytest.mark.browser

STYLE = json.loads((REPO / "schema" / "annotations.json").read_text())
COLOURS = {c["id"]: c["colour"] for c in STYLE["categories"]}
XSS = "<img src=x onerror=alert(1)>"
LIGHT = {"lut": {"colors": ["#f2f2f2"] * 20}}
DARK = {"lut": {"colors": ["#1c1c1c"] * 20}}


def rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)], np.int32)


@pytest.fixture(scope="module")
def marks_terrain(tileset) -> str:
    from isohypse.tiling import TilingOptions

    return tileset("marks_terrain", lambda: terrain_surface(12000, origin=(780000.0, 3260000.0)),
                   options=TilingOptions(tile_triangles=2048))


@pytest.fixture(scope="module")
def hills_terrain(tileset) -> str:
    from isohypse.tiling import TilingOptions

    return tileset("marks_hills", _hills, options=TilingOptions(tile_triangles=2048))


def _hills():
    """Round hills over a 20 km plain (about 12,000 triangles): hills that hide what lies behind them."""
    from isohypse.surface import Surface

    n = 78
    g = np.linspace(0.0, 20000.0, n)
    x, y = np.meshgrid(g, g, indexing="xy")
    rng = np.random.default_rng(3)
    z = np.full_like(x, -30.0)
    for cx, cy, r, h in zip(rng.uniform(0, 20000, 14), rng.uniform(0, 20000, 14),
                            rng.uniform(1200, 2800, 14), rng.uniform(25, 70, 14), strict=True):
        z += h * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))
    verts = np.column_stack([x.ravel() + 780000.0, y.ravel() + 3260000.0, z.ravel()])
    i = np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]
    a, b, c, d = i.ravel(), i.ravel() + 1, i.ravel() + n, i.ravel() + n + 1
    faces = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])]).astype(np.int64)
    return Surface(vertices=verts, faces=faces, name="hills").validate()




def project(viewer, p) -> list[float] | None:
    return viewer.js("(p) => window.isohypse.project(p[0], p[1], p[2])", p)


def set_marks(viewer, marks: list[dict]) -> None:
    viewer.js("(m) => window.isohypse.marksLayer.setMarks(m)", marks)
    frames(viewer)


def stats(viewer) -> dict:
    return viewer.js("() => window.isohypse.marksLayer.stats()")


def three_marks(viewer) -> list[dict]:
    """One mark of each kind on the surface, vertices picked at known pixels."""
    return [
        {"id": "p1", "kind": "point", "coordinates": [pick(viewer, 180, 120)], "title": "scour hole", "category": "error"},
        {"id": "l1", "kind": "polyline", "title": "channel centreline", "category": "refine",
         "coordinates": [pick(viewer, 200, 300), pick(viewer, 320, 250), pick(viewer, 470, 290)]},
        {"id": "g1", "kind": "polygon", "title": "marsh", "category": "feature",
         "coordinates": [pick(viewer, 300, 80), pick(viewer, 430, 70), pick(viewer, 460, 170), pick(viewer, 320, 180)]},
    ]


def near_colour(img: np.ndarray, xy, colour: str, radius: int = 2, tol: int = 40) -> bool:
    x, y = int(round(xy[0])), int(round(xy[1]))
    win = img[max(0, y - radius): y + radius + 1, max(0, x - radius): x + radius + 1].astype(np.int32)
    return bool((np.abs(win - rgb(colour)).max(axis=2) <= tol).any())


def overlaps(a: dict, b: dict) -> bool:
    return a["x0"] < b["x1"] and b["x0"] < a["x1"] and a["y0"] < b["y1"] and b["y0"] < a["y1"]


def open_view(viewer, dataset: str, projection: str) -> None:
    viewer.open(f"/view/{dataset}")
    viewer.page.wait_for_function("() => window.isohypse.marksLayer !== undefined")
    if projection == "3d":
        # close and exaggerated: the surface fills the canvas, hills stand out and can hide
        distance = viewer.js("() => window.isohypse.getView().distance")
        viewer.set_params({"exaggeration": 15})
        viewer.set_view({"projection": "3d", "tilt": 50, "heading": 20, "distance": distance * 0.5})


@pytest.mark.parametrize("projection", ["map", "3d"])
def test_each_kind_is_drawn_where_project_says(viewer, marks_terrain, projection):
    open_view(viewer, marks_terrain, projection)
    for name, tint in (("light", LIGHT), ("dark", DARK)):
        viewer.set_params(tint)
        set_marks(viewer, [])
        bare = viewer.canvas_image()
        save_png(OUTPUT / f"marks_{projection}_{name}_bare.png", bare)
        marks = three_marks(viewer)
        set_marks(viewer, marks)
        img = viewer.canvas_image()
        save_png(OUTPUT / f"marks_{projection}_{name}.png", img)
        s = stats(viewer)
        assert s["drawn"] == 3 and s["labels"] == 3, s
        for m in marks:
            colour = COLOURS[m["category"]]
            for v in m["coordinates"]:
                xy = project(viewer, v)
                assert xy is not None
                assert near_colour(img, xy, colour), f"{m['kind']} vertex at {xy} not drawn in {colour} ({name})"
        # a polyline's segment midpoints: exactly on the straight line in the map, on the draped one in 3D
        line = marks[1]["coordinates"]
        for a, b in zip(line, line[1:], strict=False):
            mid = project(viewer, [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2])
            assert near_colour(img, mid, COLOURS["refine"], radius=2 if projection == "map" else 6)
        # the polygon's fill: the inside tinted towards its colour at the schema's opacity
        centre = project(viewer, [sum(v[k] for v in marks[2]["coordinates"]) / 4 for k in range(3)])
        cx, cy = int(round(centre[0])) + 20, int(round(centre[1])) + 10  # off the label
        a = STYLE["style"]["polygonFillOpacity"]
        expected = (1 - a) * bare[cy, cx].astype(float) + a * rgb(COLOURS["feature"])
        assert np.abs(img[cy, cx].astype(float) - expected).max() < 8, (img[cy, cx], expected)
        # the halo: white pixels beside the point's disc, whatever the tint
        p = project(viewer, marks[0]["coordinates"][0])
        assert near_colour(img, (p[0] + STYLE["style"]["pointRadiusPx"] + 1, p[1]), STYLE["style"]["haloColour"], 1, 30)
        # labels: where the stats say, dark text with a white halo, not overlapping
        for r in s["labelRects"]:
            box = img[int(r["y0"]):int(r["y1"]) + 1, int(r["x0"]):int(r["x1"]) + 1].astype(np.int32)
            assert (np.abs(box - rgb(STYLE["style"]["labelColour"])).max(axis=2) < 60).sum() > 10
            assert (box.min(axis=2) > 235).sum() > 10


def test_labels_do_not_pile_up_nor_cover_the_furniture(viewer, marks_terrain):
    open_view(viewer, marks_terrain, "map")
    meta = viewer.js("() => window.isohypse.meta")
    (x0, y0, _), (x1, y1, _) = meta["bounds"]
    rng = np.random.default_rng(3)
    marks = [{"id": f"m{i}", "kind": "point", "title": f"mark number {i}", "category": "note",
              "coordinates": [[float(x0 + (x1 - x0) * u), float(y0 + (y1 - y0) * v), 0.0]]}
             for i, (u, v) in enumerate(rng.random((300, 2)))]
    set_marks(viewer, marks)
    s = stats(viewer)
    save_png(OUTPUT / "marks_many_labels.png", viewer.canvas_image())
    rects = s["labelRects"]
    assert 10 < s["labels"] < s["drawn"] <= 300
    for i, a in enumerate(rects):
        assert all(not overlaps(a, b) for b in rects[i + 1:]), "labels overlap"
        assert a["x0"] >= 0 and a["x1"] <= 640 and a["y0"] >= 0 and a["y1"] <= 400
    furniture = viewer.js("""() => {
        const map = document.querySelector('#map').getBoundingClientRect();
        return [...document.querySelectorAll('#north, #scalebar')].map((e) => {
            const r = e.getBoundingClientRect();
            return {x0: r.left - map.left, y0: r.top - map.top, x1: r.right - map.left, y1: r.bottom - map.top};
        });
    }""")
    assert all(not overlaps(a, f) for a in rects for f in furniture), "a label covers the scale bar or north arrow"
    # list order is the order of placement: the first mark on screen always gets its label
    first_on_screen = next(m for m in marks if (xy := project(viewer, m["coordinates"][0]))
                           and 0 <= xy[0] < 560 and 20 <= xy[1] < 340 and xy[0] > 60)
    xy = project(viewer, first_on_screen["coordinates"][0])
    style = STYLE["style"]
    assert any(abs(r["x0"] + style["labelPaddingPx"] - (xy[0] + style["labelOffsetPx"][0])) < 1e-6
               and abs((r["y0"] + r["y1"]) / 2 - (xy[1] + style["labelOffsetPx"][1])) < 1e-6 for r in rects)


def test_a_script_title_stays_text(viewer, marks_terrain):
    dialogs: list[str] = []
    viewer.page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    open_view(viewer, marks_terrain, "map")
    marks = three_marks(viewer)
    for m in marks:
        m["title"] = XSS
    set_marks(viewer, marks)
    viewer.page.wait_for_timeout(300)
    assert stats(viewer)["labels"] >= 1
    assert dialogs == []
    assert viewer.js("() => document.querySelectorAll('img').length") == 0
    assert XSS not in viewer.js("() => document.body.innerHTML")


def test_clicking_a_mark_selects_it(viewer, marks_terrain):
    open_view(viewer, marks_terrain, "map")
    marks = three_marks(viewer)
    set_marks(viewer, marks)
    viewer.js("() => { window.__sel = []; window.isohypse.marksLayer.onSelect = (id) => window.__sel.push(id); }")
    box = viewer.page.locator("canvas#map").bounding_box()
    for m in marks[:2]:
        xy = project(viewer, m["coordinates"][1 if m["kind"] == "polyline" else 0])
        viewer.page.mouse.click(box["x"] + xy[0], box["y"] + xy[1])
        viewer.page.wait_for_timeout(600)
    inside = project(viewer, [sum(v[k] for v in marks[2]["coordinates"]) / 4 for k in range(3)])
    viewer.page.mouse.click(box["x"] + inside[0] + 20, box["y"] + inside[1] + 20)
    # a long press (touch) on a mark selects it too
    p = project(viewer, marks[0]["coordinates"][0])
    viewer.js("""(p) => document.querySelector('#map').dispatchEvent(new CustomEvent('isohypse:longpress',
        {detail: {x: p[0], y: p[1]}, bubbles: true, cancelable: true}))""", p)
    assert viewer.js("() => window.__sel") == ["p1", "l1", "g1", "p1"]
    # a mark clicked or pressed pins no read-off
    assert viewer.js("() => document.querySelectorAll('#pins .pin').length") == 0
    viewer.js("() => window.isohypse.marksLayer.setSelected('l1')")
    frames(viewer)
    save_png(OUTPUT / "marks_selected.png", viewer.canvas_image())


@pytest.mark.parametrize("projection", ["map", "3d"])
def test_annotate_mode_creates_each_kind_with_picked_vertices(viewer, marks_terrain, projection):
    open_view(viewer, marks_terrain, projection)
    page = viewer.page
    box = page.locator("canvas#map").bounding_box()

    def start(kind: str) -> None:
        viewer.js("(k) => { window.__drawn = 'pending'; window.isohypse.marksLayer.startDrawing(k).then((v) => { window.__drawn = v; }); }", kind)

    def click(x: float, y: float) -> None:
        page.mouse.click(box["x"] + x, box["y"] + y)
        page.wait_for_timeout(60)

    def result():
        page.wait_for_function("() => window.__drawn !== 'pending'")
        return viewer.js("() => window.__drawn")

    # point: one click
    start("point")
    click(200, 150)
    assert result() == [pick(viewer, 200, 150)]

    # polyline: clicks, a rubber band to the cursor, a double-click finishes
    start("polyline")
    click(160, 250)
    click(300, 200)
    page.mouse.move(box["x"] + 380, box["y"] + 260)
    frames(viewer, 2)
    band = viewer.canvas_image()
    save_png(OUTPUT / f"marks_rubber_band_{projection}.png", band)
    assert near_colour(band, (340, 230), COLOURS["note"], radius=3), "no rubber band towards the cursor"
    page.mouse.dblclick(box["x"] + 420, box["y"] + 280)
    assert result() == [pick(viewer, 160, 250), pick(viewer, 300, 200), pick(viewer, 420, 280)]

    # polygon: Backspace removes the last vertex, Enter finishes
    start("polygon")
    for xy in ((320, 90), (470, 100), (480, 60)):
        click(*xy)
    page.keyboard.press("Backspace")
    click(450, 200)
    click(330, 190)
    assert stats(viewer)["vertices"] == [pick(viewer, 320, 90), pick(viewer, 470, 100),
                                         pick(viewer, 450, 200), pick(viewer, 330, 190)]
    page.keyboard.press("Enter")
    assert result() == [pick(viewer, 320, 90), pick(viewer, 470, 100), pick(viewer, 450, 200), pick(viewer, 330, 190)]

    # a drag pans and places nothing; Escape cancels
    start("polyline")
    click(150, 100)
    before = viewer.js("() => window.isohypse.getView().target")
    page.mouse.move(box["x"] + 300, box["y"] + 300)
    page.mouse.down()
    page.mouse.move(box["x"] + 340, box["y"] + 320, steps=5)
    page.mouse.up()
    assert viewer.js("() => window.isohypse.getView().target") != before
    assert len(stats(viewer)["vertices"]) == 1
    page.keyboard.press("Escape")
    assert result() is None

    # a long press (the touch controls' event) places a vertex too
    start("point")
    viewer.js("""() => document.querySelector('#map').dispatchEvent(new CustomEvent('isohypse:longpress',
        {detail: {x: 250, y: 180}, bubbles: true, cancelable: true}))""")
    assert result() == [pick(viewer, 250, 180)]
    # no read-off was pinned by the annotate clicks
    assert viewer.js("() => document.querySelectorAll('#pins .pin').length") == 0


def test_fly_to_frames_a_mark(viewer, marks_terrain):
    open_view(viewer, marks_terrain, "map")
    marks = three_marks(viewer)
    set_marks(viewer, marks)
    assert viewer.js("() => window.isohypse.marksLayer.flyTo('g1')") is True
    viewer.ready()
    frames(viewer)
    for v in marks[2]["coordinates"]:
        x, y = project(viewer, v)
        assert 30 < x < 610 and 30 < y < 370
    xs = [project(viewer, v)[0] for v in marks[2]["coordinates"]]
    assert max(xs) - min(xs) > 250  # zoomed in on it


@pytest.mark.parametrize("ground", ["hills_terrain", "marks_terrain"])
def test_3d_hides_marks_behind_terrain(viewer, request, ground):
    """Points picked top down, seen from low over exaggerated ground: drawn where the surface shows them.

    The rough field's narrow ridges are what a fixed number of samples per sight line missed.
    """
    terrain = request.getfixturevalue(ground)
    open_view(viewer, terrain, "map")
    marks = [{"id": f"h{i}_{j}", "kind": "point", "title": "", "category": "note",
              "coordinates": [pick(viewer, 150 + 17 * i, 30 + 17 * j)]} for i in range(21) for j in range(21)]
    distance = viewer.js("() => window.isohypse.getView().distance")
    viewer.set_params({"exaggeration": 40})
    viewer.set_view({"projection": "3d", "tilt": 78, "heading": 30, "distance": distance * 0.6})
    set_marks(viewer, marks)
    save_png(OUTPUT / f"marks_3d_hidden_{ground}.png", viewer.canvas_image())
    drawn = set(viewer.js("() => window.isohypse.marksLayer.drawnIds()"))
    meta = viewer.js("() => window.isohypse.meta")
    extent = meta["bounds"][1][0] - meta["bounds"][0][0]
    hidden, shown = [], []
    for m in marks:
        v = m["coordinates"][0]
        xy = project(viewer, v)
        if xy is None or not (8 < xy[0] < 632 and 8 < xy[1] < 392):
            continue
        seen = viewer.js("([x, y]) => window.isohypse.pick(x, y)", xy)
        if seen is None:
            continue
        gap = np.hypot(seen["x"] - v[0], seen["y"] - v[1])
        # hidden by at least 3 px of screen height: the overlay tolerates one (a point on the surface stays drawn)
        above = viewer.js("([x, y]) => window.isohypse.pick(x, y - 3)", xy)
        if gap > 0.02 * extent and above is not None and np.hypot(above["x"] - v[0], above["y"] - v[1]) > 0.02 * extent:
            hidden.append(m["id"] in drawn)
        elif gap < 0.002 * extent:
            shown.append(m["id"] in drawn)
    assert len(hidden) >= 10 and len(shown) >= 50, (len(hidden), len(shown))
    assert sum(hidden) <= 0.1 * len(hidden), f"{sum(hidden)} of {len(hidden)} points behind hills drawn"
    assert sum(shown) >= 0.95 * len(shown), f"only {sum(shown)} of {len(shown)} visible points drawn"


def test_a_pan_moves_the_picture_then_redraws_it_exactly(viewer, marks_terrain):
    """While the view moves the last picture is moved with it (map view: exactly); at rest it is drawn afresh."""
    open_view(viewer, marks_terrain, "map")
    marks = three_marks(viewer)
    set_marks(viewer, marks)
    point = marks[0]["coordinates"][0]
    vertices = [v for m in marks for v in m["coordinates"]]
    moving = viewer.js("""async (vs) => {
        const api = window.isohypse, overlay = api.marksLayer.overlay;
        const before = vs.map((v) => api.project(v[0], v[1], v[2]));
        const v0 = api.getView();
        api.setView({target: [v0.target[0] + v0.distance * 0.05, v0.target[1] - v0.distance * 0.03, v0.target[2]],
                     distance: v0.distance * 0.9, heading: 0.3});
        await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
        const t = overlay.moved;
        return {t, css: overlay.canvas.style.transform, pending: api.marksLayer.stats().pending, before,
                after: vs.map((v) => api.project(v[0], v[1], v[2]))};
    }""", vertices)
    t = moving["t"]
    assert t is not None and moving["css"].startswith("matrix(") and moving["pending"], moving
    for (x, y), (x1, y1) in zip(moving["before"], moving["after"], strict=True):
        assert abs(t[0] * x + t[2] * y + t[4] - x1) < 1e-3 and abs(t[1] * x + t[3] * y + t[5] - y1) < 1e-3
    frames(viewer)  # the redraw when the view rests
    rest = viewer.js("""() => {
        const overlay = window.isohypse.marksLayer.overlay, c = overlay.canvas;
        const ctx = c.getContext("2d", {willReadFrequently: true});
        const a = ctx.getImageData(0, 0, c.width, c.height).data;
        overlay.draw();  // a fresh draw of the same view
        const b = ctx.getImageData(0, 0, c.width, c.height).data;
        let differ = 0, inked = 0;
        for (let i = 0; i < a.length; i++) { if (a[i] !== b[i]) differ++; if (i % 4 === 3 && a[i]) inked++; }
        return {moved: overlay.moved, css: c.style.transform, differ, inked};
    }""")
    assert rest["moved"] is None and rest["css"] == "" and rest["differ"] == 0 and rest["inked"] > 1000, rest
    img = viewer.canvas_image()
    save_png(OUTPUT / "marks_map_after_pan.png", img)
    for m in marks:
        for v in m["coordinates"]:
            assert near_colour(img, project(viewer, v), COLOURS[m["category"]]), (m["kind"], v)
    # a hit test while the view moves answers for where the mark is now
    hit = viewer.js("""async (p) => {
        const api = window.isohypse, v0 = api.getView();
        api.setView({target: [v0.target[0] - v0.distance * 0.04, v0.target[1], v0.target[2]]});
        await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
        const moved = api.marksLayer.overlay.moved !== null;
        return {moved, id: api.marksLayer.hitTest(...api.project(p[0], p[1], p[2]))};
    }""", point)
    assert hit == {"moved": True, "id": "p1"}
