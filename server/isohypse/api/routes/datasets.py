"""``/api/datasets``: upload, list, inspect and delete datasets."""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import JSONResponse

from ...errors import InsufficientStorage
from ..access import PrincipalDep, forget_access, principal_of, requires
from ..deps import ServicesDep
from ..fairness import UploadsInFlight, check_queue_share, client_of
from ..listing import MAX_PAGE, PAGE, listing_page
from ..models import DatasetList, DatasetOut, UploadOut
from ..upload import UPLOAD_OPENAPI, receive_upload

router = APIRouter(tags=["datasets"])


@router.post(
    "/api/datasets",
    status_code=202,
    response_model=UploadOut,
    openapi_extra={**UPLOAD_OPENAPI, **requires("create")},
    responses={408: {"description": "The body stopped arriving (ISOHYPSE_REQUEST_TIMEOUT_S)"},
               413: {"description": "Upload larger than ISOHYPSE_MAX_UPLOAD_MB, too many parts, "
                          "or estimated to need more memory than ISOHYPSE_JOB_MEMORY_MB"},
               422: {"description": "No file, empty file or malformed fields"},
               429: {"description": "ISOHYPSE_MAX_QUEUED_PER_CLIENT uploads already waiting"},
               507: {"description": "Less free disk space than ISOHYPSE_MIN_FREE_DISK_MB"}},
)
async def upload_dataset(request: Request, services: ServicesDep,
                         principal: PrincipalDep) -> JSONResponse:
    """Upload one surface (form field ``file``); it is queued for conversion.

    The answer carries the owner key, this once.
    """
    settings = services.settings
    client = client_of(request, principal)
    in_flight: UploadsInFlight = services.extensions.setdefault("uploads_in_flight", UploadsInFlight())
    with in_flight.arriving(client):
        await asyncio.to_thread(check_queue_share, services.stores, settings, principal, client,
                                in_flight.others(client))
        ds = await receive_upload(request, services.stores, settings.max_upload_bytes,
                                  disk=settings.data_dir, min_free=settings.min_free_disk_bytes,
                                  job_memory=settings.job_memory_bytes, client=client)
    _share, key = await asyncio.to_thread(
        services.stores.shares.create, ds.id, role="owner", label="owner")
    services.jobs.wake()
    out = DatasetOut.of(ds, role="owner")
    out.links.share = f"/view/{ds.id}#key={key}"
    body = UploadOut(**out.model_dump(), owner_key=key)
    return JSONResponse(body.model_dump(), status_code=202,
                        headers={"Location": f"/api/datasets/{ds.id}", "Cache-Control": "no-store"})


@router.get("/api/datasets", response_model=DatasetList, openapi_extra=requires("list"),
            responses={304: {"description": "Unchanged since the ETag in If-None-Match"}})
async def list_datasets(
    request: Request, services: ServicesDep,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE, description="Most datasets per page.")] = PAGE,
    cursor: Annotated[str | None, Query(max_length=200, description=(
        "`next_cursor` of the previous page."))] = None,
) -> Response:
    """The datasets the caller's keys open (all of them for the operator), newest first.

    Paginated: ``next_cursor`` (null on the last page) fetches the next page.
    The answer carries an ETag; ``If-None-Match`` with it answers 304 while
    nothing on the page changed.
    """
    # the principal read off the request, not through a dependency: a polled
    # route, where each dependency FastAPI solves is measurable (as for tiles)
    body, etag = await listing_page(services, principal_of(request), limit, cursor,
                                    request.headers.get("if-none-match"))
    # the page depends on the caller's keys: shared caches must not reuse it
    headers = {"ETag": etag, "Cache-Control": "private, no-cache",
               "Vary": "Authorization, X-Isohypse-Key"}
    if body is None:
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="application/json", headers=headers)


@router.get("/api/datasets/{dataset_id}", response_model=DatasetOut,
            responses={404: {"description": "No such dataset"}},
            openapi_extra=requires("view"))
async def get_dataset(dataset_id: str, services: ServicesDep,
                      principal: PrincipalDep) -> DatasetOut:
    ds = await asyncio.to_thread(services.stores.datasets.require, dataset_id)
    out = DatasetOut.of(ds, principal.role)
    # the viewer says who you are, and asks for a name only when the page is the source
    out.user = principal.user
    out.user_source = "header" if services.settings.trusted_user_header else "page"
    return out


@router.delete("/api/datasets/{dataset_id}", status_code=204,
               responses={404: {"description": "No such dataset"},
                          403: {"description": "Not the owner"},
                          507: {"description": "Files removed, but no room left to record the delete"}},
               openapi_extra=requires("owner"))
async def delete_dataset(dataset_id: str, services: ServicesDep) -> Response:
    """Delete a dataset, its upload, tiles, keys and marks; a running build is stopped.

    Works on a full disk, which is when it is needed: the build is stopped
    (it writes) and the files removed (that needs no space) before the
    database is written, whose journal needs room. The upload goes last,
    after the row, unless the database needs its room too: a dataset in the
    database keeps a file while it can (the start-up checks look for one).
    """
    files, rows = services.stores.files, services.stores.datasets
    await services.jobs.cancel(dataset_id)
    services.content.forget(dataset_id)
    await asyncio.to_thread(files.delete, dataset_id, upload=False)
    try:
        await asyncio.to_thread(rows.delete, dataset_id)
    except InsufficientStorage:
        await asyncio.to_thread(files.delete, dataset_id)
        await asyncio.to_thread(rows.delete, dataset_id)  # 507 when even that was not enough
    await asyncio.to_thread(files.delete, dataset_id)
    forget_access(services)
    return Response(status_code=204)
