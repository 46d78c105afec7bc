"""The one table from :mod:`isohypse.errors` types to HTTP statuses.

A route raises an :class:`~isohypse.errors.IsohypseError`; the handler
installed by :func:`install` answers with the status of the nearest class in
the exception's MRO and a JSON body ``{"detail": message, "error": type}``.
The same one-line body answers what FastAPI and Starlette raise themselves
(request validation, unknown routes, wrong methods) and, through
:func:`internal_error`, whatever a bug lets through: a client never sees
FastAPI's error list, a plain-text page or a traceback.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..errors import (
    Conflict,
    DatabaseUnavailable,
    Forbidden,
    HeadersTooLarge,
    InputError,
    InsufficientStorage,
    InvalidParameter,
    IsohypseError,
    LimitExceeded,
    NotFound,
    QueueFull,
    RequestTimeout,
    Unavailable,
    UnknownHost,
    UnsupportedFormat,
)

STATUS: dict[type[IsohypseError], int] = {
    UnsupportedFormat: 415,
    InputError: 422,
    InvalidParameter: 422,
    LimitExceeded: 413,
    HeadersTooLarge: 431,
    RequestTimeout: 408,
    InsufficientStorage: 507,
    QueueFull: 429,
    NotFound: 404,
    Forbidden: 403,
    Conflict: 409,
    DatabaseUnavailable: 503,
    Unavailable: 503,
    UnknownHost: 400,
    IsohypseError: 400,
}

#: ``error`` of the answers to Starlette's own HTTP exceptions, by status: the
#: names of the types that would answer the same status when raised by a route.
HTTP_ERROR_NAMES = {
    400: "IsohypseError", 403: "Forbidden", 404: "NotFound", 405: "MethodNotAllowed",
    409: "Conflict", 413: "LimitExceeded", 415: "UnsupportedFormat", 422: "InvalidParameter",
    503: "Unavailable",
}
_MAX_DETAIL = 300


def status_for(exc: IsohypseError) -> int:
    """HTTP status of ``exc``: its own class's entry, else its nearest base's."""
    for cls in type(exc).__mro__:
        if cls in STATUS:
            return STATUS[cls]
    return 400


def one_line(text: str) -> str:
    """``text`` on one line, bounded: what every answer's ``detail`` is."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= _MAX_DETAIL else flat[: _MAX_DETAIL - 3] + "..."


def _json(detail: str, error: str, status: int, headers: dict[str, str] | None = None,
          **extra: Any) -> JSONResponse:
    return JSONResponse({"detail": one_line(detail) or error, "error": error, **extra},
                        status_code=status, headers={"Cache-Control": "no-store", **(headers or {})})


def error_response(exc: IsohypseError) -> JSONResponse:
    extra: dict[str, Any] = {}
    if isinstance(exc, Conflict) and exc.current is not None:
        extra["current"] = exc.current
    headers: dict[str, str] = {}
    if isinstance(exc, Unavailable) and exc.retry_after is not None:
        headers["Retry-After"] = str(exc.retry_after)
    return _json(str(exc), type(exc).__name__, status_for(exc), headers, **extra)


def validation_detail(exc: RequestValidationError) -> str:
    """The first problem of a request as ``name: reason`` (``h: Input should be a valid integer...``)."""
    problems = exc.errors()
    if not problems:
        return "malformed request"
    first = problems[0]
    # "query"/"path"/"header"/"body" say where; the name alone is what the caller typed.
    loc = [str(p) for p in first.get("loc", ())]
    where = ".".join(loc[1:] if loc and loc[0] in ("query", "path", "header", "cookie", "body") else loc)
    msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
    if first.get("type") == "json_invalid":
        msg, where = "body is not valid JSON", ""
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    return (f"{where}: {msg}" if where else msg) + more


def internal_error() -> JSONResponse:
    """The answer to a bug: one line, nothing of the server (the log has the details)."""
    return _json("internal error; the server's log has the details", "InternalError", 500)


async def _handle(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, IsohypseError)
    return error_response(exc)


async def _handle_validation(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    return _json(validation_detail(exc), "InvalidParameter", 422)


async def _handle_http(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    status = exc.status_code
    if status == 404:
        detail = f"no such route: {request.url.path}"
    elif status == 405:
        detail = f"{request.method} is not allowed on {request.url.path}"
    else:
        detail = str(exc.detail)
    return _json(detail, HTTP_ERROR_NAMES.get(status, "HTTPError"), status, dict(exc.headers or {}))


#: What every error answer is, as /openapi.json states it.
ERROR_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["detail", "error"],
    "properties": {"detail": {"type": "string"}, "error": {"type": "string"}},
}


def _document_errors(app: FastAPI) -> None:
    """Let /openapi.json describe the 422s as they are answered (one line), not as FastAPI's list."""
    original = app.openapi
    done = False

    def openapi() -> dict[str, Any]:
        nonlocal done
        schema = original()
        if not done:
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            components["ErrorAnswer"] = ERROR_SCHEMA
            for item in schema.get("paths", {}).values():
                for op in item.values():
                    answer = op.get("responses", {}).get("422") if isinstance(op, dict) else None
                    if answer is not None:
                        answer["content"] = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorAnswer"}}}
            for name in ("HTTPValidationError", "ValidationError"):
                components.pop(name, None)
            done = True
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def install(app: FastAPI) -> None:
    app.add_exception_handler(IsohypseError, _handle)
    app.add_exception_handler(RequestValidationError, _handle_validation)
    app.add_exception_handler(StarletteHTTPException, _handle_http)
    _document_errors(app)
