"""OBJ, GLB and glTF through trimesh, from an in-memory buffer with no resolver.

An OBJ ``mtllib`` or a glTF buffer outside the file can never make trimesh
read another file: external glTF URIs are refused before trimesh sees the
file, and materials are never loaded.
"""

from __future__ import annotations

import io
import json
import logging
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..surface import Surface
from ._base import default_name, finish


def _check_gltf_json(doc: Any) -> None:
    if not isinstance(doc, dict):
        raise InputError("glTF JSON is not an object")
    for kind in ("buffers", "images"):
        for item in doc.get(kind, []) or []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if uri is not None and not str(uri).startswith("data:"):
                raise InputError(
                    f"glTF refers to an external file {str(uri)[:60]!r}; only self-contained "
                    ".glb or embedded data: URIs are read"
                )


def read_trimesh(
    path: Path, *, fmt: str, elevation_up: bool = False, name: str | None = None
) -> Surface:
    """Read OBJ, GLB or glTF through trimesh, never touching other files."""
    import trimesh

    with open(path, "rb") as fh:
        data = fh.read()
    meta: dict[str, Any] = {}
    if fmt == "glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise InputError("GLB file lacks the 'glTF' magic")
        length, clen, ctype = struct.unpack_from("<III", data, 8)
        if length > len(data) or 20 + clen > len(data) or ctype != 0x4E4F534A:
            raise InputError("GLB truncated or its JSON chunk is malformed")
        try:
            _check_gltf_json(json.loads(data[20 : 20 + clen]))
        except (ValueError, UnicodeDecodeError):
            raise InputError("GLB JSON chunk is not valid JSON") from None
    elif fmt == "gltf":
        try:
            _check_gltf_json(json.loads(data))
        except (ValueError, UnicodeDecodeError):
            raise InputError("glTF file is not valid JSON") from None
    elif fmt == "obj" and (b"mtllib" in data):
        meta["ignored"] = "mtllib (materials are not read; no other file is opened)"
    log = logging.getLogger("trimesh")
    level = log.level
    try:
        # trimesh logs what it skips (materials it may not open); the reader
        # reports in its own one-line errors and meta instead.
        log.setLevel(logging.CRITICAL)
        loaded = trimesh.load(
            io.BytesIO(data), file_type=fmt, process=False, resolver=None, skip_materials=True
        )
    except InputError:
        raise
    except Exception as exc:  # trimesh raises many kinds; all mean "malformed"
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot read {fmt.upper()}: {text[:160]}") from None
    finally:
        log.setLevel(level)
    if isinstance(loaded, trimesh.Scene):
        meshes = (
            [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)] if loaded.geometry else []
        )
        if not meshes:
            raise InputError(f"{fmt.upper()} holds no triangle mesh (zero faces)")
        mesh = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
        meta["meshes"] = len(meshes)
    elif isinstance(loaded, trimesh.Trimesh):
        mesh = loaded
    else:
        raise InputError(f"{fmt.upper()} holds no triangle mesh (zero faces)")
    assert isinstance(mesh, trimesh.Trimesh)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    if fmt in ("glb", "gltf"):
        # glTF is y-up: (x, y, z) -> (x, -z, y) puts the elevation on z.
        vertices = np.column_stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]])
        meta["up_axis"] = "y (glTF), turned to z"
    return finish(vertices, faces, name=name or default_name(path), fmt=fmt, meta=meta)


def read_obj(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """OBJ (polygons triangulated; ``mtllib`` ignored)."""
    return read_trimesh(path, fmt="obj", name=name)


def read_glb(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Binary glTF; external buffers refused; y-up turned to z-up."""
    return read_trimesh(path, fmt="glb", name=name)


def read_gltf(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """JSON glTF with embedded ``data:`` buffers only."""
    return read_trimesh(path, fmt="gltf", name=name)
