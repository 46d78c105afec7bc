"""The Python shading core: shared vectors, and facts that hold by specification."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.shading import levels, lut, tiers, uniforms
from isohypse.shading.params import default_params, default_view, merge_params

VECTORS_DIR = Path(__file__).parent / "vectors"
VECTORS = json.loads((VECTORS_DIR / "shading_core.json").read_text())
META = VECTORS["meta"]


def _generator() -> Any:
    spec = importlib.util.spec_from_file_location("_make_shading_core", VECTORS_DIR / "make_shading_core.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def close(actual: Any, expected: Any, path: str = "") -> None:
    if expected is None and actual is not None:
        assert actual == math.inf, path
    elif isinstance(expected, bool | str) or expected is None:
        assert actual == expected, path
    elif isinstance(expected, int | float):
        assert math.isclose(actual, expected, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {actual} vs {expected}"
    elif isinstance(expected, list):
        assert len(actual) == len(expected), path
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            close(a, e, f"{path}[{i}]")
    else:
        assert sorted(actual) == sorted(expected), path
        for k, e in expected.items():
            close(actual[k], e, f"{path}.{k}")


def test_vectors_are_current(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Regenerating the vectors gives the committed file (the TS tests read it)."""
    gen = _generator()
    monkeypatch.setattr(gen, "OUT", tmp_path / "out.json")
    gen.main()
    close(json.loads((tmp_path / "out.json").read_text())["cases"], VECTORS["cases"])


def params(patch: dict[str, Any] | None = None) -> dict[str, Any]:
    return merge_params(default_params(META), patch or {})


# ------------------------------------------------------------- base interval and tiers


@pytest.mark.parametrize(
    ("lo", "hi", "base"),
    [(-1.618, 1.618, 1.0), (-22.4, 8.2, 10.0), (0, 1000, 1000.0), (0, 999.9, 100.0), (0, 0.05, 0.01), (0, 0, 1.0)],
)
def test_auto_base_interval(lo: float, hi: float, base: float) -> None:
    assert tiers.auto_base_interval(lo, hi) == pytest.approx(base, rel=1e-12)


def test_default_tiers_follow_the_spec_table() -> None:
    t = tiers.resolve_tiers(params(), META)  # B = 10 for -22.4..8.2
    assert [x["interval"] for x in t] == pytest.approx([10, 10, 1, 1, 0.1])
    assert [x["offset"] for x in t] == pytest.approx([0, 5, 0, 0.5, 0])
    assert t[0]["color"][0] > 0.8 and t[0]["color"][1] < 0.1  # red
    assert max(t[1]["color"]) < 0.1  # black
    assert t[0]["halfThickness"] > t[2]["halfThickness"]  # thick over thin
    # density fading: tier 2 lies halfway between tier 1's lines and fades first, tier 1 keeps its interval
    assert [x["spacing"] for x in t] == pytest.approx([10, 5, 1, 0.5, 0.1])
    alone = tiers.resolve_tiers(merge_params(params(), {"tiers": [None, {"enabled": False}]}), META)
    assert alone[0]["spacing"] == pytest.approx(10)


def test_manual_base_and_explicit_tier_values() -> None:
    p = params({"baseInterval": 4.0, "tiers": [None, {"interval": 3.0, "offset": 1.0}]})
    t = tiers.resolve_tiers(p, META)
    assert t[0]["interval"] == 4.0 and t[2]["interval"] == pytest.approx(0.4)
    assert (t[1]["interval"], t[1]["offset"]) == (3.0, 1.0)


def test_tile_error_decides_which_tiers_draw() -> None:
    t = tiers.resolve_tiers(params(), META)
    assert tiers.drawable_tiers(t, 0.0) == [0, 1, 2, 3, 4]
    assert tiers.drawable_tiers(t, 0.25) == [0, 1, 2, 3]  # 0.25 = D/4 of the 1 m tiers
    assert tiers.drawable_tiers(t, 0.26) == [0, 1]
    assert tiers.visible_tiers(t, 0.4) == [0, 1, 2, 3]  # fading, not gone, below D/2
    assert tiers.lod_fade(0.5, 1.0) == 0.0 and tiers.lod_fade(0.25, 1.0) == 1.0


def test_contours_off_disables_every_tier() -> None:
    t = tiers.resolve_tiers(params({"contours": False}), META)
    assert not any(x["enabled"] for x in t)


# ------------------------------------------------------------- mapping and legend


LINEAR = {"mapping": {"kind": "linear", "power": 1.0, "scale": 0.25}}


def test_linear_mapping_scales_each_side() -> None:
    m = lut.make_mapping(params(LINEAR), META)
    assert lut.value_to_t(m, -22.4) == 0.0
    assert lut.value_to_t(m, 8.2) == 1.0
    assert lut.value_to_t(m, -11.2) == pytest.approx(0.25)
    assert lut.value_to_t(m, 4.1) == pytest.approx(0.75)
    assert lut.value_to_t(m, 0.0) == 0.5
    assert lut.value_to_t(m, -1e-9) < 0.5  # the shore stays at h = 0


def test_atan_power_below_one_crowds_colours_near_sea_level() -> None:
    lin = lut.make_mapping(params(LINEAR), META)
    at = lut.make_mapping(params({"mapping": {"kind": "atan", "power": 0.5, "scale": 0.25}}), META)
    assert lut.value_to_t(at, 0.5) - 0.5 > 2 * (lut.value_to_t(lin, 0.5) - 0.5)
    # t = 0.5 + 0.5 (2/pi atan(h/H))^p with H = 0.25 * 8.2
    expected = 0.5 + 0.5 * ((2 / math.pi) * math.atan(1.0 / (0.25 * 8.2))) ** 0.5
    assert lut.value_to_t(at, 1.0) == pytest.approx(expected, rel=1e-12)


def test_histogram_mapping_equalises_each_side() -> None:
    m = lut.make_mapping(params({"mapping": {"kind": "histogram", "power": 1.0, "scale": 1.0}}), META)
    # Half of the sea values (counts 5, 20, 100, 400, 900) lie above about -2.4 m.
    median = lut.t_to_value(m, 0.25)
    assert -3.0 < median < -1.5
    ts = [lut.value_to_t(m, v) for v in (-20, -8, -4, -2, -1, 0, 1, 3, 8)]
    assert ts == sorted(ts)


def test_inverse_mapping_and_band_edges() -> None:
    for patch in (LINEAR, {"mapping": {"kind": "atan", "power": 0.7, "scale": 0.25}}):
        m = lut.make_mapping(params(patch), META)
        for t in (0.1, 0.45, 0.55, 0.9):
            assert lut.value_to_t(m, lut.t_to_value(m, t)) == pytest.approx(t, abs=1e-9)
        edges = lut.band_edges(m)
        assert len(edges) == 21 and edges[10] == 0.0 and edges == sorted(edges)


def test_tick_candidates_are_round_and_start_at_sea_level() -> None:
    m = lut.make_mapping(params({"mapping": {"kind": "atan", "power": 0.5, "scale": 0.1}}), META)
    c = lut.tick_candidates(m)
    assert c[0] == 0.0 and len(set(c)) == len(c)
    assert all(m.domain.min <= v <= m.domain.max for v in c)
    # sea level 2 m: the legend prints heights from sea level, so candidates stay round in h
    shifted = lut.make_mapping(params({"seaLevel": 2.0, "mapping": {"kind": "linear", "power": 1.0, "scale": 1.0}}), META)
    assert all(float(v).is_integer() for v in lut.tick_candidates(shifted))


def test_absolute_tints_mean_the_same_height_everywhere() -> None:
    prairie = {"bounds": [[0, 0, 120], [5e4, 5e4, 180]], "elevation": {"min": 120, "max": 180}, "seaLevel": 0}
    alps = {"bounds": [[0, 0, 600], [5e4, 5e4, 4800]], "elevation": {"min": 600, "max": 4800}, "seaLevel": 0}

    def entry(meta: dict[str, Any], z: float) -> int:
        m = lut.make_mapping(default_params(meta), meta)
        assert m.kind == "absolute"
        return math.floor(lut.value_to_t(m, z) * 20)

    assert entry(prairie, 150) == entry(alps, 150) == 12
    assert entry(alps, 3300) == 18
    m = lut.make_mapping(default_params(alps), alps)
    for i, z in enumerate(lut.ABSOLUTE_BREAKS[1:-1]):
        assert math.floor(lut.value_to_t(m, z - 1e-6) * 20) == i
        assert math.floor(lut.value_to_t(m, z + 1e-6) * 20) == i + 1
    field = merge_params(params(), {"field": "salinity", "mapping": {"kind": "absolute"}})
    assert lut.make_mapping(field, META).kind == "linear"


@pytest.mark.parametrize(
    ("lo", "hi", "previous", "expected"),
    [(0, 350, None, 100), (0, 90, 100, 100), (0, 60, 100, 10), (0, 1400, 100, 100), (0, 1500, 100, 1000)],
)
def test_visible_base_interval_has_hysteresis(lo: float, hi: float, previous: float | None, expected: float) -> None:
    assert tiers.visible_base_interval(lo, hi, previous) == expected


def test_visible_base_interval_is_used_only_where_asked() -> None:
    assert tiers.resolve_base_interval(params({"baseInterval": "visible"}), META, 1.0) == 1.0
    assert tiers.resolve_base_interval(params({"baseInterval": "visible"}), META) == 10.0  # no view yet: the paper's
    assert tiers.resolve_base_interval(params({"baseInterval": None}), META, 1.0) == 10.0
    assert tiers.resolve_base_interval(params({"baseInterval": 5.0}), META, 1.0) == 5.0
    assert tiers.base_interval_source(params({"baseInterval": "visible"}), 1.0) == "visible"


def test_three_presets_of_twenty_colours() -> None:
    assert {"classic", "atlas", "gray"} <= set(lut.LUT_PRESETS)
    for colours in lut.LUT_PRESETS.values():
        assert len(colours) == 20
        rgb = [lut.hex_to_rgb(c) for c in colours]
        # sea entries are bluish (or at least not warmer than land): blue >= red
        assert all(c[2] >= c[0] for c in rgb[:10])


# ------------------------------------------------------------- level of detail


def test_refinement_follows_the_finest_tier_in_view() -> None:
    p = params()
    t = tiers.resolve_tiers(p, META)
    cam = {"projection": "map", "viewportHeight": 800, "orthoHeight": 44000, "exaggeration": 1}
    flat = {"geometricError": 0.8, "distance": 1, "slope": 0.001}
    # Pixel error alone would keep this tile (0.8 m at 55 m per pixel) ...
    assert levels.screen_space_error(cam, flat) < 2
    # ... but 1 m lines show on the flat ground (18 px apart), and 0.8 m > 1/4 m.
    assert levels.needs_refinement(cam, flat, t, p)
    # With only the 10 m tiers on, 0.8 m < 2.5 m is fine.
    p2 = params({"tiers": [None, None, {"enabled": False}, {"enabled": False}, {"enabled": False}]})
    assert not levels.needs_refinement(cam, flat, tiers.resolve_tiers(p2, META), p2)
    # Contours off: pixels only.
    p3 = params({"contours": False})
    assert not levels.needs_refinement(cam, flat, tiers.resolve_tiers(p3, META), p3)


def test_screen_space_error_perspective() -> None:
    cam = {"projection": "3d", "viewportHeight": 600, "fovDeg": 45, "exaggeration": 2}
    tile = {"geometricError": 1.0, "distance": 100, "slope": 1}
    expected = 1.0 * 2 * 600 / (2 * 100 * math.tan(math.radians(22.5)))
    assert levels.screen_space_error(cam, tile) == pytest.approx(expected)


# ------------------------------------------------------------- uniforms


VIEW = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, -100.0, 1]
PROJ = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, -0.02, 0, 0, 0, -1.0, 1]


def test_uniforms_cover_the_uniform_map() -> None:
    p = params()
    frame = uniforms.frame_uniforms(p, META, PROJ, VIEW, (640, 480))
    tile = uniforms.tile_uniforms(p, META, {"hScale": 30.6, "hOffset": -22.4, "geometricError": 0.1})
    uniforms.check_against_map(frame, "frame")
    uniforms.check_against_map(tile, "tile")
    with pytest.raises(ValueError):
        uniforms.check_against_map({**frame, "u_extra": 1.0}, "frame")


def test_sea_level_is_folded_into_h_offset_and_pivot_into_the_field() -> None:
    p = params({"seaLevel": 266.5})
    tile = uniforms.tile_uniforms(p, META, {"hScale": 2.0, "hOffset": 300.0, "geometricError": 0.0})
    assert tile["u_hOffset"] == pytest.approx(33.5)
    p = params({"field": "salinity", "pivot": 12.0})
    tile = uniforms.tile_uniforms(p, META, {"hScale": 2.0, "hOffset": 0.0, "geometricError": 0.0, "fields": [[35.0, 1.0]]})
    assert (tile["u_fieldScale"], tile["u_fieldOffset"]) == (35.0, -11.0)
    frame = uniforms.frame_uniforms(p, META, PROJ, VIEW, (640, 480))
    assert frame["u_valueSource"] == 1


def test_light_direction_is_in_view_space() -> None:
    p = params({"light": {"azimuth": 90.0, "elevation": 0.0, "ambient": 0.3}})  # from the east
    frame = uniforms.frame_uniforms(p, META, PROJ, VIEW, (640, 480))
    assert frame["u_lightDirection"] == pytest.approx([1, 0, 0], abs=1e-12)
    # A camera turned 90 degrees about z sees the east light along its -y.
    rot = [0.0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    frame = uniforms.frame_uniforms(p, META, PROJ, rot, (640, 480))
    assert frame["u_lightDirection"] == pytest.approx([0, -1, 0], abs=1e-12)


def test_default_view_frames_the_surface() -> None:
    v = default_view(META)
    assert v["projection"] == "map" and v["target"][:2] == [780000, 3260000]
    visible = 2 * v["distance"] * math.tan(math.radians(22.5))
    assert visible == pytest.approx(1.1 * 40000)


def test_view_slope_is_the_median_slope_of_the_ground_in_view() -> None:
    # a stored 0..1 grid (glTF frame, y up) rising 0.3 per unit of x and 0.4 per unit of z: slope 0.5
    g = np.linspace(0.0, 1.0, 17)
    X, Z = np.meshgrid(g, g)
    pos = np.c_[X.ravel(), (0.3 * X + 0.4 * Z).ravel(), Z.ravel()]
    idx = np.arange(17 * 17).reshape(17, 17)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    cells = levels.height_cells(pos, np.r_[np.c_[a, b, c], np.c_[a, c, d]])
    # all in view of a clip matrix that maps the unit cube into the clip volume
    clip = np.array([[1.0, 0, 0, -0.5], [0, 1.0, 0, -0.5], [0, 0, 1.0, -0.5], [0, 0, 0, 1.0]])
    s, w = levels.visible_cell_slopes(cells, clip, 20.0, 100.0, 100.0)  # 20 m of height, 100 m across per unit
    assert len(s) == 64
    assert s == pytest.approx(0.5 * 20.0 / 100.0)  # the plane's slope in metres per metre, in every cell
    assert w == pytest.approx((100.0 / 8) ** 2)  # each cell's ground area
    assert levels.view_slope(s, w) == pytest.approx(0.1)
    # the area-weighted median, 0 with nothing steep, -1 (unknown) without cells
    assert levels.view_slope([0.3, 0.1, 0.2, 0.1], [5.0, 1.0, 1.0, 2.0]) == 0.3
    assert levels.view_slope([0.5, 0.05], [1.0, 3.0]) == 0.05
    assert levels.view_slope([0.0, 0.0], [1.0, 1.0]) == 0.0
    assert levels.view_slope([], []) == -1.0
