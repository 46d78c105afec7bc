"""Contour tiers: base interval, defaults, what a tile of error ``e`` can draw.

Twin of ``web/src/core/tiers.ts``.
"""

from __future__ import annotations

import math
from typing import Any

from .lut import hex_to_rgb
from .params import (
    THICK_FRACTION,
    THIN_FRACTION,
    TIER_TABLE,
    Meta,
    Params,
    elevation_range,
    horizontal_extent,
)

#: A tier is at full weight below ``LOD_FADE_START * D`` of tile error, gone above ``LOD_FADE_END * D``.
LOD_FADE_START = 0.25
LOD_FADE_END = 0.5
#: Default half-thickness of a field's tiers, fraction of the interval.
FIELD_HALF_FRACTION = 0.02


def _pow10(e: int) -> float:
    return math.pow(10, e) if e >= 0 else 1 / math.pow(10, -e)


def auto_base_interval(lo: float, hi: float) -> float:
    """``10^floor(log10(hi - lo))``; 1 for an empty or invalid range."""
    rng = hi - lo
    if not (rng > 0) or not math.isfinite(rng):
        return 1.0
    e = math.floor(math.log10(rng))
    if _pow10(e + 1) <= rng:
        e += 1
    elif _pow10(e) > rng:
        e -= 1
    return _pow10(e)


def _field(params: Params, meta: Meta) -> dict[str, Any] | None:
    if params.get("field") is None:
        return None
    return next((f for f in meta.get("fields") or [] if f["name"] == params["field"]), None)


#: How far the visible range may leave the decade ``[B, 10 B)`` before ``"visible"`` switches.
VISIBLE_HYSTERESIS = 1.5


def visible_base_interval(lo: float, hi: float, previous: float | None) -> float:
    """The ``"visible"`` base interval of the visible range ``[lo, hi]`` (``visibleBaseInterval``).

    ``auto_base_interval(lo, hi)``, except that the interval in use, ``previous``,
    is kept while ``hi - lo`` stays within ``[previous / H, 10 previous H)``,
    ``H = VISIBLE_HYSTERESIS``.
    """
    nxt = auto_base_interval(lo, hi)
    if previous is None or not (previous > 0) or nxt == previous:
        return nxt
    rng = hi - lo
    if previous / VISIBLE_HYSTERESIS <= rng < 10 * previous * VISIBLE_HYSTERESIS:
        return float(previous)
    return nxt


def base_interval_source(params: Params, visible_base: float | None = None) -> str:
    """``"manual"``, ``"visible"`` (elevation only) or ``"dataset"``: which base interval is in force."""
    b = params.get("baseInterval")
    if isinstance(b, (int, float)) and not isinstance(b, bool) and b > 0:
        return "manual"
    if b == "visible" and params.get("field") is None and visible_base is not None and visible_base > 0:
        return "visible"
    return "dataset"


def initial_visible_base(meta: Meta) -> float:
    """Where ``"visible"`` starts and its hysteresis is first measured from (``initialVisibleBase``)."""
    return auto_base_interval(*elevation_range(meta))


def dataset_base_interval(params: Params, meta: Meta) -> float:
    """The paper's base interval, from the selected value's whole range."""
    field = _field(params, meta)
    if field is not None:
        return auto_base_interval(float(field["min"]), float(field["max"]))
    return auto_base_interval(*elevation_range(meta))


def resolve_base_interval(params: Params, meta: Meta, visible_base: float | None = None) -> float:
    """The base interval in use: manual, the visible range's, or the paper's (``resolveBaseInterval``)."""
    source = base_interval_source(params, visible_base)
    if source == "manual":
        return float(params["baseInterval"])
    if source == "visible" and visible_base is not None:
        return float(visible_base)
    return dataset_base_interval(params, meta)


def resolve_tiers(params: Params, meta: Meta, visible_base: float | None = None) -> list[dict[str, Any]]:
    """The five tiers with derived values filled in (see ``resolveTiers``)."""
    B = resolve_base_interval(params, meta, visible_base)
    extent = horizontal_extent(meta)
    is_field = _field(params, meta) is not None
    out = []
    for tier, row in zip(params["tiers"], TIER_TABLE, strict=True):
        interval = tier["interval"] if tier["interval"] is not None else row["interval"] * B
        half = tier["halfThickness"]
        if half is None:
            if is_field:
                half = FIELD_HALF_FRACTION * interval
            else:
                half = (THICK_FRACTION if row["thick"] else THIN_FRACTION) * extent
        out.append(
            {
                "enabled": bool(tier["enabled"] and params["contours"]),
                "interval": float(interval),
                "offset": float(tier["offset"] if tier["offset"] is not None else row["offset"] * B),
                "color": hex_to_rgb(tier["color"]),
                "halfThickness": float(half),
                "spacing": float(interval),
            }
        )
    for t in out:
        t["spacing"] = line_spacing(out, t)
    return out


def line_spacing(tiers: list[dict[str, Any]], t: dict[str, Any]) -> float:
    """Distance from tier ``t``'s lines to those of the enabled tiers of equal interval listed before it (``lineSpacing``).

    A tier listed first keeps its own interval: where tiers 1 and 2 crowd,
    tier 2 fades first and tier 1, drawn over it, keeps the index lines (as
    a map drops intermediate lines first).
    """
    D = t["interval"]
    spacing = D
    for u in tiers[: tiers.index(t)]:
        if not u["enabled"] or not t["enabled"] or abs(u["interval"] - D) > 1e-9 * D:
            continue
        delta = (((u["offset"] - t["offset"]) % D) + D) % D
        delta = min(delta, D - delta)
        if delta > 1e-9 * D:
            spacing = min(spacing, delta)
    return float(spacing)


def smoothstep(e0: float, e1: float, x: float) -> float:
    """Hermite smoothstep as GLSL defines it."""
    t = min(1.0, max(0.0, (x - e0) / (e1 - e0)))
    return t * t * (3 - 2 * t)


def lod_fade(e: float, D: float) -> float:
    """Weight of a tier of interval ``D`` on a tile of vertical error ``e``."""
    return 1 - smoothstep(LOD_FADE_START * D, LOD_FADE_END * D, e)


def drawable_tiers(tiers: list[dict[str, Any]], e: float) -> list[int]:
    """Indices of enabled tiers drawn at full weight on a tile of error ``e``."""
    return [i for i, t in enumerate(tiers) if t["enabled"] and e <= LOD_FADE_START * t["interval"]]


def visible_tiers(tiers: list[dict[str, Any]], e: float) -> list[int]:
    """Indices of enabled tiers drawn at all on a tile of error ``e``."""
    return [i for i, t in enumerate(tiers) if t["enabled"] and lod_fade(e, t["interval"]) > 0]


def finest_interval_in_view(
    tiers: list[dict[str, Any]], px_per_metre: float, slope: float, density: dict[str, Any]
) -> float | None:
    """Finest enabled interval whose lines lie more than ``density.minPx`` apart."""
    best: float | None = None
    for t in tiers:
        if not t["enabled"]:
            continue
        spacing = (t["spacing"] / max(slope, 1e-6)) * px_per_metre
        if density["enabled"] and spacing <= density["minPx"]:
            continue
        if best is None or t["interval"] < best:
            best = t["interval"]
    return best
