"""The GeoJSON geometry of a measurement request, into the dataset's frame.

One ``Point``/``MultiPoint`` (heights), ``LineString`` (profile and lengths)
or ``Polygon`` with one ring (area and volumes). Positions are longitude and
latitude (RFC 7946) when the dataset's CRS can be geolocated, else x, y of
its projected frame; ``frame="projected"`` takes projected positions either
way. Anything else is one line of :class:`InvalidParameter`.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import crs as crs_mod
from ..errors import InvalidParameter, LimitExceeded

F64 = npt.NDArray[np.float64]

#: Longest ``geometry`` text accepted (characters).
MAX_GEOMETRY_CHARS = 60_000
_KINDS = {"Point": "point", "MultiPoint": "point", "LineString": "line", "Polygon": "polygon"}


def parse_geometry(text: str, crs: dict[str, Any] | None, frame: str | None,
                   max_vertices: int) -> tuple[str, F64, str]:
    """(kind, (k, 2) positions in the tileset frame, frame read) of a GeoJSON geometry text.

    Parameters
    ----------
    text : str
        A GeoJSON geometry object (or a Feature holding one).
    crs : dict or None
        The dataset's ``asset.extras.isohypse.crs``.
    frame : {"wgs84", "projected"} or None
        How positions are given; None: lon/lat where the CRS allows, else projected.
    max_vertices : int
    """
    if len(text) > MAX_GEOMETRY_CHARS:
        raise LimitExceeded(f"geometry longer than {MAX_GEOMETRY_CHARS} characters")
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        raise InvalidParameter("geometry is not JSON") from None
    if isinstance(doc, dict) and doc.get("type") == "Feature":
        doc = doc.get("geometry")
    if not isinstance(doc, dict) or doc.get("type") not in _KINDS:
        raise InvalidParameter("geometry must be a GeoJSON Point, MultiPoint, LineString or Polygon")
    gtype = str(doc["type"])
    coords = doc.get("coordinates")
    if gtype == "Point":
        coords = [coords]
    elif gtype == "Polygon":
        if not isinstance(coords, list) or len(coords) == 0:
            raise InvalidParameter("a Polygon needs an exterior ring")
        if len(coords) > 1:
            raise InvalidParameter("polygons with holes are not measured")
        coords = coords[0]
    if not isinstance(coords, list):
        raise InvalidParameter("coordinates must be a list of positions")
    if len(coords) > max_vertices:
        raise LimitExceeded(f"at most {max_vertices} positions, got {len(coords)}")
    xy = np.empty((len(coords), 2))
    for i, p in enumerate(coords):
        if not isinstance(p, list) or len(p) < 2 or not all(_finite(v) for v in p[:2]):
            raise InvalidParameter("each position must be [x, y] of finite numbers")
        xy[i] = float(p[0]), float(p[1])
    kind = _KINDS[gtype]
    need = {"point": 1, "line": 2, "polygon": 4}[kind]
    if len(xy) < need:
        raise InvalidParameter(f"a {gtype} needs at least {need} positions")
    geolocated = bool(crs) and crs_mod.can_geolocate(crs or {})
    if frame is None:
        frame = "wgs84" if geolocated else "projected"
    if frame not in ("wgs84", "projected"):
        raise InvalidParameter("frame must be wgs84 or projected")
    if frame == "wgs84":
        if not geolocated:
            raise InvalidParameter("the dataset has no CRS to place longitude/latitude; give frame=projected")
        if np.any(np.abs(xy[:, 1]) > 90) or np.any(np.abs(xy[:, 0]) > 360):
            raise InvalidParameter("longitude/latitude out of range")
        assert crs is not None
        x, y = crs_mod.from_lonlat(xy[:, 0], xy[:, 1], crs)
        xy = np.c_[x, y]
        if not np.isfinite(xy).all():
            raise InvalidParameter("positions cannot be projected into the dataset's frame")
    return kind, xy, frame


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
