"""The terrain program draws what shading.md says: a ramp rendered in Chromium.

A plane rising 1 m per metre from h = -2 (left) to h = +2 (right), seen top
down through an orthographic camera, 128 px for 4 m. Uniforms come from
``isohypse.shading.uniforms`` (the server renderer's path); the GLSL is the
real program. Checks read pixels of the output (blending off, so the alpha
channel is the program's own).
"""

from __future__ import annotations

import base64
import importlib.util
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.shading.includes import SHADERS_DIR, load_program
from isohypse.shading.lut import ABSOLUTE_BREAKS, LUT_PRESETS
from isohypse.shading.params import default_params, merge_params
from isohypse.shading.uniforms import frame_uniforms, tile_uniforms

pytestmark = pytest.mark.browser

LUT_PRESETS_CLASSIC = LUT_PRESETS["classic"]

REPO = Path(__file__).resolve().parents[1]
SIZE = 128
META = {"bounds": [[-2, -2, -2], [2, 2, 2]], "elevation": {"min": -2, "max": 2}, "seaLevel": 0}

PAGE_JS = """
([vs, fs, size]) => {
  const canvas = document.createElement('canvas');
  canvas.width = size; canvas.height = size;
  const gl = canvas.getContext('webgl2', {antialias: false, preserveDrawingBuffer: true});
  const sh = (t, s) => { const x = gl.createShader(t); gl.shaderSource(x, s); gl.compileShader(x);
    if (!gl.getShaderParameter(x, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(x)); return x; };
  const p = gl.createProgram();
  gl.attachShader(p, sh(gl.VERTEX_SHADER, vs)); gl.attachShader(p, sh(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  gl.useProgram(p);
  const buffers = {};
  let count = 0;
  const attribute = (name, data) => {
    const loc = gl.getAttribLocation(p, name);
    if (!buffers[name]) buffers[name] = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buffers[name]);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(data), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(loc); gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  };
  window.setMesh = (pos, nrm) => { attribute('a_position', pos); attribute('a_normal', nrm); count = pos.length / 3; };
  const fl = gl.getAttribLocation(p, 'a_field'); if (fl >= 0) gl.vertexAttrib1f(fl, 0);
  window.drawWith = (uniforms, types) => {
    for (const [name, value] of Object.entries(uniforms)) {
      const loc = gl.getUniformLocation(p, name);
      if (loc === null) continue;
      const t = types[name], v = Array.isArray(value) ? value : [value];
      if (t === 'int') gl.uniform1iv(loc, v);
      else if (t === 'float') gl.uniform1fv(loc, v);
      else if (t === 'vec2') gl.uniform2fv(loc, v);
      else if (t === 'vec3') gl.uniform3fv(loc, v);
      else if (t === 'mat3') gl.uniformMatrix3fv(loc, false, v);
      else if (t === 'mat4') gl.uniformMatrix4fv(loc, false, v);
    }
    gl.viewport(0, 0, size, size);
    gl.clearColor(0, 0, 0, 0); gl.clear(gl.COLOR_BUFFER_BIT);
    gl.drawArrays(gl.TRIANGLES, 0, count);
    const px = new Uint8Array(size * size * 4);
    gl.readPixels(0, 0, size, size, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let bin = ''; for (let i = 0; i < px.length; i++) bin += String.fromCharCode(px[i]);
    return btoa(bin);
  };
  return gl.getError();
}
"""


def _chromium_args() -> list[str]:
    spec = importlib.util.spec_from_file_location("_render_conftest", REPO / "tests" / "conftest.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return list(mod.CHROMIUM_ARGS)


@pytest.fixture(scope="module")
def page(chromium: str) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    vs, fs = load_program()
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=_chromium_args())
        pg = browser.new_page()
        pg.set_content("<!doctype html><title>render</title>")
        assert pg.evaluate(PAGE_JS, [vs, fs, SIZE]) == 0
        pg.evaluate("([p, n]) => window.setMesh(p, n)", ramp_mesh())
        yield pg
        browser.close()


S = math.sqrt(0.5)


def ramp_mesh(n: int = 1, zigzag: float = 0.0) -> list[list[float]]:
    """A ramp of n x 1 quads: a_position.y = a_position.x (height rises with
    x), optionally with every other vertex column raised by ``zigzag`` (in
    a_position units), which tilts the triangles differently while the
    vertex normals stay those of the smooth ramp."""
    pos: list[float] = []
    for i in range(n):
        x0, x1 = i / n, (i + 1) / n
        y0 = x0 + (zigzag if i % 2 else 0.0)
        y1 = x1 + (0.0 if i % 2 else zigzag)
        a, b, c, d = (x0, y0, 0.0), (x1, y1, 0.0), (x0, y0, 1.0), (x1, y1, 1.0)
        pos += [*a, *b, *c, *b, *d, *c]
    nrm = [-S, 0.0, S] * (len(pos) // 3)
    return [pos, nrm]


TYPES = {k: v["type"] for k, v in json.loads((SHADERS_DIR / "terrain.uniforms.json").read_text())["uniforms"].items()}

# Top down: view x = data x, view y = data y, camera 10 m above z = 0.
VIEW = [1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -10, 1]
# Orthographic, 4 m across, near 1, far 20.
PROJ = [0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, -2 / 19, 0, 0, 0, -21 / 19, 1]
# a_position -> view: x = 4 ax - 2, y = -(4 az - 2), z = E h - 10 with h = 4 ay - 2.
MODEL_VIEW = [4.0, 0, 0, 0, 0, 0, 4, 0, 0, -4, 0, 0, -2, 2, -12, 1]


def ortho(half: float) -> list[float]:
    """Orthographic projection showing 2 * half metres across, near 1, far 20."""
    return [1 / half, 0, 0, 0, 0, 1 / half, 0, 0, 0, 0, -2 / 19, 0, 0, 0, -21 / 19, 1]


def render(
    page: Any,
    patch: dict[str, Any] | None = None,
    tile_error: float = 0.0,
    projection: list[float] = PROJ,
    model_view: list[float] = MODEL_VIEW,
    view: list[float] = VIEW,
    heights: tuple[float, float] = (-2.0, 2.0),
) -> np.ndarray:
    """RGBA image (SIZE, SIZE, 4) uint8, row 0 at the top; ``heights``: h at the left and right edges."""
    params = merge_params(default_params(META), {"exaggeration": 1.0, **(patch or {})})
    values = frame_uniforms(params, META, projection, view, (SIZE, SIZE))
    h0, h1 = heights
    values.update(tile_uniforms(params, META, {"hScale": h1 - h0, "hOffset": h0, "geometricError": tile_error}, model_view))
    data = base64.b64decode(page.evaluate("([u, t]) => window.drawWith(u, t)", [values, TYPES]))
    img = np.frombuffer(data, np.uint8).reshape(SIZE, SIZE, 4)[::-1]
    return img


def column_of(h: float) -> int:
    """Pixel column where the ramp has elevation h (x = h)."""
    return int(round((h + 2) / 4 * SIZE - 0.5))


def redness(img: np.ndarray, col: int, plain: np.ndarray | None = None, half: int = 2) -> float:
    """Strongest red-line signal within a few columns of col (middle rows):
    how much redder than the surface without lines the image is there."""
    rows = slice(SIZE // 4, 3 * SIZE // 4)
    cols = slice(max(0, col - half), col + half + 1)
    band = img[rows, cols, :3].astype(float)
    red = band[..., 0] - np.maximum(band[..., 1], band[..., 2])
    if plain is not None:
        ref = plain[rows, cols, :3].astype(float)
        red = red - (ref[..., 0] - np.maximum(ref[..., 1], ref[..., 2]))
    return float(red.max())


ONLY_TIER_1 = {"tiers": [{"halfThickness": 0.05}, {"enabled": False}, {"enabled": False}, {"enabled": False}, {"enabled": False}]}


def test_sea_is_blue_and_land_green_with_the_shore_at_h0(page: Any) -> None:
    img = render(page, {"contours": False})
    sea = img[SIZE // 2, column_of(-1.5), :3].astype(int)
    land = img[SIZE // 2, column_of(0.3), :3].astype(int)
    assert sea[2] > sea[0] and sea[2] > sea[1] - 10, sea
    assert land[1] > land[0] and land[1] > land[2], land
    assert (img[..., 3] == 255).all()


def test_moving_the_sea_level_moves_the_shore(page: Any) -> None:
    img = render(page, {"contours": False, "seaLevel": 1.0})
    # h = 0.5 above datum is now below the sea: blue.
    c = img[SIZE // 2, column_of(0.5), :3].astype(int)
    assert c[2] > c[0] and c[2] > c[1] - 10, c


def test_thick_red_lines_at_the_base_interval(page: Any) -> None:
    img = render(page, ONLY_TIER_1)
    plain = render(page, {"contours": False})
    for h in (-1.0, 0.0, 1.0):
        assert redness(img, column_of(h), plain) > 100, h
    for h in (-1.5, -0.5, 0.5, 1.5):
        assert redness(img, column_of(h), plain) < 5, h


def test_toggling_a_tier_removes_its_colour(page: Any) -> None:
    plain = render(page, {"contours": False})
    on = render(page, ONLY_TIER_1)
    assert redness(on, column_of(0.0), plain) > 100
    off = render(page, {"tiers": [{"enabled": False, "halfThickness": 0.05}] + [{"enabled": False}] * 4})
    for h in (-1.0, 0.0, 1.0):
        assert redness(off, column_of(h), plain) < 5
    assert np.abs(off.astype(int) - plain.astype(int)).max() <= 1


def test_black_tier_two_at_half_intervals(page: Any) -> None:
    p = {"tiers": [{"enabled": False}, {"halfThickness": 0.05}, {"enabled": False}, {"enabled": False}, {"enabled": False}]}
    img = render(page, p)
    plain = render(page, {"contours": False})
    col = column_of(0.5)
    dark = img[SIZE // 2, col - 2 : col + 3, :3].astype(int).sum(axis=1).min()
    assert dark < plain[SIZE // 2, col, :3].astype(int).sum() - 150


def test_level_of_detail_fades_a_tier_on_an_inaccurate_tile(page: Any) -> None:
    # Tier 1 has D = 1: full weight at e <= 0.25, gone at e >= 0.5.
    plain = render(page, {"contours": False})
    assert redness(render(page, ONLY_TIER_1, tile_error=0.2), column_of(0.0), plain) > 100
    assert redness(render(page, ONLY_TIER_1, tile_error=0.6), column_of(0.0), plain) < 5


def test_density_fading_removes_crowded_tiers(page: Any) -> None:
    # Tier 5 (D = 0.01 m) would have lines 0.32 px apart here.
    fine = {"tiers": [{"enabled": False}] * 4 + [{"color": "#ff0000", "halfThickness": 0.01}]}
    img = render(page, fine)
    plain = render(page, {"contours": False})
    assert np.abs(img.astype(int) - plain.astype(int)).max() <= 2
    no_fading = render(page, {**fine, "density": {"enabled": False, "minPx": 4.0, "maxPx": 8.0}})
    assert np.abs(no_fading.astype(int) - plain.astype(int)).max() > 40


def test_contours_only_keeps_lines_opaque(page: Any) -> None:
    img = render(page, {**ONLY_TIER_1, "opacity": 0.0})
    plain = render(page, {"contours": False, "opacity": 0.0})
    assert img[SIZE // 2, column_of(-0.5), 3] == 0  # between lines: nothing
    col = column_of(0.0)
    assert img[SIZE // 2, col - 2 : col + 3, 3].max() == 255  # on the line: opaque
    assert redness(img, col, plain) > 100


def test_screen_mode_draws_the_same_lines(page: Any) -> None:
    img = render(page, {**ONLY_TIER_1, "fading": {"mode": "screen", "v0": 1.0, "k": 0.6}})
    plain = render(page, {"contours": False})
    for h in (-1.0, 0.0, 1.0):
        assert redness(img, column_of(h), plain) > 100
    assert redness(img, column_of(0.5), plain) < 5


def test_exaggeration_changes_shading_but_not_lines(page: Any) -> None:
    flat = render(page, ONLY_TIER_1)
    steep = render(page, {**ONLY_TIER_1, "exaggeration": 3.0})
    plain = render(page, {"contours": False, "exaggeration": 3.0})
    # Same line places (h is never exaggerated) ...
    for h in (-1.0, 0.0, 1.0):
        assert redness(steep, column_of(h), plain) > 100
    # ... but the relief shading differs.
    c = column_of(-1.5)
    assert np.abs(flat[SIZE // 2, c, :3].astype(int) - steep[SIZE // 2, c, :3].astype(int)).max() > 3


def test_water_is_shinier_than_land(page: Any) -> None:
    # Light from straight behind the camera: specular peaks everywhere on the ramp's half-way vector.
    base = {"contours": False, "light": {"azimuth": 270.0, "elevation": 45.0, "ambient": 0.3},
            "mapping": {"kind": "linear", "power": 1.0, "scale": 0.25}}
    dull = render(page, {**base, "water": {"shininess": 60.0, "specular": 0.0}})
    shiny = render(page, {**base, "water": {"shininess": 1.0, "specular": 0.8}})
    sea, land = column_of(-1.0), column_of(1.0)
    assert shiny[SIZE // 2, sea, :3].astype(int).sum() > dull[SIZE // 2, sea, :3].astype(int).sum() + 30
    assert abs(int(shiny[SIZE // 2, land, :3].astype(int).sum()) - int(dull[SIZE // 2, land, :3].astype(int).sum())) <= 2


@pytest.mark.parametrize(("mode", "thin_d", "thick_d"), [("paper", 0.02, 0.3), ("map", 0.005, 0.02)])
def test_lines_get_thicker_with_half_thickness(page: Any, mode: str, thin_d: float, thick_d: float) -> None:
    # map mode: weights follow d over an index tier's default (0.01 m here) within 0.4..2 of it
    def width(d: float) -> int:
        img = render(page, {"tiers": [{"halfThickness": d}] + [{"enabled": False}] * 4, "fading": {"mode": mode}})
        row = img[SIZE // 2, :, :3].astype(int)
        red = (row[:, 0] - np.maximum(row[:, 1], row[:, 2])) > 60
        return int(red[column_of(0.0) - 20 : column_of(0.0) + 21].sum())

    thin, thick = width(thin_d), width(thick_d)
    assert 1 <= thin < thick, (thin, thick)
    assert math.isfinite(thick)


def line_width(img: np.ndarray, plain: np.ndarray, row: int | None = None) -> float:
    """Summed line weight along one row (pixels of full line colour)."""
    r = SIZE // 2 if row is None else row
    # Columns at the ramp's ends are left out: h = -2 and +2 are lines too.
    a = img[r, 4:-4, :3].astype(float)
    b = plain[r, 4:-4, :3].astype(float)
    c = np.array([224.0, 16.0, 16.0])  # tier 1 red
    w = np.clip(((a - b) * (c - b)).sum(axis=1) / np.maximum(((c - b) ** 2).sum(axis=1), 1e-9), 0, 1)
    return float(w.sum())


def test_visibility_fading_in_an_orthographic_zoom(page: Any) -> None:
    """Zooming in 4x: with k = 0.6 lines get 4^0.4 = 1.7x wider on screen
    (crisper than the 4x of fixed-width lines), with k = 1 they keep their
    pixel width (the paper's measure works without a camera distance)."""
    def width(k: float, half: float) -> float:
        patch = {**ONLY_TIER_1, "fading": {"mode": "paper", "v0": 1.0, "k": k}}
        img = render(page, patch, projection=ortho(half))
        plain = render(page, {"contours": False}, projection=ortho(half))
        lines = 3 if half == 2.0 else 1  # at half = 0.5 only the line at h = 0 is in view
        return line_width(img, plain) / lines

    wide, zoomed = width(0.6, 2.0), width(0.6, 0.5)
    assert 1.4 < zoomed / wide < 2.1, (wide, zoomed)
    wide, zoomed = width(1.0, 2.0), width(1.0, 0.5)
    assert 0.8 < zoomed / wide < 1.25, (wide, zoomed)


def test_density_fading_is_continuous_across_triangles(page: Any) -> None:
    """On a mesh whose triangles tilt differently (zigzag) but whose smooth
    normals agree, a tier at the edge of density fading fades by the same
    amount everywhere: no triangle-shaped dashes (lessons.md)."""
    # Lines of D = 0.1875 lie 6 px apart on the smooth ramp: half way through
    # the 4..8 px fade. Thin lines (about a pixel), so that they are not
    # crowded by their own width.
    tier = {"interval": 0.1875, "offset": 0.0, "halfThickness": 0.02}
    patch = {
        "tiers": [tier] + [{"enabled": False}] * 4,
        "fading": {"mode": "paper", "v0": 1.0, "k": 0.0},
        "gradientExponent": 0.0,
    }
    n = 16
    try:
        page.evaluate("([p, n]) => window.setMesh(p, n)", ramp_mesh(n, zigzag=0.02))
        faded = render(page, patch)
        full = render(page, {**patch, "density": {"enabled": False, "minPx": 4, "maxPx": 8}})
        plain = render(page, {"contours": False})
    finally:
        page.evaluate("([p, n]) => window.setMesh(p, n)", ramp_mesh())
    c = np.array([224.0, 16.0, 16.0])

    def coverage(img: np.ndarray) -> np.ndarray:
        a, b = img[8:-8, :, :3].astype(float), plain[8:-8, :, :3].astype(float)
        w = np.clip(((a - b) * (c - b)).sum(axis=2) / np.maximum(((c - b) ** 2).sum(axis=2), 1e-9), 0, 1)
        # per quad column (its triangles tilt one way or the other), inner part only
        step = SIZE // n
        return np.array([w[:, i * step + 2 : (i + 1) * step - 2].sum() for i in range(n)])

    on, off = coverage(faded), coverage(full)
    ratio = on[off > 10] / off[off > 10]  # columns that hold a line
    assert len(ratio) >= n // 2
    # the zigzag changes how many lines each column holds, not how much they fade
    assert 0.35 < float(np.median(ratio)) < 0.65, ratio
    assert float(ratio.max() - ratio.min()) < 0.08, ratio


def test_perspective_view_renders_without_holes(page: Any) -> None:
    """A tilted perspective camera: every pixel of the ramp is drawn (no NaN
    from the P/Q projection) and the lines show."""
    import numpy.linalg as la

    eye = np.array([0.0, -6.0, 4.0])
    target = np.array([0.0, 0.0, 0.0])
    f = (target - eye) / la.norm(target - eye)
    r = np.cross(f, [0, 0, 1.0])
    r /= la.norm(r)
    u = np.cross(r, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = r, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    # a_position -> world: x = 4 ax - 2, y = -(4 az - 2), z = 4 ay - 2 (h, E = 1)
    model = np.array([[4.0, 0, 0, -2], [0, 0, -4, 2], [0, 4, 0, -2], [0, 0, 0, 1]])
    n_, f_ = 0.5, 50.0
    t = 1 / math.tan(math.radians(22.5))
    proj = np.array([[t, 0, 0, 0], [0, t, 0, 0], [0, 0, (f_ + n_) / (n_ - f_), 2 * f_ * n_ / (n_ - f_)], [0, 0, -1, 0]])
    as_list = lambda m: [float(x) for x in m.T.reshape(-1)]  # noqa: E731 - column-major
    img = render(page, {**ONLY_TIER_1}, projection=as_list(proj), model_view=as_list(view @ model), view=as_list(view))
    drawn = img[..., 3] == 255
    assert drawn.sum() > 0.2 * SIZE * SIZE
    # The ramp is convex on screen: in every row its pixels are contiguous.
    for row in drawn:
        xs = np.nonzero(row)[0]
        if len(xs):
            assert xs.max() - xs.min() + 1 == len(xs), "holes in the drawn surface"
    plain = render(page, {"contours": False}, projection=as_list(proj), model_view=as_list(view @ model), view=as_list(view))
    assert np.abs(img.astype(int) - plain.astype(int)).max() > 100  # the lines are there


SPECULAR_PEAK = {"contours": False, "light": {"azimuth": 270.0, "elevation": 45.0, "ambient": 0.3},
                 "water": {"shininess": 1.0, "specular": 1.0}}


def test_water_shine_never_reads_as_snow(page: Any) -> None:
    """At full specular strength every water colour keeps its blue: no streak reaches the
    highest land colour (white in the classic LUT), as added white light did."""
    white = np.array([255, 255, 255])
    for entry in range(10):
        # a single sea colour under the specular peak: a LUT whose ten sea entries are that colour
        colours = [LUT_PRESETS_CLASSIC[entry]] * 10 + LUT_PRESETS_CLASSIC[10:]
        img = render(page, {**SPECULAR_PEAK, "lut": {"preset": "classic", "stepped": True, "colors": colours},
                            "mapping": {"kind": "linear", "power": 1.0, "scale": 0.25}})
        sea = img[SIZE // 4: 3 * SIZE // 4, column_of(-1.8): column_of(-0.2), :3].astype(int).reshape(-1, 3)
        albedo = np.array([int(LUT_PRESETS_CLASSIC[entry][k:k + 2], 16) for k in (1, 3, 5)])
        assert (sea[:, 2] >= sea[:, 0]).all() and (sea[:, 2] >= sea[:, 1]).all(), entry  # still blue
        # at least as saturated as the tint itself, so never whiter than the palest water
        assert (sea[:, 2] - sea[:, 0]).min() >= 0.9 * (albedo[2] - albedo[0]) - 2, (entry, sea.min(axis=0))
        assert np.abs(sea - white).sum(axis=1).min() > 40, entry


def test_absolute_tints_change_at_the_fixed_heights(page: Any) -> None:
    """The shader's absolute branch: a ramp from -2500 m to +2500 m shows each LUT colour
    between its breaks, and the colour changes where core says (within a pixel)."""
    flat = {"contours": False, "light": {"azimuth": 0.0, "elevation": 90.0, "ambient": 1.0},
            "water": {"shininess": 60.0, "specular": 0.0}, "land": {"shininess": 8.0, "specular": 0.0},
            "mapping": {"kind": "absolute", "power": 1.0, "scale": 0.25}}
    lo, hi = -2500.0, 2500.0
    img = render(page, flat, heights=(lo, hi))
    row = img[SIZE // 2, :, :3].astype(int)
    breaks = [b for b in ABSOLUTE_BREAKS if lo < b < hi]
    for b, nxt in zip(breaks, breaks[1:], strict=False):
        mid = (b + nxt) / 2
        col = int(round((mid - lo) / (hi - lo) * SIZE - 0.5))
        entry = ABSOLUTE_BREAKS.index(b)
        want = np.array([int(LUT_PRESETS_CLASSIC[entry][k:k + 2], 16) for k in (1, 3, 5)])
        if abs(nxt - b) / (hi - lo) * SIZE >= 3:  # a band at least 3 px wide
            assert np.abs(row[col] - want).max() <= 2, (b, row[col], want)
    # 1000 m, a band edge far from others: the colour changes within a pixel of it
    x_edge = (1000.0 - lo) / (hi - lo) * SIZE
    change = np.flatnonzero(np.abs(np.diff(row, axis=0)).max(axis=1) > 10)
    assert np.min(np.abs(change + 1 - x_edge)) <= 1.0, (change, x_edge)
