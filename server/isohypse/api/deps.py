"""What every route depends on: the services of this app and the access check.

Routes get :class:`Services` through ``Depends(get_services)`` (it lives on
``app.state``, one per app: no module-level state). Access is decided in
:mod:`isohypse.api.access`, whose ``authorize`` every router is included with.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, Request

from ..errors import Conflict, NotFound
from ..jobs import JobRunner
from ..settings import Settings
from ..store import Stores
from .content import ContentCache


@dataclass
class Services:
    """Everything a request may use, built by the app's lifespan.

    ``extensions`` holds components other rooms attach lazily (the render
    pool of the thumbnail route, say); ``closers`` run at shutdown.
    """

    settings: Settings
    stores: Stores
    jobs: JobRunner
    content: ContentCache
    extensions: dict[str, Any] = field(default_factory=dict)
    closers: list[Callable[[], Any]] = field(default_factory=list)


async def get_services(request: Request) -> Services:
    # async on purpose: FastAPI runs plain-def dependencies in the thread pool,
    # which cost a third of the time of a cached tile request.
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


async def ready_tileset(services: Services, dataset_id: str) -> Path:
    """The folder of a ready dataset's tileset: 404 without the dataset or its files, 409 while not built."""
    ds = await asyncio.to_thread(services.stores.datasets.require, dataset_id)
    if ds.status != "ready":
        raise Conflict(f"dataset {dataset_id} is {ds.status}, not ready")
    folder = await asyncio.to_thread(services.stores.files.tileset_path, dataset_id)
    if folder is None:
        raise NotFound(f"dataset {dataset_id} has no local tileset")
    return Path(folder)
