"""Safe EXT_meshopt_compression decoding on top of the pinned ``meshoptimizer``.

The Python package's decoders call the reference C library, which checks the
encoded input and never reads past it. What crashed a prototype was the
package's *wrapper*: ``decode_vertex_buffer(..., dtype=d)`` allocates
``vertex_count`` items of ``d`` while the C decoder writes
``vertex_count * vertex_size`` bytes, so any ``d`` narrower than the vertex
overruns the heap (reproduced: ``dtype=np.uint16`` with 8-byte vertices aborts
with "free(): corrupted unsorted chunks"). Called without ``dtype`` it
allocates exactly ``count * size`` bytes, and that path decodes bit-exact
against the npm ``meshoptimizer`` decoder (``tests/test_render_meshopt.py``).

This module only ever uses the byte-exact paths, checks every size before a
call, and converts decoder failures to :class:`isohypse.errors.InputError`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError

# Far above any tile of ours, low enough that a forged count cannot make us
# allocate gigabytes.
MAX_DECODED_BYTES = 512 * 1024 * 1024

MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL")


def decode_gltf_buffer(
    source: bytes | memoryview | npt.NDArray[np.uint8],
    count: int,
    stride: int,
    mode: str,
    filter: str = "NONE",
) -> npt.NDArray[np.uint8]:
    """Decode one EXT_meshopt_compression bufferView.

    Parameters
    ----------
    source : bytes-like, (k,) uint8
        The compressed bytes (``byteOffset``/``byteLength`` of the extension).
    count, stride : int
        ``count`` elements of ``stride`` bytes each (the extension's fields).
    mode : {"ATTRIBUTES", "TRIANGLES", "INDICES"}
    filter : {"NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"}

    Returns
    -------
    (count * stride,) uint8
        The decoded bytes, exactly as the npm ``decodeGltfBuffer`` writes them.
    """
    import meshoptimizer as mo  # imported lazily: loads a shared library

    if mode not in MODES:
        raise InputError(f"meshopt: unknown mode {mode!r}")
    if filter not in FILTERS:
        raise InputError(f"meshopt: unsupported filter {filter!r}")
    if not (isinstance(count, int) and isinstance(stride, int)) or count < 0 or stride <= 0:
        raise InputError(f"meshopt: bad count/stride {count!r}/{stride!r}")
    if count * stride > MAX_DECODED_BYTES:
        raise InputError(f"meshopt: {count} x {stride} bytes is more than a tile may hold")
    src = np.frombuffer(source, dtype=np.uint8)
    if count == 0:
        return np.zeros(0, dtype=np.uint8)
    nbytes = count * stride
    try:
        if mode == "ATTRIBUTES":
            if stride % 4 or stride > 256:
                raise InputError(f"meshopt: attribute stride {stride} is not 4..256, multiple of 4")
            # No dtype: the wrapper then allocates exactly count * stride bytes.
            out = np.ascontiguousarray(mo.decode_vertex_buffer(count, stride, src))
            data = out.view(np.uint8).reshape(-1)
            if data.size != nbytes:
                raise InputError("meshopt: decoder returned the wrong size")
            if filter != "NONE":
                data = _unfilter(mo, data, count, stride, filter)
            return data
        if stride not in (2, 4):
            raise InputError(f"meshopt: index stride {stride} is not 2 or 4")
        if filter != "NONE":
            raise InputError(f"meshopt: filter {filter} is only defined for attributes")
        # The wrapper's destination is count uint32 (4*count bytes): enough for
        # either index size; the C decoder writes count*stride bytes at its start.
        if mode == "TRIANGLES":
            if count % 3:
                raise InputError(f"meshopt: triangle index count {count} is not a multiple of 3")
            dest = mo.decode_index_buffer(count, stride, src)
        else:
            dest = mo.decode_index_sequence(count, stride, src)
        dest = np.ascontiguousarray(dest, dtype=np.uint32)
        if dest.size != count:
            raise InputError("meshopt: decoder returned the wrong size")
        return dest.view(np.uint8).reshape(-1)[:nbytes].copy()
    except RuntimeError as exc:  # the C decoder's error code
        raise InputError(f"meshopt: corrupt {mode.lower()} data ({exc})") from None
    except ValueError as exc:  # the wrapper's limits
        raise InputError(f"meshopt: {exc}") from None


def _unfilter(mo: object, data: npt.NDArray[np.uint8], count: int, stride: int, filter: str) -> npt.NDArray[np.uint8]:
    """Undo a vertex filter in place of a copy; the buffer is count*stride bytes."""
    fn = {
        "OCTAHEDRAL": ("decode_filter_oct", (4, 8)),
        "QUATERNION": ("decode_filter_quat", (8,)),
        "EXPONENTIAL": ("decode_filter_exp", None),
    }[filter]
    name, strides = fn
    if strides is not None and stride not in strides:
        raise InputError(f"meshopt: filter {filter} needs stride {strides}, got {stride}")
    if filter == "EXPONENTIAL" and stride % 4:
        raise InputError(f"meshopt: filter {filter} needs a stride multiple of 4")
    buf = np.ascontiguousarray(data, dtype=np.uint8)
    out = getattr(mo, name)(buf, count, stride)
    out = np.ascontiguousarray(out).view(np.uint8).reshape(-1)
    if out.size != count * stride:
        raise InputError("meshopt: filter returned the wrong size")
    return out
