"""The ``#include <name>`` resolver of the terrain program (contract 5).

Twin of ``web/src/core/shaderInclude.ts``; the same rules: an include line is
replaced by ``chunks/<name>.glsl`` resolved recursively, a chunk included
before is replaced by a comment (so two chunks may share a third), and a
missing chunk, a cycle or a malformed include line raises
:class:`ShaderIncludeError` naming the include chain.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from isohypse.errors import IsohypseError
from isohypse.resources import data_dir

#: Folder of the shared GLSL sources (``shaders/``: package data or the checkout).
SHADERS_DIR = data_dir("shaders")

_INCLUDE = re.compile(r"^[ \t]*#[ \t]*include[ \t]*<([A-Za-z0-9_\-/]+)>[ \t]*$")
_ANY_INCLUDE = re.compile(r"^[ \t]*#[ \t]*include\b")

ChunkLoader = Callable[[str], "str | None"]


class ShaderIncludeError(IsohypseError):
    """A missing chunk, an include cycle or a malformed ``#include`` line."""


def resolve_includes(source: str, load: ChunkLoader, origin: str = "<source>") -> str:
    """Resolve every ``#include`` of a shader source.

    Parameters
    ----------
    source : str
        Program source (one stage).
    load : callable
        ``load(name)`` returns the text of ``chunks/<name>.glsl`` or ``None``.
    origin : str
        Name of ``source`` for error messages.

    Returns
    -------
    str
        The source with every include expanded.

    Raises
    ------
    ShaderIncludeError
        On a missing chunk, a cycle or a malformed include line.
    """
    done: set[str] = set()

    def expand(text: str, chain: list[str]) -> str:
        out: list[str] = []
        for line in text.split("\n"):
            if not _ANY_INCLUDE.match(line):
                out.append(line)
                continue
            m = _INCLUDE.match(line.rstrip("\r"))
            if m is None:
                raise ShaderIncludeError(
                    f"{' -> '.join(chain)}: malformed include line '{line.strip()}'"
                )
            name = m.group(1)
            if name in chain:
                raise ShaderIncludeError(f"include cycle: {' -> '.join([*chain, name])}")
            if name in done:
                out.append(f"// #include <{name}> (already included)")
                continue
            chunk = load(name)
            if chunk is None:
                raise ShaderIncludeError(f"{' -> '.join(chain)}: missing chunk '{name}'")
            body = expand(chunk[:-1] if chunk.endswith("\n") else chunk, [*chain, name])
            done.add(name)
            out.append(body)
        return "\n".join(out)

    return expand(source, [origin])


def directory_loader(chunks_dir: Path) -> ChunkLoader:
    """A loader reading ``<chunks_dir>/<name>.glsl`` (``None`` when absent).

    Names cannot leave the folder: the include syntax has no ``.``, and the
    resolved path is checked as well, for callers that pass other names.
    """
    root = chunks_dir.resolve()

    def load(name: str) -> str | None:
        path = (root / f"{name}.glsl").resolve()
        if root not in path.parents or not path.is_file():
            return None
        return path.read_text(encoding="utf-8")

    return load


def with_version(source: str, version_line: str) -> str:
    """Replace the ``#version`` line, the only line a renderer may change.

    Raises
    ------
    ShaderIncludeError
        If the source does not start with ``#version``.
    """
    lines = source.split("\n")
    if not lines or not lines[0].startswith("#version"):
        raise ShaderIncludeError("source does not start with #version")
    lines[0] = version_line
    return "\n".join(lines)


def load_program(shaders_dir: Path = SHADERS_DIR, version_line: str | None = None) -> tuple[str, str]:
    """The terrain program's two stages with includes resolved.

    Parameters
    ----------
    shaders_dir : Path
        Folder holding ``terrain.vert.glsl``, ``terrain.frag.glsl`` and ``chunks/``.
    version_line : str, optional
        Replacement ``#version`` line (e.g. ``"#version 330"``), else kept.

    Returns
    -------
    (str, str)
        Vertex and fragment source.
    """
    load = directory_loader(shaders_dir / "chunks")
    stages = []
    for name in ("terrain.vert.glsl", "terrain.frag.glsl"):
        text = resolve_includes((shaders_dir / name).read_text(encoding="utf-8"), load, name)
        stages.append(with_version(text, version_line) if version_line else text)
    return stages[0], stages[1]
