"""``/api/datasets/{id}/annotations``: marks, their replies, and GeoJSON export/import.

Bodies are read here and checked by :mod:`isohypse.annotations.models`, so a
bad one is one line (422), or 413 past its byte limit. Marks need only
coordinates: a dataset that is still building may be marked.
"""

from __future__ import annotations

import asyncio
import re
from typing import Any, TypeVar

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from ...annotations.exchange import decode_geojson, export_dataset, import_dataset
from ...annotations.facts import load_facts
from ...annotations.models import (
    MAX_BODY_BYTES,
    MarkIn,
    MarkPatch,
    ReplyIn,
    body_schema,
    parse_body,
)
from ...errors import InvalidParameter, LimitExceeded, NotFound, UnsupportedFormat
from ...store.files import safe_filename
from ..access import PrincipalDep, requires
from ..deps import ServicesDep

router = APIRouter(tags=["annotations"])

_ID = re.compile(r"^[0-9a-f]{32}$")
_NO_STORE = {"Cache-Control": "no-store"}
M = TypeVar("M", bound=BaseModel)


def check_entity(entity_id: str, what: str) -> str:
    """``entity_id`` if it could be an id (32 hex digits), else NotFound."""
    if not _ID.match(entity_id):
        raise NotFound(f"no {what} {entity_id[:40]!r}")
    return entity_id


def version_param(value: str | None, *, required: bool = True) -> int | None:
    """The ``?version=N`` of a deletion (the version the client saw)."""
    if value is None:
        if required:
            raise InvalidParameter("version=N (the version you are deleting) is required")
        return None
    if not value.isdigit() or int(value) < 1:
        raise InvalidParameter("version must be a positive integer")
    return int(value)


def require_json(request: Request) -> None:
    """Refuse bodies not declared JSON (415).

    A cross-site HTML form can post ``text/plain`` without the browser asking
    first; JSON cannot be sent cross-site without CORS allowing it, so
    requiring it keeps other sites from writing marks in ``--public`` mode.
    """
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind != "application/json" and not kind.endswith("+json"):
        raise UnsupportedFormat(f"send the body as application/json, not {kind[:60] or 'nothing'}")


async def read_body(request: Request, limit: int) -> bytes:
    """The request body, refused with 413 as soon as it passes ``limit`` bytes."""
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > limit:
        raise LimitExceeded(f"body larger than {limit} bytes")
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise LimitExceeded(f"body larger than {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def read_model(request: Request, model: type[M]) -> M:
    require_json(request)
    return parse_body(model, await read_body(request, MAX_BODY_BYTES))


def no_store_json(body: Any, status: int = 200,
                  headers: dict[str, str] | None = None) -> JSONResponse:
    """A JSON answer that no cache keeps (marks change under the same URL)."""
    return JSONResponse(body, status_code=status, headers={**_NO_STORE, **(headers or {})})


_MARK = "/api/datasets/{dataset_id}/annotations"


@router.get(_MARK, openapi_extra=requires("view"))
async def list_marks(dataset_id: str, services: ServicesDep) -> JSONResponse:
    """``{"annotations": [Mark...], "seq": n}``: stream changes from ``?since=n`` to stay current."""
    seq, marks = await asyncio.to_thread(services.stores.annotations.snapshot, dataset_id)
    return no_store_json({"annotations": [m.to_dict() for m in marks], "seq": seq})


@router.post(_MARK, status_code=201,
             openapi_extra={**requires("edit"), **body_schema(MarkIn)})
async def create_mark(dataset_id: str, request: Request, services: ServicesDep,
                      principal: PrincipalDep) -> JSONResponse:
    """A new mark (version 1), attributed to the caller."""
    body = await read_model(request, MarkIn)
    mark = await asyncio.to_thread(services.stores.annotations.create_mark, dataset_id, body,
                                   author=principal.user, share_id=principal.share_id)
    return no_store_json(mark.to_dict(), 201, {"Location": f"{_MARK.format(dataset_id=dataset_id)}/{mark.id}"})


@router.get(_MARK + "/{mark_id}", openapi_extra=requires("view"))
async def get_mark(dataset_id: str, mark_id: str, services: ServicesDep) -> JSONResponse:
    check_entity(mark_id, "mark")
    mark = await asyncio.to_thread(services.stores.annotations.require_mark, dataset_id, mark_id)
    return no_store_json(mark.to_dict())


@router.patch(_MARK + "/{mark_id}",
              openapi_extra={**requires("edit"), **body_schema(MarkPatch)},
              responses={409: {"description": "Stale version: `current` holds the stored mark"}})
async def update_mark(dataset_id: str, mark_id: str, request: Request, services: ServicesDep,
                      principal: PrincipalDep) -> JSONResponse:
    """Change fields of the ``version`` the caller edited; 409 with the current mark if stale."""
    check_entity(mark_id, "mark")
    body = await read_model(request, MarkPatch)
    mark = await asyncio.to_thread(services.stores.annotations.update_mark, dataset_id, mark_id,
                                   body.version, body.changes(), author=principal.user)
    return no_store_json(mark.to_dict())


@router.delete(_MARK + "/{mark_id}", status_code=204, openapi_extra=requires("edit"),
               responses={409: {"description": "Stale version: `current` holds the stored mark"}})
async def delete_mark(dataset_id: str, mark_id: str, services: ServicesDep,
                      principal: PrincipalDep, version: str | None = None) -> Response:
    """Delete ``?version=N`` of a mark and its replies."""
    check_entity(mark_id, "mark")
    v = version_param(version)
    assert v is not None
    await asyncio.to_thread(services.stores.annotations.delete_mark, dataset_id, mark_id, v,
                            author=principal.user)
    return Response(status_code=204)


@router.get(_MARK + "/{mark_id}/replies", openapi_extra=requires("view"))
async def list_replies(dataset_id: str, mark_id: str, services: ServicesDep) -> JSONResponse:
    """``{"replies": [Reply...]}``, oldest first."""
    check_entity(mark_id, "mark")
    replies = await asyncio.to_thread(services.stores.annotations.list_replies, dataset_id, mark_id)
    return no_store_json({"replies": [r.to_dict() for r in replies]})


@router.post(_MARK + "/{mark_id}/replies", status_code=201,
             openapi_extra={**requires("edit"), **body_schema(ReplyIn)})
async def add_reply(dataset_id: str, mark_id: str, request: Request, services: ServicesDep,
                    principal: PrincipalDep) -> JSONResponse:
    check_entity(mark_id, "mark")
    body = await read_model(request, ReplyIn)
    reply = await asyncio.to_thread(services.stores.annotations.add_reply, dataset_id, mark_id,
                                    body.text, author=principal.user, share_id=principal.share_id)
    return no_store_json(reply.to_dict(), 201)


@router.delete(_MARK + "/{mark_id}/replies/{reply_id}", status_code=204,
               openapi_extra=requires("edit"))
async def delete_reply(dataset_id: str, mark_id: str, reply_id: str, services: ServicesDep,
                       principal: PrincipalDep) -> Response:
    check_entity(mark_id, "mark")
    check_entity(reply_id, "reply")
    await asyncio.to_thread(services.stores.annotations.delete_reply, dataset_id, mark_id,
                            reply_id, author=principal.user)
    return Response(status_code=204)


_GEOJSON = "/api/datasets/{dataset_id}/annotations.geojson"


@router.get(_GEOJSON, openapi_extra=requires("view"),
            responses={200: {"content": {"application/geo+json": {}}}})
async def export_geojson(dataset_id: str, services: ServicesDep) -> JSONResponse:
    """Every mark as an RFC 7946 FeatureCollection (lon/lat where the dataset's CRS is known)."""
    doc = await asyncio.to_thread(export_dataset, services.stores, dataset_id)
    name = safe_filename(f"{doc.get('name') or dataset_id}-marks.geojson")
    return JSONResponse(doc, media_type="application/geo+json",
                        headers={**_NO_STORE,
                                 "Content-Disposition": f'attachment; filename="{name}"'})


@router.post(_GEOJSON, status_code=201, openapi_extra={
    **requires("edit"),
    "requestBody": {"required": True, "content": {"application/geo+json": {}, "application/json": {}}},
}, responses={413: {"description": "Body larger than limits.importBytes"},
              422: {"description": "Not GeoJSON, or a feature breaks a mark's limits"}})
async def import_geojson(dataset_id: str, request: Request, services: ServicesDep,
                         principal: PrincipalDep) -> JSONResponse:
    """Import a FeatureCollection: ``{"imported", "annotations", "skipped": [{"index", "reason"}]}``.

    Features that cannot be marks (no geometry, a GeometryCollection, a
    polygon with holes, off the surface without z) are skipped and listed.
    """
    require_json(request)
    raw = await read_body(request, load_facts().limit("importBytes"))
    doc = await asyncio.to_thread(decode_geojson, raw)
    result = await asyncio.to_thread(import_dataset, services.stores, dataset_id, doc,
                                     author=principal.user, share_id=principal.share_id)
    return no_store_json(result, 201)
