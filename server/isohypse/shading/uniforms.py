"""Params + tile record -> uniform values, per ``shaders/terrain.uniforms.json``.

Twin of ``web/src/core/uniforms.ts``. Values are floats/ints or flat lists
(matrices column-major, arrays of vectors flattened), which moderngl's
``program[name].value`` / ``.write`` accept after packing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from .includes import SHADERS_DIR
from .lut import ABSOLUTE_BREAKS, LUT_SIZE, hex_to_rgb, lut_colors, make_mapping
from .params import THICK_FRACTION, Meta, Params, horizontal_extent
from .schema import direct_uniforms, uniform_code
from .tiers import (
    FIELD_HALF_FRACTION,
    LOD_FADE_END,
    LOD_FADE_START,
    resolve_base_interval,
    resolve_tiers,
)

UniformValues = dict[str, float | int | list[float]]

_IDENTITY4 = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]


def uniform_map() -> dict[str, Any]:
    """The uniform map of the terrain program (``shaders/terrain.uniforms.json``)."""
    table: dict[str, Any] = json.loads((SHADERS_DIR / "terrain.uniforms.json").read_text(encoding="utf-8"))
    return table


def rotation_of(m: Sequence[float]) -> list[float]:
    """Upper-left 3x3 of a column-major 4x4, column-major."""
    return [float(m[i]) for i in (0, 1, 2, 4, 5, 6, 8, 9, 10)]


def light_vector(azimuth_deg: float, elevation_deg: float) -> list[float]:
    """Unit vector towards the light in the data frame (azimuth from north, clockwise)."""
    az = azimuth_deg * math.pi / 180
    el = elevation_deg * math.pi / 180
    return [math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)]


def _mat3_mul(m: list[float], v: list[float]) -> list[float]:
    return [
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    ]


def _normalise(v: list[float]) -> list[float]:
    n = math.hypot(*v) or 1.0
    return [c / n for c in v]


#: Map mode: width in pixels of an index tier's lines per unit of V0.
MAP_MAJOR_PX = 2.5
#: Map mode: a tier's weight follows its half-thickness over an index tier's default, within these bounds...
MAP_RATIO_RANGE = (0.4, 2.0)
#: ... to the power of this (the default 2.5 : 1 in half-thickness gives 2 : 1 in pixels).
MAP_RATIO_EXPONENT = 0.75
#: Map mode: the finest tier (its interval below every other enabled tier's) is drawn this much thinner (under 1.1 px a line flickers between pixels).
MAP_FINEST_FACTOR = 0.9


def index_half_thickness(params: Params, meta: Meta) -> float:
    """Default half-thickness of an index tier (tiers 1, 2): what map mode scales weights from."""
    if field_index(params, meta) >= 0:
        return FIELD_HALF_FRACTION * resolve_base_interval(params, meta)
    return THICK_FRACTION * horizontal_extent(meta)


def map_line_half_px(tiers: list[dict[str, Any]], reference: float, v0: float) -> list[float]:
    """Half-widths in pixels of each tier's lines in map mode (``mapLineHalfPx``).

    A printed map's weights, the same at every zoom: a tier whose
    half-thickness is an index tier's default is ``2.5 * v0`` px wide, the
    others follow their half-thickness over that (within 0.4..2, to the
    power 0.75: the default thin tiers become 1.26 px), and the finest tier,
    where it is finer than every other enabled tier, is 0.9 times thinner
    still (1.13 px).

    Parameters
    ----------
    tiers : list of dict
        Resolved tiers (``resolve_tiers``), five.
    reference : float
        ``index_half_thickness``, value units.
    v0 : float
        ``fading.v0``, pixels.

    Returns
    -------
    list of 5 float
    """
    intervals = [t["interval"] for t in tiers if t["enabled"]]
    finest, coarse = (min(intervals), max(intervals)) if intervals else (0.0, 0.0)
    lo, hi = MAP_RATIO_RANGE
    out = []
    for t in tiers:
        ratio = min(hi, max(lo, t["halfThickness"] / reference)) if reference > 0 else 1.0
        px = MAP_MAJOR_PX * v0 * math.pow(ratio, MAP_RATIO_EXPONENT)
        if finest < coarse and t["interval"] <= finest * (1 + 1e-9):
            px *= MAP_FINEST_FACTOR
        out.append(px / 2)
    return out


def field_index(params: Params, meta: Meta) -> int:
    """Index of the selected field in ``meta["fields"]``, -1 for elevation/unknown."""
    if params.get("field") is None:
        return -1
    for i, f in enumerate(meta.get("fields") or []):
        if f["name"] == params["field"]:
            return i
    return -1


def frame_uniforms(
    params: Params,
    meta: Meta,
    projection_matrix: Sequence[float],
    view_matrix: Sequence[float],
    viewport: tuple[float, float],
    visible_base: float | None = None,
    view_slope: float | None = None,
) -> UniformValues:
    """Uniforms shared by all tiles of a frame.

    Parameters
    ----------
    params, meta
        Shading parameters and ``asset.extras.isohypse``.
    projection_matrix : sequence of 16 float
        View -> clip, column-major.
    view_matrix : sequence of 16 float
        World -> view, column-major; world axes parallel to the data frame.
    viewport : (float, float)
        Drawing-buffer width and height, pixels.
    visible_base : float, optional
        The base interval that follows the visible range (``visible_base_interval``
        of the tiles in view), used when ``params["baseInterval"]`` is ``"visible"``.
    view_slope : float, optional
        The slope density fading judges every tier from (``levels.view_slope``
        of the tiles in view); None: each fragment's smooth normal judges.
    """
    mapping = make_mapping(params, meta)
    tiers = resolve_tiers(params, meta, visible_base)
    rot = rotation_of(view_matrix)
    colors = lut_colors(params)
    light = params["light"]
    return {
        "u_projectionMatrix": [float(x) for x in projection_matrix],
        "u_dataToView": rot,
        "u_exaggeration": float(params["exaggeration"]),
        "u_valueSource": 1 if field_index(params, meta) >= 0 else 0,
        "u_viewport": [float(viewport[0]), float(viewport[1])],
        **direct_uniforms(params),
        "u_mapping": uniform_code("mapping.kind", mapping.kind),
        "u_mappingPower": float(params["mapping"]["power"]),
        "u_mappingScale": [mapping.scales[0], mapping.scales[1]],
        "u_histCdf": mapping.samples if mapping.samples is not None else [0.0] * 64,
        "u_histRange": [mapping.domain.min, mapping.domain.max],
        "u_tintBreaks": [float(b) for b in ABSOLUTE_BREAKS],
        "u_lut": [c for h in colors[:LUT_SIZE] for c in hex_to_rgb(h)],
        "u_lutStepped": 1 if params["lut"]["stepped"] else 0,
        "u_contours": 1 if params["contours"] and any(t["enabled"] for t in tiers) else 0,
        "u_tierEnabled": [1.0 if t["enabled"] else 0.0 for t in tiers],
        "u_tierInterval": [t["interval"] for t in tiers],
        "u_tierOffset": [t["offset"] for t in tiers],
        "u_tierHalfWidth": [t["halfThickness"] for t in tiers],
        "u_tierSpacing": [t["spacing"] for t in tiers],
        "u_tierHalfWidthK": [math.pow(t["halfThickness"], params["fading"]["k"]) for t in tiers],
        "u_tierLinePx": map_line_half_px(tiers, index_half_thickness(params, meta), float(params["fading"]["v0"])),
        "u_tierColor": [c for t in tiers for c in t["color"]],
        "u_fadingMode": uniform_code("fading.mode", params["fading"]["mode"]),
        "u_density": [
            1.0 if params["density"]["enabled"] else 0.0,
            float(params["density"]["minPx"]),
            float(params["density"]["maxPx"]),
        ],
        "u_viewSlope": -1.0 if view_slope is None else float(view_slope),
        "u_lodFade": [LOD_FADE_START, LOD_FADE_END],
        "u_lightDirection": _normalise(_mat3_mul(rot, light_vector(light["azimuth"], light["elevation"]))),
        "u_shininess": [float(params["water"]["shininess"]), float(params["land"]["shininess"])],
        "u_specular": [float(params["water"]["specular"]), float(params["land"]["specular"])],
    }


def tile_uniforms(
    params: Params,
    meta: Meta,
    tile: dict[str, Any],
    model_view_matrix: Sequence[float] = _IDENTITY4,
) -> UniformValues:
    """Uniforms of one tile (``tile``: node ``extras.isohypse``, contract 3).

    ``h`` affine with sea level folded in, field affine with the pivot folded
    in (both float64 here), vertical error, and the model-view matrix the
    renderer composed in float64.
    """
    i = field_index(params, meta)
    scale = offset = 0.0
    if i >= 0:
        f = meta["fields"][i]
        fields = tile.get("fields") or []
        a, b = fields[i] if i < len(fields) else (1.0, 0.0)
        pivot = params.get("pivot")
        pivot = float(pivot) if pivot is not None else (f["min"] + f["max"]) / 2
        scale, offset = float(a), float(b) - pivot
    return {
        "u_modelViewMatrix": [float(x) for x in model_view_matrix],
        "u_hScale": float(tile["hScale"]),
        "u_hOffset": float(tile["hOffset"]) - float(params["seaLevel"]),
        "u_fieldScale": scale,
        "u_fieldOffset": offset,
        "u_tileError": float(tile["geometricError"]),
    }


def check_against_map(values: UniformValues, scope: str) -> None:
    """Raise ``ValueError`` unless ``values`` holds exactly the map's ``scope`` uniforms, sized by type.

    Used by the tests and available to renderers as a guard.
    """
    sizes = {"float": 1, "int": 1, "vec2": 2, "vec3": 3, "vec4": 4, "mat3": 9, "mat4": 16}
    spec = {k: v for k, v in uniform_map()["uniforms"].items() if v["scope"] == scope}
    if set(values) != set(spec):
        raise ValueError(f"{scope} uniforms differ from the map: {sorted(set(values) ^ set(spec))}")
    for name, s in spec.items():
        n = sizes[s["type"]] * s.get("count", 1)
        v = values[name]
        got = len(v) if isinstance(v, list) else 1
        if got != n:
            raise ValueError(f"{name}: {got} numbers, the map says {n}")
