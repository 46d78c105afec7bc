"""GLB container for one tile: one mesh, one primitive, meshopt-compressed views.

Layout (lessons.md): ``buffers[0]`` is the GLB BIN chunk and holds only the
compressed bytes; ``buffers[1]`` is the uncompressed fallback buffer with a
``byteLength`` but no data (``EXT_meshopt_compression.fallback``), which the
plain bufferViews point into. Every bufferView carries the extension object
pointing back at buffer 0.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from typing import Any

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
BYTE = 5120
SHORT = 5122
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
FLOAT = 5126


def _pad4(n: int) -> int:
    return (n + 3) & ~3


@dataclass
class View:
    """One compressed bufferView.

    Attributes
    ----------
    data : bytes
        The meshopt bitstream.
    count : int
        Elements (vertices, or indices for TRIANGLES).
    stride : int
        Bytes per element once decoded.
    mode : str
        ``"ATTRIBUTES"`` or ``"TRIANGLES"``.
    filter : str
        ``"NONE"``, ``"OCTAHEDRAL"`` or ``"EXPONENTIAL"``.
    """

    data: bytes
    count: int
    stride: int
    mode: str
    filter: str = "NONE"


@dataclass
class Accessor:
    """An accessor on one :class:`View` (index into the tile's view list)."""

    view: int
    component_type: int
    type: str
    count: int
    normalized: bool = False
    min: list[float] | None = None
    max: list[float] | None = None


@dataclass
class TileGltf:
    """What a tile's GLB holds, before serialising."""

    views: list[View]
    attributes: dict[str, Accessor]
    indices: Accessor
    translation: list[float]
    scale: list[float]
    node_extras: dict[str, Any]
    extensions: list[str] = field(default_factory=list)


def glb_bytes(tile: TileGltf) -> bytes:
    """Serialise a tile to a GLB (glTF 2.0 binary)."""
    bin_parts: list[bytes] = []
    bin_len = 0
    fallback_len = 0
    views_json = []
    for v in tile.views:
        raw_len = v.count * v.stride
        ext: dict[str, Any] = {
            "buffer": 0,
            "byteOffset": bin_len,
            "byteLength": len(v.data),
            "byteStride": v.stride,
            "count": v.count,
            "mode": v.mode,
        }
        if v.filter != "NONE":
            ext["filter"] = v.filter
        bv: dict[str, Any] = {
            "buffer": 1,
            "byteOffset": fallback_len,
            "byteLength": raw_len,
            "extensions": {"EXT_meshopt_compression": ext},
        }
        if v.mode == "ATTRIBUTES":
            bv["byteStride"] = v.stride
            bv["target"] = ARRAY_BUFFER
        else:
            bv["target"] = ELEMENT_ARRAY_BUFFER
        views_json.append(bv)
        pad = _pad4(len(v.data)) - len(v.data)
        bin_parts.append(v.data + b"\0" * pad)
        bin_len += len(v.data) + pad
        fallback_len += _pad4(raw_len)

    accessors = []

    def add(a: Accessor) -> int:
        d: dict[str, Any] = {
            "bufferView": a.view,
            "componentType": a.component_type,
            "count": a.count,
            "type": a.type,
        }
        if a.normalized:
            d["normalized"] = True
        if a.min is not None:
            d["min"] = a.min
            d["max"] = a.max
        accessors.append(d)
        return len(accessors) - 1

    attributes = {name: add(a) for name, a in tile.attributes.items()}
    indices = add(tile.indices)
    extensions = ["EXT_meshopt_compression", *tile.extensions]
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "isohypse"},
        "extensionsUsed": extensions,
        "extensionsRequired": extensions,
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {
                "mesh": 0,
                "translation": tile.translation,
                "scale": tile.scale,
                "extras": tile.node_extras,
            }
        ],
        "meshes": [{"primitives": [{"attributes": attributes, "indices": indices, "mode": 4}]}],
        "accessors": accessors,
        "bufferViews": views_json,
        "buffers": [
            {"byteLength": bin_len},
            {"byteLength": fallback_len, "extensions": {"EXT_meshopt_compression": {"fallback": True}}},
        ],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (_pad4(len(js)) - len(js))
    body = b"".join(bin_parts)
    total = 12 + 8 + len(js) + 8 + len(body)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(js), b"JSON"),
            js,
            struct.pack("<I4s", len(body), b"BIN\0"),
            body,
        ]
    )
