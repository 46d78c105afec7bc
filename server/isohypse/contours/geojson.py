"""Contour lines as a GeoJSON FeatureCollection, written in pieces so large answers stream.

Positions are ``[lon, lat, z]`` (RFC 7946, WGS 84) when the mesh's CRS is
known, else, or when asked (``frame="projected"``), ``[x, y, z]`` in its
projected frame with a ``crs`` member naming the EPSG code where there is
one (not RFC 7946, but what GDAL and QGIS read). Each feature is one
LineString with its level as ``properties.elevation`` and whether it is a
ring as ``properties.closed``. Degrees are rounded to 9 decimals and metres
to 4 (both about 0.1 mm); points that rounding makes equal to the one
before are dropped, so no step has zero length.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import crs as crs_mod
from ..errors import InputError, InvalidParameter
from .lines import Contours
from .text import coordinates

FRAMES = ("wgs84", "projected")
DEGREE_DECIMALS, METRE_DECIMALS = 9, 4
#: Features per piece written: about 1 MB for typical lines.
FEATURES_PER_PIECE = 500


def choose_frame(crs: dict[str, Any], frame: str | None) -> str:
    """``frame`` checked against ``crs``; default lon/lat where the CRS is known.

    Raises
    ------
    InvalidParameter
        An unknown frame, or lon/lat asked for a mesh of no known CRS.
    """
    can = crs_mod.can_geolocate(crs)
    if frame is None:
        return "wgs84" if can else "projected"
    if frame not in FRAMES:
        raise InvalidParameter(f"frame must be 'wgs84' or 'projected', got {frame!r}")
    if frame == "wgs84" and not can:
        raise InvalidParameter("the surface has no known CRS: its contours can only be written "
                               "in its own frame")
    return frame


@dataclass(frozen=True)
class Positions:
    """Lines ready to write: rounded positions in the output frame, repeats dropped.

    Attributes
    ----------
    x, y : (p,) float64
    offsets : (l + 1,) int64
        Line ``i`` of the :class:`Contours` is ``x[offsets[i]:offsets[i + 1]]``.
    lines : (w,) int64
        The lines to write (those rounding left at least 2 points, 4 for a ring).
    frame : str
    """

    x: npt.NDArray[np.float64]
    y: npt.NDArray[np.float64]
    offsets: npt.NDArray[np.int64]
    lines: npt.NDArray[np.int64]
    frame: str

    def __len__(self) -> int:
        return int(len(self.lines))


def positions(c: Contours, crs: dict[str, Any], frame: str) -> Positions:
    """The positions of ``c`` in ``frame`` (see :func:`choose_frame`), rounded."""
    if frame == "wgs84":
        x, y = crs_mod.to_lonlat(c.x, c.y, crs)
        decimals = DEGREE_DECIMALS
    else:
        x, y = c.x, c.y
        decimals = METRE_DECIMALS
    x = np.round(x, decimals) + 0.0  # + 0.0: no "-0.0" in the text
    y = np.round(y, decimals) + 0.0
    keep = np.ones(len(x), bool)
    keep[1:] = (x[1:] != x[:-1]) | (y[1:] != y[:-1])
    keep[c.offsets[:-1]] = True  # a line's first point is never a repeat of the line before
    kept_before = np.concatenate([[0], np.cumsum(keep)])
    offsets = kept_before[c.offsets]
    n = np.diff(offsets)
    lines = np.flatnonzero(np.where(c.closed, n >= 4, n >= 2))
    return Positions(x[keep], y[keep], offsets, lines, frame)


def pieces(
    c: Contours,
    p: Positions,
    crs: dict[str, Any],
    members: dict[str, Any] | None = None,
) -> Iterator[bytes]:
    """The FeatureCollection of ``c``, as UTF-8 pieces to write or stream in order.

    The positions' text is made here, before the first piece (so a refusal
    comes before anything is sent); the pieces are joined as they are taken.

    Parameters
    ----------
    c : Contours
        Lines in the frame of ``crs``.
    p : Positions
        From :func:`positions`.
    crs : dict
        A ``Surface.crs``.
    members : dict, optional
        Further top-level members (JSON values), written before ``features``.
    """
    head: dict[str, Any] = {"type": "FeatureCollection"}
    if p.frame == "projected" and crs.get("epsg"):
        head["crs"] = {"type": "name",
                       "properties": {"name": f"urn:ogc:def:crs:EPSG::{int(crs['epsg'])}"}}
    head["isohypse:frame"] = p.frame
    head.update(members or {})
    decimals = DEGREE_DECIMALS if p.frame == "wgs84" else METRE_DECIMALS
    heights = c.levels[c.level_index]
    big = max(float(np.abs(p.x).max(initial=0.0)), float(np.abs(p.y).max(initial=0.0)))
    if big * 10.0**decimals >= 9e18 or float(np.abs(heights).max(initial=0.0)) >= 1e14:
        raise InputError("coordinates too large to write as GeoJSON")
    text, ends = coordinates(p.x, p.y, heights, p.offsets, p.lines, decimals, METRE_DECIMALS)
    start = json.dumps(head, separators=(",", ":"), allow_nan=False)[:-1] + ',"features":['
    return _joined(c, p, start.encode("utf-8"), text.tobytes(), ends, heights)


def _joined(c: Contours, p: Positions, start: bytes, raw: bytes, ends: npt.NDArray[np.int64],
            heights: npt.NDArray[np.float64]) -> Iterator[bytes]:
    yield start
    out: list[bytes] = []
    for n, i in enumerate(p.lines.tolist()):
        props = (f'}},"properties":{{"elevation":{json.dumps(float(heights[i]))},'
                 f'"closed":{"true" if c.closed[i] else "false"}}}}}')
        out.append(b'{"type":"Feature","geometry":{"type":"LineString","coordinates":'
                   if n == 0 else b',{"type":"Feature","geometry":{"type":"LineString","coordinates":')
        out.append(raw[ends[n]:ends[n + 1]])
        out.append(props.encode("ascii"))
        if len(out) >= 3 * FEATURES_PER_PIECE:
            yield b"".join(out)
            out = []
    out.append(b"]}\n")
    yield b"".join(out)
