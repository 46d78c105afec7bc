"""``schema/annotations.json``: kinds, limits, categories and colours of marks.

The file is shared with the viewer and both renderers (docs/collaboration.md);
this module is its only reader on the server.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from isohypse.resources import data_dir

SCHEMA_PATH = data_dir("schema") / "annotations.json"


@dataclass(frozen=True)
class Facts:
    """The parsed facts.

    Attributes
    ----------
    kinds : tuple of str
        ``point``, ``polyline``, ``polygon``.
    min_vertices : dict of str to int
        Fewest vertices per kind.
    max_vertices : int
        Most vertices of any mark.
    limits : dict of str to int
        Character limits (``title``, ``note``, ``reply``, ``viewName``,
        ``label``, ``user``) and ``importBytes``.
    default_category : str
    colours : dict of str to str
        Category id to ``#rrggbb``, in the file's order.
    style : dict
        Drawing facts for the renderers, as in the file.
    raw : dict
        The whole document.
    """

    kinds: tuple[str, ...]
    min_vertices: dict[str, int]
    max_vertices: int
    limits: dict[str, int]
    default_category: str
    colours: dict[str, str]
    style: dict[str, Any]
    raw: dict[str, Any]

    def limit(self, name: str) -> int:
        return int(self.limits[name])


@lru_cache(maxsize=4)
def load_facts(path: Path = SCHEMA_PATH) -> Facts:
    """Read and check ``schema/annotations.json`` (cached: the file ships with the code)."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    colours = {str(c["id"]): str(c["colour"]) for c in doc["categories"]}
    facts = Facts(
        kinds=tuple(doc["kinds"]),
        min_vertices={str(k): int(v) for k, v in doc["minVertices"].items()},
        max_vertices=int(doc["maxVertices"]),
        limits={str(k): int(v) for k, v in doc["limits"].items()},
        default_category=str(doc["defaultCategory"]),
        colours=colours,
        style=dict(doc.get("style", {})),
        raw=doc,
    )
    if facts.default_category not in colours or set(facts.min_vertices) != set(facts.kinds):
        raise ValueError(f"{path}: defaultCategory or minVertices do not match the lists")
    return facts
