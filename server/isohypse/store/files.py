"""Where uploads, tilesets and caches live: the :class:`FileStore` interface.

The service talks to files only through this interface, so that object
storage can replace the local disk later: uploads are written through a
writer, tiles are read by ``(dataset id, relative path)``, and a build writes
to a local folder that :meth:`FileStore.publish` makes visible. The local
implementation keeps everything under the data directory::

    DATA_DIR/uploads/<id>/<filename>       the uploaded source file
    DATA_DIR/tilesets/<id>/tileset/...     the published tileset
    DATA_DIR/tilesets/<id>/...             build scratch (build()'s temporary sibling)
    DATA_DIR/cache/<id>/...                derived files (thumbnails), bounded by their owner
    DATA_DIR/numba/                        compiled pipeline kernels (the job workers')
    DATA_DIR/tmp/                          scratch of the server itself (the demo files)

Whatever a process killed mid-way leaves behind is scratch by its name: an
upload being received is ``uploads/<id>/.partial-<filename>``, a build writes
``tilesets/<id>/.tileset.tmp-<hex>`` beside the tileset it replaces, a cache
entry is written as ``.tmp-*`` before its rename. :meth:`LocalFileStore.sweep`
removes all of it (and ``tmp/``) when the server starts.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from ..errors import InvalidParameter, NotFound

ID_RE = re.compile(r"^[0-9a-f]{32}$")
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")
#: Names of scratch: an upload not yet committed, a build's or a cache write's temporary.
#: All start with a dot, which no committed upload (:func:`safe_filename`) or tileset does.
_SCRATCH = re.compile(r"^\.(partial-|tmp-|.*\.tmp-)")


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


@dataclass(frozen=True)
class Swept:
    """What :meth:`FileStore.sweep` removed: entries (files or folders) and their bytes."""

    entries: int = 0
    bytes: int = 0

    def __add__(self, other: Swept) -> Swept:
        return Swept(self.entries + other.entries, self.bytes + other.bytes)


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
        """A local folder for derived files (thumbnails); whoever writes there creates it.

        It is not created here: reading a cache must work on a full disk.
        """
        ...

    def cache_root(self) -> Path:
        """The local folder holding every dataset's :meth:`cache_dir` (one bound covers them all)."""
        ...

    def delete(self, dataset_id: str, *, upload: bool = True) -> None:
        """Remove every file of ``dataset_id`` (but the uploaded file if not ``upload``).

        Writes nothing, so it works on a full disk.
        """
        ...

    def sweep(self) -> Swept:
        """Remove the scratch of interrupted uploads, builds and cache writes.

        Call at start, before this server receives an upload or starts a
        build: everything of that kind still there belongs to a process that
        died (one server per data directory, as the job runner's recovery of
        interrupted builds assumes too).
        """
        ...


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
        return self._dir("cache", dataset_id)

    def cache_root(self) -> Path:
        return self.root / "cache"

    def delete(self, dataset_id: str, *, upload: bool = True) -> None:
        # Unlinking needs no free space.
        for kind in ("tilesets", "cache", *(("uploads",) if upload else ())):
            shutil.rmtree(self._dir(kind, dataset_id), ignore_errors=True)

    def sweep(self) -> Swept:
        """Remove ``.partial-*`` uploads, ``*.tmp-*`` build and cache scratch, and ``tmp/``.

        Only the places scratch is written are looked at (the top of each
        upload and tileset folder, the cache tree), not the tiles. Symbolic
        links are removed as links, never followed, so nothing outside the
        data directory is touched. Upload and scratch folders left empty go
        too; a published tileset, a committed upload and the numba kernels stay.
        """
        swept = Swept()
        for kind in ("uploads", "tilesets"):
            for folder in _subdirs(self.root / kind):
                for entry in _entries(folder):
                    if _SCRATCH.search(entry.name):
                        swept += _remove(entry)
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only when now empty: the upload never committed
        for dirpath, dirs, names in os.walk(self.root / "cache"):
            for name in [*dirs, *names]:
                if _SCRATCH.search(name):
                    swept += _remove(Path(dirpath) / name)
            dirs[:] = [d for d in dirs if not _SCRATCH.search(d)]
        for entry in _entries(self.root / "tmp"):
            swept += _remove(entry)
        return swept


def _entries(folder: Path) -> list[Path]:
    try:
        return [Path(e.path) for e in os.scandir(folder)]
    except OSError:  # missing, or not a folder
        return []


def _subdirs(folder: Path) -> list[Path]:
    """The real folders (not links to folders) directly in ``folder``."""
    found = []
    for p in _entries(folder):
        with contextlib.suppress(OSError):
            if stat.S_ISDIR(p.lstat().st_mode):
                found.append(p)
    return found


def _size(path: Path) -> int:
    """Bytes of the file or of every file in the folder ``path`` (links not followed)."""
    try:
        st = path.lstat()
    except OSError:
        return 0
    if not stat.S_ISDIR(st.st_mode):
        return st.st_size
    total = 0
    for dirpath, _dirs, names in os.walk(path):
        for name in names:
            with contextlib.suppress(OSError):
                total += os.lstat(os.path.join(dirpath, name)).st_size
    return total


def _remove(path: Path) -> Swept:
    """Delete a file, link or folder tree; what it held, or nothing when it could not go."""
    nbytes = _size(path)
    try:
        if stat.S_ISDIR(path.lstat().st_mode):
            shutil.rmtree(path)
        else:
            path.unlink()
    except OSError:
        return Swept()
    return Swept(1, nbytes)
