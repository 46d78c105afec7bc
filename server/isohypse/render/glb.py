"""Reading one tile's GLB: glTF 2.0 binary, EXT_meshopt_compression, KHR_mesh_quantization.

A tile of contract 3 holds one mesh with one indexed triangle primitive.
:func:`read_glb` returns the attributes *as stored* (what the shader's
``a_position`` receives in the browser, after GL normalisation) plus what is
needed to dequantise them in float64 on the CPU.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from .meshopt import decode_gltf_buffer
from .normals import MAX_SLOPE

GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

# componentType -> numpy dtype
COMPONENT: dict[int, np.dtype[Any]] = {
    5120: np.dtype(np.int8),
    5121: np.dtype(np.uint8),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
NCOMP: dict[str, int] = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


@dataclass
class Accessor:
    """One decoded accessor.

    Attributes
    ----------
    values : (count, ncomp) array of the stored component type
    normalized : bool
        Whether GL maps the integers to [0, 1] (unsigned) or [-1, 1] (signed).
    """

    values: npt.NDArray[Any]
    normalized: bool

    def as_float(self) -> npt.NDArray[np.float64]:
        """Values as the shader sees them, in float64 ((count, ncomp))."""
        v = self.values
        if not self.normalized or v.dtype.kind == "f":
            return v.astype(np.float64)
        info = np.iinfo(v.dtype)
        if v.dtype.kind == "u":
            return v.astype(np.float64) / info.max
        # glTF / GL ES 3: signed normalized is max(c / (2^(b-1) - 1), -1)
        return np.maximum(v.astype(np.float64) / info.max, -1.0)


@dataclass
class GlbTile:
    """A tile mesh as stored, with its node's dequantisation.

    Attributes
    ----------
    position : Accessor
        ``POSITION``, (n, 3).
    indices : (m, 3) uint32
    fields : list of Accessor
        ``_F0``, ``_F1``, ... each (n, 1).
    normal : Accessor or None
        ``NORMAL`` (n, 3) as stored (in the space of the stored positions).
    slope : Accessor or None
        ``_SLOPE`` (n, 1) as stored.
    height : Accessor or None
        ``_H`` (n, 1) as stored: elevation of a georeferenced tile, whose
        ``POSITION`` is in the earth-centred frame (``hScale``, ``hOffset``
        then apply to it).
    translation, scale : (3,) float64
        The node's TRS (glTF frame, y up); rotation must be identity.
    extras : dict
        The node's ``extras.isohypse``.
    """

    position: Accessor
    indices: npt.NDArray[np.uint32]
    fields: list[Accessor] = field(default_factory=list)
    translation: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    scale: npt.NDArray[np.float64] = field(default_factory=lambda: np.ones(3))
    extras: dict[str, Any] = field(default_factory=dict)
    normal: Accessor | None = None
    slope: Accessor | None = None
    height: Accessor | None = None

    def positions_gltf(self) -> npt.NDArray[np.float64]:
        """Dequantised positions in the glTF frame of the tile (node TRS applied), (n, 3)."""
        return self.position.as_float() * self.scale + self.translation

    def positions_local(self) -> npt.NDArray[np.float64]:
        """Dequantised positions in the tileset frame (z up), before the tile transform, (n, 3).

        glTF (x, y, z) is tileset (X, Z, -Y), so X = x, Y = -z, Z = y.
        """
        g = self.positions_gltf()
        return np.stack([g[:, 0], -g[:, 2], g[:, 1]], axis=1)

    def stored_normals(self) -> npt.NDArray[np.float32] | None:
        """The stored ``NORMAL`` as unit normals in the tileset frame (z up), (n, 3), or None.

        glTF applies the node's scale ``S`` to normals through the inverse
        transpose: the true normal is ``normalize(NORMAL / S)`` in glTF axes.
        """
        if self.normal is None:
            return None
        g = self.normal.as_float() / self.scale
        length = np.linalg.norm(g, axis=1)
        ok = length > 0
        g[ok] /= length[ok, None]
        g[~ok] = (0.0, 1.0, 0.0)
        return np.stack([g[:, 0], -g[:, 2], g[:, 1]], axis=1).astype(np.float32)

    def stored_slopes(self) -> npt.NDArray[np.float32] | None:
        """The stored ``_SLOPE`` as rise over run, (n,), or None (absent, or no usable ``slopeAngle`` affine)."""
        aff = self.extras.get("slopeAngle")
        if self.slope is None or not isinstance(aff, list) or len(aff) != 2:
            return None
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in aff):
            return None
        angle = np.clip(float(aff[0]) * self.slope.as_float()[:, 0] + float(aff[1]), 0.0, np.pi / 2)
        return np.minimum(np.tan(angle), MAX_SLOPE).astype(np.float32)


def _parse_container(data: bytes) -> tuple[dict[str, Any], memoryview]:
    if len(data) < 20:
        raise InputError("glb: file too short")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC or version != 2:
        raise InputError("glb: not a glTF 2.0 binary")
    if length > len(data):
        raise InputError("glb: truncated")
    pos = 12
    doc: dict[str, Any] | None = None
    binary = memoryview(b"")
    mv = memoryview(data)
    while pos + 8 <= length:
        clen, ctype = struct.unpack_from("<II", data, pos)
        pos += 8
        if pos + clen > length:
            raise InputError("glb: chunk runs past the end")
        if ctype == CHUNK_JSON:
            try:
                doc = json.loads(bytes(mv[pos : pos + clen]).decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise InputError(f"glb: bad JSON chunk ({exc})") from None
        elif ctype == CHUNK_BIN:
            binary = mv[pos : pos + clen]
        pos += clen
    if not isinstance(doc, dict):
        raise InputError("glb: no JSON chunk")
    return doc, binary


class _Reader:
    def __init__(self, doc: dict[str, Any], binary: memoryview) -> None:
        self.doc = doc
        self.binary = binary
        self._views: dict[int, memoryview] = {}

    def _buffer(self, index: int) -> memoryview:
        buffers = self.doc.get("buffers", [])
        if not 0 <= index < len(buffers):
            raise InputError(f"glb: buffer {index} does not exist")
        if index != 0 or "uri" in buffers[0]:
            raise InputError("glb: only the binary chunk (buffer 0) can hold data")
        return self.binary

    def view(self, index: int) -> memoryview:
        """The bytes of a bufferView, decompressed when meshopt-compressed."""
        if index in self._views:
            return self._views[index]
        views = self.doc.get("bufferViews", [])
        if not 0 <= index < len(views):
            raise InputError(f"glb: bufferView {index} does not exist")
        bv = views[index]
        ext = bv.get("extensions", {}).get("EXT_meshopt_compression")
        if ext is not None:
            src = self._slice(self._buffer(int(ext["buffer"])), ext.get("byteOffset", 0), ext["byteLength"])
            out = decode_gltf_buffer(
                src, int(ext["count"]), int(ext["byteStride"]), str(ext.get("mode", "ATTRIBUTES")),
                str(ext.get("filter", "NONE")),
            )
            if out.size < int(bv["byteLength"]):
                raise InputError("glb: meshopt view decodes to fewer bytes than the bufferView holds")
            data = memoryview(out.tobytes())[: int(bv["byteLength"])]
        else:
            data = self._slice(self._buffer(int(bv["buffer"])), bv.get("byteOffset", 0), bv["byteLength"])
        self._views[index] = data
        return data

    @staticmethod
    def _slice(buf: memoryview, offset: Any, length: Any) -> memoryview:
        o, n = int(offset), int(length)
        if o < 0 or n < 0 or o + n > len(buf):
            raise InputError("glb: a bufferView runs past its buffer")
        return buf[o : o + n]

    def accessor(self, index: int) -> Accessor:
        accessors = self.doc.get("accessors", [])
        if not 0 <= index < len(accessors):
            raise InputError(f"glb: accessor {index} does not exist")
        acc = accessors[index]
        if "sparse" in acc:
            raise InputError("glb: sparse accessors are not supported")
        dtype = COMPONENT.get(acc.get("componentType"))
        ncomp = NCOMP.get(acc.get("type"))
        if dtype is None or ncomp is None:
            raise InputError(f"glb: unsupported accessor {acc.get('componentType')}/{acc.get('type')}")
        count = int(acc["count"])
        bvi = acc.get("bufferView")
        if bvi is None:
            return Accessor(np.zeros((count, ncomp), dtype=dtype), bool(acc.get("normalized", False)))
        bv = self.doc["bufferViews"][bvi]
        elem = dtype.itemsize * ncomp
        stride = int(bv.get("byteStride") or elem)
        offset = int(acc.get("byteOffset", 0))
        raw = self.view(bvi)
        need = offset + (count - 1) * stride + elem if count else 0
        if need > len(raw) or stride < elem:
            raise InputError(f"glb: accessor {index} runs past its bufferView")
        arr = np.ndarray(
            (count, ncomp), dtype=dtype, buffer=raw, offset=offset, strides=(stride, dtype.itemsize)
        )
        return Accessor(np.ascontiguousarray(arr), bool(acc.get("normalized", False)))


def read_glb(data: bytes) -> GlbTile:
    """Parse a tile GLB (contract 3) into stored attributes and dequantisation.

    Parameters
    ----------
    data : bytes
        The whole ``.glb`` file.

    Raises
    ------
    InputError
        Malformed container, unsupported layout, corrupt compressed data.
    """
    doc, binary = _parse_container(data)
    known = {"EXT_meshopt_compression", "KHR_mesh_quantization"}
    unknown = set(doc.get("extensionsRequired", [])) - known
    if unknown:
        raise InputError(f"glb: required extensions not supported: {sorted(unknown)}")
    r = _Reader(doc, binary)
    nodes = [n for n in doc.get("nodes", []) if "mesh" in n]
    if len(nodes) != 1:
        raise InputError(f"glb: expected one mesh node, found {len(nodes)}")
    node = nodes[0]
    if "matrix" in node or any(abs(a - b) > 1e-12 for a, b in zip(node.get("rotation", [0, 0, 0, 1]), [0, 0, 0, 1], strict=True)):
        raise InputError("glb: the mesh node must have translation/scale only")
    try:
        prims = doc["meshes"][node["mesh"]]["primitives"]
    except (KeyError, IndexError, TypeError):
        raise InputError("glb: the node's mesh does not exist") from None
    if len(prims) != 1:
        raise InputError(f"glb: expected one primitive, found {len(prims)}")
    prim = prims[0]
    if prim.get("mode", 4) != 4 or "indices" not in prim:
        raise InputError("glb: the primitive must be indexed triangles")
    attrs = prim.get("attributes", {})
    if "POSITION" not in attrs:
        raise InputError("glb: no POSITION attribute")
    position = r.accessor(int(attrs["POSITION"]))
    if position.values.shape[1] != 3:
        raise InputError("glb: POSITION must be VEC3")
    idx = r.accessor(int(prim["indices"])).values.reshape(-1)
    if idx.dtype.kind != "u" or idx.size % 3:
        raise InputError("glb: indices must be unsigned and a multiple of three")
    n = position.values.shape[0]
    if idx.size and int(idx.max()) >= n:
        raise InputError("glb: an index points past the vertices")
    fields = []
    k = 0
    while f"_F{k}" in attrs:
        acc = r.accessor(int(attrs[f"_F{k}"]))
        if acc.values.shape != (n, 1):
            raise InputError(f"glb: _F{k} must be SCALAR with one value per vertex")
        fields.append(acc)
        k += 1
    normal = slope = None
    if "NORMAL" in attrs:
        normal = r.accessor(int(attrs["NORMAL"]))
        if normal.values.shape != (n, 3):
            raise InputError("glb: NORMAL must be VEC3 with one value per vertex")
    if "_SLOPE" in attrs:
        slope = r.accessor(int(attrs["_SLOPE"]))
        if slope.values.shape != (n, 1):
            raise InputError("glb: _SLOPE must be SCALAR with one value per vertex")
    height = None
    if "_H" in attrs:
        height = r.accessor(int(attrs["_H"]))
        if height.values.shape != (n, 1):
            raise InputError("glb: _H must be SCALAR with one value per vertex")
    extras = node.get("extras", {}).get("isohypse", {})
    return GlbTile(
        position=position,
        indices=idx.astype(np.uint32).reshape(-1, 3),
        fields=fields,
        translation=np.asarray(node.get("translation", [0, 0, 0]), dtype=np.float64),
        scale=np.asarray(node.get("scale", [1, 1, 1]), dtype=np.float64),
        extras=dict(extras) if isinstance(extras, dict) else {},
        normal=normal,
        slope=slope,
        height=height,
    )
