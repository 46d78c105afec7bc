"""``GET /api/datasets/{id}/events``: server-sent events of progress and status.

Each event's data is the dataset as ``GET /api/datasets/{id}`` returns it.
The event name is ``progress`` while queued or building, then ``ready`` or
``failed`` (the stream ends), or ``deleted``. Progress is read from the
database, so any server sharing it can stream any job.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator

from fastapi import APIRouter
from fastapi.responses import StreamingResponse

from ...store.datasets import TERMINAL
from ..access import requires
from ..deps import Services, ServicesDep
from ..models import DatasetOut

router = APIRouter(tags=["datasets"])

POLL_S = 0.25
KEEPALIVE_S = 15.0


def _event(name: str, data: str) -> str:
    return f"event: {name}\ndata: {data}\n\n"


async def _stream(services: Services, dataset_id: str) -> AsyncIterator[str]:
    repo = services.stores.datasets
    yield "retry: 2000\n\n"
    last: tuple[object, ...] | None = None
    last_sent = time.monotonic()
    while True:
        ds = await asyncio.to_thread(repo.get, dataset_id)
        if ds is None:
            yield _event("deleted", json.dumps({"id": dataset_id}))
            return
        key = (ds.status, round(ds.progress, 3), ds.stage)
        if key != last:
            last = key
            name = ds.status if ds.status in TERMINAL else "progress"
            yield _event(name, DatasetOut.of(ds).model_dump_json())
            last_sent = time.monotonic()
            if ds.status in TERMINAL:
                return
        elif time.monotonic() - last_sent > KEEPALIVE_S:
            yield ": keepalive\n\n"
            last_sent = time.monotonic()
        await asyncio.sleep(POLL_S)


@router.get(
    "/api/datasets/{dataset_id}/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}},
                     "description": "Events `progress`, then `ready` or `failed`"},
               404: {"description": "No such dataset"}},
    openapi_extra=requires("view"),
)
async def dataset_events(dataset_id: str, services: ServicesDep) -> StreamingResponse:
    await asyncio.to_thread(services.stores.datasets.require, dataset_id)
    return StreamingResponse(
        _stream(services, dataset_id),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
