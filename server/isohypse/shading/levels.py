"""Level-of-detail rule: screen-space error AND vertical error vs the finest tier.

Twin of ``web/src/core/levels.ts``; the server renderer picks tiles with it
exactly as the viewer does. ``camera`` is a dict ``{projection,
viewportHeight, orthoHeight?, fovDeg?, exaggeration}``, ``tile`` a dict
``{geometricError, distance, slope}``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from .params import FOV_DEG, Params
from .tiers import LOD_FADE_START, finest_interval_in_view

MAX_SCREEN_ERROR_PX = 2.0


def slope_from_box(dx: float, dy: float, dz: float) -> float:
    """Height of a box over its larger side (errs low, so towards refining)."""
    return max(1e-3, dz / max(dx, dy, 1e-9))


def box_height_range(box: Sequence[float]) -> tuple[float, float]:
    """Lowest and highest z of a 3D Tiles ``boundingVolume.box`` (``boxHeightRange``)."""
    half = abs(box[5]) + abs(box[8]) + abs(box[11])
    return float(box[2] - half), float(box[2] + half)


def visible_height_range(boxes: Iterable[Sequence[float]]) -> tuple[float, float] | None:
    """Union of the boxes' height ranges: the visible range of the drawn tiles (None if none)."""
    lo, hi = math.inf, -math.inf
    for b in boxes:
        a, c = box_height_range(b)
        lo, hi = min(lo, a), max(hi, c)
    return (lo, hi) if lo <= hi else None


def pixels_per_metre(camera: dict[str, Any], distance: float) -> float:
    """Pixels per metre at ``distance`` (3d) or anywhere (map)."""
    if camera["projection"] == "map":
        return camera["viewportHeight"] / max(camera.get("orthoHeight") or 1.0, 1e-12)
    fov = (camera.get("fovDeg") or FOV_DEG) * math.pi / 180
    return camera["viewportHeight"] / (2 * max(distance, 1e-9) * math.tan(fov / 2))


def screen_space_error(camera: dict[str, Any], tile: dict[str, Any]) -> float:
    """Screen-space error of a tile, pixels, exaggeration included."""
    return tile["geometricError"] * camera["exaggeration"] * pixels_per_metre(camera, tile["distance"])


def allowed_vertical_error(
    camera: dict[str, Any], tile: dict[str, Any], tiers: list[dict[str, Any]], params: Params
) -> float:
    """A quarter of the finest tier interval that shows on the tile (inf if none)."""
    if not params["contours"]:
        return math.inf
    D = finest_interval_in_view(
        tiers, pixels_per_metre(camera, tile["distance"]), tile["slope"], params["density"]
    )
    return math.inf if D is None else LOD_FADE_START * D


def refinement_error(
    camera: dict[str, Any],
    tile: dict[str, Any],
    tiers: list[dict[str, Any]],
    params: Params,
    max_screen_error: float = MAX_SCREEN_ERROR_PX,
) -> float:
    """One pixel figure, above ``max_screen_error`` exactly when refining is needed."""
    sse = screen_space_error(camera, tile)
    allowed = allowed_vertical_error(camera, tile, tiers, params)
    vertical = (
        (max_screen_error * tile["geometricError"]) / max(allowed, 1e-30) if math.isfinite(allowed) else 0.0
    )
    return max(sse, vertical)


def needs_refinement(
    camera: dict[str, Any],
    tile: dict[str, Any],
    tiers: list[dict[str, Any]],
    params: Params,
    max_screen_error: float = MAX_SCREEN_ERROR_PX,
) -> bool:
    """Whether a tile with children must be replaced by them."""
    return refinement_error(camera, tile, tiers, params, max_screen_error) > max_screen_error
