"""``/api/datasets``: upload, list, inspect and delete datasets."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse

from ...store.files import check_id
from ..deps import ServicesDep
from ..models import DatasetList, DatasetOut
from ..upload import UPLOAD_OPENAPI, receive_upload

router = APIRouter(tags=["datasets"])


@router.post(
    "/api/datasets",
    status_code=202,
    response_model=DatasetOut,
    openapi_extra=UPLOAD_OPENAPI,
    responses={413: {"description": "Upload larger than ISOHYPSE_MAX_UPLOAD_MB"},
               422: {"description": "No file, empty file or malformed fields"}},
)
async def upload_dataset(request: Request, services: ServicesDep) -> JSONResponse:
    """Upload one surface (form field ``file``); it is queued for conversion."""
    ds = await receive_upload(request, services.stores, services.settings.max_upload_bytes)
    services.jobs.wake()
    body = DatasetOut.of(ds)
    return JSONResponse(body.model_dump(), status_code=202,
                        headers={"Location": f"/api/datasets/{ds.id}"})


@router.get("/api/datasets", response_model=DatasetList)
async def list_datasets(services: ServicesDep) -> DatasetList:
    rows = await asyncio.to_thread(services.stores.datasets.list_all)
    return DatasetList(datasets=[DatasetOut.of(d) for d in rows])


@router.get("/api/datasets/{dataset_id}", response_model=DatasetOut,
            responses={404: {"description": "No such dataset"}})
async def get_dataset(dataset_id: str, services: ServicesDep) -> DatasetOut:
    check_id(dataset_id)
    return DatasetOut.of(await asyncio.to_thread(services.stores.datasets.require, dataset_id))


@router.delete("/api/datasets/{dataset_id}", status_code=204,
               responses={404: {"description": "No such dataset"}})
async def delete_dataset(dataset_id: str, services: ServicesDep) -> Response:
    """Delete a dataset, its upload and its tiles; a running build is stopped."""
    check_id(dataset_id)
    repo = services.stores.datasets
    await asyncio.to_thread(repo.require, dataset_id)
    await asyncio.to_thread(repo.delete, dataset_id)
    await services.jobs.cancel(dataset_id)
    services.content.forget(dataset_id)
    await asyncio.to_thread(services.stores.files.delete, dataset_id)
    return Response(status_code=204)
