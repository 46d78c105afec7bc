"""Serving immutable files fast and correctly: ETags, 304s, gzip, caching.

Tiles never change once their dataset is ``ready`` (ids are never reused), so
each file is read once, hashed (the strong ETag is a digest of the bytes) and,
for JSON and text, gzip-compressed once; later requests are answered from an
in-memory LRU bounded in bytes. The gzip variant has its own ETag, as strong
ETags must differ between representations.
"""

from __future__ import annotations

import asyncio
import gzip
import hashlib
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

from fastapi import Request, Response

from ..errors import Conflict, NotFound
from ..store import Stores
from ..store.files import check_id, safe_relpath

IMMUTABLE = "public, max-age=31536000, immutable"
#: The same for a private dataset: a shared cache (proxy, CDN) must not keep
#: what only a key opens, since "public" would let it answer anyone.
IMMUTABLE_PRIVATE = "private, max-age=31536000, immutable"
REVALIDATE = "no-cache"

CONTENT_TYPES = {
    ".glb": "model/gltf-binary",
    ".gltf": "model/gltf+json",
    ".json": "application/json",
    ".subtree": "application/octet-stream",
    ".bin": "application/octet-stream",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".webp": "image/webp",
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".map": "application/json",
    ".svg": "image/svg+xml",
    ".ico": "image/x-icon",
    ".wasm": "application/wasm",
    ".txt": "text/plain; charset=utf-8",
}
_COMPRESSIBLE = ("application/json", "model/gltf+json", "text/", "image/svg+xml")
_MIN_GZIP = 512  # below this gzip does not pay for its header
#: Seconds a "dataset is ready" answer is reused before asking the database again.
READY_TTL_S = 5.0


def content_type(name: str) -> str:
    return CONTENT_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")


@dataclass(frozen=True)
class Entry:
    """One file ready to send: bytes, ETag, and the gzip variant when worth it."""

    body: bytes
    etag: str
    media_type: str
    gz_body: bytes | None = None
    gz_etag: str | None = None

    @property
    def nbytes(self) -> int:
        return len(self.body) + len(self.gz_body or b"")


def make_entry(body: bytes, media_type: str) -> Entry:
    digest = hashlib.blake2b(body, digest_size=16).hexdigest()
    gz_body = gz_etag = None
    if len(body) >= _MIN_GZIP and media_type.startswith(_COMPRESSIBLE):
        packed = gzip.compress(body, compresslevel=6, mtime=0)
        if len(packed) < len(body):
            gz_body, gz_etag = packed, f'"{digest}-gz"'
    return Entry(body, f'"{digest}"', media_type, gz_body, gz_etag)


def _accepts_gzip(header: str) -> bool:
    for item in header.split(","):
        token, _, params = item.strip().partition(";")
        if token.strip().lower() in ("gzip", "*"):
            q = params.strip().lower()
            return not (q.startswith("q=") and float(q[2:] or 0) == 0)
    return False


def _matches(if_none_match: str, etag: str) -> bool:
    """RFC 9110 weak comparison, as If-None-Match requires."""
    if if_none_match.strip() == "*":
        return True
    bare = etag.removeprefix("W/")
    return any(t.strip().removeprefix("W/") == bare for t in if_none_match.split(","))


def respond(request: Request, entry: Entry, cache_control: str) -> Response:
    """The response for ``entry``: 304 when the client's copy is current."""
    use_gz = entry.gz_body is not None and _accepts_gzip(request.headers.get("accept-encoding", ""))
    etag = entry.gz_etag if use_gz and entry.gz_etag else entry.etag
    headers = {"ETag": etag, "Cache-Control": cache_control}
    if entry.gz_body is not None:
        headers["Vary"] = "Accept-Encoding"
    inm = request.headers.get("if-none-match")
    if inm is not None and _matches(inm, etag):
        return Response(status_code=304, headers=headers)
    if use_gz:
        headers["Content-Encoding"] = "gzip"
        assert entry.gz_body is not None
        return Response(entry.gz_body, media_type=entry.media_type, headers=headers)
    return Response(entry.body, media_type=entry.media_type, headers=headers)


class ContentCache:
    """LRU of :class:`Entry` by key, bounded by total bytes; plus ready checks."""

    def __init__(self, stores: Stores, max_bytes: int = 256 * 1024 * 1024) -> None:
        self.stores = stores
        self.max_bytes = max_bytes
        self._entries: OrderedDict[tuple[str, ...], Entry] = OrderedDict()
        self._bytes = 0
        self._ready_until: dict[str, float] = {}

    def get(self, key: tuple[str, ...]) -> Entry | None:
        entry = self._entries.get(key)
        if entry is not None:
            self._entries.move_to_end(key)
        return entry

    def put(self, key: tuple[str, ...], entry: Entry) -> None:
        if entry.nbytes > self.max_bytes // 4:
            return  # one huge file must not flush everything else
        old = self._entries.pop(key, None)
        if old is not None:
            self._bytes -= old.nbytes
        self._entries[key] = entry
        self._bytes += entry.nbytes
        while self._bytes > self.max_bytes and self._entries:
            _, dropped = self._entries.popitem(last=False)
            self._bytes -= dropped.nbytes

    def forget(self, dataset_id: str) -> None:
        """Drop everything of a dataset (deleted)."""
        self._ready_until.pop(dataset_id, None)
        for key in [k for k in self._entries if k[0] == "tile" and k[1] == dataset_id]:
            self._bytes -= self._entries.pop(key).nbytes

    async def _check_ready(self, dataset_id: str) -> None:
        now = time.monotonic()
        if self._ready_until.get(dataset_id, 0.0) > now:
            return
        ds = await asyncio.to_thread(self.stores.datasets.get, dataset_id)
        if ds is None:
            raise NotFound(f"no dataset {dataset_id!r}")
        if ds.status != "ready":
            # Never serve a tileset that is still being (re)built.
            raise Conflict(f"dataset {dataset_id} is {ds.status}, not ready")
        self._ready_until[dataset_id] = now + READY_TTL_S

    async def tile(self, dataset_id: str, relpath: str) -> Entry:
        """The tileset file ``relpath`` of a ready dataset."""
        check_id(dataset_id)
        safe_relpath(relpath)
        await self._check_ready(dataset_id)
        key = ("tile", dataset_id, relpath)
        entry = self.get(key)
        if entry is None:
            body = await asyncio.to_thread(self.stores.files.read_bytes, dataset_id, relpath)
            entry = await asyncio.to_thread(make_entry, body, content_type(relpath))
            self.put(key, entry)
        return entry

    async def local_file(self, root: Path, relpath: str) -> Entry:
        """A file below ``root`` (the built web app); re-read when it changes on disk."""
        parts = safe_relpath(relpath)
        path = root.joinpath(*parts)
        try:
            st = await asyncio.to_thread(path.stat)
        except (FileNotFoundError, NotADirectoryError):
            raise NotFound(f"no such file: {relpath!r}") from None
        if not path.is_file() or not path.resolve().is_relative_to(root.resolve()):
            raise NotFound(f"no such file: {relpath!r}")
        key = ("file", str(path), str(st.st_mtime_ns), str(st.st_size))
        entry = self.get(key)
        if entry is None:
            body = await asyncio.to_thread(path.read_bytes)
            entry = await asyncio.to_thread(make_entry, body, content_type(path.name))
            self.put(key, entry)
        return entry
