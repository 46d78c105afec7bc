"""The web app: ``/`` start page, ``/view/{id}`` viewer, ``/assets/...``.

Files come from ``settings.web_dir`` (``web/dist``, built by ``npm run
build``). Hashed assets are immutable; the two pages are revalidated each time
(their ETag changes when the app is rebuilt).
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from ...errors import NotFound
from ..access import requires
from ..content import IMMUTABLE, REVALIDATE, respond
from ..deps import Services, ServicesDep

router = APIRouter(tags=["web"], include_in_schema=False)


async def _page(services: Services, request: Request, name: str) -> Response:
    root = services.settings.web_dir
    try:
        entry = await services.content.local_file(root, name)
    except NotFound:
        # Not the path: an answer never tells a client where the server keeps its files.
        raise NotFound(f"the web app is not built ({name} missing): run npm run build, "
                       "or set ISOHYPSE_WEB_DIR") from None
    return respond(request, entry, REVALIDATE)


@router.api_route("/", methods=["GET", "HEAD"], openapi_extra=requires("public"))
async def start_page(request: Request, services: ServicesDep) -> Response:
    return await _page(services, request, "index.html")


@router.api_route("/view/{dataset_id}", methods=["GET", "HEAD"], openapi_extra=requires("public"))
async def viewer_page(dataset_id: str, request: Request, services: ServicesDep) -> Response:
    # Served for any id: the page itself reports a missing dataset.
    return await _page(services, request, "view.html")


@router.api_route("/assets/{path:path}", methods=["GET", "HEAD"], openapi_extra=requires("public"))
async def asset(path: str, request: Request, services: ServicesDep) -> Response:
    entry = await services.content.local_file(services.settings.web_dir / "assets", path)
    return respond(request, entry, IMMUTABLE)


@router.api_route("/{name}", methods=["GET", "HEAD"], openapi_extra=requires("public"))
async def top_level_file(name: str, request: Request, services: ServicesDep) -> Response:
    """Files Vite copies from ``web/public`` to the top of ``web/dist`` (favicon...)."""
    if name.endswith(".html"):
        raise NotFound(f"no such file: {name!r}")
    entry = await services.content.local_file(services.settings.web_dir, name)
    return respond(request, entry, REVALIDATE)
