"""PLY (ASCII and binary, either byte order), with per-vertex scalar properties as fields.

Parsed here, vectorised, because PLY carries the big meshes and the hostile
headers: counts are checked against the file size before any array is
allocated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..limits import Estimate, mesh_estimate
from ..surface import Surface
from ._base import check_count, default_name, file_size, finish, floats, parse_int
from .polygons import fan, polygons_to_triangles

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
# Vertex properties that describe appearance, not the terrain.
#: Longest element or property name read (names in real files are words).
MAX_NAME = 40
NOT_FIELDS = {"x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha",
              "r", "g", "b", "a", "diffuse_red", "diffuse_green", "diffuse_blue",
              "texture_u", "texture_v", "texture_s", "texture_t", "s", "t"}  # fmt: skip
MAX_HEADER = 1 << 20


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


def _check_name(name: str, what: str, taken: list[str]) -> None:
    """Refuse a name declared twice or unfit for a one-line message (found by tests/fuzz).

    Two elements (or properties) of one name would mix their columns, and a
    name of 8 KB of control bytes would be quoted into every message about it.
    """
    if len(name) > MAX_NAME or not name.isprintable():
        raise InputError(f"PLY {what} name of {len(name)} characters is too long or not printable")
    if name in taken:
        raise InputError(f"PLY {what} {name!r} is declared twice")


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
                raise InputError(f"PLY format {' '.join(parts[1:2])[:MAX_NAME]!r} not recognised")
            fmt = parts[1]
        elif key == "element":
            if len(parts) != 3:
                raise InputError(f"PLY element line malformed: {raw.strip()[:60]!r}")
            _check_name(parts[1], "element", [e.name for e in elements])
            elements.append(_Element(parts[1], parse_int(parts[2], f"{parts[1]} count")))
        elif key == "property":
            if not elements:
                raise InputError("PLY property before any element")
            _check_name(parts[-1], "property", [p.name for p in elements[-1].props])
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
        dt = np.dtype(fields)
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


def estimate_ply(path: Path) -> Estimate | None:
    """Cost of the vertex and face counts of the header."""
    with open(path, "rb") as fh:
        _, elements, _, _ = _ply_header(fh.read(MAX_HEADER + 64))
    counts = {el.name: el.count for el in elements}
    # The whole file is held while its records are parsed.
    return mesh_estimate(counts.get("vertex", 0), counts.get("face", 0), extra_bytes=file_size(path))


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
        faces = polygons_to_triangles([np.asarray(p, dtype=np.int64) for p in idx])
    else:
        if idx.ndim == 1:
            idx = idx.reshape(-1, 1)
        if idx.dtype.kind == "f" and (idx != np.round(idx)).any():
            raise InputError("PLY face indices are not integers")
        faces = fan(idx.astype(np.int64)) if idx.shape[0] else np.zeros((0, 3), np.int64)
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
