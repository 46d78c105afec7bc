"""``GET /api/datasets/{id}/measure``: profile, lengths, area and volumes at full resolution.

``geometry`` is a GeoJSON geometry (URL-encoded): a ``Point``/``MultiPoint``
(heights), a ``LineString`` (the profile, exact at every triangle edge, and
the horizontal and surface lengths) or a ``Polygon`` (area, surface area, and
the volume above and below ``level``, default the dataset's sea level).
Positions are longitude/latitude where the dataset has a CRS (RFC 7946),
else projected; ``frame=projected`` forces the latter. Every answer states
what it was read at and within what (``error``: level, vertical and
horizontal error, slope and bound, see ``isohypse.readoff``). Bad geometry is
422, too large a geometry or area 413, a dataset not built 409.

The kernels are compiled by numba on the first measurement of an
installation (tens of seconds on a busy machine) and loaded from its disk
cache afterwards (under a second per process).
"""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse

from ...errors import InvalidParameter
from ...readoff.fullres import FullResolution, MeasureLimits
from ...readoff.geometry import parse_geometry
from ..access import requires
from ..deps import ServicesDep, ready_tileset

router = APIRouter(tags=["read-off"])


def _measure(folder: Any, geometry: str, level: float | None, frame: str | None) -> dict[str, Any]:
    full = FullResolution(folder, MeasureLimits())
    kind, xy, used = parse_geometry(geometry, full.tileset.meta.get("crs"), frame, full.limits.vertices)
    sea = full.tileset.meta.get("seaLevel")
    ref = float(level) if level is not None else float(sea) if isinstance(sea, int | float) else 0.0
    out = full.measure(kind, xy, ref)
    return {"kind": kind, "frame": used, "units": full.tileset.meta.get("units", "m"), **out}


@router.get(
    "/api/datasets/{dataset_id}/measure",
    responses={200: {"description": "The measurement and its error bound"},
               404: {"description": "No such dataset"},
               409: {"description": "Dataset not ready"},
               413: {"description": "Geometry or the area it covers too large"},
               422: {"description": "Malformed geometry, frame or level"}},
    openapi_extra=requires("view"),
)
async def measure(
    dataset_id: str,
    services: ServicesDep,
    geometry: str = Query(..., description="GeoJSON Point, MultiPoint, LineString or Polygon (one ring)"),
    level: float | None = Query(None, description="reference height for volumes (m); default the sea level"),
    frame: str | None = Query(None, description="wgs84 (lon/lat) or projected; default wgs84 where the dataset has a CRS"),
) -> JSONResponse:
    folder = await ready_tileset(services, dataset_id)
    if level is not None and not (-1e7 < level < 1e7):
        raise InvalidParameter("level must be a finite height in metres")
    out = await asyncio.to_thread(_measure, folder, geometry, level, frame)
    return JSONResponse(out, headers={"Cache-Control": "private, max-age=60"})
