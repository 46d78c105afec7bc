"""Marks drawn by the server renderer: where they land, what hides them, labels, text as text."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.errors import InvalidParameter
from isohypse.render.marks import (
    MarkPainter,
    MarkStyle,
    _clip_ranges,
    _label_text,
    label_anchor,
    mark_from_record,
)
from isohypse.render.renderer import Scene, TerrainRenderer, scene_defaults
from isohypse.render.service import RenderService
from isohypse.render.tileset import Tileset, TileStore
from isohypse.shading.viewstate import decode_view_state
from test_render_fixtures import build_tileset, hill, hill_height

ORIGIN = (780000.0, 3260000.0)
STYLE = MarkStyle.load()
W, H = 320, 240


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tileset(hill(65), tmp_path_factory.mktemp("hill-marks") / "tileset")


@pytest.fixture(scope="module")
def renderer():
    r = TerrainRenderer(TileStore())
    yield r
    r.close()


def heights(xy: np.ndarray) -> np.ndarray:
    """The hill's surface under dataset points (NaN outside), as the sampler answers."""
    x, y = xy[:, 0] - ORIGIN[0], xy[:, 1] - ORIGIN[1]
    inside = (x >= 0) & (x <= 1000) & (y >= 0) & (y <= 1000)
    return np.where(inside, hill_height(x, y), np.nan)


def on_hill(x: float, y: float) -> list[float]:
    """A dataset-frame vertex on the surface, ``x``, ``y`` metres from the hill's corner."""
    return [ORIGIN[0] + x, ORIGIN[1] + y, float(hill_height(np.array(x), np.array(y)))]


def mark(kind: str, coords: list[list[float]], title: str = "", category: str = "note", n: int = 0,
         version: int = 1) -> dict[str, Any]:
    return {"id": f"{n:032x}", "version": version, "kind": kind, "coordinates": coords,
            "title": title, "category": category}


def colour(category: str) -> np.ndarray:
    return np.array(STYLE.category_colour(category))


def draw(renderer: TerrainRenderer, ts: Tileset, records: list[dict[str, Any]], view: str | None = None,
         size: tuple[int, int] = (W, H), **scene: Any) -> tuple[np.ndarray, np.ndarray]:
    """(picture without marks, picture with them) of ``view`` over the dataset's defaults."""
    dv, dp = scene_defaults(ts)
    if view:
        st = decode_view_state(view, {"view": dv, "params": dp})
        dv, dp = st["view"], st["params"]
    marks = tuple(mark_from_record(r, STYLE) for r in records)
    base = renderer.render(Scene(ts, dv, dp, *size, **{k: v for k, v in scene.items() if k == "background"}))
    return base, renderer.render(Scene(ts, dv, dp, *size, marks=marks, **scene))


def map_pixel(ts: Tileset, x: float, y: float, size: tuple[int, int] = (W, H)) -> tuple[float, float]:
    """Where the default map view puts a dataset point: written out from the view, not the renderer."""
    dv, _ = scene_defaults(ts)
    w, h = size
    mpp = 2 * dv["distance"] * math.tan(math.radians(22.5)) / h
    return w / 2 + (x - dv["target"][0]) / mpp, h / 2 - (y - dv["target"][1]) / mpp


def near(img: np.ndarray, rgb: np.ndarray, tol: int = 10) -> np.ndarray:
    return np.all(np.abs(img[..., :3].astype(int) - rgb) <= tol, axis=2)


def changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.any(a != b, axis=2)


# ----------------------------------------------------------------------------- map view


@pytest.mark.parametrize(("x", "y"), [(450.0, 550.0), (120.0, 130.0), (871.3, 702.9)])
def test_a_point_lands_on_its_pixel_in_map_view(folder: Path, renderer: TerrainRenderer, x: float, y: float) -> None:
    ts = Tileset(folder)
    base, img = draw(renderer, ts, [mark("point", [on_hill(x, y)], category="question")])
    disc = near(img, colour("question")) & changed(base, img)
    assert disc.sum() > 50, "the disc was not drawn"
    iy, ix = np.nonzero(disc)
    ex, ey = map_pixel(ts, ORIGIN[0] + x, ORIGIN[1] + y)
    cx, cy = ix.mean() + 0.5, iy.mean() + 0.5  # canvas pixel i spans [i, i + 1)
    assert abs(cx - ex) <= 1 and abs(cy - ey) <= 1, ((cx, cy), (ex, ey))
    # the disc is pointRadiusPx across, the halo haloWidthPx around it
    r = math.sqrt(disc.sum() / math.pi)
    assert abs(r - STYLE.point_radius) <= 1, r
    ring = changed(base, img) & ~disc
    assert math.sqrt((disc | ring).sum() / math.pi) == pytest.approx(STYLE.point_radius + STYLE.halo_width, abs=1)


def test_line_and_polygon_in_map_view(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    a, b = on_hill(100, 300), on_hill(800, 300)
    tri = [on_hill(200, 700), on_hill(500, 900), on_hill(400, 600)]
    base, img = draw(renderer, ts, [mark("polyline", [a, b], category="refine", n=1),
                                    mark("polygon", tri, category="error", n=2)])
    # the stroke's middle is the category colour; off the line (beyond the halo) nothing changed
    mx, my = map_pixel(ts, (a[0] + b[0]) / 2, a[1])
    assert np.abs(img[int(my), int(mx)].astype(int) - colour("refine")).max() <= 10
    half = STYLE.line_width / 2 + STYLE.halo_width
    for off in (-(half + 2), half + 2):
        assert not changed(base, img)[int(my + off), int(mx) - 20: int(mx) + 20].any()
    # inside the polygon: the surface under polygonFillOpacity of its colour
    cx, cy = map_pixel(ts, np.mean([p[0] for p in tri]), np.mean([p[1] for p in tri]))
    o = STYLE.fill_opacity
    want = base[int(cy), int(cx)] * (1 - o) + colour("error") * o
    assert np.abs(img[int(cy), int(cx)].astype(float) - want).max() <= 2, (img[int(cy), int(cx)], want)
    # its outline is drawn where its first edge runs
    ex, ey = map_pixel(ts, (tri[0][0] + tri[1][0]) / 2, (tri[0][1] + tri[1][1]) / 2)
    assert np.abs(img[int(ey), int(ex)].astype(int) - colour("error")).max() <= 30


def test_edges_are_antialiased(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    base, img = draw(renderer, ts, [mark("polyline", [on_hill(100, 100), on_hill(900, 650)], category="feature")])
    diff = changed(base, img)
    # pixels partly covered by the halo: neither the background nor full white
    rows = img[diff].astype(int)
    bases = base[diff].astype(int)
    partial = np.any((rows != 255) & (rows != bases), axis=1) & ~near(img[diff][None], colour("feature"), 0)[0]
    assert partial.sum() > 50


def test_transparent_picture_keeps_marks_opaque(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    # a point off the surface, in the transparent margin of the picture
    base, img = draw(renderer, ts, [mark("point", [[ORIGIN[0] - 30, ORIGIN[1] + 500, 0.0]])], background=None)
    assert img.shape[2] == 4
    ex, ey = map_pixel(ts, ORIGIN[0] - 30, ORIGIN[1] + 500)
    assert base[int(ey), int(ex), 3] == 0
    assert img[int(ey), int(ex), 3] == 255
    assert np.abs(img[int(ey), int(ex), :3].astype(int) - colour("note")).max() <= 2


# ----------------------------------------------------------------------------- labels


def test_labels_do_not_pile_up(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    painter = MarkPainter(STYLE)
    spot = np.array([100.0, 100.0])
    placed = painter.place_labels([("Alpha", spot), ("Beta", spot + 3), ("Gamma", spot + [0, 40])], W, H)
    assert [p[0] for p in placed] == ["Alpha", "Gamma"]
    # nothing of a left-out label reaches the picture; a label with room does
    dv, _ = scene_defaults(ts)
    step = 2 * dv["distance"] * math.tan(math.radians(22.5)) / H  # metres per pixel
    a = mark("point", [on_hill(300, 500)], "Alpha", n=1)
    b = on_hill(300 + 3 * step, 500)
    far = on_hill(300, 500 - 60 * step)
    _, both = draw(renderer, ts, [a, mark("point", [b], "Beta", n=2)])
    _, untitled = draw(renderer, ts, [a, mark("point", [b], "", n=2)])
    assert np.array_equal(both, untitled), "the overlapping label was drawn"
    _, room = draw(renderer, ts, [a, mark("point", [far], "Gamma", n=2)])
    _, room_untitled = draw(renderer, ts, [a, mark("point", [far], "", n=2)])
    assert changed(room, room_untitled).sum() > 30


def test_label_anchors_are_the_viewers() -> None:
    assert label_anchor("point", np.array([[1.0, 2.0, 3.0]])).tolist() == [1, 2, 3]
    # the middle of the horizontal length, not of the vertices
    line = np.array([[0.0, 0, 0], [10, 0, 10], [10, 30, 20]])
    assert label_anchor("polyline", line).tolist() == pytest.approx([10, 10, 10 + 10 / 3])
    # a polygon's area centroid, far from the origin as projected coordinates are
    sq = np.array([[0.0, 0, 1], [4, 0, 2], [4, 2, 3], [0, 2, 6]]) + [780000.0, 3260000.0, 0]
    assert label_anchor("polygon", sq).tolist() == pytest.approx([780002, 3260001, 3])
    tri = np.array([[0.0, 0, 0], [6, 0, 0], [0, 3, 3]])
    assert label_anchor("polygon", tri).tolist() == pytest.approx([2, 1, 1])


def test_a_title_with_markup_is_drawn_as_its_characters(folder: Path, renderer: TerrainRenderer) -> None:
    from PIL import ImageFont

    ts = Tileset(folder)
    title = "<img src=x onerror=alert(1)>"
    p = on_hill(60, 500)
    _, untitled = draw(renderer, ts, [mark("point", [p])])
    _, img = draw(renderer, ts, [mark("point", [p], title)])
    # labelColour glyph cores: dark where the map was not (a dark contour under the halo's edge is not a glyph)
    text = changed(untitled, img) & np.all(img[..., :3] < 90, axis=2) & ~np.all(untitled[..., :3] < 90, axis=2)
    iy, ix = np.nonzero(text)
    font = ImageFont.truetype("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", STYLE.label_font_px)
    ax, ay = map_pixel(ts, p[0], p[1])
    x0, y0, x1, y1 = font.getbbox(title, anchor="lm")
    # every character is there as a glyph: the ink spans the string's own advance, from the label offset
    assert abs(ix.min() - (ax + STYLE.label_offset[0] + x0)) <= 2
    assert abs(ix.max() + 1 - (ax + STYLE.label_offset[0] + x1)) <= 2
    assert abs(iy.min() - (ay + STYLE.label_offset[1] + y0)) <= 2
    # a newline in a title does not start a second line
    _, two = draw(renderer, ts, [mark("point", [p], "first\nsecond")])
    rows = np.nonzero((changed(untitled, two) & np.all(two[..., :3] < 90, axis=2)).any(axis=1))[0]
    assert rows.max() - rows.min() <= STYLE.label_font_px + 2



def test_bidi_and_control_characters_in_a_title_are_drawn_inert(folder: Path, renderer: TerrainRenderer) -> None:
    # As the viewer's overlay shows them (tests/vectors/inert.json): "[U+202E]" is drawn, and
    # the override cannot reverse the rest, so the label is the picture of its literal codes.
    for case in json.loads((Path(__file__).parent / "vectors" / "inert.json").read_text("utf-8"))["cases"]:
        assert _label_text(case["text"], 200) == re.sub(r"[\t\n\r]", " ", case["label"]), case
    assert _label_text(" \u202egpj.exe\t", 3) == "[U+202E]gp"  # the limit counts the title's characters
    ts = Tileset(folder)
    p = on_hill(60, 500)
    _, img = draw(renderer, ts, [mark("point", [p], "report\u202egpj.exe\x1b")])
    _, literal = draw(renderer, ts, [mark("point", [p], "report[U+202E]gpj.exe[U+001B]")])
    _, plain = draw(renderer, ts, [mark("point", [p], "reportgpj.exe")])
    assert np.array_equal(img, literal)
    assert changed(img, plain).sum() > 30

# ----------------------------------------------------------------------------- 3D


def test_3d_hides_a_line_behind_the_hill(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    behind = mark("polyline", [on_hill(380, 900), on_hill(520, 900)], category="refine")
    front = mark("polyline", [on_hill(380, 150), on_hill(520, 150)], category="refine")
    south = "v1;p:3;i:80;h:0"  # looking north, low over the sea: the hill stands between
    north = "v1;p:3;i:80;h:180"
    base, img = draw(renderer, ts, [behind], south, heights=heights)
    hidden = changed(base, img).sum()
    base, img = draw(renderer, ts, [front], south, heights=heights)
    seen_front = changed(base, img).sum()
    base, img = draw(renderer, ts, [behind], north, heights=heights)
    seen_north = changed(base, img).sum()
    assert seen_front > 200 and seen_north > 200, (seen_front, seen_north)
    assert hidden <= 0.02 * seen_north, (hidden, seen_north)


def test_3d_lines_follow_the_surface(folder: Path, renderer: TerrainRenderer) -> None:
    from isohypse.render.renderer import camera_for

    ts = Tileset(folder)
    line = [mark("polyline", [on_hill(60, 550), on_hill(940, 550)], category="feature")]
    view = "v1;p:3;i:60;h:0"
    base, flat = draw(renderer, ts, line, view)  # z straight between the ends: under the hill, hidden
    base, draped = draw(renderer, ts, line, view, heights=heights)
    green = colour("feature")
    n_flat, n_draped = ((near(x, green, 20) & changed(base, x)).sum() for x in (flat, draped))
    assert n_draped > 1.5 * n_flat, (n_flat, n_draped)
    # over the summit the line is where the camera puts the surface point
    dv, dp = scene_defaults(ts)
    st = decode_view_state(view, {"view": dv, "params": dp})
    cam, group = camera_for(Scene(ts, st["view"], st["params"], W, H))
    c = cam.projection @ cam.view @ group @ np.r_[on_hill(450, 550), 1.0]
    px, py = (c[0] / c[3] + 1) / 2 * W, (1 - c[1] / c[3]) / 2 * H
    iy, ix = np.nonzero(near(draped, green, 20))
    assert np.min(np.hypot(ix + 0.5 - px, iy + 0.5 - py)) <= 2


def test_a_3d_polygon_is_hidden_with_the_surface(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    ring = [on_hill(300, 820), on_hill(600, 820), on_hill(600, 980), on_hill(300, 980)]
    base, south = draw(renderer, ts, [mark("polygon", ring, category="error")], "v1;p:3;i:80;h:0", heights=heights)
    base_n, north = draw(renderer, ts, [mark("polygon", ring, category="error")], "v1;p:3;i:80;h:180", heights=heights)
    assert changed(base_n, north).sum() > 300
    assert changed(base, south).sum() <= 0.02 * changed(base_n, north).sum()


def test_edges_are_clipped_to_the_frustum() -> None:
    # w > 0 ahead of the camera: a segment from ahead (w = 1) to behind (w = -1) keeps its first half
    ahead = np.array([[0.0, 0.0, 0.0, 1.0]])
    behind = np.array([[0.0, 0.0, -2.0, -1.0]])
    t0, t1, keep = _clip_ranges(ahead, behind)
    assert keep[0] and t0[0] == 0 and 0 < t1[0] < 0.5
    # wholly beside the (widened) frustum: dropped
    t0, t1, keep = _clip_ranges(np.array([[5.0, 0, 0, 1]]), np.array([[6.0, 0, 0, 1]]))
    assert not keep[0]


def test_a_line_through_the_camera_draws_only_what_is_ahead(folder: Path, renderer: TerrainRenderer) -> None:
    ts = Tileset(folder)
    dv, _ = scene_defaults(ts)
    x = dv["target"][0] - ORIGIN[0]
    # low and close, looking north along a line that runs from far behind the camera to far ahead
    long = mark("polyline", [on_hill(x, -3000), on_hill(x, 4000)], category="note")
    view = f"v1;p:3;i:85;h:0;d:150;t:{dv['target'][0]},{ORIGIN[1] + 200},0"
    base, img = draw(renderer, ts, [long], view, heights=heights)
    iy, ix = np.nonzero(changed(base, img))
    assert len(ix) > 100
    # straight up the middle of the picture; nothing of the part behind the camera mirrored in
    half = STYLE.line_width / 2 + STYLE.halo_width + 1
    assert np.all(np.abs(ix + 0.5 - W / 2) <= half), (ix.min(), ix.max())
    assert iy.max() >= H - 2  # it comes in under the camera


# ----------------------------------------------------------------------------- records and the service


@pytest.mark.parametrize(
    ("record", "words"),
    [
        (mark("circle", [[0, 0, 0]]), "kind"),
        (mark("polyline", [[0, 0, 0]]), "vertices"),
        (mark("polygon", [[0, 0, 0], [1, 1, 1]]), "vertices"),
        (mark("point", [[float("nan"), 0, 0]]), "finite"),
        (mark("point", [["a", 0, 0]]), "numbers"),
    ],
)
def test_bad_marks_are_invalid_parameter(record: dict[str, Any], words: str) -> None:
    with pytest.raises(InvalidParameter, match=words):
        mark_from_record(record, STYLE)


def test_marks_enter_the_cache_key_and_the_png(folder: Path) -> None:
    p = mark("point", [on_hill(450, 550)], "Summit", n=1)
    line = mark("polyline", [on_hill(100, 100), on_hill(900, 900)], "Line", n=2)
    with RenderService(workers=1) as svc:
        plain = svc.job(folder, 96, 72, "v1;p:m")
        assert svc.job(folder, 96, 72, "v1;p:m", marks=()) == plain
        with_marks = svc.job(folder, 96, 72, "v1;p:m", marks=[p, line])
        keys = {
            svc.key(plain, "ds"),
            svc.key(with_marks, "ds"),
            svc.key(svc.job(folder, 96, 72, "v1;p:m", marks=[p, {**line, "version": 2}]), "ds"),
            svc.key(svc.job(folder, 96, 72, "v1;p:m", marks=[p, {**line, "title": "Renamed"}]), "ds"),
            svc.key(svc.job(folder, 96, 72, "v1;p:m", marks=[p, {**line, "coordinates": [on_hill(1, 1), on_hill(2, 2)]}]), "ds"),
            svc.key(svc.job(folder, 96, 72, "v1;p:m", marks=[line, p]), "ds"),  # order is drawing order
            svc.key(svc.job(folder, 96, 72, "v1;p:m", marks=[p]), "ds"),
        }
        assert len(keys) == 7
        assert svc.key(svc.job(folder, 96, 72, "v1;p:m", marks=[p, line]), "ds") == svc.key(with_marks, "ds")
        assert svc.render(with_marks) != svc.render(plain)
        with pytest.raises(InvalidParameter):
            svc.job(folder, 96, 72, "v1;p:m", marks=[mark("point", [])])
