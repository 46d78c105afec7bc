"""Shading parameters and the camera view, with defaults from dataset metadata.

Twin of ``web/src/core/params.ts``: the same structure as plain dicts with
the same keys (camelCase, as in the JSON the viewer exchanges), the same
defaults for the same metadata. Defaults, ranges and codes live in
``shaders/params.json`` (``schema.py``); those that depend on the dataset are
computed here from ``meta``, ``asset.extras.isohypse`` of the tileset
(contract 3).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

from .schema import schema_defaults

Params = dict[str, Any]
View = dict[str, Any]
Meta = dict[str, Any]

#: Vertical field of view of the 3D view, degrees (not in the view state).
FOV_DEG = 45.0

TIER_COLORS = {"red": "#e01010", "black": "#141414", "gray": "#808080"}

#: Default tiers of shading.md section 3, as multiples of the base interval.
TIER_TABLE: list[dict[str, Any]] = [
    {"interval": 1.0, "offset": 0.0, "color": TIER_COLORS["red"], "thick": True},
    {"interval": 1.0, "offset": 0.5, "color": TIER_COLORS["black"], "thick": True},
    {"interval": 0.1, "offset": 0.0, "color": TIER_COLORS["red"], "thick": False},
    {"interval": 0.1, "offset": 0.05, "color": TIER_COLORS["black"], "thick": False},
    {"interval": 0.01, "offset": 0.0, "color": TIER_COLORS["gray"], "thick": False},
]

#: Default half-thicknesses as fractions of the horizontal extent (see params.ts).
THICK_FRACTION = 0.0025
THIN_FRACTION = 0.001


def horizontal_extent(meta: Meta) -> float:
    """Larger side of the bounds, metres (1 if degenerate)."""
    lo, hi = meta["bounds"]
    e = max(hi[0] - lo[0], hi[1] - lo[1])
    return float(e) if e > 0 else 1.0


def elevation_range(meta: Meta) -> tuple[float, float]:
    """``(min, max)`` elevation from ``elevation``, else from the bounds."""
    el = meta.get("elevation")
    if el:
        return float(el["min"]), float(el["max"])
    lo, hi = meta["bounds"]
    return float(lo[2]), float(hi[2])


def nice_floor(x: float) -> float:
    """1, 2 or 5 times a power of ten, the nearest at or below ``x``."""
    if not (x > 0) or not math.isfinite(x):
        return 1.0
    p = math.pow(10, math.floor(math.log10(x)))
    m = x / p
    f = 5 if m >= 5 - 1e-9 else 2 if m >= 2 - 1e-9 else 1
    return f * p


def default_exaggeration(meta: Meta) -> float:
    """Relief about a twentieth of the extent, 1-2-5 rounded, within 1..100."""
    zmin, zmax = elevation_range(meta)
    relief = zmax - zmin
    if not (relief > 0):
        return 1.0
    e = nice_floor((0.05 * horizontal_extent(meta)) / relief)
    return float(min(100.0, max(1.0, e)))


def in_metres(meta: Meta) -> bool:
    """Whether the dataset's heights are metres (``inMetres``)."""
    units = meta.get("units")
    return units is None or str(units).lower() in ("m", "metre", "metres", "meter", "meters")


def default_mapping_kind(meta: Meta) -> str:
    """``absolute`` for heights in metres; else ``linear``, or ``histogram`` for a
    surface wholly on one side of sea level (``defaultMappingKind``)."""
    if in_metres(meta):
        return "absolute"
    lo, hi = elevation_range(meta)
    sea = meta.get("seaLevel")
    sea = float(sea) if sea is not None else 0.0
    hist = meta.get("histogram")
    one_sided = lo >= sea or hi <= sea
    return "histogram" if one_sided and hist and len(hist.get("counts") or []) > 0 else "linear"


def _target(meta: Meta, _tier: int | None = None) -> list[float]:
    lo, hi = meta["bounds"]
    return [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2]


def _distance(meta: Meta, _tier: int | None = None) -> float:
    # The whole surface with a 10 % margin in a square viewport.
    lo, hi = meta["bounds"]
    size = max(hi[0] - lo[0], hi[1] - lo[1], 1e-9)
    return float((1.1 * size) / (2 * math.tan((FOV_DEG * math.pi) / 360)))


def _sea_level(meta: Meta, _tier: int | None = None) -> float:
    sea = meta.get("seaLevel")
    return float(sea) if sea is not None else 0.0


#: The defaults the schema derives from the dataset (``{"derive": name}`` in
#: ``shaders/params.json``); the same names as ``DERIVATIONS`` in params.ts.
DERIVATIONS: dict[str, Callable[[Meta, int | None], Any]] = {
    "seaLevel": _sea_level,
    "exaggeration": lambda meta, _tier: default_exaggeration(meta),
    "mappingKind": lambda meta, _tier: default_mapping_kind(meta),
    "tierColor": lambda _meta, tier: TIER_TABLE[tier or 0]["color"],
    "target": _target,
    "distance": _distance,
}


def default_params(meta: Meta) -> Params:
    """Default shading parameters for a dataset (same as ``defaultParams``)."""
    return schema_defaults("params", meta, DERIVATIONS)


def default_view(meta: Meta) -> View:
    """Map view, north up, the whole surface with a 10 % margin (square viewport)."""
    return schema_defaults("view", meta, DERIVATIONS)


def merge_params(base: Params, patch: dict[str, Any]) -> Params:
    """Merge a partial update (groups merged one level deep, tiers per index)."""
    out = copy.deepcopy(base)
    for key, value in patch.items():
        if value is None and key not in ("field", "pivot", "baseInterval"):
            continue
        if key == "tiers" and isinstance(value, list):
            for i, t in enumerate(value[:5]):
                if t:
                    out["tiers"][i] = {**out["tiers"][i], **t}
        elif isinstance(value, dict):
            out[key] = {**out.get(key, {}), **value}
        else:
            out[key] = value
    return out
