"""Marks as GeoJSON (RFC 7946) and back.

Export writes ``[lon, lat, z]`` when the dataset's CRS is known
(``"isohypse:frame": "wgs84"``), else ``[x, y, z]`` in the dataset's
projected frame (``"isohypse:frame": "projected"``); both say the CRS in
``"isohypse:crs"``. Degrees are rounded to 9 decimals (0.1 mm), metres to 4,
and import keeps exactly what it reads, so export -> import into another
dataset of the same surface -> export gives the same features (new ids).

Import takes that and plain GeoJSON (QGIS): unknown properties are kept in
the mark's ``properties``; positions without z get the surface's height
under them; ``Multi*`` geometries become one mark per part; what cannot be a
mark (no geometry, a GeometryCollection, a polygon with holes, a position
off the surface without z) is skipped and listed with its reason. A feature
that could be a mark but breaks a limit refuses the whole import (422).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import crs as crs_mod
from ..errors import InvalidParameter
from ..store.annotations import Mark
from ..store.rows import iso_or_none, parse_time
from .facts import load_facts
from .models import MarkIn, parse_value

DEGREE_DECIMALS = 9
METRE_DECIMALS = 4
#: Property names that are fields of a mark, not free properties.
RESERVED = ("title", "note", "category", "colour", "author", "created_at", "updated_at",
            "version", "replies", "id", "kind")
_GEOMETRY = {"point": "Point", "polyline": "LineString", "polygon": "Polygon"}

#: ``heights(xy (n, 2) float64) -> (n,) float64``, NaN off the surface.
Heights = Callable[[np.ndarray], np.ndarray]


def frame_of(crs: dict[str, Any] | None) -> str:
    """``"wgs84"`` when positions can be written as lon/lat for this CRS, else ``"projected"``."""
    return "wgs84" if crs and crs_mod.can_geolocate(crs) else "projected"


def _round(values: np.ndarray, decimals: int) -> list[float]:
    # +0.0 turns -0.0 into 0.0, so that a rounded zero reads back alike.
    return [float(v) + 0.0 for v in np.round(values, decimals)]


def _positions_out(coords: list[list[float]], crs: dict[str, Any] | None) -> list[list[float]]:
    a = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    if frame_of(crs) == "wgs84":
        assert crs is not None
        lon, lat = crs_mod.to_lonlat(a[:, 0], a[:, 1], crs)
        xs, ys = _round(lon, DEGREE_DECIMALS), _round(lat, DEGREE_DECIMALS)
    else:
        xs, ys = _round(a[:, 0], METRE_DECIMALS), _round(a[:, 1], METRE_DECIMALS)
    zs = _round(a[:, 2], METRE_DECIMALS)
    return [[x, y, z] for x, y, z in zip(xs, ys, zs, strict=True)]


def feature(mark: Mark, crs: dict[str, Any] | None) -> dict[str, Any]:
    """One mark as a GeoJSON Feature."""
    pos = _positions_out(mark.coordinates, crs)
    geometry: dict[str, Any]
    if mark.kind == "point":
        geometry = {"type": "Point", "coordinates": pos[0]}
    elif mark.kind == "polyline":
        geometry = {"type": "LineString", "coordinates": pos}
    else:
        geometry = {"type": "Polygon", "coordinates": [[*pos, pos[0]]]}
    props: dict[str, Any] = dict(mark.properties)
    props.update(title=mark.title, note=mark.note, category=mark.category, colour=mark.colour,
                 author=mark.author, created_at=mark.created_at, updated_at=mark.updated_at)
    return {"type": "Feature", "id": mark.id, "geometry": geometry, "properties": props}


def export_collection(marks: Sequence[Mark], crs: dict[str, Any] | None,
                      name: str | None = None) -> dict[str, Any]:
    """A FeatureCollection of ``marks`` of a dataset whose ``Surface.crs`` is ``crs`` (None: unknown)."""
    doc: dict[str, Any] = {"type": "FeatureCollection"}
    if name:
        doc["name"] = name
    doc["isohypse:frame"] = frame_of(crs)
    doc["isohypse:crs"] = dict(crs) if crs else {"kind": "unknown"}
    doc["features"] = [feature(m, crs) for m in marks]
    return doc


# -- import ---------------------------------------------------------------------


@dataclass
class Parsed:
    """Marks read from a FeatureCollection and what was left out.

    Attributes
    ----------
    marks : list of MarkIn
    provenance : list of dict
        Per mark, ``author``/``created_at``/``updated_at`` the file gave (kept on import).
    skipped : list of dict
        ``{"index": feature index, "reason": str}`` for every feature not imported.
    """

    marks: list[MarkIn] = field(default_factory=list)
    provenance: list[dict[str, Any]] = field(default_factory=list)
    skipped: list[dict[str, Any]] = field(default_factory=list)


def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InvalidParameter("coordinates must be finite numbers")
    return float(v)


def _ring(pos: list[Any]) -> list[Any]:
    # GeoJSON closes rings; a mark's polygon ring is implicitly closed.
    if len(pos) >= 2 and pos[0] == pos[-1]:
        return pos[:-1]
    return pos


def _parts(geometry: Any) -> tuple[list[tuple[str, list[Any]]], str | None]:
    """``[(kind, raw positions), ...]`` of a geometry, or a reason to skip it."""
    if not isinstance(geometry, dict):
        return [], "no geometry"
    gtype, coords = geometry.get("type"), geometry.get("coordinates")
    if gtype not in ("Point", "LineString", "Polygon", "MultiPoint", "MultiLineString",
                     "MultiPolygon"):
        return [], f"unsupported geometry {str(gtype)[:40]}"
    if not isinstance(coords, list):
        raise InvalidParameter(f"{gtype} without a coordinates list")
    singles = coords if gtype.startswith("Multi") else [coords]
    base = gtype.removeprefix("Multi")
    out: list[tuple[str, list[Any]]] = []
    for part in singles:
        if base == "Point":
            out.append(("point", [part]))
        elif base == "LineString":
            out.append(("polyline", part if isinstance(part, list) else []))
        else:
            if not isinstance(part, list) or not part:
                raise InvalidParameter("a Polygon needs an exterior ring")
            if len(part) > 1:
                return [], "polygon with holes (marks have one ring)"
            ring = part[0] if isinstance(part[0], list) else []
            out.append(("polygon", _ring(ring)))
    return out, None


def _to_frame(raw: list[Any], *, lonlat: bool, crs: dict[str, Any] | None,
              heights: Heights | None) -> tuple[list[list[float]] | None, str | None]:
    """Positions in the dataset frame, or a reason to skip them (off the surface without z)."""
    if len(raw) > load_facts().max_vertices:
        raise InvalidParameter(f"at most {load_facts().max_vertices} vertices, got {len(raw)}")
    xy = np.empty((len(raw), 2))
    z = np.full(len(raw), np.nan)
    for i, p in enumerate(raw):
        if not isinstance(p, list) or len(p) < 2:
            raise InvalidParameter("each position must be [x, y] or [x, y, z]")
        xy[i] = _number(p[0]), _number(p[1])
        if len(p) >= 3 and p[2] is not None:
            z[i] = _number(p[2])
    if lonlat:
        if np.any(np.abs(xy[:, 1]) > 90) or np.any(np.abs(xy[:, 0]) > 360):
            raise InvalidParameter("longitude/latitude out of range (is the file in degrees?)")
        assert crs is not None
        x, y = crs_mod.from_lonlat(xy[:, 0], xy[:, 1], crs)
        xy = np.c_[x, y]
        if not np.isfinite(xy).all():
            raise InvalidParameter("positions cannot be projected into the dataset's frame")
    missing = np.isnan(z)
    if missing.any():
        if heights is None:
            return None, "positions without z, and the dataset has no surface built to sample"
        z[missing] = heights(xy[missing])
        if np.isnan(z).any():
            return None, "a position without z lies off the surface"
    return np.c_[xy, z].tolist(), None


def _iso_or_none(v: Any) -> str | None:
    if not isinstance(v, str) or len(v) > 64:
        return None
    return iso_or_none(parse_time(v))


def parse_collection(doc: Any, crs: dict[str, Any] | None, heights: Heights | None) -> Parsed:
    """Marks from a GeoJSON FeatureCollection (or one Feature) for a dataset of ``crs``.

    Parameters
    ----------
    doc : dict
        The decoded file.
    crs : dict or None
        The dataset's ``Surface.crs`` (None: not known, e.g. not built yet).
    heights : callable or None
        ``xy (n, 2) -> z (n,)`` sampling the dataset's surface, for positions without z.

    Raises
    ------
    InvalidParameter
        Not GeoJSON, coordinates in degrees for a dataset without a CRS, or a
        feature that breaks a mark's limits (the message names its index).
    """
    if isinstance(doc, dict) and doc.get("type") == "Feature":
        doc = {"type": "FeatureCollection", "features": [doc]}
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise InvalidParameter("body must be a GeoJSON FeatureCollection")
    features = doc.get("features")
    if not isinstance(features, list):
        raise InvalidParameter("FeatureCollection without a features list")
    frame = doc.get("isohypse:frame")
    if frame not in (None, "wgs84", "projected"):
        raise InvalidParameter("isohypse:frame must be 'wgs84' or 'projected'")
    geolocated = frame_of(crs) == "wgs84"
    if frame == "wgs84" and not geolocated:
        raise InvalidParameter("the file is in longitude/latitude but this dataset's frame has "
                               "no known CRS; export it in the dataset's projected frame")
    # Plain GeoJSON is WGS 84 (RFC 7946) unless the dataset has no CRS to turn degrees into.
    lonlat = frame != "projected" and geolocated
    out = Parsed()
    for index, f in enumerate(features):
        try:
            if not isinstance(f, dict) or f.get("type") != "Feature":
                raise InvalidParameter("not a Feature")
            parts, reason = _parts(f.get("geometry"))
            if reason is not None:
                out.skipped.append({"index": index, "reason": reason})
                continue
            props = f.get("properties") or {}
            if not isinstance(props, dict):
                raise InvalidParameter("properties must be an object")
            for kind, raw in parts:
                coords, reason = _to_frame(raw, lonlat=lonlat, crs=crs, heights=heights)
                if coords is None:
                    out.skipped.append({"index": index, "reason": reason})
                    continue
                title = props.get("title", props.get("name", ""))
                mark = parse_value(MarkIn, {
                    "kind": kind, "coordinates": coords,
                    "title": title if isinstance(title, str) else str(title),
                    "note": props.get("note") if isinstance(props.get("note"), str) else "",
                    "category": props.get("category"),
                    "properties": {k: v for k, v in props.items() if k not in RESERVED},
                })
                out.marks.append(mark)
                author = props.get("author")
                out.provenance.append({
                    "author": author[:80] if isinstance(author, str) and author.strip() else None,
                    "created_at": _iso_or_none(props.get("created_at")),
                    "updated_at": _iso_or_none(props.get("updated_at")),
                })
        except InvalidParameter as exc:
            raise InvalidParameter(f"feature {index}: {exc}") from None
    return out
