"""On-disk cache of rendered PNGs, keyed by dataset and every parameter of the picture.

The key includes the identity of the tileset on disk (``tileset.json``'s size
and modification time, so a rebuilt dataset never serves an old picture) and
a fingerprint of the shader sources and renderer version (so a changed shader
does not either). Files are written to a temporary name and renamed into
place: concurrent writers of one key produce one complete file, and readers
never see half a PNG.

Any client may ask for new views, so the cache is bounded: one
:class:`CacheBudget` covers every PNG under its root (all datasets' caches),
holds it under a byte limit by evicting the least recently used pictures
(a hit refreshes a file's modification time, so the order survives a
restart), and never writes into the last few per cent of the disk. A picture
that cannot be stored (too large, disk nearly full, a failed write) is still
answered, just not kept: the cache is an optimisation, never a reason to fail.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import logging
import os
import shutil
import stat
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

log = logging.getLogger("isohypse.render.cache")

#: The cache leaves at least this much of its disk free: the smaller of these
#: two (5 % of a small test filesystem, 256 MiB of a real disk).
KEEP_FREE_BYTES = 256 << 20
KEEP_FREE_FRACTION = 0.05
#: Eviction goes this far below the limit, so a full cache rescans its folder
#: once per tenth of its size written rather than at every new picture.
LOW_WATER = 0.9


def cache_key(parts: dict[str, Any]) -> str:
    """Hex SHA-256 of the canonical JSON of ``parts`` (sorted keys, no spaces)."""
    blob = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def _free_bytes(path: Path) -> tuple[int, int]:
    """(free, total) bytes of the filesystem of ``path`` or of its nearest existing parent."""
    for p in (path, *path.parents):
        with contextlib.suppress(OSError):
            usage = shutil.disk_usage(p)
            return usage.free, usage.total
    return 0, 0


class CacheBudget:
    """A byte limit over every PNG cache under ``root``, least recently used out first.

    Thread-safe; one per server. The index (path -> bytes, least recent
    first) is read from the folder on first use and again whenever the
    limit is reached, so files removed behind its back (a deleted dataset's
    cache) and pictures of an earlier run are counted as they are.

    Parameters
    ----------
    root : Path
        Folder holding the caches (``DATA_DIR/cache``).
    max_bytes : int
        Limit of all PNGs under ``root`` together; 0 stores nothing.
    keep_free : int or None
        Bytes of the disk a write must leave free; None: the smaller of
        :data:`KEEP_FREE_BYTES` and :data:`KEEP_FREE_FRACTION` of the disk.
    """

    def __init__(self, root: Path, max_bytes: int, keep_free: int | None = None) -> None:
        self.root = Path(root)
        self.max_bytes = max(0, int(max_bytes))
        self._keep_free = keep_free
        self._lock = threading.Lock()
        self._lru: OrderedDict[str, int] | None = None
        self._bytes = 0
        self.evicted = 0

    @property
    def bytes(self) -> int:
        """Bytes the index counts (stored pictures plus writes in progress)."""
        with self._lock:
            self._ensure()
            return self._bytes

    def keep_free(self) -> int:
        if self._keep_free is not None:
            return self._keep_free
        _free, total = _free_bytes(self.root)
        return min(KEEP_FREE_BYTES, int(total * KEEP_FREE_FRACTION))

    def _ensure(self) -> OrderedDict[str, int]:
        if self._lru is None:
            self._scan()
        assert self._lru is not None
        return self._lru

    def _scan(self) -> None:
        found: list[tuple[int, str, int]] = []
        for dirpath, _dirs, names in os.walk(self.root):  # links to folders are not followed
            for name in names:
                if not name.endswith(".png") or name.startswith("."):
                    continue  # ".tmp-*": a write in progress, or scratch the start-up sweep removes
                path = os.path.join(dirpath, name)
                with contextlib.suppress(OSError):
                    st = os.lstat(path)
                    if stat.S_ISREG(st.st_mode):
                        found.append((st.st_mtime_ns, path, st.st_size))
        found.sort()
        old = self._lru or OrderedDict()
        pending = self._bytes - sum(old.values())
        on_disk = {path: size for _t, path, size in found}
        # Files this index has not seen (an earlier run's, another process's)
        # come first, oldest first by mtime; then this index's own order, which
        # is finer than the file system's timestamps.
        lru = OrderedDict((path, size) for _t, path, size in found if path not in old)
        lru.update((path, on_disk[path]) for path in old if path in on_disk)
        self._lru = lru
        self._bytes = sum(lru.values()) + max(0, pending)

    def touch(self, path: Path) -> None:
        """``path`` was read: it becomes the most recently used."""
        with self._lock:
            lru = self._ensure()
            if str(path) in lru:
                lru.move_to_end(str(path))
        now = time.time_ns()  # explicit: "now" of utime() is the coarse kernel clock
        with contextlib.suppress(OSError):
            os.utime(path, ns=(now, now))

    def admit(self, nbytes: int) -> bool:
        """Reserve room for a new picture of ``nbytes``, evicting old ones; False: do not store it.

        A True answer must be followed by :meth:`record` (stored) or
        :meth:`release` (the write failed).
        """
        if nbytes > self.max_bytes:
            return False
        with self._lock:
            lru = self._ensure()
            if self._bytes + nbytes > self.max_bytes:
                self._scan()
                lru = self._ensure()
                low = int(self.max_bytes * LOW_WATER)
                while lru and self._bytes + nbytes > low:
                    path, size = lru.popitem(last=False)
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(path)
                    self._bytes -= size
                    self.evicted += 1
                if self._bytes + nbytes > self.max_bytes:
                    return False  # writes in progress hold the rest
            free, _total = _free_bytes(self.root)
            if free - nbytes < self.keep_free():
                return False
            self._bytes += nbytes
            return True

    def record(self, path: Path, nbytes: int) -> None:
        """The reserved picture is stored at ``path`` (replacing any file there)."""
        with self._lock:
            lru = self._ensure()
            old = lru.pop(str(path), None)
            if old is not None:
                self._bytes -= old
            lru[str(path)] = nbytes

    def release(self, nbytes: int) -> None:
        """The reserved picture was not stored."""
        with self._lock:
            self._bytes = max(0, self._bytes - nbytes)


class PngCache:
    """PNG files under ``root/<kk>/<key>.png``.

    Parameters
    ----------
    root : Path
        Folder of the cache (created when first written).
    budget : CacheBudget or None
        The bound this cache shares with the others under the budget's
        root; None: unbounded (a command-line tool's private cache).
    """

    def __init__(self, root: Path, budget: CacheBudget | None = None) -> None:
        self.root = Path(root)
        self.budget = budget

    def path(self, key: str) -> Path:
        if len(key) != 64 or any(c not in "0123456789abcdef" for c in key):
            raise ValueError("cache key must be a hex SHA-256")
        return self.root / key[:2] / f"{key}.png"

    def get(self, key: str) -> bytes | None:
        """The cached PNG, or None (also for a damaged entry, which is removed)."""
        p = self.path(key)
        try:
            data = p.read_bytes()
        except OSError:
            return None
        if not data.startswith(PNG_SIGNATURE):
            with contextlib.suppress(OSError):
                p.unlink()
            return None
        if self.budget is not None:
            self.budget.touch(p)
        return data

    def put(self, key: str, data: bytes) -> Path | None:
        """Store ``data`` atomically; the final path, or None when it was not stored.

        Not stored: over the budget's limit or its disk's free-space floor,
        or the write failed (a full disk, say); the caller has the picture anyway.
        """
        p = self.path(key)
        if self.budget is not None and not self.budget.admit(len(data)):
            return None
        tmp: str | None = None
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=".tmp-", suffix=".png")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, p)
        except OSError as exc:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            if self.budget is not None:
                self.budget.release(len(data))
            # one line, no path: the answer goes out uncached
            log.warning("picture not cached: %s", errno.errorcode.get(exc.errno or 0, type(exc).__name__))
            return None
        except BaseException:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            if self.budget is not None:
                self.budget.release(len(data))
            raise
        if self.budget is not None:
            self.budget.record(p, len(data))
        return p
