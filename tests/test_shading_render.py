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
from isohypse.shading.params import default_params, merge_params
from isohypse.shading.uniforms import frame_uniforms, tile_uniforms

pytestmark = pytest.mark.browser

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
  // Ramp: a_position.x = a_position.y (height rises with x), z across.
  const pos = new Float32Array([0,0,0, 1,1,0, 0,0,1, 1,1,1]);
  const s = Math.SQRT1_2, nrm = new Float32Array([-s,0,s, -s,0,s, -s,0,s, -s,0,s]);
  const buf = (data, name) => { const b = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW); const loc = gl.getAttribLocation(p, name);
    gl.enableVertexAttribArray(loc); gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0); };
  buf(pos, 'a_position'); buf(nrm, 'a_normal');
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
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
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
        yield pg
        browser.close()


TYPES = {k: v["type"] for k, v in json.loads((SHADERS_DIR / "terrain.uniforms.json").read_text())["uniforms"].items()}

# Top down: view x = data x, view y = data y, camera 10 m above z = 0.
VIEW = [1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -10, 1]
# Orthographic, 4 m across, near 1, far 20.
PROJ = [0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, -2 / 19, 0, 0, 0, -21 / 19, 1]
# a_position -> view: x = 4 ax - 2, y = -(4 az - 2), z = E h - 10 with h = 4 ay - 2.
MODEL_VIEW = [4.0, 0, 0, 0, 0, 0, 4, 0, 0, -4, 0, 0, -2, 2, -12, 1]


def render(page: Any, patch: dict[str, Any] | None = None, tile_error: float = 0.0) -> np.ndarray:
    """RGBA image (SIZE, SIZE, 4) uint8, row 0 at the top."""
    params = merge_params(default_params(META), {"exaggeration": 1.0, **(patch or {})})
    values = frame_uniforms(params, META, PROJ, VIEW, (SIZE, SIZE))
    values.update(tile_uniforms(params, META, {"hScale": 4.0, "hOffset": -2.0, "geometricError": tile_error}, MODEL_VIEW))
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
    base = {"contours": False, "light": {"azimuth": 270.0, "elevation": 45.0, "ambient": 0.3}}
    dull = render(page, {**base, "water": {"shininess": 60.0, "specular": 0.0}})
    shiny = render(page, {**base, "water": {"shininess": 1.0, "specular": 0.8}})
    sea, land = column_of(-1.0), column_of(1.0)
    assert shiny[SIZE // 2, sea, :3].astype(int).sum() > dull[SIZE // 2, sea, :3].astype(int).sum() + 30
    assert abs(int(shiny[SIZE // 2, land, :3].astype(int).sum()) - int(dull[SIZE // 2, land, :3].astype(int).sum())) <= 2


def test_lines_get_thicker_with_half_thickness(page: Any) -> None:
    def width(d: float) -> int:
        img = render(page, {"tiers": [{"halfThickness": d}] + [{"enabled": False}] * 4})
        row = img[SIZE // 2, :, :3].astype(int)
        red = (row[:, 0] - np.maximum(row[:, 1], row[:, 2])) > 60
        return int(red[column_of(0.0) - 20 : column_of(0.0) + 21].sum())

    thin, thick = width(0.02), width(0.3)
    assert 1 <= thin < thick, (thin, thick)
    assert math.isfinite(thick)
