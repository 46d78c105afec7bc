"""Start-up checks of ``isohypse serve``: the database is sound, Isohypse's, and this data's.

:func:`check_stores` runs before the server listens, so that a database it
cannot use ends the program with one line and exit code 2 (the CLI's answer to
every :class:`~isohypse.errors.IsohypseError`) instead of a traceback from
inside the ASGI lifespan. In order, writing nothing until all have passed:

1. the URL parses and its driver is installed (:func:`.db.make_engine`);
2. the database opens, read-only for a SQLite file (a 0-byte file stays
   0 bytes); a SQLite file passes ``PRAGMA quick_check`` (page structure,
   linear in the file's size: milliseconds for this service's metadata);
3. it is empty or Isohypse's, at a revision this version knows
   (:func:`.db.check_schema`);
4. the database and the data directory describe the same datasets. An empty
   database beside stored uploads or tilesets (a 0-byte, missing or new
   database file, or a PostgreSQL URL pointing at a fresh database) refuses to
   start, and so does a database none of whose datasets has files here (a
   wrong ``--data-dir``). The index is *not* rebuilt from the files: names,
   owner keys, shares, marks and replies live only in the database, so a
   rebuilt index would silently lose them all and lock the owners out of
   their own datasets, while the real database may still be in a backup.
   A partial mismatch (a few folders no dataset owns, left by an interrupted
   upload or delete; a few datasets whose files are gone) is reported, not
   refused;
5. the schema is migrated to the latest revision.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from sqlalchemy import text

from ..errors import DatabaseUnavailable
from ..settings import Settings
from .db import (
    check_schema,
    database_errors,
    describe,
    make_engine,
    migrate,
    parse_url,
    quick_check,
)
from .files import ID_RE, safe_filename


@dataclass
class StoredData:
    """Which datasets have files in the data directory (the local file store's layout)."""

    ids: set[str] = field(default_factory=set)

    @classmethod
    def scan(cls, root: Path) -> StoredData:
        """Ids with an uploaded file (``uploads/<id>/<name>``) or a tileset
        (``tilesets/<id>/tileset/tileset.json``) under ``root``.

        A folder holding only a ``.partial-*`` upload or build scratch is not
        a dataset's data (an upload or build that never finished).
        """
        ids: set[str] = set()
        uploads, tilesets = root / "uploads", root / "tilesets"
        if uploads.is_dir():
            for folder in uploads.iterdir():
                if ID_RE.match(folder.name) and folder.is_dir() and any(
                        not f.name.startswith(".") and f.is_file() for f in folder.iterdir()):
                    ids.add(folder.name)
        if tilesets.is_dir():
            for folder in tilesets.iterdir():
                if ID_RE.match(folder.name) and (folder / "tileset" / "tileset.json").is_file():
                    ids.add(folder.name)
        return cls(ids)


def _has_files(root: Path, dataset_id: str, filename: str) -> bool:
    return ((root / "uploads" / dataset_id / safe_filename(filename)).is_file()
            or (root / "tilesets" / dataset_id / "tileset" / "tileset.json").is_file())


def _count(n: int, what: str) -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


def _examples(ids: list[str]) -> str:
    shown = ", ".join(sorted(ids)[:3])
    return shown + (", ..." if len(ids) > 3 else "")


def check_stores(settings: Settings) -> list[str]:
    """Check the database and the data directory before serving; migrate the schema.

    Returns
    -------
    list of str
        Lines for the operator: what was checked (quick check, revision,
        datasets), then one warning line per partial mismatch.

    Raises
    ------
    InvalidParameter
        The database URL is malformed or its driver is missing.
    DatabaseUnavailable
        The database cannot be opened, is damaged, is another program's, or
        does not match the data directory (see the module docstring).
    """
    url = settings.resolved_database_url
    parsed = parse_url(url)
    what = describe(parsed)
    root = settings.data_dir
    t0 = time.perf_counter()
    sqlite_file = (Path(str(parsed.database)) if parsed.get_backend_name() == "sqlite"
                   and parsed.database not in (None, "", ":memory:") else None)
    checked = []
    rows: list[tuple[str, str]] = []
    revision = None
    # a missing SQLite file is an empty database: opening it would create it
    if sqlite_file is None or sqlite_file.exists():
        engine = make_engine(url, read_only=True)
        try:
            if quick_check(engine):
                checked.append("quick check ok")
            revision = check_schema(engine)
            if revision is not None:
                with database_errors(parsed), engine.connect() as conn:
                    rows = [(str(i), str(f)) for i, f in
                            conn.execute(text("SELECT id, filename FROM datasets"))]
        finally:
            engine.dispose()

    stored = StoredData.scan(root)
    known = {dataset_id for dataset_id, _ in rows}
    if not rows and stored.ids:
        state = ("does not exist" if sqlite_file is not None and not sqlite_file.exists()
                 else "is empty (0 bytes)" if sqlite_file is not None
                 and sqlite_file.stat().st_size == 0 else "lists no datasets")
        raise DatabaseUnavailable(
            f"the {what} {state}, but the data directory {root} holds the files of "
            f"{_count(len(stored.ids), 'dataset')} ({_examples(list(stored.ids))}): restore "
            "the database from a backup, or move uploads/ and tilesets/ aside to start "
            "an empty service")
    missing = [i for i, f in rows if not _has_files(root, i, f)]
    if rows and len(missing) == len(rows):
        raise DatabaseUnavailable(
            f"the {what} lists {_count(len(rows), 'dataset')} but the data directory {root} "
            f"holds the files of none of them ({_examples(missing)}): is --data-dir right? "
            "Else restore the data directory from a backup")

    engine = make_engine(url, pool=False)
    try:
        migrate(engine)
    finally:
        engine.dispose()
    ms = (time.perf_counter() - t0) * 1000
    checked.append(f"schema {revision}" if revision else "new database")
    lines = [f"{what}: {', '.join(checked)}, {_count(len(rows), 'dataset')} ({ms:.0f} ms)"]
    if missing:
        lines.append(f"warning: {_count(len(missing), 'dataset')} in the database "
                     f"{'has' if len(missing) == 1 else 'have'} no files in {root} "
                     f"({_examples(missing)}): they cannot be shown; delete them")
    orphans = sorted(stored.ids - known)
    if orphans:
        lines.append(f"warning: {_count(len(orphans), 'folder')} in {root}/uploads or "
                     f"tilesets {'belongs' if len(orphans) == 1 else 'belong'} to no dataset ({_examples(orphans)}), left by an "
                     "interrupted upload or delete")
    return lines
