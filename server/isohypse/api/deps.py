"""What every route depends on: the services of this app and the access check.

Routes get :class:`Services` through ``Depends(get_services)`` (it lives on
``app.state``, one per app: no module-level state). Access is decided in
:mod:`isohypse.api.access`, whose ``authorize`` every router is included with.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends, Request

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
