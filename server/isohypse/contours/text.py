"""Decimal text of many coordinates at once, compiled with numba.

``json.dumps`` of nested lists spends about a microsecond per number; a 2M
triangle surface's 1 m contours hold six million numbers. Here each number
is written as fixed-point decimal digits straight into a byte buffer.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
U8 = npt.NDArray[np.uint8]

#: Most characters one number takes: sign, 19 digits, point.
_WIDTH = 22


@numba.njit(cache=True, nogil=True, inline="always")
def _number(buf: U8, at: int, v: float, decimals: int, scale: float, digits: U8) -> int:
    """Write ``v`` rounded to ``decimals`` places (trailing zeros dropped) at ``buf[at]``."""
    n = np.int64(np.round(v * scale))
    if n < 0:
        buf[at] = 45  # "-"
        at += 1
        n = -n
    k = 0
    while True:
        digits[k] = 48 + n % 10
        n //= 10
        k += 1
        if n == 0 and k > decimals:
            break
    # fractional digits are digits[0:decimals] (lowest first); drop trailing zeros
    low = 0
    while low < decimals and digits[low] == 48:
        low += 1
    for i in range(k - 1, decimals - 1, -1):
        buf[at] = digits[i]
        at += 1
    if low < decimals:
        buf[at] = 46  # "."
        at += 1
        for i in range(decimals - 1, low - 1, -1):
            buf[at] = digits[i]
            at += 1
    return at


@numba.njit(cache=True, nogil=True)
def coordinates(x: F64, y: F64, z: F64, offsets: I64, lines: I64,
                xy_decimals: int, z_decimals: int) -> tuple[U8, I64]:
    """``[[x,y,z],...]`` of each of ``lines`` as ASCII, one after the other.

    Parameters
    ----------
    x, y : (p,) float64
    z : (l,) float64
        The height of each line (every position of a line has it).
    offsets : (l + 1,) int64
        Line ``i`` is ``x[offsets[i]:offsets[i + 1]]``.
    lines : (w,) int64
        The lines to write, in order.
    xy_decimals, z_decimals : int
        Places kept (at most 12: the integers must fit 64 bits).

    Returns
    -------
    text : (c,) uint8
    ends : (w + 1,) int64
        Line ``lines[j]``'s text is ``text[ends[j]:ends[j + 1]]``.
    """
    total = 0
    for i in lines:
        total += offsets[i + 1] - offsets[i]
    buf = np.empty(total * (3 * _WIDTH + 5) + 2 * len(lines) + 1, np.uint8)
    ends = np.empty(len(lines) + 1, np.int64)
    sxy = 10.0 ** xy_decimals
    digits = np.empty(24, np.uint8)
    sz = 10.0 ** z_decimals
    at = 0
    for j in range(len(lines)):
        i = lines[j]
        ends[j] = at
        buf[at] = 91  # "["
        at += 1
        for q in range(offsets[i], offsets[i + 1]):
            if q > offsets[i]:
                buf[at] = 44  # ","
                at += 1
            buf[at] = 91
            at = _number(buf, at + 1, x[q], xy_decimals, sxy, digits)
            buf[at] = 44
            at = _number(buf, at + 1, y[q], xy_decimals, sxy, digits)
            buf[at] = 44
            at = _number(buf, at + 1, z[i], z_decimals, sz, digits)
            buf[at] = 93  # "]"
            at += 1
        buf[at] = 93
        at += 1
    ends[len(lines)] = at
    return buf[:at], ends
