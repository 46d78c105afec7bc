"""Checks every tileset of the test suite must pass: the official 3D Tiles 1.1
JSON schemas (Draft 2020-12, read in place from ../shared/data/3d-tiles-1.1-schema)
and the rules a schema cannot state.

Rules (3D Tiles 1.1, sections "Geometric error" and "Bounding volumes"):
geometric error never grows from parent to child; a child's volume lies
inside its parent's; decoded content lies inside its tile's volume.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from jsonschema import Draft202012Validator
from referencing import Registry, Resource

SCHEMA_DIR = Path(
    os.environ.get("ISOHYPSE_3DTILES_SCHEMA", Path(__file__).resolve().parents[2] / "shared" / "data" / "3d-tiles-1.1-schema")
)
# JSON boxes round to ~1e-12 relative; content decodes within float32 of its grid
SLACK = 1e-3


@lru_cache(maxsize=1)
def validator() -> Draft202012Validator:
    """A Draft 2020-12 validator of ``tileset.schema.json`` with every schema file registered by its path."""
    resources = []
    for p in SCHEMA_DIR.rglob("*.schema.json"):
        doc = json.loads(p.read_text("utf-8"))
        res = Resource.from_contents(doc)
        rel = p.relative_to(SCHEMA_DIR).as_posix()
        resources.append((rel, res))
        if "$id" in doc:
            resources.append((doc["$id"], res))
    registry: Registry[Any] = Registry().with_resources(resources)
    root = json.loads((SCHEMA_DIR / "tileset.schema.json").read_text("utf-8"))
    return Draft202012Validator(root, registry=registry)


def schema_errors(doc: dict[str, Any]) -> list[str]:
    """Messages of every schema violation of a tileset document (empty when valid)."""
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}"[:300] for e in validator().iter_errors(doc)]


def _corners(box: list[float]) -> np.ndarray:
    c = np.asarray(box[:3], dtype=np.float64)
    a = np.asarray(box[3:], dtype=np.float64).reshape(3, 3)
    s = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    out: np.ndarray = c + s @ a
    return out


def inside_box(points: np.ndarray, box: list[float], slack: float = SLACK) -> bool:
    """Whether (n, 3) points lie in an oriented ``box`` (centre, three half-axes), give or take ``slack`` metres."""
    c = np.asarray(box[:3], dtype=np.float64)
    a = np.asarray(box[3:], dtype=np.float64).reshape(3, 3)
    d = np.asarray(points, dtype=np.float64) - c
    for k in range(3):
        length = float(np.linalg.norm(a[k]))
        if length == 0:
            if np.abs(d @ np.zeros(3)).max(initial=0) > slack:
                return False
            continue
        if (np.abs(d @ (a[k] / length)) - length).max(initial=-1) > slack:
            return False
    return True


def rule_errors(doc: dict[str, Any]) -> list[str]:
    """The tree rules: errors never grow, children inside parents (boxes in one frame: only the root transforms)."""
    out: list[str] = []

    def walk(t: dict[str, Any], path: str) -> None:
        box = t["boundingVolume"].get("box")
        for i, ch in enumerate(t.get("children", [])):
            p = f"{path}/{i}"
            if "transform" in ch:
                out.append(f"{p}: only the root may transform (rules check one frame)")
            if ch["geometricError"] > t["geometricError"]:
                out.append(f"{p}: geometricError {ch['geometricError']} > parent's {t['geometricError']}")
            cb = ch["boundingVolume"].get("box")
            if box is not None and cb is not None and not inside_box(_corners(cb), box):
                out.append(f"{p}: bounding box not inside the parent's")
            walk(ch, p)

    if doc["root"]["geometricError"] > doc["geometricError"]:
        out.append("root geometricError exceeds the tileset's")
    walk(doc["root"], "root")
    return out


def content_errors(folder: Path, doc: dict[str, Any]) -> list[str]:
    """Decoded content of every tile inside its tile's bounding box (the standard frame: F or projected)."""
    from isohypse.render.glb import read_glb

    out: list[str] = []

    def walk(t: dict[str, Any]) -> None:
        uri = (t.get("content") or {}).get("uri")
        if uri:
            g = read_glb((folder / uri).read_bytes())
            if not inside_box(g.positions_local(), t["boundingVolume"]["box"]):
                out.append(f"{uri}: content outside its bounding box")
        for ch in t.get("children", []):
            walk(ch)

    walk(doc["root"])
    return out


def check_tileset(folder: Path, geometry: bool = True) -> list[str]:
    """Everything above for the tileset in ``folder``; empty when it passes."""
    doc = json.loads((folder / "tileset.json").read_text("utf-8"))
    errs = schema_errors(doc) + rule_errors(doc)
    if geometry:
        errs += content_errors(folder, doc)
    return errs
