"""``/tiles/{id}/...``: the tileset of a ready dataset, cached hard.

Content never changes under an id, so responses are ``immutable`` with a
strong ETag of the bytes; JSON goes gzip-compressed when the client accepts
it; ``If-None-Match`` is answered 304. Paths that try to leave the tileset
(``..``, absolute, hidden files) are 404.
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from ..access import principal_of, requires
from ..content import IMMUTABLE, IMMUTABLE_PRIVATE, respond
from ..deps import ServicesDep

router = APIRouter(tags=["tiles"])


@router.get(
    "/tiles/{dataset_id}/{path:path}",
    responses={200: {"content": {"application/json": {}, "model/gltf-binary": {}}},
               304: {"description": "Not modified"},
               404: {"description": "No such dataset or file"},
               409: {"description": "Dataset not ready"}},
    openapi_extra=requires("view"),
)
async def tile(dataset_id: str, path: str, request: Request, services: ServicesDep) -> Response:
    # The principal is read off the request, not through a dependency: on the
    # hottest route, each dependency FastAPI solves is measurable.
    entry = await services.content.tile(dataset_id, path)
    public = principal_of(request).role == "public"
    return respond(request, entry, IMMUTABLE if public else IMMUTABLE_PRIVATE)


router.add_api_route("/tiles/{dataset_id}/{path:path}", tile, methods=["HEAD"],
                     include_in_schema=False, openapi_extra=requires("view"))
