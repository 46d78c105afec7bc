"""The include resolver on the real shaders and on the shared fixtures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from isohypse.shading.includes import (
    SHADERS_DIR,
    ShaderIncludeError,
    directory_loader,
    load_program,
    resolve_includes,
    with_version,
)

FIXTURES = Path(__file__).parent / "vectors" / "includes"
CASES = json.loads((FIXTURES / "cases.json").read_text())["cases"]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c["name"])
def test_fixture(case: dict[str, Any]) -> None:
    folder = FIXTURES / case["name"]
    source = (folder / "main.glsl").read_text()
    load = directory_loader(folder / "chunks")
    if case["expect"] == "ok":
        assert resolve_includes(source, load, "main.glsl") == (folder / "expected.glsl").read_text()
    else:
        with pytest.raises(ShaderIncludeError) as info:
            resolve_includes(source, load, "main.glsl")
        for part in case["message"]:
            assert part in str(info.value)


def test_real_program_has_no_include_left_and_keeps_its_version() -> None:
    vertex, fragment = load_program()
    for text in (vertex, fragment):
        assert "#include" not in text
        assert text.startswith("#version 300 es\n")
    # Every chunk is used by the fragment stage exactly once.
    for chunk in (SHADERS_DIR / "chunks").glob("*.glsl"):
        first = chunk.read_text().splitlines()[0]
        assert fragment.count(first) == 1, chunk.name


def test_only_the_version_line_may_change() -> None:
    vertex, _ = load_program()
    v330, _ = load_program(version_line="#version 330 core")
    assert v330.split("\n")[0] == "#version 330 core"
    assert v330.split("\n")[1:] == vertex.split("\n")[1:]
    with pytest.raises(ShaderIncludeError):
        with_version("void main() {}", "#version 330")


def test_loader_stays_in_its_folder(tmp_path: Path) -> None:
    (tmp_path / "secret.glsl").write_text("float secret;")
    (tmp_path / "chunks").mkdir()
    load = directory_loader(tmp_path / "chunks")
    assert load("../secret") is None
    # The include syntax itself has no '.', so such a name never reaches a loader.
    with pytest.raises(ShaderIncludeError, match="malformed include"):
        resolve_includes("#include <../secret>", load)
