"""STL (binary and ASCII): a triangle soup whose bit-identical corners are welded."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..limits import Estimate, mesh_estimate
from ..surface import Surface
from ._base import default_name, file_size, finish, numbers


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


def estimate_stl(path: Path) -> Estimate | None:
    """Cost of a binary STL's facet count (an ASCII one is bounded by its size)."""
    size = file_size(path)
    with open(path, "rb") as fh:
        head = fh.read(84)
    if len(head) < 84:
        return None
    n = struct.unpack_from("<I", head, 80)[0]
    if 84 + 50 * n > size:
        return None
    # Three float64 corners per facet and their welding are held before the
    # surface has about one vertex per two facets.
    return mesh_estimate(n // 2 + 3, n, extra_bytes=size + n * 3 * 3 * 8 * 2)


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
