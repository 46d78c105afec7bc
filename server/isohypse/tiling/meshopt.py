"""Thin ctypes bindings to the pinned ``meshoptimizer`` package's C library.

The package's Python wrappers copy and convert on every call and its decoder
crashed for the prototype; we call the handful of C entry points we need
directly, on a private handle so our argtypes do not touch the package's.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, c_float, c_int, c_size_t, c_uint, c_void_p

import numpy as np
from meshoptimizer import _loader

_lib = ctypes.CDLL(_loader.find_library())

SIMPLIFY_LOCK_BORDER = 1

_lib.meshopt_simplify.argtypes = [
    c_void_p, c_void_p, c_size_t, c_void_p, c_size_t, c_size_t, c_size_t, c_float, c_uint,
    POINTER(c_float),
]
_lib.meshopt_simplify.restype = c_size_t
_lib.meshopt_optimizeVertexCache.argtypes = [c_void_p, c_void_p, c_size_t, c_size_t]
_lib.meshopt_optimizeVertexCache.restype = None
_lib.meshopt_optimizeVertexCacheStrip.argtypes = [c_void_p, c_void_p, c_size_t, c_size_t]
_lib.meshopt_optimizeVertexCacheStrip.restype = None
_lib.meshopt_optimizeVertexFetchRemap.argtypes = [c_void_p, c_void_p, c_size_t, c_size_t]
_lib.meshopt_optimizeVertexFetchRemap.restype = c_size_t
_lib.meshopt_encodeVertexBufferBound.argtypes = [c_size_t, c_size_t]
_lib.meshopt_encodeVertexBufferBound.restype = c_size_t
_lib.meshopt_encodeVertexBuffer.argtypes = [c_void_p, c_size_t, c_void_p, c_size_t, c_size_t]
_lib.meshopt_encodeVertexBuffer.restype = c_size_t
_lib.meshopt_encodeVertexVersion.argtypes = [c_int]
_lib.meshopt_encodeVertexVersion.restype = None
_lib.meshopt_encodeIndexBufferBound.argtypes = [c_size_t, c_size_t]
_lib.meshopt_encodeIndexBufferBound.restype = c_size_t
_lib.meshopt_encodeIndexBuffer.argtypes = [c_void_p, c_size_t, c_void_p, c_size_t]
_lib.meshopt_encodeIndexBuffer.restype = c_size_t
_lib.meshopt_encodeIndexSequenceBound.argtypes = [c_size_t, c_size_t]
_lib.meshopt_encodeIndexSequenceBound.restype = c_size_t
_lib.meshopt_encodeIndexSequence.argtypes = [c_void_p, c_size_t, c_void_p, c_size_t]
_lib.meshopt_encodeIndexSequence.restype = c_size_t
_lib.meshopt_encodeIndexVersion.argtypes = [c_int]
_lib.meshopt_encodeIndexVersion.restype = None
_lib.meshopt_encodeFilterOct.argtypes = [c_void_p, c_size_t, c_size_t, c_int, c_void_p]
_lib.meshopt_encodeFilterOct.restype = None


def _u32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.uint32).ravel()


def simplify(indices: np.ndarray, positions: np.ndarray, target_triangles: int) -> np.ndarray:
    """Border-locked edge-collapse simplification (vertices stay a subset).

    Parameters
    ----------
    indices : (t, 3) int
        Triangles over ``positions``.
    positions : (v, 3) float32
        Small, tile-local coordinates (float32 is only good near zero).
    target_triangles : int

    Returns
    -------
    (t', 3) uint32
        Surviving triangles, indexing the same ``positions``.
    """
    idx = _u32(indices)
    pos = np.ascontiguousarray(positions, dtype=np.float32)
    out = np.empty_like(idx)
    err = c_float(0.0)
    n = _lib.meshopt_simplify(
        out.ctypes.data, idx.ctypes.data, idx.size, pos.ctypes.data, len(pos), 12,
        3 * int(target_triangles), c_float(1e30), SIMPLIFY_LOCK_BORDER, ctypes.byref(err),
    )
    return out[:n].reshape(-1, 3)


def optimise_order(indices: np.ndarray, vertex_count: int, strip: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-cache triangle order, then vertices in first-use order.

    The strip-like order (``meshopt_optimizeVertexCacheStrip``) compresses
    better than the cache-optimal one on the 2M terrain's leaves: 2.20 +
    1.15 bytes per triangle (positions + indices) against 2.31 + 1.22, for
    the same time (BENCHMARKS.md).

    Parameters
    ----------
    indices : (t, 3) int
    vertex_count : int
    strip : bool
        Strip-like order (default) or ``meshopt_optimizeVertexCache``'s.

    Returns
    -------
    indices : (t, 3) uint32
        Reordered triangles over the remapped vertices.
    remap : (vertex_count,) uint32
        New index of each old vertex (``new[remap] = old``).
    """
    idx = _u32(indices)
    cache = np.empty_like(idx)
    fn = _lib.meshopt_optimizeVertexCacheStrip if strip else _lib.meshopt_optimizeVertexCache
    fn(cache.ctypes.data, idx.ctypes.data, idx.size, vertex_count)
    remap = np.empty(vertex_count, dtype=np.uint32)
    _lib.meshopt_optimizeVertexFetchRemap(remap.ctypes.data, cache.ctypes.data, cache.size, vertex_count)
    return remap[cache].reshape(-1, 3), remap


def encode_vertices(data: np.ndarray) -> bytes:
    """EXT_meshopt_compression mode 0 (ATTRIBUTES), bitstream version 0 (header 0xa0).

    Parameters
    ----------
    data : (v, stride) uint8
        One row of bytes per vertex, stride a multiple of 4.
    """
    data = np.ascontiguousarray(data, dtype=np.uint8)
    count, stride = data.shape
    bound = _lib.meshopt_encodeVertexBufferBound(count, stride)
    buf = np.empty(bound, dtype=np.uint8)
    # EXT_meshopt_compression admits only version 0 (version 1 is KHR_meshopt_compression).
    _lib.meshopt_encodeVertexVersion(0)
    n = _lib.meshopt_encodeVertexBuffer(buf.ctypes.data, bound, data.ctypes.data, count, stride)
    if n == 0:
        raise RuntimeError("meshopt vertex encoding failed")
    return buf[:n].tobytes()


def encode_triangles(indices: np.ndarray, vertex_count: int) -> bytes:
    """Mode 1 (TRIANGLES), index codec version 1 (header 0xe1).

    Parameters
    ----------
    indices : (t, 3) int
    """
    idx = _u32(indices)
    bound = _lib.meshopt_encodeIndexBufferBound(idx.size, vertex_count)
    buf = np.empty(bound, dtype=np.uint8)
    _lib.meshopt_encodeIndexVersion(1)
    n = _lib.meshopt_encodeIndexBuffer(buf.ctypes.data, bound, idx.ctypes.data, idx.size)
    if n == 0:
        raise RuntimeError("meshopt index encoding failed")
    return buf[:n].tobytes()


def encode_index_sequence(indices: np.ndarray, vertex_count: int) -> bytes:
    """Mode 2 (INDICES), the alternative index codec (measured, see BENCHMARKS.md)."""
    idx = _u32(indices)
    bound = _lib.meshopt_encodeIndexSequenceBound(idx.size, vertex_count)
    buf = np.empty(bound, dtype=np.uint8)
    _lib.meshopt_encodeIndexVersion(1)
    n = _lib.meshopt_encodeIndexSequence(buf.ctypes.data, bound, idx.ctypes.data, idx.size)
    if n == 0:
        raise RuntimeError("meshopt index sequence encoding failed")
    return buf[:n].tobytes()


def encode_filter_oct(normals: np.ndarray, bits: int = 8) -> np.ndarray:
    """OCTAHEDRAL filter of unit vectors: 4 bytes each up to 8 bits, else 8 bytes.

    Parameters
    ----------
    normals : (v, 3) float
        Unit vectors.
    bits : int
        Bits per component (2..16).

    Returns
    -------
    (v, 4) uint8 or (v, 8) uint8
    """
    stride = 4 if bits <= 8 else 8
    data = np.zeros((len(normals), 4), dtype=np.float32)
    data[:, :3] = normals
    out = np.empty((len(normals), stride), dtype=np.uint8)
    _lib.meshopt_encodeFilterOct(out.ctypes.data, len(normals), stride, bits, data.ctypes.data)
    return out
