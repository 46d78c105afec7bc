"""Which levels to draw: a list given, or every ``offset + k * interval`` in the height range."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..errors import InvalidParameter

#: Most levels one request may ask for.
MAX_LEVELS = 5000


def parse_levels(text: str | None) -> list[float] | None:
    """``"0,10.5,20"`` (the ``--levels`` option, the ``levels`` query parameter) as floats; None for None."""
    if text is None:
        return None
    try:
        return [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise InvalidParameter(f"--levels must be numbers separated by commas, got {text[:80]!r}") from None


def choose_levels(
    zmin: float,
    zmax: float,
    *,
    interval: float | None = None,
    offset: float = 0.0,
    levels: Sequence[float] | None = None,
    max_levels: int = MAX_LEVELS,
) -> npt.NDArray[np.float64]:
    """The levels to contour, sorted and distinct.

    Parameters
    ----------
    zmin, zmax : float
        The mesh's height range (m); interval levels outside it cross nothing.
    interval : float, optional
        Spacing (m) of levels ``offset + k * interval``.
    offset : float
        The level the interval counts from (m).
    levels : sequence of float, optional
        Explicit levels (m), alone or added to the interval's.
    max_levels : int

    Returns
    -------
    (k,) float64

    Raises
    ------
    InvalidParameter
        Neither an interval nor levels, an interval not positive and finite,
        a level not finite, or more than ``max_levels`` levels.
    """
    out: list[float] = []
    if interval is None and levels is None:
        raise InvalidParameter("give an interval or a list of levels")
    if levels is not None:
        try:
            given = [float(v) for v in levels]
        except (TypeError, ValueError):
            raise InvalidParameter("levels must be numbers (metres)") from None
        if not all(math.isfinite(v) for v in given):
            raise InvalidParameter("levels must be finite numbers (metres)")
        if len(given) > max_levels:
            raise InvalidParameter(f"{len(given)} levels asked for; at most {max_levels}")
        out.extend(given)
    if interval is not None:
        if not (math.isfinite(interval) and interval > 0):
            raise InvalidParameter(f"interval must be a positive number of metres, got {interval:g}")
        if not math.isfinite(offset):
            raise InvalidParameter(f"offset must be a finite number of metres, got {offset:g}")
        lo, hi = (zmin - offset) / interval, (zmax - offset) / interval
        if not (math.isfinite(lo) and math.isfinite(hi) and max(abs(lo), abs(hi)) < 2.0**52):
            raise InvalidParameter(f"interval {interval:g} m from offset {offset:g} m cannot count "
                                   f"the heights {zmin:g}..{zmax:g} m")
        k0, k1 = math.ceil(lo), math.floor(hi)
        if k1 - k0 + 1 > max_levels:
            raise InvalidParameter(
                f"interval {interval:g} m gives {k1 - k0 + 1} levels over {zmin:g}..{zmax:g} m; "
                f"at most {max_levels}")
        out.extend((offset + np.arange(k0, k1 + 1, dtype=np.float64) * interval).tolist())
    chosen = np.unique(np.asarray(out, dtype=np.float64))
    if len(chosen) > max_levels:
        raise InvalidParameter(f"{len(chosen)} levels asked for; at most {max_levels}")
    return chosen
