"""The FastAPI application factory.

``create_app(settings)`` returns an app that owns everything it uses (stores,
job runner, caches) through its lifespan; nothing is module-level, so tests
can run several apps side by side. Routes are the ``router`` objects listed
in :data:`ROUTERS`, each included behind the one access check
(:func:`isohypse.api.access.authorize`).
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import logging
from collections.abc import AsyncIterator

from fastapi import Depends, FastAPI

from .. import __version__
from ..jobs import JobRunner
from ..settings import Settings
from ..store import open_stores
from . import errors
from .access import authorize
from .content import ContentCache
from .deps import Services
from .guard import Guard
from .limits import BodyTimeout
from .listing import ListingGate
from .routes import annotations as annotation_routes  # `annotations` is a __future__ name
from .routes import (
    changes,
    contours,
    datasets,
    events,
    health,
    measure,
    shares,
    thumbnails,
    tiles,
    views,
    web,
)

log = logging.getLogger("isohypse.api")

#: Every router of the app, in matching order (the web app's catch-all last).
ROUTERS = [
    health.router,
    datasets.router,
    shares.router,
    events.router,
    tiles.router,
    thumbnails.router,
    measure.router,
    contours.router,
    annotation_routes.router,
    views.router,
    changes.router,
    web.router,
]


def create_app(settings: Settings, *, stores_checked: bool = False) -> FastAPI:
    """The Isohypse service configured by ``settings``.

    ``stores_checked``: the database was checked and migrated before
    (``isohypse serve`` runs :func:`isohypse.store.startup.check_stores`
    before it listens), so the start-up does neither again.
    """

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        stores = await asyncio.to_thread(open_stores, settings, run_migrations=not stores_checked)
        # Before any upload or build of ours: what is there was left by a killed process.
        swept = await asyncio.to_thread(stores.files.sweep)
        if swept.entries:
            log.info("removed %d scratch entries (%.1f MiB) left by interrupted uploads or builds",
                     swept.entries, swept.bytes / (1 << 20))
        jobs = JobRunner(settings, stores)
        services = Services(settings=settings, stores=stores, jobs=jobs,
                            content=ContentCache(stores))
        app.state.services = services
        if settings.demo:
            from ..demo import seed_demo

            try:
                ids = await asyncio.to_thread(seed_demo, stores, settings.data_dir / "tmp")
                if ids:
                    log.info("queued %d demo datasets", len(ids))
            except Exception:  # a demo must never keep the service from starting
                log.exception("could not prepare the demo datasets")
        await jobs.start()
        try:
            yield
        finally:
            await jobs.stop()
            for close in reversed(services.closers):
                result = close()
                if inspect.isawaitable(result):
                    await result
            stores.close()

    app = FastAPI(
        title="Isohypse",
        version=__version__,
        summary="Elevation and bathymetry meshes as 3D Tiles, drawn like a topographic map.",
        lifespan=lifespan,
    )
    errors.install(app)
    # polled listings queue before routing, so that they cannot crowd the tiles out
    app.add_middleware(ListingGate)
    # a body that stops arriving ends its request (408) instead of holding it forever
    app.add_middleware(BodyTimeout, seconds=settings.request_timeout_s)
    app.add_middleware(Guard, allowed_hosts=settings.host_names,
                       allowed_origins=settings.origins)
    for router in ROUTERS:
        app.include_router(router, dependencies=[Depends(authorize)])
    return app
