"""``GET /api/datasets/{id}/thumbnail.png``: a server-side picture of a ready dataset.

``view`` is the viewer's URL-hash encoding (``docs/view-state.md``) or the
id of a saved view, drawn with its marks (``render/views.py``); without it
the default map view frames the whole surface. Width and height are at
most 4096 (else 422); a malformed view is 422 with the reason; a full render
queue is 503 with ``Retry-After``, a machine without EGL 503 saying so. PNGs are cached
on disk per dataset (``cache/<id>/thumbnails``) under a key of the build and
every parameter, so a repeated request is a file read. The render pool is
created on first use and attached to the app's services (closed at shutdown).

All datasets' caches share one bound (``--thumbnail-cache-mb``, least
recently used out first, never into the disk's last free space), made on
first use like the pool.
"""

from __future__ import annotations

import asyncio
import os
from typing import TYPE_CHECKING

from fastapi import APIRouter, Query, Request, Response

from ...render.cache import CacheBudget, PngCache
from ...render.views import resolve_view
from ..access import PrincipalDep, requires
from ..deps import Services, ServicesDep, ready_tileset

if TYPE_CHECKING:  # the GL stack loads on the first thumbnail, not at app start
    from ...render.service import RenderService

router = APIRouter(tags=["thumbnails"])

_EXTENSION = "render"
_CACHE_EXTENSION = "thumbnail-cache"


def render_service(services: Services) -> RenderService:
    """The app's render pool, made on first use (the event loop thread only, so no race)."""
    from ...render.service import RenderService

    svc = services.extensions.get(_EXTENSION)
    if svc is None:
        workers = max(1, min(2, os.cpu_count() or 1))
        svc = RenderService(workers=workers)
        services.extensions[_EXTENSION] = svc
        services.closers.append(svc.close)
    assert isinstance(svc, RenderService)
    return svc


def thumbnail_cache(services: Services, dataset_id: str) -> PngCache:
    """The PNG cache of ``dataset_id`` under the app's one budget (made on first use)."""
    budget = services.extensions.get(_CACHE_EXTENSION)
    if budget is None:
        # The same free-space margin as uploads (507): a picture is never
        # cached into the space an upload would be refused for.
        budget = CacheBudget(services.stores.files.cache_root(),
                             services.settings.thumbnail_cache_mb << 20,
                             keep_free=services.settings.min_free_disk_mb << 20)
        services.extensions[_CACHE_EXTENSION] = budget
    assert isinstance(budget, CacheBudget)
    return PngCache(services.stores.files.cache_dir(dataset_id) / "thumbnails", budget)


@router.get(
    "/api/datasets/{dataset_id}/thumbnail.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "The picture"},
               304: {"description": "Not modified"},
               404: {"description": "No such dataset or saved view"},
               409: {"description": "Dataset not ready"},
               503: {"description": "Too many renders queued (Retry-After), or no OpenGL on the server"},
               422: {"description": "Size over 4096 or malformed view state (reason in detail)"}},
    openapi_extra=requires("view"),
)
async def thumbnail(
    dataset_id: str,
    request: Request,
    services: ServicesDep,
    principal: PrincipalDep,
    w: int = Query(320, description="width in pixels, 1..4096"),
    h: int = Query(240, description="height in pixels, 1..4096"),
    view: str | None = Query(None, description="view state (the viewer's URL hash, v1;...) or a saved view id"),
) -> Response:
    folder = await ready_tileset(services, dataset_id)
    state, marks = await asyncio.to_thread(resolve_view, services.stores.annotations, dataset_id, view)
    svc = render_service(services)
    job = await asyncio.to_thread(svc.job, folder, w, h, state, marks=marks)
    cache = thumbnail_cache(services, dataset_id)
    key = svc.key(job, dataset_id)
    etag = f'"{key[:32]}"'
    shared = "public" if principal.role == "public" else "private"
    headers = {"ETag": etag, "Cache-Control": f"{shared}, max-age=300"}
    if request.headers.get("if-none-match") == etag:
        return Response(status_code=304, headers=headers)
    png = await asyncio.to_thread(cache.get, key)
    headers["X-Isohypse-Cache"] = "hit" if png is not None else "miss"
    if png is None:
        png = await asyncio.wrap_future(svc.submit(job))
        await asyncio.to_thread(cache.put, key, png)
    return Response(png, media_type="image/png", headers=headers)
