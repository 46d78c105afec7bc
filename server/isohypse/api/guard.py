"""What every request passes before a route sees it, and every answer carries.

:class:`Guard` is the app's outermost middleware (pure ASGI, so streamed
answers and event streams pass through untouched):

- **Host**: only the names in ``--allowed-hosts`` are served (by default the
  host the server listens on plus the loopback names). A page of
  ``evil.example`` whose name an attacker points at 127.0.0.1 (DNS rebinding)
  sends ``Host: evil.example`` and is refused with 400, so it can neither read
  nor delete a local user's datasets.
- **Origin**: a state-changing request (anything but GET, HEAD, OPTIONS) that
  a browser sent from another origin is refused with 403: same origin (the
  ``Origin`` names the host the request was sent to) or one of
  ``--allowed-origins``. Requests without ``Origin`` (curl, scripts) pass,
  unless the browser's ``Sec-Fetch-Site`` says they are cross-site.
- **Headers**: a Content-Security-Policy that fits the app (module scripts and
  styles of its own origin; WebAssembly for the meshopt decoder; workers and
  images from ``blob:``; no framing), ``X-Content-Type-Options: nosniff``,
  ``X-Frame-Options: DENY`` for older browsers, ``Referrer-Policy``; the API
  browser at ``/docs`` gets a policy of its own (:data:`DOCS_CSP`).
- **Failures**: an exception no handler took becomes the one-line 500 of
  :func:`~isohypse.api.errors.internal_error` (logged once, with its
  traceback, for the operator); a client that goes away mid-request (an
  aborted upload) is one log line, not a traceback.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.requests import ClientDisconnect
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ..errors import Forbidden, IsohypseError, UnknownHost
from .errors import error_response, internal_error

log = logging.getLogger("isohypse.api")

#: Methods that change nothing; every other one must come from an allowed origin.
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
#: What the pages need, and nothing more. ``'wasm-unsafe-eval'``: the meshopt
#: decoder compiles WebAssembly; ``blob:`` workers: its optional decoding
#: workers; ``blob:``/``data:`` images: thumbnails the start page keeps as
#: object URLs; ``frame-ancestors 'none'``: no page may frame the Delete
#: buttons (clickjacking). No ``'unsafe-inline'``: the built pages have no
#: inline script or style.
CSP = "; ".join([
    "default-src 'self'",
    "script-src 'self' 'wasm-unsafe-eval'",
    "worker-src 'self' blob:",
    "connect-src 'self'",
    "img-src 'self' blob: data:",
    "style-src 'self'",
    "font-src 'self'",
    "object-src 'none'",
    "base-uri 'none'",
    "form-action 'self'",
    "frame-ancestors 'none'",
])
_OTHER_HEADERS: list[tuple[bytes, bytes]] = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
]
SECURITY_HEADERS = [(b"content-security-policy", CSP.encode()), *_OTHER_HEADERS]
#: FastAPI's API browser (``/docs``, ``/redoc``) is an inline script loading
#: Swagger UI or ReDoc from a CDN; it shows no user data, so it gets what it
#: needs there and nothing more (still no framing, no foreign connections).
_CDN = "https://cdn.jsdelivr.net"
DOCS_CSP = "; ".join([
    "default-src 'self'",
    f"script-src 'self' 'unsafe-inline' {_CDN}",
    f"style-src 'self' 'unsafe-inline' {_CDN} https://fonts.googleapis.com",
    "font-src 'self' https://fonts.gstatic.com",
    "img-src 'self' data: https://fastapi.tiangolo.com https://cdn.redoc.ly",
    "worker-src 'self' blob:",
    "connect-src 'self'",
    "object-src 'none'",
    "base-uri 'none'",
    "frame-ancestors 'none'",
])
DOCS_HEADERS = [(b"content-security-policy", DOCS_CSP.encode()), *_OTHER_HEADERS]
DOCS_PATHS = frozenset({"/docs", "/docs/oauth2-redirect", "/redoc"})


def host_name(host: str) -> str:
    """``Host`` header value to a bare lower-case name: port, brackets, trailing dot dropped."""
    host = host.strip().lower()
    if host.startswith("["):  # [::1]:8000
        return host[1:].partition("]")[0]
    if host.count(":") == 1:
        host = host.partition(":")[0]
    return host.rstrip(".")


def _netloc(value: str, scheme: str | None = None) -> str:
    """``host[:port]`` in lower case, the scheme's default port dropped."""
    value = value.strip().lower()
    for default in ((":80",) if scheme == "http" else (":443",) if scheme == "https" else (":80", ":443")):
        if value.endswith(default):
            return value[: -len(default)]
    return value


class Guard:
    """ASGI middleware: host and origin checks, security headers, last-resort errors.

    Parameters
    ----------
    app : ASGIApp
        The application behind it.
    allowed_hosts : iterable of str
        Host names served (``*`` for any).
    allowed_origins : iterable of str
        Origins (``https://maps.example.org``) allowed to send state-changing
        requests besides the server's own (``*`` for any).
    """

    def __init__(self, app: ASGIApp, allowed_hosts: Iterable[str],
                 allowed_origins: Iterable[str] = ()) -> None:
        self.app = app
        self.hosts = {host_name(h) for h in allowed_hosts}
        self.origins = {o.strip().lower().rstrip("/") for o in allowed_origins}

    def check(self, scope: Scope) -> None:
        """Raise what the request's ``Host`` and ``Origin`` say about it."""
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope.get("headers", [])}
        host = headers.get("host", "")
        if "*" not in self.hosts and host_name(host) not in self.hosts:
            shown = host[:80] or "(none)"
            raise UnknownHost(f"host {shown!r} is not served here; the operator can add it "
                              f"with --allowed-hosts")
        if scope.get("method", "GET") in SAFE_METHODS:
            return
        origin = headers.get("origin")
        if origin is None:
            if headers.get("sec-fetch-site", "") in ("cross-site", "same-site"):
                raise Forbidden("cross-site request refused (Sec-Fetch-Site without Origin)")
            return
        if "*" in self.origins or origin.strip().lower().rstrip("/") in self.origins:
            return
        parts = urlsplit(origin.strip())
        if parts.scheme in ("http", "https") and parts.netloc and \
                _netloc(parts.netloc, parts.scheme) == _netloc(host):
            return
        raise Forbidden(f"cross-site request refused: origin {origin[:80]!r} is not this server's; "
                        f"the operator can allow it with --allowed-origins")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False
        extra = DOCS_HEADERS if scope.get("path") in DOCS_PATHS else SECURITY_HEADERS

        async def send_with_headers(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                have = {k.lower() for k, _ in message.get("headers", [])}
                message["headers"] = [*message.get("headers", []),
                                      *(h for h in extra if h[0] not in have)]
            await send(message)

        try:
            self.check(scope)
        except IsohypseError as exc:
            await error_response(exc)(scope, receive, send_with_headers)
            return
        try:
            await self.app(scope, receive, send_with_headers)
        except ClientDisconnect:
            # The client is gone (an aborted upload): nobody to answer, nothing to trace.
            log.info("client went away during %s %r", scope.get("method"), scope.get("path"))
        except Exception:
            log.exception("unexpected error answering %s %r", scope.get("method"), scope.get("path"))
            if not started:
                await internal_error()(scope, receive, send_with_headers)
