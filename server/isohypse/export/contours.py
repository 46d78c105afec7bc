"""Contour lines of a stitched mesh as GeoJSON LineStrings (marching triangles, numpy).

For each level L, a vertex is above when ``z >= L``; a triangle with
vertices on both sides is crossed by one segment joining the points where
L cuts its two changing edges, interpolated linearly in float64. The point
on an edge is computed once per edge (from its lower-numbered vertex), so
the two triangles beside an edge share it bit for bit, and segments are
joined into lines through those shared edge points. Segments run with
higher ground on their left; a line that comes back to its start is closed
(first position repeated, as GeoJSON rings are).

Positions are ``[lon, lat, z]`` (RFC 7946, WGS 84) when the tileset's CRS
is known, else ``[x, y, z]`` in the tileset's projected frame; the
collection says which in ``"isohypse:frame"`` and gives the CRS in
``"isohypse:crs"``, the convention of ``isohypse annotations export``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from ..errors import InvalidParameter
from .mesh import StitchedMesh
from .writing import write_atomically

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

#: Most levels one export may ask for (each is a pass over every triangle).
MAX_LEVELS = 5000
#: Degrees to 9 decimals (0.1 mm), metres to 4, as the marks' GeoJSON export.
DEGREE_DECIMALS, METRE_DECIMALS = 9, 4


@dataclass
class ContourLine:
    """One connected contour line.

    Attributes
    ----------
    elevation : float
        The level (m).
    points : (k, 3) float64
        Projected-frame positions along the line, z equal to ``elevation``.
    closed : bool
        Whether the last point is the first (a ring).
    """

    elevation: float
    points: F64
    closed: bool


def contour_levels(zmin: float, zmax: float, interval: float, base: float = 0.0) -> F64:
    """Every ``base + k * interval`` within ``[zmin, zmax]``, (n,) float64.

    Raises
    ------
    InvalidParameter
        ``interval`` not a positive finite number, or more than :data:`MAX_LEVELS` levels.
    """
    if not (isinstance(interval, int | float) and math.isfinite(interval) and interval > 0):
        raise InvalidParameter(f"interval must be a positive number of metres, got {interval!r}")
    k0 = math.ceil((zmin - base) / interval)
    k1 = math.floor((zmax - base) / interval)
    if k1 - k0 + 1 > MAX_LEVELS:
        raise InvalidParameter(f"interval {interval:g} m gives {k1 - k0 + 1} levels over "
                               f"{zmin:g}..{zmax:g} m; at most {MAX_LEVELS}")
    return base + np.arange(k0, k1 + 1, dtype=np.float64) * interval


def segments(positions: F64, faces: I64, level: float) -> tuple[I64, I64, dict[int, F64]]:
    """Where ``level`` crosses the mesh: one segment per crossed triangle.

    Parameters
    ----------
    positions : (n, 3) float64
    faces : (m, 3) int64
        Counter-clockwise seen from above.
    level : float

    Returns
    -------
    start, end : (s,) int64
        Edge keys (``lo * n + hi`` of the edge's vertex indices) of each
        segment's first and last point; higher ground on the left.
    points : dict of int to (3,) float64
        The crossing point of each edge key (computed once per edge).
    """
    n = len(positions)
    z = positions[:, 2]
    above = z[faces] >= level  # (m, 3)
    count = above.sum(axis=1)
    crossed = (count == 1) | (count == 2)
    f = faces[crossed]
    a = above[crossed]
    # ccw edge k runs from vertex k to vertex k+1: "down" leaves the high side, "up" enters it.
    nxt = np.roll(np.arange(3), -1)
    down = a & ~a[:, nxt]
    up = ~a & a[:, nxt]
    rows = np.arange(len(f))
    kd, ku = np.argmax(down, axis=1), np.argmax(up, axis=1)

    def key(k: I64) -> I64:
        i, j = f[rows, k], f[rows, nxt[k]]
        out: I64 = np.minimum(i, j) * n + np.maximum(i, j)
        return out

    start, end = key(kd), key(ku)
    edges = np.unique(np.concatenate([start, end]))
    lo, hi = edges // n, edges % n
    t = (level - z[lo]) / (z[hi] - z[lo])
    pts = positions[lo] + t[:, None] * (positions[hi] - positions[lo])
    pts[:, 2] = level
    return start, end, dict(zip(edges.tolist(), pts, strict=True))


def chain(start: I64, end: I64) -> list[tuple[list[int], bool]]:
    """Join directed segments into lines: lists of edge keys, and whether each is closed."""
    succ = dict(zip(start.tolist(), end.tolist(), strict=True))
    has_pred = set(end.tolist())
    lines: list[tuple[list[int], bool]] = []
    seen: set[int] = set()
    # Open lines first (they start at the mesh's border), then the rings left.
    heads = [s for s in succ if s not in has_pred] + list(succ)
    for head in heads:
        if head in seen:
            continue
        keys = [head]
        seen.add(head)
        k = head
        closed = False
        while k in succ:
            k = succ[k]
            if k == head:
                closed = True
                keys.append(k)
                break
            if k in seen:  # a non-manifold join: end here rather than loop
                keys.append(k)
                break
            seen.add(k)
            keys.append(k)
        lines.append((keys, closed))
    return lines


def contour_lines(mesh: StitchedMesh, levels: Sequence[float]) -> list[ContourLine]:
    """Every contour line of ``mesh`` at ``levels``, in level order."""
    out: list[ContourLine] = []
    for level in levels:
        start, end, points = segments(mesh.positions, mesh.faces, float(level))
        for keys, closed in chain(start, end):
            p = np.array([points[k] for k in keys])
            # A vertex exactly on the level makes zero-length steps: drop repeated points.
            keep = np.r_[True, np.any(p[1:] != p[:-1], axis=1)]
            p = p[keep]
            if closed and len(p) > 1 and not np.array_equal(p[0], p[-1]):
                p = np.vstack([p, p[:1]])
            if len(p) >= 2 and not (closed and len(p) < 4):
                out.append(ContourLine(float(level), p, closed))
    return out


def _round(values: F64, decimals: int) -> list[float]:
    return [float(v) + 0.0 for v in np.round(values, decimals)]


def feature_collection(mesh: StitchedMesh, lines: list[ContourLine], frame: str) -> dict[str, Any]:
    """The GeoJSON FeatureCollection of ``lines`` in ``frame`` (``"wgs84"`` or ``"projected"``)."""
    from .. import crs as crs_mod

    features = []
    for line in lines:
        x, y, z = line.points[:, 0], line.points[:, 1], line.points[:, 2]
        if frame == "wgs84":
            lon, lat = crs_mod.to_lonlat(x, y, mesh.crs)
            cols = [_round(lon, DEGREE_DECIMALS), _round(lat, DEGREE_DECIMALS)]
        else:
            cols = [_round(x, METRE_DECIMALS), _round(y, METRE_DECIMALS)]
        cols.append(_round(z, METRE_DECIMALS))
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": [list(c) for c in zip(*cols, strict=True)]},
            "properties": {"elevation": line.elevation, "closed": line.closed},
        })
    doc: dict[str, Any] = {"type": "FeatureCollection", "name": f"{mesh.name} contours"}
    if frame == "projected" and mesh.crs.get("epsg"):
        # Not RFC 7946, but what GDAL and QGIS read for a projected GeoJSON.
        doc["crs"] = {"type": "name", "properties": {"name": f"urn:ogc:def:crs:EPSG::{int(mesh.crs['epsg'])}"}}
    doc["isohypse:frame"] = frame
    doc["isohypse:crs"] = mesh.crs
    doc["isohypse:level"] = mesh.level
    doc["isohypse:seaLevel"] = mesh.sea_level
    doc["features"] = features
    return doc


def write(mesh: StitchedMesh, out: Path, *, levels: Sequence[float] | None = None,
          interval: float | None = None, frame: str | None = None) -> dict[str, Any]:
    """Write the contour lines of ``mesh`` as a GeoJSON file ``out``, atomically.

    Parameters
    ----------
    mesh : StitchedMesh
    out : Path
    levels : sequence of float, optional
        Elevations (m) to draw; default every ``interval`` from sea level.
    interval : float, optional
        Spacing (m); default the tileset's base interval.
    frame : {"wgs84", "projected"}, optional
        Default lon/lat when the CRS is known, else projected.

    Returns
    -------
    dict
        ``lines``, ``levels`` (how many), ``interval`` (or None), ``frame``.
    """
    from .. import crs as crs_mod

    can = crs_mod.can_geolocate(mesh.crs)
    if frame is None:
        frame = "wgs84" if can else "projected"
    if frame not in ("wgs84", "projected"):
        raise InvalidParameter(f"frame must be 'wgs84' or 'projected', got {frame!r}")
    if frame == "wgs84" and not can:
        raise InvalidParameter("the tileset has no known CRS: its contours can only be written "
                               "in its projected frame (frame='projected')")
    z = mesh.positions[:, 2]
    if levels is not None:
        if interval is not None:
            raise InvalidParameter("give levels or an interval, not both")
        try:
            chosen = np.asarray([float(v) for v in levels], dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidParameter("levels must be numbers (metres)") from None
        if not np.isfinite(chosen).all() or not 0 < len(chosen) <= MAX_LEVELS:
            raise InvalidParameter(f"levels must be 1..{MAX_LEVELS} finite numbers")
    else:
        if interval is None:
            interval = float(mesh.meta.get("baseInterval") or 0.0) or 10.0
        chosen = contour_levels(float(z.min()), float(z.max()), interval, mesh.sea_level)
    lines = contour_lines(mesh, chosen.tolist())
    doc = feature_collection(mesh, lines, frame)

    def body(fh: IO[bytes]) -> None:
        fh.write(json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8"))
        fh.write(b"\n")

    write_atomically(out, body)
    return {"lines": len(lines), "levels": len(chosen), "interval": interval, "frame": frame}
