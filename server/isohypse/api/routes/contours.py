"""``GET /api/datasets/{id}/contours.geojson``: exact contour lines of a ready dataset.

Computed from the dataset's uploaded source at full resolution (the file
the build read, read again with the same options), so the lines are those
of ``isohypse contours`` on that file. The surface last read is kept for the
next request (one per app), since a viewer asks again for each bounding box.
One computation runs at a time per app, in a worker thread; a few more wait,
and beyond that the answer is 503 with ``Retry-After``. The answer is bounded
(:data:`MAX_SEGMENTS` crossed triangles, about 40 bytes each in the text:
413 beyond it, saying how to narrow it) and streams as it is written.

``bbox`` is ``west,south,east,north`` in longitude/latitude when the
dataset's CRS is known (in the source's frame otherwise, or with
``crs=source``): the lines of every triangle that overlaps the box, not
clipped to it.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse

from ... import crs as crs_mod
from ...contours import choose_levels, contour, geojson, parse_levels
from ...errors import Conflict, InvalidParameter, Unavailable
from ...limits import refuse_over
from ...store.datasets import Dataset
from ...surface import Surface
from ..access import requires
from ..deps import Services, ServicesDep

router = APIRouter(tags=["contours"])

#: Most crossed triangles (summed over levels) in one answer.
MAX_SEGMENTS = 1_000_000
#: Requests that may wait for the one computation before the answer is 503.
MAX_WAITING = 4
_EXTENSION = "contours"


class _State:
    """Per app: the one computation at a time, and the surface read last."""

    def __init__(self) -> None:
        self.running = asyncio.Semaphore(1)
        self.waiting = 0
        self.lock = threading.Lock()
        self.surface: tuple[tuple[str, int, str | None], Surface] | None = None


def _state(services: Services) -> _State:
    st = services.extensions.get(_EXTENSION)
    if st is None:
        st = _State()
        services.extensions[_EXTENSION] = st
    assert isinstance(st, _State)
    return st


@dataclass(frozen=True)
class _Answer:
    lines: int
    body: Iterator[bytes]


def _surface(services: Services, st: _State, ds: Dataset) -> Surface:
    from ...readers import estimate, read

    key = (ds.id, ds.attempt, ds.finished_at)
    with st.lock:
        if st.surface is not None and st.surface[0] == key:
            return st.surface[1]
        st.surface = None  # let the old one go before the new one is read
    source = services.stores.files.source_path(ds.id, ds.filename)
    refuse_over(estimate(source), services.settings.job_memory_bytes, setting="ISOHYPSE_JOB_MEMORY_MB")
    surface = read(source, elevation_up=bool(ds.options.get("elevation_up", False)), name=ds.name)
    with st.lock:
        st.surface = (key, surface)
    return surface


def _parse_bbox(text: str) -> tuple[float, float, float, float]:
    try:
        w, s, e, n = (float(p) for p in text.split(","))
    except ValueError:
        raise InvalidParameter("bbox must be four numbers: west,south,east,north") from None
    if not (np.isfinite([w, s, e, n]).all() and w < e and s < n):
        raise InvalidParameter("bbox must be finite with west < east and south < north")
    return w, s, e, n


def _faces_in(surface: Surface, box: tuple[float, float, float, float], frame: str) -> np.ndarray:
    """The faces whose footprint overlaps ``box`` (in ``frame``)."""
    w, s, e, n = box
    if frame == "wgs84":
        # the box's outline in the source frame; its bounding rectangle holds the box
        t = np.linspace(0.0, 1.0, 33)
        lon = np.concatenate([w + (e - w) * t, np.full_like(t, e), e - (e - w) * t, np.full_like(t, w)])
        lat = np.concatenate([np.full_like(t, s), s + (n - s) * t, np.full_like(t, n), n - (n - s) * t])
        try:
            x, y = crs_mod.from_lonlat(lon, lat, surface.crs)
        except Exception:  # pyproj's errors for places the projection cannot reach
            x = y = np.array([np.inf])
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            raise InvalidParameter("bbox lies outside what the dataset's CRS can place")
        w, e, s, n = float(x.min()), float(x.max()), float(y.min()), float(y.max())
    xy = surface.vertices[:, :2][surface.faces]  # (m, 3, 2)
    lo, hi = xy.min(axis=1), xy.max(axis=1)
    keep = (hi[:, 0] >= w) & (lo[:, 0] <= e) & (hi[:, 1] >= s) & (lo[:, 1] <= n)
    out: np.ndarray = surface.faces[keep]
    return out


def _compute(services: Services, st: _State, ds: Dataset, interval: float | None, offset: float,
             levels: list[float] | None, bbox: tuple[float, float, float, float] | None,
             frame_asked: str | None) -> _Answer:
    surface = _surface(services, st, ds)
    frame = geojson.choose_frame(surface.crs, frame_asked)
    z = surface.vertices[:, 2]
    chosen = choose_levels(float(z.min()), float(z.max()), interval=interval, offset=offset, levels=levels)
    faces = surface.faces if bbox is None else _faces_in(surface, bbox, frame)
    lines = contour(surface.vertices, faces, chosen, max_segments=MAX_SEGMENTS)
    members = {"name": f"{ds.name} contours", "isohypse:crs": surface.crs,
               "isohypse:levels": chosen.tolist()}
    positions = geojson.positions(lines, surface.crs, frame)
    return _Answer(len(positions), geojson.pieces(lines, positions, surface.crs, members))


@router.get(
    "/api/datasets/{dataset_id}/contours.geojson",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/geo+json": {}},
                     "description": "A FeatureCollection of LineStrings, level in properties.elevation"},
               404: {"description": "No such dataset"},
               409: {"description": "Dataset not ready"},
               413: {"description": "An answer over the limit (fewer levels or a smaller bbox)"},
               422: {"description": "Bad interval, levels, bbox or crs"},
               503: {"description": "Too many contour requests waiting (Retry-After)"}},
    openapi_extra=requires("view"),
)
async def contours_geojson(
    dataset_id: str,
    services: ServicesDep,
    interval: float | None = Query(None, description="spacing of the levels (m)"),
    offset: float = Query(0.0, description="the level the interval counts from (m)"),
    levels: str | None = Query(None, max_length=20000, description="levels (m), comma-separated"),
    bbox: str | None = Query(None, max_length=200,
                             description="west,south,east,north (lon/lat where the CRS is known)"),
    crs: str | None = Query(None, description="lonlat (RFC 7946, the default where the CRS is known) "
                                              "or source (the source's projected frame)"),
) -> StreamingResponse:
    ds = await asyncio.to_thread(services.stores.datasets.require, dataset_id)
    if ds.status != "ready":
        raise Conflict(f"dataset {dataset_id} is {ds.status}, not ready")
    frames = {"lonlat": "wgs84", "source": "projected", None: None}
    if crs not in frames:
        raise InvalidParameter(f"crs must be 'lonlat' or 'source', got {crs!r}")
    asked = parse_levels(levels)
    if interval is None and not asked:
        raise InvalidParameter("give an interval or levels")
    box = _parse_bbox(bbox) if bbox is not None else None
    st = _state(services)
    if st.waiting >= MAX_WAITING:
        raise Unavailable("too many contour requests are waiting; try again shortly", retry_after=2)
    st.waiting += 1
    try:
        await st.running.acquire()
    finally:
        st.waiting -= 1
    try:
        answer = await asyncio.to_thread(_compute, services, st, ds, interval, offset, asked, box,
                                         frames[crs])
    finally:
        st.running.release()
    return StreamingResponse(answer.body, media_type="application/geo+json",
                             headers={"X-Isohypse-Lines": str(answer.lines),
                                      "Cache-Control": "private, max-age=300"})
