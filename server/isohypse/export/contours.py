"""Contour lines of a stitched mesh as GeoJSON LineStrings: the exporter's side of :mod:`isohypse.contours`.

The lines are the contour kernel's (:func:`isohypse.contours.contour`: a
vertex on a level counts as above it, segments joined into lines and
rings, higher ground on the left) and the text is its GeoJSON writer's
(:mod:`isohypse.contours.geojson`), as ``isohypse contours`` writes them
from a source file; here the mesh is a level of a tileset.

Positions are ``[lon, lat, z]`` (RFC 7946, WGS 84) when the tileset's CRS
is known, else ``[x, y, z]`` in the tileset's projected frame; the
collection says which in ``"isohypse:frame"`` and gives the CRS in
``"isohypse:crs"``, the convention of ``isohypse annotations export``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from ..contours import MAX_LEVELS, choose_levels, contour, geojson
from ..errors import InvalidParameter
from .mesh import StitchedMesh
from .writing import write_atomically

F64 = npt.NDArray[np.float64]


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


def contour_lines(mesh: StitchedMesh, levels: Sequence[float]) -> list[ContourLine]:
    """Every contour line of ``mesh`` at ``levels``, in level order."""
    c = contour(mesh.positions, mesh.faces, np.asarray(levels, dtype=np.float64))
    out = []
    for i in range(len(c)):
        p = c.points(i)
        out.append(ContourLine(c.elevation(i), np.column_stack([p, np.full(len(p), c.elevation(i))]),
                               bool(c.closed[i])))
    return out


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
    frame = geojson.choose_frame(mesh.crs, frame)
    z = mesh.positions[:, 2]
    if levels is not None:
        if interval is not None:
            raise InvalidParameter("give levels or an interval, not both")
        if not 0 < len(levels) <= MAX_LEVELS:
            raise InvalidParameter(f"levels must be 1..{MAX_LEVELS} finite numbers")
        chosen = choose_levels(float(z.min()), float(z.max()), levels=levels)
    else:
        if interval is None:
            interval = float(mesh.meta.get("baseInterval") or 0.0) or 10.0
        chosen = choose_levels(float(z.min()), float(z.max()), interval=interval, offset=mesh.sea_level)
    lines = contour(mesh.positions, mesh.faces, chosen)
    positions = geojson.positions(lines, mesh.crs, frame)
    members = {"name": f"{mesh.name} contours", "isohypse:crs": mesh.crs,
               "isohypse:level": mesh.level, "isohypse:seaLevel": mesh.sea_level}
    pieces = geojson.pieces(lines, positions, mesh.crs, members)

    def body(fh: IO[bytes]) -> None:
        for piece in pieces:
            fh.write(piece)

    write_atomically(out, body)
    return {"lines": len(positions), "levels": len(chosen), "interval": interval, "frame": frame}
