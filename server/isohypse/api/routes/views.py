"""``/api/datasets/{id}/views``: named views (a view state and the marks it shows)."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse

from ...annotations.models import ViewIn, ViewPatch, body_schema
from ..access import PrincipalDep, requires
from ..deps import ServicesDep
from .annotations import check_entity, no_store_json, read_model, version_param

router = APIRouter(tags=["annotations"])

_VIEWS = "/api/datasets/{dataset_id}/views"


@router.get(_VIEWS, openapi_extra=requires("view"))
async def list_views(dataset_id: str, services: ServicesDep) -> JSONResponse:
    """``{"views": [View...]}``, oldest first."""
    views = await asyncio.to_thread(services.stores.annotations.list_views, dataset_id)
    return no_store_json({"views": [v.to_dict() for v in views]})


@router.post(_VIEWS, status_code=201, openapi_extra={**requires("edit"), **body_schema(ViewIn)})
async def create_view(dataset_id: str, request: Request, services: ServicesDep,
                      principal: PrincipalDep) -> JSONResponse:
    """Save a view: ``{name, state: "v1;...", marks: null (all) | [mark ids]}``."""
    body = await read_model(request, ViewIn)
    view = await asyncio.to_thread(services.stores.annotations.create_view, dataset_id,
                                   name=body.name, state=body.state, marks=body.marks,
                                   author=principal.user)
    return no_store_json(view.to_dict(), 201,
                         {"Location": f"{_VIEWS.format(dataset_id=dataset_id)}/{view.id}"})


@router.get(_VIEWS + "/{view_id}", openapi_extra=requires("view"))
async def get_view(dataset_id: str, view_id: str, services: ServicesDep) -> JSONResponse:
    check_entity(view_id, "saved view")
    view = await asyncio.to_thread(services.stores.annotations.require_view, dataset_id, view_id)
    return no_store_json(view.to_dict())


@router.patch(_VIEWS + "/{view_id}", openapi_extra={**requires("edit"), **body_schema(ViewPatch)},
              responses={409: {"description": "Stale version: `current` holds the stored view"}})
async def update_view(dataset_id: str, view_id: str, request: Request, services: ServicesDep,
                      principal: PrincipalDep) -> JSONResponse:
    """Change fields of the ``version`` the caller edited; 409 with the current view if stale."""
    check_entity(view_id, "saved view")
    body = await read_model(request, ViewPatch)
    view = await asyncio.to_thread(services.stores.annotations.update_view, dataset_id, view_id,
                                   body.version, body.changes(), author=principal.user)
    return no_store_json(view.to_dict())


@router.delete(_VIEWS + "/{view_id}", status_code=204, openapi_extra=requires("edit"),
               responses={409: {"description": "`?version=N` given and stale"}})
async def delete_view(dataset_id: str, view_id: str, services: ServicesDep,
                      principal: PrincipalDep, version: str | None = None) -> Response:
    """Delete a saved view (only while still at ``?version=N`` when given)."""
    check_entity(view_id, "saved view")
    await asyncio.to_thread(services.stores.annotations.delete_view, dataset_id, view_id,
                            version_param(version, required=False), author=principal.user)
    return Response(status_code=204)
