"""The terrain program compiles and links in WebGL2 (headless Chromium).

A GLSL error anywhere in ``shaders/`` fails this test before the viewer
exists. It also checks the program against the uniform map: every active
uniform is in ``shaders/terrain.uniforms.json`` with the same type and array
size, and every attribute the map names is what the program declares.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from isohypse.shading.includes import SHADERS_DIR, load_program

REPO = Path(__file__).resolve().parents[1]


def chromium_args() -> list[str]:
    """CHROMIUM_ARGS of tests/conftest.py, whatever module name pytest gave it."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_shading_conftest", REPO / "tests" / "conftest.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return list(mod.CHROMIUM_ARGS)

pytestmark = pytest.mark.browser

# GL enum -> GLSL type name, for the types the program may use.
GL_TYPES = {
    0x1404: "int",
    0x1406: "float",
    0x8B50: "vec2",
    0x8B51: "vec3",
    0x8B52: "vec4",
    0x8B5A: "mat2",
    0x8B5B: "mat3",
    0x8B5C: "mat4",
    0x8B56: "bool",
    0x8B5E: "sampler2D",
}

PAGE_JS = """
([vs, fs]) => {
  const canvas = document.createElement('canvas');
  canvas.width = 4; canvas.height = 4;
  const gl = canvas.getContext('webgl2');
  if (!gl) return {error: 'no WebGL2 context'};
  const compile = (type, src) => {
    const sh = gl.createShader(type);
    gl.shaderSource(sh, src); gl.compileShader(sh);
    return [sh, gl.getShaderParameter(sh, gl.COMPILE_STATUS), gl.getShaderInfoLog(sh)];
  };
  const [v, vok, vlog] = compile(gl.VERTEX_SHADER, vs);
  const [f, fok, flog] = compile(gl.FRAGMENT_SHADER, fs);
  if (!vok || !fok) return {vertexLog: vlog, fragmentLog: flog, linked: false};
  const p = gl.createProgram();
  gl.attachShader(p, v); gl.attachShader(p, f); gl.linkProgram(p);
  const linked = gl.getProgramParameter(p, gl.LINK_STATUS);
  const uniforms = [], attributes = [];
  if (linked) {
    for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS); i++) {
      const u = gl.getActiveUniform(p, i); uniforms.push([u.name, u.type, u.size]);
    }
    for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_ATTRIBUTES); i++) {
      const a = gl.getActiveAttrib(p, i); attributes.push([a.name, a.type, a.size]);
    }
  }
  return {vertexLog: vlog, fragmentLog: flog, linked, linkLog: gl.getProgramInfoLog(p),
          uniforms, attributes, renderer: gl.getParameter(gl.RENDERER)};
}
"""


def compile_in_chromium(chromium: str, vertex: str, fragment: str) -> dict:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=chromium_args())
        try:
            page = browser.new_page()
            page.set_content("<!doctype html><title>compile</title>")
            return page.evaluate(PAGE_JS, [vertex, fragment])
        finally:
            browser.close()


@pytest.fixture(scope="module")
def compiled(chromium: str) -> dict:
    vertex, fragment = load_program()
    return compile_in_chromium(chromium, vertex, fragment)


def test_program_compiles_and_links(compiled: dict) -> None:
    assert "error" not in compiled, compiled.get("error")
    assert compiled["linked"], (
        f"vertex: {compiled['vertexLog']}\nfragment: {compiled['fragmentLog']}\n"
        f"link: {compiled.get('linkLog')}"
    )


def test_active_uniforms_match_the_uniform_map(compiled: dict) -> None:
    spec = json.loads((SHADERS_DIR / "terrain.uniforms.json").read_text())["uniforms"]
    seen = {}
    for name, gltype, size in compiled["uniforms"]:
        base = name.removesuffix("[0]")
        seen[base] = (GL_TYPES.get(gltype, hex(gltype)), size)
    for name, (gltype, size) in seen.items():
        assert name in spec, f"active uniform {name} is not in terrain.uniforms.json"
        assert gltype == spec[name]["type"], f"{name}: program {gltype}, map {spec[name]['type']}"
        assert size == spec[name].get("count", 1), f"{name}: array size {size}"
    # Every uniform of the map is used by the program (an unused one would be
    # optimised away and silently ignored when set).
    assert set(spec) == set(seen), f"in the map but not active: {sorted(set(spec) - set(seen))}"


def test_attributes_match_the_uniform_map(compiled: dict) -> None:
    spec = json.loads((SHADERS_DIR / "terrain.uniforms.json").read_text())["attributes"]
    seen = {name: GL_TYPES.get(t, hex(t)) for name, t, _ in compiled["attributes"]}
    assert seen == {k: v["type"] for k, v in spec.items()}


def test_a_glsl_error_is_reported(chromium: str, tmp_path: Path) -> None:
    # The harness itself must be able to fail: a broken fragment stage does not link.
    vertex, fragment = load_program()
    broken = fragment.replace("o_color = vec4(", "o_color = vec3(", 1)
    result = compile_in_chromium(chromium, vertex, broken)
    assert not result["linked"]
    assert result["fragmentLog"]
