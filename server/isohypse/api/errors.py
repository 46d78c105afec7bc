"""The one table from :mod:`isohypse.errors` types to HTTP statuses.

A route raises an :class:`~isohypse.errors.IsohypseError`; the handler
installed by :func:`install` answers with the status of the nearest class in
the exception's MRO and a JSON body ``{"detail": message, "error": type}``.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from ..errors import (
    Conflict,
    DatabaseUnavailable,
    Forbidden,
    InputError,
    InsufficientStorage,
    InvalidParameter,
    IsohypseError,
    LimitExceeded,
    NotFound,
    UnsupportedFormat,
)

STATUS: dict[type[IsohypseError], int] = {
    UnsupportedFormat: 415,
    InputError: 422,
    InvalidParameter: 422,
    LimitExceeded: 413,
    InsufficientStorage: 507,
    NotFound: 404,
    Forbidden: 403,
    Conflict: 409,
    DatabaseUnavailable: 503,
    IsohypseError: 400,
}


def status_for(exc: IsohypseError) -> int:
    """HTTP status of ``exc``: its own class's entry, else its nearest base's."""
    for cls in type(exc).__mro__:
        if cls in STATUS:
            return STATUS[cls]  # type: ignore[index]
    return 400


def error_response(exc: IsohypseError) -> JSONResponse:
    body: dict[str, object] = {"detail": str(exc) or type(exc).__name__, "error": type(exc).__name__}
    if isinstance(exc, Conflict) and exc.current is not None:
        body["current"] = exc.current
    return JSONResponse(
        body,
        status_code=status_for(exc),
        headers={"Cache-Control": "no-store"},
    )


async def _handle(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, IsohypseError)
    return error_response(exc)


def install(app: FastAPI) -> None:
    app.add_exception_handler(IsohypseError, _handle)
