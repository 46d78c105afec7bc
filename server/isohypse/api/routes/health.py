"""``GET /api/health``: is the service up, and what is it building."""

from __future__ import annotations

from fastapi import APIRouter

from ... import __version__
from ..access import requires
from ..deps import ServicesDep
from ..models import Health

router = APIRouter(tags=["service"])


@router.get("/api/health", response_model=Health, openapi_extra=requires("public"))
async def health(services: ServicesDep) -> Health:
    return Health(
        status="ok",
        version=__version__,
        workers=services.settings.workers,
        building=sorted(services.jobs.running),
    )
