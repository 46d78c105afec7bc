"""The error bound every read-off states (TypeScript twin: ``web/src/core/readoff.ts``).

A tile's heights are the source heights within its vertical error, but its
vertices also moved horizontally onto the quantisation grid, by up to the
build's largest horizontal deviation (4.9 cm for the default 6.9 cm step).
Read at a fixed x, y, a vertex moved by ``d`` on a slope ``s`` changes the
height there by up to ``d * s``: on a 1:1 slope fifty times the 1 mm vertical
error. The slope that counts is the steepest around the triangles read (their
vertices' steepest incident slopes), since the source triangle under a point
can be a neighbour of the decoded one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class ReadoffError:
    """What a read-off's heights are within, and where that comes from.

    Attributes
    ----------
    level : int
        Tile level read (0 = root; the leaves are full resolution).
    vertical : float
        Vertical error of the tiles read (m).
    horizontal : float
        Largest horizontal deviation of a decoded vertex from the source (m).
    slope : float
        Steepest slope (rise over run) around the triangles read.
    bound : float
        ``vertical + horizontal * slope`` (m).
    """

    level: int
    vertical: float
    horizontal: float
    slope: float
    bound: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, keys as in the TypeScript ``ReadoffError``."""
        return asdict(self)


def readoff_bound(vertical: float, horizontal: float, slope: float) -> float:
    """``vertical + horizontal * slope`` (m)."""
    return vertical + horizontal * slope


def readoff_error(level: int, vertical: float, horizontal: float, slope: float) -> ReadoffError:
    """A :class:`ReadoffError` with its bound."""
    return ReadoffError(int(level), float(vertical), float(horizontal), float(slope),
                        readoff_bound(float(vertical), float(horizontal), float(slope)))


def horizontal_error(extras: dict[str, Any] | None) -> float:
    """Largest horizontal deviation of a decoded vertex from the source (m).

    The build's measured ``summary.max_leaf_horizontal_error_m``, else half
    the grid cell's diagonal (the most rounding to the grid moves a vertex),
    else 0 (positions stored unquantised).

    Parameters
    ----------
    extras : dict or None
        ``asset.extras.isohypse`` of the tileset.
    """
    extras = extras or {}
    summary = extras.get("summary")
    measured = summary.get("max_leaf_horizontal_error_m") if isinstance(summary, dict) else None
    if isinstance(measured, int | float) and math.isfinite(measured) and measured >= 0:
        return float(measured)
    quant = extras.get("quantization")
    step = quant.get("step") if isinstance(quant, dict) else None
    if isinstance(step, list) and len(step) >= 2 and all(isinstance(s, int | float) and math.isfinite(s) for s in step[:2]):
        return 0.5 * math.hypot(float(step[0]), float(step[1]))
    return 0.0
