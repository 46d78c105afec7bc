"""Static checks of the GLSL in shaders/: WebGL2 only, naming conventions."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from isohypse.shading.includes import SHADERS_DIR

FILES = sorted(SHADERS_DIR.rglob("*.glsl"))

WEBGL1 = {
    r"\bgl_FragColor\b": "gl_FragColor (use an out variable)",
    r"\bgl_FragData\b": "gl_FragData",
    r"\btexture2D\b": "texture2D (use texture)",
    r"\btextureCube\b": "textureCube",
    r"^\s*attribute\b": "attribute (use in)",
    r"^\s*varying\b": "varying (use in/out)",
    r"\bGL_OES_\w+": "a GL_OES extension",
    r"\bGL_EXT_\w+": "a GL_EXT extension",
    r"#\s*extension\b": "an #extension directive",
}


def strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def test_there_are_shaders() -> None:
    names = {p.relative_to(SHADERS_DIR).as_posix() for p in FILES}
    assert {"terrain.vert.glsl", "terrain.frag.glsl"} <= names
    assert any(n.startswith("chunks/") for n in names)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_no_webgl1_leftovers(path: Path) -> None:
    code = strip_comments(path.read_text())
    for pattern, what in WEBGL1.items():
        m = re.search(pattern, code, flags=re.M)
        assert m is None, f"{path.name}: {what}"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_naming(path: Path) -> None:
    code = strip_comments(path.read_text())
    stage = "vert" if path.name.endswith(".vert.glsl") else "frag"
    for m in re.finditer(r"^\s*uniform\s+(?:(?:lowp|mediump|highp)\s+)?\w+\s+(\w+)", code, flags=re.M):
        assert m.group(1).startswith("u_"), f"{path.name}: uniform {m.group(1)} lacks u_"
    for m in re.finditer(r"^\s*(in|out)\s+(?:(?:flat|smooth)\s+)?(?:(?:lowp|mediump|highp)\s+)?\w+\s+(\w+)\s*;", code, flags=re.M):
        qualifier, name = m.groups()
        if stage == "vert":
            want = "a_" if qualifier == "in" else "v_"
        else:
            want = "v_" if qualifier == "in" else "o_"
        assert name.startswith(want), f"{path.name}: {qualifier} {name} should start with {want}"


def test_only_the_stages_have_a_version_line_and_it_is_webgl2() -> None:
    for path in FILES:
        first = path.read_text().split("\n", 1)[0]
        if path.parent.name == "chunks":
            assert "#version" not in path.read_text(), path.name
        else:
            assert first == "#version 300 es", path.name


def test_the_naming_check_can_fail() -> None:
    bad = "uniform float scale;\nattribute vec3 position;\nvoid main() { gl_FragColor = texture2D(t, uv); }"
    code = strip_comments(bad)
    assert re.search(r"^\s*uniform\s+\w+\s+(?!u_)\w+", code, flags=re.M)
    assert sum(bool(re.search(p, code, flags=re.M)) for p in WEBGL1) == 3


def test_every_uniform_declared_is_in_the_map() -> None:
    spec = json.loads((SHADERS_DIR / "terrain.uniforms.json").read_text())["uniforms"]
    declared = set()
    for path in FILES:
        declared |= set(re.findall(r"^\s*uniform\s+\w+\s+(u_\w+)", strip_comments(path.read_text()), flags=re.M))
    assert declared == set(spec)
