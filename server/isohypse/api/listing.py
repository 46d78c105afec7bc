"""``GET /api/datasets`` pages: keyset cursors, ETags, and the cost kept off the event loop.

A listing used to be every dataset in one answer, built and encoded on the
event loop: 64 clients polling it held 115 req/s with a p99 of 1.1 s and
slowed cached tiles to 70-720 ms. Now

- a page holds at most ``limit`` datasets (default :data:`PAGE`), filtered by
  the caller's keys in the database; ``next_cursor`` continues after the
  page's last dataset (``created_at``, ``id``), stable while datasets come
  and go;
- encoded pages are cached by the datasets' change token
  (:meth:`~isohypse.store.datasets.DatasetRepository.change_token`: one
  aggregate query, as every write of a dataset row sets ``updated_at``), the
  caller's roles and the page asked for; the ETag is a digest of the page's
  bytes, so a change to a dataset on another page costs one rebuild, not
  the clients' 304s. The token is read in a worker thread, once for all
  the requests waiting at that moment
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
from dataclasses import dataclass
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
#: Encoded pages kept: how many, and how many bytes together.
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


@dataclass(frozen=True)
class Page:
    """One encoded page and its ETag (a digest of the bytes: strong, per representation)."""

    etag: str
    body: bytes

    @classmethod
    def of(cls, body: bytes) -> Page:
        return cls('"' + hashlib.blake2b(body, digest_size=16).hexdigest() + '"', body)


class PageCache:
    """Encoded pages by their key, least recently used dropped first; thread-safe."""

    def __init__(self, pages: int = CACHE_PAGES, max_bytes: int = CACHE_BYTES) -> None:
        self.pages = pages
        self.max_bytes = max_bytes
        self._entries: OrderedDict[str, Page] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: str) -> Page | None:
        with self._lock:
            page = self._entries.get(key)
            if page is not None:
                self._entries.move_to_end(key)
            return page

    def put(self, key: str, page: Page) -> None:
        if len(page.body) > self.max_bytes:
            return
        with self._lock:
            old = self._entries.pop(key, None)
            self._bytes -= len(old.body) if old is not None else 0
            self._entries[key] = page
            self._bytes += len(page.body)
            while len(self._entries) > self.pages or self._bytes > self.max_bytes:
                _, dropped = self._entries.popitem(last=False)
                self._bytes -= len(dropped.body)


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


def page_key(token: str, roles: dict[str, str] | None, limit: int, cursor: str | None) -> str:
    """What a cached page is found by: the change token, the caller's roles, the page asked for."""
    seen = None if roles is None else sorted(roles.items())
    return hashlib.blake2b(repr((token, seen, limit, cursor)).encode(), digest_size=16).hexdigest()


def encode_page(services: Services, roles: dict[str, str] | None, limit: int,
                after: tuple[datetime, str] | None) -> Page:
    """One page read from the database and encoded as JSON (call in a worker thread)."""
    ids = None if roles is None else roles.keys()
    rows, more = services.stores.datasets.list_page(limit, after=after, ids=ids)
    page = DatasetList(datasets=[DatasetOut.of(d, listed_role(roles, d.id)) for d in rows],
                       next_cursor=encode_cursor(rows[-1]) if more and rows else None)
    return Page.of(page.model_dump_json().encode())


async def listing_page(services: Services, principal: Principal, limit: int, cursor: str | None,
                       if_none_match: str | None) -> tuple[bytes | None, str]:
    """One page as JSON bytes (None when ``if_none_match`` names it), and its ETag.

    The token is read after the request came and before its page is: a
    cached page is at least as new as the request, so a 304 is never wrong
    (a change in between is only answered again on the next ask).
    """
    after = decode_cursor(cursor)
    roles = await listing_roles_cached(services, principal)
    state = listings(services)
    key = page_key(await state.token.get(), roles, limit, cursor)
    page = state.pages.get(key)
    if page is None:
        async with state.slots:
            # whoever waited here for the same page finds it built
            page = state.pages.get(key)
            if page is None:
                page = await asyncio.to_thread(encode_page, services, roles, limit, after)
                state.pages.put(key, page)
    if etag_matches(if_none_match, page.etag):
        return None, page.etag
    return page.body, page.etag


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
