"""``GET /api/datasets/{id}/changes``: live changes to marks, replies and views (server-sent events).

``event: hello`` with the current seq, then one ``event: change`` per change
(``id:`` its seq), after ``Last-Event-ID`` or ``?since=`` (the header wins: it
is what a reconnecting browser sends), else from now. Every stream of the app
is fed by one :class:`~isohypse.annotations.live.ChangeHub`.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from ...annotations.live import ChangeHub
from ...errors import InvalidParameter
from ..access import PrincipalDep, requires
from ..deps import Services, ServicesDep

router = APIRouter(tags=["annotations"])

HUB_KEY = "change-hub"


def change_hub(services: Services) -> ChangeHub:
    """The app's hub, made on first use (inside the app's loop) and closed at shutdown."""
    hub = services.extensions.get(HUB_KEY)
    if hub is None:
        shares = services.stores.shares

        def active_shares(hashes: list[str]) -> set[str]:
            return {s.id for s in shares.active_by_hash(hashes)}

        hub = services.extensions[HUB_KEY] = ChangeHub(services.stores.annotations,
                                                       active_shares=active_shares)
        services.closers.append(hub.close)
    assert isinstance(hub, ChangeHub)
    return hub


def _seq(value: str | None, what: str) -> int | None:
    if value is None or value.strip() == "":
        return None
    value = value.strip()
    if not value.isdigit() or len(value) > 18:
        raise InvalidParameter(f"{what} must be a change seq (a non-negative integer)")
    return int(value)


@router.get(
    "/api/datasets/{dataset_id}/changes",
    response_class=StreamingResponse,
    openapi_extra=requires("view"),
    responses={200: {"content": {"text/event-stream": {}},
                     "description": "`hello`, then `change` events"}},
)
async def dataset_changes(dataset_id: str, request: Request, services: ServicesDep,
                          principal: PrincipalDep, since: str | None = None) -> StreamingResponse:
    """Live changes; a stream opened with a key ends within seconds of its revocation."""
    start = _seq(request.headers.get("last-event-id"), "Last-Event-ID")
    if start is None:
        start = _seq(since, "since")
    await asyncio.to_thread(services.stores.datasets.require, dataset_id)
    return StreamingResponse(
        change_hub(services).stream(
            dataset_id, start, share_id=None if principal.admin else principal.share_id,
            key_hashes=principal.key_hashes),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
