"""GLB layout traps (lessons.md): BIN chunk is buffers[0], fallback buffer, bitstream headers."""

from __future__ import annotations

import json
import struct

import numpy as np
from scipy.spatial import Delaunay

from isohypse.tiling import TilingOptions
from isohypse.tiling.encode import encode_tile
from isohypse.tiling.quantise import make_grid


def parse(glb: bytes) -> tuple[dict, bytes]:  # type: ignore[type-arg]
    magic, version, length = struct.unpack_from("<4sII", glb, 0)
    assert magic == b"glTF" and version == 2 and length == len(glb)
    jlen, jtype = struct.unpack_from("<I4s", glb, 12)
    assert jtype == b"JSON" and jlen % 4 == 0
    doc = json.loads(glb[20 : 20 + jlen])
    blen, btype = struct.unpack_from("<I4s", glb, 20 + jlen)
    assert btype == b"BIN\0" and blen % 4 == 0
    return doc, glb[28 + jlen : 28 + jlen + blen]


def tile(n: int = 2000, fields: int = 1) -> tuple[dict, bytes]:  # type: ignore[type-arg]
    rng = np.random.default_rng(5)
    xy = rng.uniform(0, 1000, (n, 2)) + [780000, 3260000]
    v = np.column_stack([xy, rng.normal(0, 2, n)])
    f = Delaunay(xy - xy.min(axis=0)).simplices.astype(np.int64)
    o = TilingOptions()
    grid = make_grid(v, o.horizontal_step, o.vertical_step)
    fq = [rng.integers(0, 65536, n).astype(np.uint16) for _ in range(fields)]
    enc = encode_tile(grid.quantise(v), f, grid, fq, [(2.0, 1.0)] * fields, {"level": 0, "x": 0, "y": 0, "geometricError": 0.5})
    return parse(enc.glb)


def test_buffers_views_and_headers() -> None:
    doc, bin_chunk = tile()
    assert doc["buffers"][0] == {"byteLength": len(bin_chunk)}
    fb = doc["buffers"][1]
    assert fb["extensions"]["EXT_meshopt_compression"]["fallback"] is True and "uri" not in fb
    assert set(doc["extensionsRequired"]) == {"EXT_meshopt_compression", "KHR_mesh_quantization"}
    modes = []
    for bv in doc["bufferViews"]:
        ext = bv["extensions"]["EXT_meshopt_compression"]
        assert bv["buffer"] == 1 and ext["buffer"] == 0
        assert bv["byteOffset"] + bv["byteLength"] <= fb["byteLength"]
        assert ext["byteOffset"] % 4 == 0 and ext["byteOffset"] + ext["byteLength"] <= len(bin_chunk)
        head = bin_chunk[ext["byteOffset"]]
        # EXT_meshopt_compression: attribute bitstream v0 (0xa0), triangle codec 0xe1.
        assert head == (0xA0 if ext["mode"] == "ATTRIBUTES" else 0xE1)
        assert bv["byteLength"] == ext["count"] * ext["byteStride"]
        modes.append(ext["mode"])
    assert modes == ["ATTRIBUTES", "ATTRIBUTES", "TRIANGLES"]
    prim = doc["meshes"][0]["primitives"][0]
    assert set(prim["attributes"]) == {"POSITION", "_F0"}
    pos = doc["accessors"][prim["attributes"]["POSITION"]]
    assert pos["componentType"] == 5123 and pos["normalized"] is True
    assert all(0 <= a <= b <= 65535 for a, b in zip(pos["min"], pos["max"], strict=True))
    node = doc["nodes"][0]
    assert node["extras"]["isohypse"]["fields"] == [[2.0, 1.0]]
    assert node["extras"]["isohypse"]["geometricError"] == 0.5
    assert all(s > 0 for s in node["scale"])
