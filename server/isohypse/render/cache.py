"""On-disk cache of rendered PNGs, keyed by dataset and every parameter of the picture.

The key includes the identity of the tileset on disk (``tileset.json``'s size
and modification time, so a rebuilt dataset never serves an old picture) and
a fingerprint of the shader sources and renderer version (so a changed shader
does not either). Files are written to a temporary name and renamed into
place: concurrent writers of one key produce one complete file, and readers
never see half a PNG.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def cache_key(parts: dict[str, Any]) -> str:
    """Hex SHA-256 of the canonical JSON of ``parts`` (sorted keys, no spaces)."""
    blob = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class PngCache:
    """PNG files under ``root/<kk>/<key>.png``.

    Parameters
    ----------
    root : Path
        Folder of the cache (created when first written).
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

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
        return data

    def put(self, key: str, data: bytes) -> Path:
        """Store ``data`` atomically; returns the final path."""
        p = self.path(key)
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=".tmp-", suffix=".png")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, p)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return p
