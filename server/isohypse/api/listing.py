"""``GET /api/datasets`` pages: keyset cursors, ETags, and the cost kept off the event loop.

A listing used to be every dataset in one answer, built and encoded on the
event loop: 64 clients polling it held 115 req/s with a p99 of 1.1 s and
slowed cached tiles to 70-720 ms. Now

- a page holds at most ``limit`` datasets (default :data:`PAGE`), filtered by
  the caller's keys in the database; ``next_cursor`` continues after the
  page's last dataset (``created_at``, ``id``), stable while datasets come
  and go;
- the ETag hashes the datasets' change token
  (:meth:`~isohypse.store.datasets.DatasetRepository.change_token`: one
  aggregate query, as every write of a dataset row sets ``updated_at``), the
  caller's roles and the page asked for. The token is read in a worker
  thread, once for all the requests waiting at that moment
  (:class:`CoalescedRead`, never on the event loop: a pooled connection
  may have to wait), so a polled listing costs a fraction of a millisecond
  of server CPU whatever the page's size: a matching ``If-None-Match`` is
  answered 304 and an unchanged page from a small cache of encoded pages,
  both on the event loop;
- only a page not in the cache is read and encoded, in a worker thread, at
  most :data:`LISTING_SLOTS` at once (each holds the GIL while it works;
  more of them would starve the event loop, and the tiles it serves, as
  surely as running them on it);
- at most :data:`LISTING_REQUESTS` listing requests are inside the app at
  once (:class:`ListingGate`, before routing: most of a cheap request's
  cost is the framework's). The rest wait, parked, so that however many
  clients poll the listing, a tile request finds at most that many ahead of
  it on the event loop: 64 polling clients slowed cached tiles to 16 ms
  p50 and 200 ms p99 with every listing request let in, on two cores.
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable
from datetime import datetime

from ..errors import InvalidParameter
from ..store import Dataset
from ..store.files import ID_RE
from ..store.rows import parse_time
from .access import Principal, listed_role, listing_roles_cached
from .deps import Services
from .limits import ASGIApp, Receive, Scope, Send
from .models import DatasetList, DatasetOut

#: Datasets per page by default, and at most.
PAGE, MAX_PAGE = 100, 500
#: Listings built at once, and listing requests in the app at once (the module docstring).
LISTING_SLOTS, LISTING_REQUESTS = 2, 4
#: Encoded pages kept, by ETag: how many, and how many bytes together.
CACHE_PAGES, CACHE_BYTES = 64, 8 << 20


def encode_cursor(ds: Dataset) -> str:
    """The cursor of the page that follows ``ds``."""
    return base64.urlsafe_b64encode(f"{ds.created_at}|{ds.id}".encode()).decode().rstrip("=")


def decode_cursor(cursor: str | None) -> tuple[datetime, str] | None:
    """The (created_at, id) a cursor names; InvalidParameter for anything else."""
    if cursor is None:
        return None
    try:
        text = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode()
        at, ds_id = text.split("|")
    except ValueError:  # binascii.Error and UnicodeDecodeError are ValueErrors
        raise InvalidParameter("cursor: not a cursor this listing gave") from None
    when = parse_time(at)
    if when is None or not ID_RE.match(ds_id):
        raise InvalidParameter("cursor: not a cursor this listing gave")
    return when, ds_id


def etag_matches(if_none_match: str | None, etag: str) -> bool:
    """Whether an ``If-None-Match`` header names ``etag`` (weak or strong) or ``*``."""
    if not if_none_match:
        return False
    tags = [t.strip().removeprefix("W/") for t in if_none_match.split(",")]
    return "*" in tags or etag in tags


class PageCache:
    """Encoded pages by ETag, least recently used dropped first; thread-safe."""

    def __init__(self, pages: int = CACHE_PAGES, max_bytes: int = CACHE_BYTES) -> None:
        self.pages = pages
        self.max_bytes = max_bytes
        self._entries: OrderedDict[str, bytes] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, etag: str) -> bytes | None:
        with self._lock:
            body = self._entries.get(etag)
            if body is not None:
                self._entries.move_to_end(etag)
            return body

    def put(self, etag: str, body: bytes) -> None:
        if len(body) > self.max_bytes:
            return
        with self._lock:
            old = self._entries.pop(etag, None)
            self._bytes -= len(old) if old is not None else 0
            self._entries[etag] = body
            self._bytes += len(body)
            while len(self._entries) > self.pages or self._bytes > self.max_bytes:
                _, dropped = self._entries.popitem(last=False)
                self._bytes -= len(dropped)


class CoalescedRead:
    """A blocking read run in a worker thread, shared by every caller waiting for it.

    A caller joins the next read that *starts* after it asked, never one
    already under way (that one may have missed a write the caller saw
    complete), so at most one read runs and one waits, however many callers
    ask at once; each sees a value read after it asked.

    Parameters
    ----------
    read
        The read (it blocks; it runs in a worker thread).
    """

    def __init__(self, read: Callable[[], str]) -> None:
        self._read = read
        self._waiting: asyncio.Future[str] | None = None
        self._running: asyncio.Task[None] | None = None

    async def get(self) -> str:
        """A value read after this call began."""
        future = self._waiting
        if future is None:
            future = self._waiting = asyncio.get_running_loop().create_future()
            if self._running is None:
                self._start()
        # shielded: a caller that goes away must not cancel the others' read
        return await asyncio.shield(future)

    def _start(self) -> None:
        future, self._waiting = self._waiting, None
        assert future is not None
        self._running = asyncio.get_running_loop().create_task(self._run(future))

    async def _run(self, future: asyncio.Future[str]) -> None:
        try:
            future.set_result(await asyncio.to_thread(self._read))
        except asyncio.CancelledError:  # the app is stopping
            future.cancel()
            raise
        except Exception as exc:  # each waiting caller raises it
            future.set_exception(exc)
            future.exception()  # retrieved: no "never retrieved" warning if none waits now
        finally:
            self._running = None
            if self._waiting is not None and not future.cancelled():
                self._start()


class Listings:
    """One app's listing machinery: the change token, the encoded pages, the build slots."""

    def __init__(self, services: Services) -> None:
        repo = services.stores.datasets
        # looked up at each read, so that a test may replace the repository's method
        self.token = CoalescedRead(lambda: repo.change_token())
        self.pages = PageCache()
        self.slots = asyncio.Semaphore(LISTING_SLOTS)


def listings(services: Services) -> Listings:
    found = services.extensions.get("listings")
    if found is None:
        found = services.extensions["listings"] = Listings(services)
    assert isinstance(found, Listings)
    return found


def page_etag(token: str, roles: dict[str, str] | None, limit: int, cursor: str | None) -> str:
    """The ETag of a page: the change token, the caller's roles and the page asked for."""
    seen = None if roles is None else sorted(roles.items())
    return '"' + hashlib.sha256(repr((token, seen, limit, cursor)).encode()).hexdigest()[:32] + '"'


def encode_page(services: Services, roles: dict[str, str] | None, limit: int,
                after: tuple[datetime, str] | None) -> bytes:
    """One page read from the database and encoded as JSON (call in a worker thread)."""
    ids = None if roles is None else roles.keys()
    rows, more = services.stores.datasets.list_page(limit, after=after, ids=ids)
    page = DatasetList(datasets=[DatasetOut.of(d, listed_role(roles, d.id)) for d in rows],
                       next_cursor=encode_cursor(rows[-1]) if more and rows else None)
    return page.model_dump_json().encode()


async def listing_page(services: Services, principal: Principal, limit: int, cursor: str | None,
                       if_none_match: str | None) -> tuple[bytes | None, str]:
    """One page as JSON bytes (None when ``if_none_match`` names it), and its ETag.

    The token is read before the page: a change in between leaves the ETag
    older than the body, which only costs a full answer on the next ask,
    never a wrong 304.
    """
    after = decode_cursor(cursor)
    roles = await listing_roles_cached(services, principal)
    state = listings(services)
    etag = page_etag(await state.token.get(), roles, limit, cursor)
    if etag_matches(if_none_match, etag):
        return None, etag
    body = state.pages.get(etag)
    if body is None:
        async with state.slots:
            # whoever waited here for the same page finds it built
            body = state.pages.get(etag)
            if body is None:
                body = await asyncio.to_thread(encode_page, services, roles, limit, after)
                state.pages.put(etag, body)
    return body, etag


class ListingGate:
    """ASGI middleware: at most ``slots`` ``GET /api/datasets`` inside ``app`` at once.

    The others wait here, in arrival order, before routing, validation and
    the access check (see the module docstring).
    """

    def __init__(self, app: ASGIApp, slots: int = LISTING_REQUESTS) -> None:
        self.app = app
        self.slots = slots
        self._gate: asyncio.Semaphore | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (scope["type"] != "http" or scope.get("path") != "/api/datasets"
                or scope.get("method") not in ("GET", "HEAD")):
            await self.app(scope, receive, send)
            return
        if self._gate is None:  # made on the event loop that serves the app
            self._gate = asyncio.Semaphore(self.slots)
        async with self._gate:
            await self.app(scope, receive, send)
