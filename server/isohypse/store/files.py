"""Where uploads, tilesets and caches live: the :class:`FileStore` interface.

The service talks to files only through this interface, so that object
storage can replace the local disk later: uploads are written through a
writer, tiles are read by ``(dataset id, relative path)``, and a build writes
to a local folder that :meth:`FileStore.publish` makes visible. The local
implementation keeps everything under the data directory::

    DATA_DIR/uploads/<id>/<filename>       the uploaded source file
    DATA_DIR/tilesets/<id>/tileset/...     the published tileset
    DATA_DIR/tilesets/<id>/...             build scratch (build()'s temporary sibling)
    DATA_DIR/cache/<id>/...                derived files (thumbnails)
    DATA_DIR/numba/                        compiled pipeline kernels (the job workers')
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from ..errors import InvalidParameter, NotFound

ID_RE = re.compile(r"^[0-9a-f]{32}$")
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")


def check_id(dataset_id: str) -> str:
    """``dataset_id`` if it is a well-formed id (32 hex digits), else NotFound."""
    if not ID_RE.match(dataset_id):
        raise NotFound(f"no dataset {dataset_id!r}")
    return dataset_id


def safe_filename(name: str | None) -> str:
    """A file name that keeps the extension readers look at, and nothing else.

    Directories are dropped (``../../x.ply`` -> ``x.ply``), characters outside
    ``A-Za-z0-9._+-`` become ``_``, leading dots go.
    """
    base = (name or "").replace("\\", "/").rsplit("/", 1)[-1]
    base = _UNSAFE.sub("_", base).lstrip(".")[-200:]
    return base or "upload"


def safe_relpath(relpath: str) -> tuple[str, ...]:
    """Split a tile path into parts, refusing anything that could leave the tileset.

    Raises NotFound for absolute paths, ``..``/``.``/empty/hidden segments,
    backslashes and NUL bytes (they name no tile, so 404 rather than 400).
    """
    if not relpath or "\\" in relpath or "\x00" in relpath or relpath.startswith("/"):
        raise NotFound(f"no such file: {relpath!r}")
    parts = tuple(relpath.split("/"))
    if any(p in ("", ".", "..") or p.startswith(".") for p in parts):
        raise NotFound(f"no such file: {relpath!r}")
    return parts


@dataclass(frozen=True)
class FileInfo:
    size: int
    mtime_ns: int


class UploadWriter(Protocol):
    """A file being uploaded; becomes visible only on :meth:`commit`."""

    size: int

    def write(self, data: bytes) -> None: ...

    def commit(self) -> int: ...

    def abort(self) -> None: ...


class FileStore(Protocol):
    """Storage of uploads, tilesets and caches, keyed by dataset id."""

    def open_upload(self, dataset_id: str, filename: str) -> UploadWriter: ...

    def source_path(self, dataset_id: str, filename: str) -> Path:
        """A local path of the uploaded file for the reader (may fetch it)."""
        ...

    def build_dir(self, dataset_id: str) -> Path:
        """The local ``out_dir`` to hand to ``build()``; any leftovers are cleared."""
        ...

    def publish(self, dataset_id: str, built: Path) -> None:
        """Make the tileset built in ``built`` the one served for ``dataset_id``."""
        ...

    def stat(self, dataset_id: str, relpath: str) -> FileInfo | None: ...

    def read_bytes(self, dataset_id: str, relpath: str) -> bytes: ...

    def tileset_path(self, dataset_id: str) -> Path | None:
        """Local folder of the published tileset, or None (not built, or not local)."""
        ...

    def cache_dir(self, dataset_id: str) -> Path:
        """A local folder for derived files (thumbnails); created on demand."""
        ...

    def delete(self, dataset_id: str) -> None: ...


class _LocalUpload:
    def __init__(self, final: Path) -> None:
        self.final = final
        self.partial = final.with_name(f".partial-{final.name}")
        final.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.partial, "wb")  # noqa: SIM115 - closed in commit/abort
        self.size = 0

    def write(self, data: bytes) -> None:
        self._fh.write(data)
        self.size += len(data)

    def commit(self) -> int:
        self._fh.close()
        os.replace(self.partial, self.final)
        return self.size

    def abort(self) -> None:
        # closing flushes; on a full disk that fails, and the partial file must still go
        with contextlib.suppress(OSError):
            self._fh.close()
        self.partial.unlink(missing_ok=True)
        # The upload folder holds only this file: remove it when now empty.
        with contextlib.suppress(OSError):
            self.final.parent.rmdir()


class LocalFileStore:
    """:class:`FileStore` on the local disk under ``root`` (the data directory)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root).resolve()
        for sub in ("uploads", "tilesets", "cache"):
            (self.root / sub).mkdir(parents=True, exist_ok=True)

    def _dir(self, kind: str, dataset_id: str) -> Path:
        return self.root / kind / check_id(dataset_id)

    def open_upload(self, dataset_id: str, filename: str) -> _LocalUpload:
        return _LocalUpload(self._dir("uploads", dataset_id) / safe_filename(filename))

    def source_path(self, dataset_id: str, filename: str) -> Path:
        path = self._dir("uploads", dataset_id) / safe_filename(filename)
        if not path.is_file():
            raise NotFound(f"the uploaded file of dataset {dataset_id} is missing")
        return path

    def build_dir(self, dataset_id: str) -> Path:
        scratch = self._dir("tilesets", dataset_id)
        # A killed build may have left its temporary sibling (or worse): start clean.
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        return scratch / "tileset"

    def publish(self, dataset_id: str, built: Path) -> None:
        target = self._dir("tilesets", dataset_id) / "tileset"
        if built.resolve() != target:
            raise InvalidParameter(f"tileset built outside the store: {built}")
        if not (target / "tileset.json").is_file():
            raise NotFound(f"the build of {dataset_id} wrote no tileset.json")
        # build() already renamed the finished folder into place atomically;
        # drop whatever scratch it left beside it.
        for other in target.parent.iterdir():
            if other.name != "tileset":
                shutil.rmtree(other, ignore_errors=True) if other.is_dir() else other.unlink()

    def _file(self, dataset_id: str, relpath: str) -> Path:
        base = self._dir("tilesets", dataset_id) / "tileset"
        path = base.joinpath(*safe_relpath(relpath))
        # Belt and braces against symlinks inside a tileset pointing outside.
        if not path.resolve().is_relative_to(base.resolve()):
            raise NotFound(f"no such file: {relpath!r}")
        return path

    def stat(self, dataset_id: str, relpath: str) -> FileInfo | None:
        try:
            st = self._file(dataset_id, relpath).stat()
        except (FileNotFoundError, NotADirectoryError):
            return None
        if not os.path.isfile(self._file(dataset_id, relpath)):
            return None
        return FileInfo(size=st.st_size, mtime_ns=st.st_mtime_ns)

    def read_bytes(self, dataset_id: str, relpath: str) -> bytes:
        try:
            return self._file(dataset_id, relpath).read_bytes()
        except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
            raise NotFound(f"no such file: {relpath!r}") from None

    def tileset_path(self, dataset_id: str) -> Path | None:
        path = self._dir("tilesets", dataset_id) / "tileset"
        return path if (path / "tileset.json").is_file() else None

    def cache_dir(self, dataset_id: str) -> Path:
        path = self._dir("cache", dataset_id)
        path.mkdir(parents=True, exist_ok=True)
        return path

    def delete(self, dataset_id: str) -> None:
        for kind in ("uploads", "tilesets", "cache"):
            shutil.rmtree(self._dir(kind, dataset_id), ignore_errors=True)
