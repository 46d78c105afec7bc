"""``GET /api/datasets`` pages: keyset cursors, ETags, and the cost kept off the event loop.

A listing used to be every dataset in one answer, built and encoded on the
event loop: 64 clients polling it held 115 req/s with a p99 of 1.1 s and
slowed cached tiles to 70-720 ms. Now

- a page holds at most ``limit`` datasets (default :data:`PAGE`), filtered by
  the caller's keys in the database; ``next_cursor`` continues after the
  page's last dataset (``created_at``, ``id``), stable while datasets come
  and go;
- the ETag hashes the page's ``(id, updated_at, role)`` (every write of a
  dataset row sets ``updated_at``), read with one narrow query before the
  page: a matching ``If-None-Match`` is answered 304 without building it,
  and an unchanged page is answered from a small cache of encoded pages;
- all of it runs in a worker thread, at most :data:`LISTING_SLOTS` at once
  (each holds the GIL while it works; more of them would starve the event
  loop as surely as running them on it).
"""

from __future__ import annotations

import base64
import hashlib
import threading
from collections import OrderedDict
from datetime import datetime

from ..errors import InvalidParameter
from ..store import Dataset
from ..store.files import ID_RE
from ..store.rows import parse_time
from .access import Principal, listed_role, listing_roles
from .deps import Services
from .models import DatasetList, DatasetOut

#: Datasets per page by default, and at most.
PAGE, MAX_PAGE = 100, 500
#: Listings built at once (see the module docstring).
LISTING_SLOTS = 2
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


def page_cache(services: Services) -> PageCache:
    cache = services.extensions.get("listing-pages")
    if cache is None:
        cache = services.extensions["listing-pages"] = PageCache()
    assert isinstance(cache, PageCache)
    return cache


def listing_page(services: Services, principal: Principal, limit: int, cursor: str | None,
                 if_none_match: str | None) -> tuple[bytes | None, str]:
    """One page as JSON bytes (None when ``if_none_match`` names it), and its ETag.

    Call in a worker thread. The versions are read before the page: a change
    in between leaves the ETag older than the body, which only costs a full
    answer on the next ask, never a wrong 304.
    """
    after = decode_cursor(cursor)
    roles = listing_roles(services, principal)
    ids = None if roles is None else roles.keys()
    repo = services.stores.datasets
    versions, more = repo.page_versions(limit, after=after, ids=ids)
    listed = [(i, u, listed_role(roles, i)) for i, u in versions]
    etag = '"' + hashlib.sha256(repr((listed, more)).encode()).hexdigest()[:32] + '"'
    if etag_matches(if_none_match, etag):
        return None, etag
    cache = page_cache(services)
    body = cache.get(etag)
    if body is None:
        rows, more = repo.list_page(limit, after=after, ids=ids)
        page = DatasetList(datasets=[DatasetOut.of(d, listed_role(roles, d.id)) for d in rows],
                           next_cursor=encode_cursor(rows[-1]) if more and rows else None)
        body = page.model_dump_json().encode()
        cache.put(etag, body)
    return body, etag
