"""A stitched mesh as one plain glTF 2.0 binary: float32 positions, uint32 indices, one buffer.

No extension is used or required (no meshopt, no quantisation), so any
glTF reader takes it: QGIS's tinygltf, py3dtiles, Blender, trimesh.
glTF allows no float64 positions, so the vertices are float32 offsets from
the mesh's centre, which the node's translation (float64 in JSON) adds
back: across 100 km that rounds a position by at most 4 mm. glTF is y up:
projected (x, y, z) is glTF (x, z, -y); ``asset.extras.isohypse`` says so
with the CRS.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from .mesh import StitchedMesh
from .writing import describe_frame, write_atomically

FLOAT, UINT = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def _pad(data: bytes, fill: bytes = b"\0") -> bytes:
    return data + fill * (-len(data) % 4)


def encode(mesh: StitchedMesh) -> bytes:
    """The GLB bytes of ``mesh`` (glTF 2.0, no extensions).

    Parameters
    ----------
    mesh : StitchedMesh

    Returns
    -------
    bytes
        Positions (n, 3) float32 relative to the node translation, glTF
        axes; indices (3m,) uint32; one float32 ``_<FIELD>`` attribute per
        field.
    """
    p = mesh.positions
    centre = (p.min(axis=0) + p.max(axis=0)) / 2.0
    local = p - centre
    gl = np.stack([local[:, 0], local[:, 2], -local[:, 1]], axis=1).astype("<f4")
    translation = [float(centre[0]), float(centre[2]), float(-centre[1])]
    blobs: list[bytes] = []
    views: list[dict[str, Any]] = []
    accessors: list[dict[str, Any]] = []

    def add(data: np.ndarray, target: int, acc: dict[str, Any]) -> int:
        offset = sum(len(b) for b in blobs)
        raw = _pad(np.ascontiguousarray(data).tobytes())
        blobs.append(raw)
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": data.nbytes, "target": target})
        accessors.append({"bufferView": len(views) - 1, **acc})
        return len(accessors) - 1

    attributes = {"POSITION": add(gl, ARRAY_BUFFER, {
        "componentType": FLOAT, "count": len(gl), "type": "VEC3",
        "min": [float(v) for v in gl.min(axis=0)], "max": [float(v) for v in gl.max(axis=0)],
    })}
    for name, values in mesh.fields.items():
        key = "_" + "".join(c if c.isalnum() else "_" for c in name.upper())
        attributes[key] = add(values.astype("<f4"), ARRAY_BUFFER,
                              {"componentType": FLOAT, "count": len(values), "type": "SCALAR"})
    indices = add(mesh.faces.astype("<u4").reshape(-1), ELEMENT_ARRAY_BUFFER,
                  {"componentType": UINT, "count": int(mesh.faces.size), "type": "SCALAR"})
    binary = b"".join(blobs)
    doc = {
        "asset": {"version": "2.0", "generator": "isohypse export",
                  "extras": {"isohypse": {**describe_frame(mesh), "axes": "glTF y up: (x, y, z) projected = (x, -z, y) glTF"}}},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": mesh.name, "translation": translation}],
        "meshes": [{"name": mesh.name, "primitives": [{"attributes": attributes, "indices": indices, "mode": 4}]}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    js = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    total = 12 + 8 + len(js) + 8 + len(binary)
    return b"".join([
        struct.pack("<III", 0x46546C67, 2, total),
        struct.pack("<II", len(js), 0x4E4F534A), js,
        struct.pack("<II", len(binary), 0x004E4942), binary,
    ])


def write(mesh: StitchedMesh, out: Path) -> None:
    """Write ``mesh`` as ``out`` (a ``.glb``), atomically."""
    data = encode(mesh)
    write_atomically(out, lambda fh: fh.write(data))
