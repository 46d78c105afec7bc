"""What every route depends on: the services of this app and the access check.

Routes get :class:`Services` through ``Depends(get_services)`` (it lives on
``app.state``, one per app: no module-level state). Every router is included
with ``Depends(authorize)`` by :mod:`isohypse.api.app`, so access control is
added in exactly one place.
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


async def authorize(request: Request) -> None:
    """The access check every route passes through. Today everyone may do everything.

    To restrict access, inspect ``request`` (headers, session) here and raise
    an HTTPException (401/403).
    """
    return None


ServicesDep = Annotated[Services, Depends(get_services)]
