"""Triangle meshes: PLY, STL, OFF (own vectorised parsers), OBJ, GLB/glTF (trimesh).

PLY, STL and OFF are parsed here because they carry the big meshes and the
hostile headers: counts are checked against the file size before any array
is allocated, and PLY per-vertex scalar properties become fields. The other
formats go through trimesh from an in-memory buffer with no resolver, so a
``mtllib`` or an external glTF buffer can never make it read another file.
"""

from __future__ import annotations

import io
import json
import logging
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..surface import Surface
from ._base import check_count, default_name, file_size, finish, floats, numbers, parse_int

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
# Vertex properties that describe appearance, not the terrain.
NOT_FIELDS = {"x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha",
              "r", "g", "b", "a", "diffuse_red", "diffuse_green", "diffuse_blue",
              "texture_u", "texture_v", "texture_s", "texture_t", "s", "t"}  # fmt: skip
MAX_HEADER = 1 << 20


# ---------------------------------------------------------------- PLY


class _Prop:
    def __init__(self, name: str, dtype: str, count_dtype: str | None = None) -> None:
        self.name = name
        self.dtype = dtype
        self.count_dtype = count_dtype  # None for scalars

    @property
    def is_list(self) -> bool:
        return self.count_dtype is not None


class _Element:
    def __init__(self, name: str, count: int) -> None:
        self.name = name
        self.count = count
        self.props: list[_Prop] = []


def _ply_header(data: bytes) -> tuple[str, list[_Element], int, list[str]]:
    end = data.find(b"end_header", 0, MAX_HEADER)
    if not data.startswith(b"ply") or end < 0:
        raise InputError("PLY header missing or not terminated by 'end_header'")
    nl = data.find(b"\n", end)
    body_start = len(data) if nl < 0 else nl + 1
    text = data[:end].decode("latin-1")
    fmt = ""
    elements: list[_Element] = []
    comments: list[str] = []
    for raw in text.splitlines()[1:]:
        parts = raw.split()
        if not parts:
            continue
        key = parts[0]
        if key == "format":
            if len(parts) < 2 or parts[1] not in (
                "ascii",
                "binary_little_endian",
                "binary_big_endian",
            ):
                raise InputError(f"PLY format {' '.join(parts[1:2])!r} not recognised")
            fmt = parts[1]
        elif key == "element":
            if len(parts) != 3:
                raise InputError(f"PLY element line malformed: {raw.strip()[:60]!r}")
            elements.append(_Element(parts[1], parse_int(parts[2], f"{parts[1]} count")))
        elif key == "property":
            if not elements:
                raise InputError("PLY property before any element")
            if len(parts) == 5 and parts[1] == "list":
                if parts[2] not in PLY_TYPES or parts[3] not in PLY_TYPES:
                    raise InputError(f"PLY property type unknown: {raw.strip()[:60]!r}")
                elements[-1].props.append(_Prop(parts[4], PLY_TYPES[parts[3]], PLY_TYPES[parts[2]]))
            elif len(parts) == 3 and parts[1] in PLY_TYPES:
                elements[-1].props.append(_Prop(parts[2], PLY_TYPES[parts[1]]))
            else:
                raise InputError(f"PLY property line malformed: {raw.strip()[:60]!r}")
        elif key in ("comment", "obj_info"):
            comments.append(raw[len(key) :].strip())
    if not fmt:
        raise InputError("PLY header has no format line")
    return fmt, elements, body_start, comments


def _fan(polys: np.ndarray) -> np.ndarray:
    """(m, k) polygons to (m*(k-2), 3) triangles by fanning from the first corner."""
    k = polys.shape[1]
    if k < 3:
        raise InputError(f"faces with {k} corners cannot be triangulated")
    if k == 3:
        return polys
    parts = [polys[:, [0, j, j + 1]] for j in range(1, k - 1)]
    return np.stack(parts, axis=1).reshape(-1, 3)


def _polygons_to_triangles(lists: list[np.ndarray]) -> np.ndarray:
    """Variable-length polygons (mixed tri/quad/...) to triangles."""
    lengths = np.fromiter((len(p) for p in lists), dtype=np.int64, count=len(lists))
    out = []
    for k in np.unique(lengths):
        if k < 3:
            continue
        sel = np.flatnonzero(lengths == k)
        out.append(_fan(np.array([lists[i] for i in sel], dtype=np.int64)))
    if not out:
        return np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(out)


def _binary_element(
    data: bytes, offset: int, el: _Element, endian: str
) -> tuple[dict[str, Any], int]:
    """Parse one element of a binary PLY; returns columns and the new offset."""
    available = len(data) - offset
    min_size = sum(np.dtype(p.count_dtype or p.dtype).itemsize for p in el.props)
    check_count(el.count, min_size, available, f"{el.name} records")
    lists = [p for p in el.props if p.is_list]
    if not lists:
        dt = np.dtype([(p.name, endian + p.dtype) for p in el.props])
        arr = np.frombuffer(data, dtype=dt, count=el.count, offset=offset)
        return {p.name: arr[p.name] for p in el.props}, offset + dt.itemsize * el.count
    if el.count == 0:
        return {p.name: np.zeros((0, 0)) for p in el.props}, offset
    # Fast path: one list property whose length is the same in every record.
    if len(lists) == 1:
        lp = lists[0]
        pre = 0
        for p in el.props:
            if p is lp:
                break
            pre += np.dtype(p.dtype).itemsize
        cdt = np.dtype(endian + str(lp.count_dtype))
        k = int(np.frombuffer(data, dtype=cdt, count=1, offset=offset + pre)[0])
        fields: list[Any] = []
        for p in el.props:
            if p is lp:
                fields.append(("__n", cdt))
                fields.append((p.name, np.dtype(endian + p.dtype), (k,)) if k else (p.name, cdt))
            else:
                fields.append((p.name, np.dtype(endian + p.dtype)))
        dt = np.dtype(fields)  # type: ignore[arg-type]
        if k > 0 and offset + dt.itemsize * el.count <= len(data):
            arr = np.frombuffer(data, dtype=dt, count=el.count, offset=offset)
            if (arr["__n"] == k).all():
                return {p.name: arr[p.name] for p in el.props}, offset + dt.itemsize * el.count
    # General path: records of varying length, walked one by one.
    cols: dict[str, list[Any]] = {p.name: [] for p in el.props}
    pos = offset
    try:
        for _ in range(el.count):
            for p in el.props:
                if p.is_list:
                    cdt = np.dtype(endian + str(p.count_dtype))
                    n = int(np.frombuffer(data, dtype=cdt, count=1, offset=pos)[0])
                    pos += cdt.itemsize
                    idt = np.dtype(endian + p.dtype)
                    cols[p.name].append(np.frombuffer(data, dtype=idt, count=n, offset=pos))
                    pos += idt.itemsize * n
                else:
                    sdt = np.dtype(endian + p.dtype)
                    cols[p.name].append(np.frombuffer(data, dtype=sdt, count=1, offset=pos)[0])
                    pos += sdt.itemsize
    except ValueError:
        raise InputError(f"PLY truncated inside element {el.name!r}") from None
    out: dict[str, Any] = {}
    for p in el.props:
        out[p.name] = cols[p.name] if p.is_list else np.array(cols[p.name])
    return out, pos


def _ascii_element(vals: np.ndarray, pos: int, el: _Element) -> tuple[dict[str, Any], int]:
    """Parse one element of an ASCII PLY from the flat array of all body numbers."""
    check_count(el.count, len(el.props), vals.size - pos, f"{el.name} values")
    lists = [p for p in el.props if p.is_list]
    if not lists:
        n = len(el.props) * el.count
        arr = vals[pos : pos + n].reshape(el.count, len(el.props))
        return {p.name: arr[:, i] for i, p in enumerate(el.props)}, pos + n
    if el.count == 0:
        return {p.name: np.zeros((0, 0)) for p in el.props}, pos
    if len(lists) == 1:
        lp = lists[0]
        pre = el.props.index(lp)
        k = int(vals[pos + pre]) if pos + pre < vals.size and np.isfinite(vals[pos + pre]) else -1
        width = len(el.props) + k
        n = width * el.count
        if k >= 0 and pos + n <= vals.size:
            arr = vals[pos : pos + n].reshape(el.count, width)
            if (arr[:, pre] == k).all():
                out: dict[str, Any] = {}
                col = 0
                for p in el.props:
                    if p is lp:
                        out[p.name] = arr[:, col + 1 : col + 1 + k]
                        col += 1 + k
                    else:
                        out[p.name] = arr[:, col]
                        col += 1
                return out, pos + n
    # Records of varying length (mixed polygons): walk them one by one.
    cols: dict[str, list[Any]] = {p.name: [] for p in el.props}
    for _ in range(el.count):
        for p in el.props:
            if pos >= vals.size:
                raise InputError(f"PLY truncated inside element {el.name!r}")
            if p.is_list:
                n = vals[pos]
                if not (np.isfinite(n) and n >= 0 and n == int(n)) or pos + 1 + int(n) > vals.size:
                    raise InputError(f"PLY truncated or corrupt inside element {el.name!r}")
                cols[p.name].append(vals[pos + 1 : pos + 1 + int(n)])
                pos += 1 + int(n)
            else:
                cols[p.name].append(vals[pos])
                pos += 1
    return {p.name: (cols[p.name] if p.is_list else np.array(cols[p.name])) for p in el.props}, pos


def read_ply(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read a PLY mesh (ASCII or binary, polygons fanned into triangles).

    Returns
    -------
    Surface
        Vertices (n, 3) from x, y, z; faces from ``vertex_indices``; every
        other scalar vertex property (not normals or colours) as a field.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    fmt, elements, body, comments = _ply_header(data)
    byname = {e.name: e for e in elements}
    if "vertex" not in byname:
        raise InputError("PLY has no vertex element")
    vprops = {p.name for p in byname["vertex"].props}
    if not {"x", "y", "z"} <= vprops:
        raise InputError("PLY vertex element lacks x, y or z")
    columns: dict[str, dict[str, Any]] = {}
    if fmt == "ascii":
        # Check counts before parsing: a value takes at least 2 bytes ("0 ").
        for el in elements[: [e.name for e in elements].index("vertex") + 1]:
            check_count(el.count, max(len(el.props), 1) * 2, len(data) - body, f"{el.name} records")
        vals = floats(data[body:], "PLY body")
        pos = 0
        for el in elements:
            columns[el.name], pos = _ascii_element(vals, pos, el)
            if el.name in ("vertex", "face") and set(columns) >= {"vertex", "face"}:
                break
    else:
        endian = "<" if fmt == "binary_little_endian" else ">"
        off = body
        for el in elements:
            columns[el.name], off = _binary_element(data, off, el, endian)
            if set(columns) >= {"vertex", "face"}:
                break
    v = columns["vertex"]
    vertices = np.column_stack([np.asarray(v[c], dtype=np.float64) for c in ("x", "y", "z")])
    fields = {
        p.name: np.asarray(v[p.name], dtype=np.float64)
        for p in byname["vertex"].props
        if not p.is_list and p.name not in NOT_FIELDS
    }
    face = columns.get("face")
    if face is None:
        raise InputError("PLY has no face element (zero faces)")
    key = next((k for k in ("vertex_indices", "vertex_index") if k in face), None)
    if key is None:
        raise InputError("PLY face element has no vertex_indices list")
    idx = face[key]
    if isinstance(idx, list):
        faces = _polygons_to_triangles([np.asarray(p, dtype=np.int64) for p in idx])
    else:
        if idx.ndim == 1:
            idx = idx.reshape(-1, 1)
        if idx.dtype.kind == "f" and (idx != np.round(idx)).any():
            raise InputError("PLY face indices are not integers")
        faces = _fan(idx.astype(np.int64)) if idx.shape[0] else np.zeros((0, 3), np.int64)
    meta: dict[str, Any] = {"encoding": fmt}
    if comments:
        meta["comments"] = comments[:20]
    return finish(
        vertices,
        faces,
        name=name or default_name(path),
        fmt="ply",
        fields=fields,
        meta=meta,
    )


# ---------------------------------------------------------------- STL


def _weld_exact(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_merge_vertices` by sorting whole rows (slower; used on hash collisions)."""
    c = np.ascontiguousarray(c) + c.dtype.type(0)
    key = c.view(np.dtype((np.void, c.dtype.itemsize * 3))).ravel()
    _, first_idx, inverse = np.unique(key, return_index=True, return_inverse=True)
    rank = np.argsort(first_idx)
    remap = np.empty_like(rank)
    remap[rank] = np.arange(rank.size)
    return c[first_idx[rank]].astype(np.float64), remap[inverse.ravel()].reshape(-1, 3).astype(
        np.int64
    )


def _merge_vertices(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weld bit-identical corners of a triangle soup.

    One argsort of a 64-bit hash of the coordinate bits (collisions are
    checked, and fall back to an exact row sort), instead of sorting rows.

    Parameters
    ----------
    corners : (3m, 3) float32 or float64

    Returns
    -------
    vertices : (n, 3) float64
        In order of first appearance.
    faces : (m, 3) int64
    """
    c = np.ascontiguousarray(corners) + corners.dtype.type(0)  # -0.0 and 0.0 are one point
    bits = c.view(np.uint32 if c.dtype.itemsize == 4 else np.uint64).astype(np.uint64)
    keys = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9], dtype=np.uint64)
    h = (bits[:, 0] * keys[0]) ^ (bits[:, 1] * keys[1]) ^ (bits[:, 2] * keys[2])
    order = np.argsort(h)
    hs = h[order]
    new = np.empty(order.size, dtype=bool)
    new[0] = True
    np.not_equal(hs[1:], hs[:-1], out=new[1:])
    cs = c[order]
    same = ~new[1:]
    if not (cs[1:][same] == cs[:-1][same]).all():
        return _weld_exact(c)
    starts = np.flatnonzero(new)
    first = np.minimum.reduceat(order, starts)  # earliest corner of each point
    rank = np.argsort(first)
    remap = np.empty_like(rank)
    remap[rank] = np.arange(rank.size)
    group = np.cumsum(new) - 1
    inverse = np.empty(order.size, dtype=np.int64)
    inverse[order] = remap[group]
    return c[first[rank]].astype(np.float64), inverse.reshape(-1, 3)


def read_stl(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read binary or ASCII STL; identical corners are welded into shared vertices."""
    size = file_size(path)
    with open(path, "rb") as fh:
        data = fh.read()
    binary = size >= 84 and 84 + 50 * struct.unpack_from("<I", data, 80)[0] <= size
    if not binary and data.lstrip()[:5].lower() == b"solid":
        tokens = data.split()
        arr = np.array(tokens, dtype=np.bytes_)
        at = np.flatnonzero(np.char.lower(arr) == b"vertex")
        if at.size == 0 or at.size % 3 or at[-1] + 3 >= arr.size:
            raise InputError("ASCII STL has no complete facets")
        corners = numbers(
            list(arr[(at[:, None] + np.arange(1, 4)).ravel()]), np.float64, "STL vertex"
        )
        corners = corners.reshape(-1, 3)
        encoding = "ascii"
    else:
        if size < 84:
            raise InputError(f"binary STL truncated: {size} bytes, the header alone is 84")
        n = struct.unpack_from("<I", data, 80)[0]
        need = 84 + 50 * n
        if need > size:
            raise InputError(
                f"binary STL truncated: header claims {n} facets ({need} bytes), file has {size}"
            )
        dt = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
        rec = np.frombuffer(data, dtype=dt, count=n, offset=84)
        corners = rec["v"].reshape(-1, 3)
        encoding = "binary"
    if corners.shape[0] == 0:
        raise InputError("STL has no facets (zero faces)")
    vertices, faces = _merge_vertices(corners)
    return finish(
        vertices,
        faces,
        name=name or default_name(path),
        fmt="stl",
        meta={"encoding": encoding, "facets": int(faces.shape[0])},
    )


# ---------------------------------------------------------------- trimesh formats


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
    """Read OBJ, OFF, GLB or glTF through trimesh, never touching other files."""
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


def read_off(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read OFF (also COFF/NOFF: extra vertex columns ignored), polygons fanned.

    Counts are checked against the file size before anything is allocated,
    and a file with fewer vertex or face lines than its header says is
    refused as truncated.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    if b"#" in data:
        data = re.sub(rb"#[^\n]*", b"", data)
    lines = [ln for ln in data.replace(b"\r", b"").split(b"\n", 3) if ln.strip()][:2]
    magic = lines[0].split()[0].upper() if lines else b""
    if not magic.endswith(b"OFF"):
        raise InputError("OFF file must start with 'OFF'")
    # The counts may share the magic's line ("OFF 4 2 0") or follow it.
    body = data[data.index(magic[-3:]) + 3 if magic[-3:] in data else 0 :]
    head_end = 0
    counts: list[int] = []
    for _ in range(3):
        m = re.compile(rb"\s*(\S+)").match(body, head_end)
        if m is None:
            break
        counts.append(parse_int(m.group(1), "OFF count"))
        head_end = m.end()
    if len(counts) < 2:
        raise InputError("OFF header lacks vertex/face counts")
    nv, nf = counts[0], counts[1]
    check_count(nv, 6, len(body), "vertices")
    check_count(nf, 8, len(body) - 6 * nv, "faces")
    if nf == 0:
        raise InputError("OFF file has no faces")
    rest = body[head_end:].split(b"\n")
    rows = [ln for ln in rest if ln.strip()]
    if len(rows) < nv + nf:
        raise InputError(
            f"OFF truncated: header claims {nv} vertices and {nf} faces, file has {len(rows)} lines"
        )
    vtok = b" ".join(rows[:nv]).split()
    if len(vtok) == 3 * nv:
        vertices = numbers(vtok, np.float64, "OFF vertices").reshape(nv, 3)
    else:
        vertices = numbers(
            [t for r in rows[:nv] for t in r.split()[:3]], np.float64, "OFF vertices"
        )
        if vertices.size != 3 * nv:
            raise InputError("OFF vertex lines need 3 coordinates")
        vertices = vertices.reshape(nv, 3)
    ftok = b" ".join(rows[nv : nv + nf]).split()
    k = parse_int(ftok[0], "OFF face size")
    table = None
    if len(ftok) == nf * (k + 1):
        table = numbers(ftok, np.int64, "OFF faces").reshape(nf, k + 1)
        if (table[:, 0] != k).any():
            table = None
    if table is not None:
        faces = _fan(table[:, 1:])
    else:
        polys = []
        for r in rows[nv : nv + nf]:
            parts = r.split()
            n = parse_int(parts[0], "OFF face size")
            if len(parts) < n + 1:
                raise InputError("OFF face line lists fewer indices than its count")
            polys.append(numbers(parts[1 : n + 1], np.int64, "OFF faces"))
        faces = _polygons_to_triangles(polys)
    return finish(vertices, faces, name=name or default_name(path), fmt="off")


def read_glb(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Binary glTF; external buffers refused; y-up turned to z-up."""
    return read_trimesh(path, fmt="glb", name=name)


def read_gltf(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """JSON glTF with embedded ``data:`` buffers only."""
    return read_trimesh(path, fmt="gltf", name=name)
