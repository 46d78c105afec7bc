"""Bounds on what one request may hold: header size and count, time, disk.

Three places enforce them, each where the cost arises:

- :func:`bounded_http_protocol`, uvicorn's httptools protocol with a limit on
  the bytes and the number of request headers and on the time the header
  block may take to arrive. uvicorn itself accepts any header size and count
  (a 20 MiB header is held in memory before the app sees a byte), and waits
  forever for headers that stop halfway.
- :class:`BodyTimeout`, ASGI middleware: a request body that stops arriving
  for ``seconds`` ends the request with 408 (``RequestTimeout`` raised from
  ``receive``, so the route's clean-up runs: an upload's ``.partial`` goes),
  and any answer sent while the body is still unread closes the connection
  instead of reading, say, the rest of a declared 2 GiB.
- :func:`check_free_space`: an upload is refused with 507 while the data
  directory's disk has less than the margin free.
"""

from __future__ import annotations

import asyncio
import shutil
from collections.abc import Awaitable, Callable, MutableMapping
from pathlib import Path
from typing import Any

from ..errors import (
    HeadersTooLarge,
    InsufficientStorage,
    IsohypseError,
    RequestTimeout,
)
from .errors import error_response

#: Seconds a refused connection's further bytes are read and dropped before it closes.
LINGER_S = 1.0

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def _expects_body(scope: Scope) -> bool:
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            return value.strip() not in (b"", b"0")
        if name == b"transfer-encoding":
            return True
    return False


class BodyTimeout:
    """End a request whose body pauses longer than ``seconds`` with 408.

    Parameters
    ----------
    app : ASGI application
    seconds : float
        Longest pause between two pieces of a request body.
    """

    def __init__(self, app: ASGIApp, seconds: float) -> None:
        self.app = app
        self.seconds = seconds

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not _expects_body(scope):
            await self.app(scope, receive, send)
            return
        complete = False

        async def timed_receive() -> Message:
            nonlocal complete
            if complete:
                # after the body only http.disconnect can come: an event stream waits
                # for it as long as it runs, which is no stall
                return await receive()
            try:
                async with asyncio.timeout(self.seconds):
                    message = await receive()
            except TimeoutError:
                raise RequestTimeout(
                    f"the request body stopped arriving for {self.seconds:g} s") from None
            if message["type"] != "http.request" or not message.get("more_body", False):
                complete = True
            return message

        async def closing_send(message: Message) -> None:
            if message["type"] == "http.response.start" and not complete:
                # the rest of the body is not wanted: close rather than read it all
                message["headers"] = [*message.get("headers", ()), (b"connection", b"close")]
            await send(message)

        await self.app(scope, timed_receive, closing_send)


def raw_error(exc: IsohypseError) -> bytes:
    """``exc`` as a whole HTTP/1.1 answer that closes the connection (the app's JSON)."""
    from http import HTTPStatus

    resp = error_response(exc)
    status = resp.status_code
    head = [f"HTTP/1.1 {status} {HTTPStatus(status).phrase}".encode(),
            b"content-type: application/json",
            b"content-length: %d" % len(resp.body),
            b"cache-control: no-store",
            b"connection: close"]
    return b"\r\n".join(head) + b"\r\n\r\n" + bytes(resp.body)


def bounded_http_protocol(max_header_bytes: int, max_headers: int,
                          header_timeout_s: float) -> type[asyncio.Protocol]:
    """uvicorn's httptools protocol refusing oversized or slow header blocks.

    Parameters
    ----------
    max_header_bytes : int
        Most bytes of the request line's target and all header names and
        values together; more is answered 431 and the connection closed.
    max_headers : int
        Most header lines; more is 431.
    header_timeout_s : float
        Longest time from a connection's (or a request's) first byte until
        its header block is complete; then 408 and the connection closed.

    Returns
    -------
    type
        A protocol class for ``uvicorn.run(http=...)``.
    """
    from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

    class BoundedHttpToolsProtocol(HttpToolsProtocol):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._in_head = True
            self._head_bytes = 0  # raw bytes received while the header block is incomplete
            self._head_size = 0  # target + header names and values, as parsed
            self._head_count = 0
            self._refusal: IsohypseError | None = None
            self._head_timer: asyncio.TimerHandle | None = None
            self._discarding = False

        def _arm_head_timer(self) -> None:
            self._disarm_head_timer()
            self._head_timer = self.loop.call_later(header_timeout_s, self._head_timed_out)

        def _disarm_head_timer(self) -> None:
            if self._head_timer is not None:
                self._head_timer.cancel()
                self._head_timer = None

        def _head_timed_out(self) -> None:
            self._head_timer = None
            if self._in_head and not self._discarding and not self.transport.is_closing():
                self._refuse(RequestTimeout(
                    f"the request headers did not arrive within {header_timeout_s:g} s"))

        def _refuse(self, exc: IsohypseError) -> None:
            self.transport.write(raw_error(exc))
            # A lingering close: closing with unread data would reset the connection
            # and the client might lose the answer; so stop sending, drop what still
            # comes for a moment, then close.
            self._discarding = True
            if self.transport.can_write_eof():
                self.transport.write_eof()
            self.loop.call_later(LINGER_S, self.transport.close)

        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            self._arm_head_timer()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm_head_timer()
            super().connection_lost(exc)

        def data_received(self, data: bytes) -> None:
            if self._discarding:
                return
            if self._in_head:
                self._head_bytes += len(data)
            super().data_received(data)
            # a header block still incomplete past the limit: refuse before holding more
            if (self._in_head and self._head_bytes > max_header_bytes + 8192
                    and not self._discarding and not self.transport.is_closing()):
                self._refuse(self._too_large())

        def _too_large(self) -> HeadersTooLarge:
            return HeadersTooLarge(
                f"request headers larger than {max_header_bytes // 1024} KiB")

        def send_400_response(self, msg: str) -> None:
            refusal, self._refusal = self._refusal, None
            # not a request at all: 400 (the base type), in the same one-line JSON
            self._refuse(refusal or IsohypseError("invalid HTTP request"))

        def on_message_begin(self) -> None:
            super().on_message_begin()
            self._in_head = True
            self._head_size = self._head_count = 0
            if self._head_timer is None:
                self._arm_head_timer()

        def on_url(self, url: bytes) -> None:
            super().on_url(url)
            self._count(len(url))

        def on_header(self, name: bytes, value: bytes) -> None:
            self._head_count += 1
            if self._head_count > max_headers:
                self._refusal = HeadersTooLarge(f"more than {max_headers} request headers")
                raise self._refusal
            self._count(len(name) + len(value))
            super().on_header(name, value)

        def _count(self, size: int) -> None:
            self._head_size += size
            if self._head_size > max_header_bytes:
                self._refusal = self._too_large()
                raise self._refusal

        def on_headers_complete(self) -> None:
            self._in_head = False
            self._head_bytes = 0
            self._disarm_head_timer()
            super().on_headers_complete()

    return BoundedHttpToolsProtocol


def check_free_space(path: Path, margin_bytes: int, incoming: int = 0) -> None:
    """Refuse a write of ``incoming`` bytes that would leave less than the margin free.

    Raises
    ------
    InsufficientStorage
        Free space on ``path``'s file system, less ``incoming``, is below
        ``margin_bytes`` (answered 507).
    """
    free = shutil.disk_usage(path).free
    if free - incoming < margin_bytes:
        mib = 1024 * 1024
        need = f" for {incoming // mib} MiB more" if incoming >= mib else ""
        raise InsufficientStorage(
            f"the server's disk is nearly full: {free // mib} MiB free{need}, "
            f"{margin_bytes // mib} MiB must stay free; delete datasets or try later")


def is_disk_full(exc: OSError) -> bool:
    """Whether ``exc`` says the disk or the quota is full."""
    import errno

    return exc.errno in (errno.ENOSPC, errno.EDQUOT)


__all__ = ["BodyTimeout", "bounded_http_protocol", "check_free_space", "is_disk_full",
           "raw_error"]
