"""A database the service cannot use: one line, exit code 2, nothing written (issue 10, Database).

Each case is tried through ``isohypse serve`` (the exit code, the one line,
the time to answer, the files left) where the command line is the point, and
through :func:`isohypse.store.startup.check_stores` directly for the rest.
PostgreSQL cases run against a throwaway cluster (``postgres_cluster``).
"""

from __future__ import annotations

import hashlib
import sqlite3
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import text

from conftest import free_port
from isohypse.errors import DatabaseUnavailable, InvalidParameter
from isohypse.store.datasets import DatasetRepository
from isohypse.store.db import make_engine, migrate, redact_url
from isohypse.store.startup import check_stores
from service_support import REPO, postgres_cluster, server, test_settings

SECRET = "s3cret-pw"
ID1, ID2 = "a" * 32, "b" * 32


def seed(data: Path, url: str | None = None, ids: tuple[str, ...] = (ID1,)) -> None:
    """A data directory as a running service leaves it: rows, uploads and tilesets."""
    engine = make_engine(url or f"sqlite:///{data / 'isohypse.db'}")
    migrate(engine)
    repo = DatasetRepository(engine)
    for dataset_id in ids:
        repo.create(dataset_id, name="hill", filename="hill.asc", size_bytes=10)
        (data / "uploads" / dataset_id).mkdir(parents=True)
        (data / "uploads" / dataset_id / "hill.asc").write_text("ncols 2\n")
        (data / "tilesets" / dataset_id / "tileset").mkdir(parents=True)
        (data / "tilesets" / dataset_id / "tileset" / "tileset.json").write_text("{}")
    engine.dispose()
    if url is None:  # as after a clean shutdown: everything in the main file
        conn = sqlite3.connect(data / "isohypse.db")
        conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        conn.close()


def damage_page(db: Path) -> None:
    """Point the first cell of the datasets table's leaf page off the end of the page.

    The file still opens and the start-up reads of Alembic succeed; only a
    check (or the first listing) finds it.
    """
    with sqlite3.connect(db) as conn:
        root = conn.execute(
            "SELECT rootpage FROM sqlite_master WHERE name = 'datasets'").fetchone()[0]
        page_size = conn.execute("PRAGMA page_size").fetchone()[0]
    conn.close()
    raw = bytearray(db.read_bytes())
    at = (root - 1) * page_size + 8
    raw[at:at + 2] = struct.pack(">H", page_size - 6)
    db.write_bytes(bytes(raw))


def snapshot(root: Path) -> dict[str, str]:
    """Every file under ``root`` and a hash of its bytes (SQLite's -wal/-shm aside)."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.endswith(("-wal", "-shm"))}


def serve(data: Path, *extra: str, timeout: float = 120) -> tuple[int, list[str], float]:
    """``isohypse serve`` that is expected to refuse: exit code, output lines, seconds."""
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "isohypse", "serve", "--no-demo", "--public", "--port",
         str(free_port()), "--data-dir", str(data), *extra],
        cwd=REPO, capture_output=True, text=True, timeout=timeout)
    lines = (proc.stdout + proc.stderr).splitlines()
    return proc.returncode, lines, time.monotonic() - t0


def assert_refused(data: Path, *extra: str, says: tuple[str, ...]) -> str:
    """Exit 2 with one line that says all of ``says``, in bounded time, data untouched."""
    before = snapshot(data)
    code, lines, seconds = serve(data, *extra)
    assert code == 2, lines
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("isohypse: error: "), line
    for words in says:
        assert words in line, line
    assert "Traceback" not in line and SECRET not in line
    assert seconds < 60, f"took {seconds:.1f} s"
    assert snapshot(data) == before, "the refused start changed the data directory"
    return line


# -- SQLite: the file is damaged, foreign, empty or missing ---------------------------


def test_corrupt_file_is_one_line_exit_2(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    db = data / "isohypse.db"
    db.write_bytes(bytes(range(256)) * 256)  # not a database at all
    line = assert_refused(data, says=(str(db), "not an SQLite database", "restore it from a backup"))
    assert "file is not a database" in line


def test_damaged_page_is_found_by_quick_check(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    db = data / "isohypse.db"
    damage_page(db)
    with sqlite3.connect(db) as conn:  # opening works: only a check finds it
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] != "ok"
    assert_refused(data, says=(str(db), "is damaged (quick check:", "Extends off end of page",
                               "restore it from a backup"))


def test_foreign_sqlite_file_is_not_migrated(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    db = data / "isohypse.db"
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE moz_places (id INTEGER PRIMARY KEY, url TEXT)")
    before = db.read_bytes()
    with pytest.raises(DatabaseUnavailable, match="not an Isohypse database .*moz_places"):
        check_stores(test_settings(tmp_path))
    assert db.read_bytes() == before


def test_zero_byte_database_beside_stored_data_refuses(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data, ids=(ID1, ID2))
    (data / "isohypse.db").write_bytes(b"")
    assert_refused(data, says=("is empty (0 bytes)", "holds the files of 2 datasets", ID1,
                               "restore the database from a backup", "move uploads/"))
    assert (data / "isohypse.db").stat().st_size == 0


def test_missing_database_beside_stored_data_refuses_and_creates_nothing(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    (data / "isohypse.db").unlink()
    with pytest.raises(DatabaseUnavailable, match="does not exist, but the data directory"):
        check_stores(test_settings(tmp_path))
    assert not (data / "isohypse.db").exists()


def test_database_without_its_data_refuses(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    for kind in ("uploads", "tilesets"):
        for folder in (data / kind).iterdir():
            for f in sorted(folder.rglob("*"), reverse=True):
                f.unlink() if f.is_file() else f.rmdir()
            folder.rmdir()
    with pytest.raises(DatabaseUnavailable, match="lists 1 dataset but .* none of them"):
        check_stores(test_settings(tmp_path))


def test_unknown_schema_revision_refuses(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    with sqlite3.connect(data / "isohypse.db") as conn:
        conn.execute("UPDATE alembic_version SET version_num = '9999'")
    with pytest.raises(DatabaseUnavailable, match="schema revision '9999'.*does not know"):
        check_stores(test_settings(tmp_path))


def test_partial_mismatch_is_reported_not_refused(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data, ids=(ID1, ID2))
    # ID2's files are gone; an interrupted upload left a folder no row owns,
    # and one that holds only a .partial (not a dataset's data)
    for p in sorted((data / "uploads" / ID2).rglob("*"), reverse=True):
        p.unlink()
    (data / "tilesets" / ID2 / "tileset" / "tileset.json").unlink()
    (data / "uploads" / ("c" * 32)).mkdir()
    (data / "uploads" / ("c" * 32) / "x.ply").write_text("ply\n")
    (data / "uploads" / ("d" * 32)).mkdir()
    (data / "uploads" / ("d" * 32) / ".partial-x.ply").write_text("pl")
    lines = check_stores(test_settings(tmp_path))
    assert lines[0].startswith(f"database file {data / 'isohypse.db'}: quick check ok, "
                               "schema 0002, 2 datasets")
    assert len(lines) == 3
    assert "1 dataset in the database has no files" in lines[1] and ID2 in lines[1]
    assert "1 folder" in lines[2] and "c" * 32 in lines[2] and "d" * 32 not in lines[2]


def test_healthy_and_fresh_start_say_what_was_checked(tmp_path: Path) -> None:
    lines = check_stores(test_settings(tmp_path / "fresh"))
    assert lines == [lines[0]] and "new database, 0 datasets" in lines[0]
    data = tmp_path / "old" / "data"
    seed(data)
    before = snapshot(data)
    lines = check_stores(test_settings(tmp_path / "old"))
    assert lines == [lines[0]] and "quick check ok, schema 0002, 1 dataset (" in lines[0]
    assert snapshot(data) == before  # at the latest revision: nothing to write


def test_healthy_server_prints_the_check(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    with server(data, free_port(), extra=["--no-demo"]) as s:
        r = httpx.get(f"{s.base}/api/datasets", timeout=10)
        assert r.status_code == 200 and [d["id"] for d in r.json()["datasets"]] == [ID1]
        assert f"isohypse: database file {data / 'isohypse.db'}: quick check ok" in s.output()


def test_serve_checks_and_migrates_the_database_once(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    import uvicorn
    from click.testing import CliRunner
    from fastapi.testclient import TestClient

    import isohypse.store as stores
    import isohypse.store.startup as startup
    from isohypse.cli.serve import serve as serve_command

    data = tmp_path / "data"
    seed(data)
    calls: list[str] = []

    def counted(name: str, real: object) -> object:
        def call(engine: object) -> object:
            calls.append(name)
            return real(engine)  # type: ignore[operator]
        return call

    for module in (stores, startup):
        monkeypatch.setattr(module, "quick_check", counted("quick_check", module.quick_check))
        monkeypatch.setattr(module, "migrate", counted("migrate", module.migrate))
    served: list[int] = []

    def start_and_stop(app: object, **_kw: object) -> None:
        with TestClient(app, base_url="http://127.0.0.1") as client:  # type: ignore[arg-type]
            served.append(client.get("/api/datasets").status_code)

    monkeypatch.setattr(uvicorn, "run", start_and_stop)
    result = CliRunner().invoke(serve_command, [
        "--no-demo", "--public", "--workers", "1", "--data-dir", str(data)])
    assert result.exit_code == 0, result.output
    assert served == [200]
    assert calls == ["quick_check", "migrate"]


# -- the database URL: one line, never the password -----------------------------------


@pytest.mark.parametrize(("url", "says"), [
    (f"postgresql+psycopg://isohypse:{SECRET}@127.0.0.1:1/isohypse", "Connection refused"),
    (f"postgresql+psycopg://isohypse:{SECRET}%zz@127.0.0.1:1/isohypse", "Connection refused"),
    (f"postgres://isohypse:{SECRET}@127.0.0.1/isohypse", "no database dialect 'postgres'"),
    (f"mysql://isohypse:{SECRET}@127.0.0.1/isohypse", "driver for mysql://isohypse:***@"),
    (f"postgresql+psycopg://isohypse:{SECRET}@127.0.0.1:port/isohypse", "invalid database URL"),
    (f"isohypse:{SECRET}@127.0.0.1/isohypse", "invalid database URL isohypse:***@127.0.0.1"),
    (f"postgresql+psycopg://isohypse@127.0.0.1:1/isohypse?password={SECRET}", "password=***"),
])
def test_bad_database_url_hides_the_password(tmp_path: Path, url: str, says: str) -> None:
    with pytest.raises((InvalidParameter, DatabaseUnavailable)) as info:
        check_stores(test_settings(tmp_path, database_url=url))
    message = str(info.value)
    assert says in message and SECRET not in message and "\n" not in message


def test_bad_database_url_through_the_cli(tmp_path: Path) -> None:
    url = f"postgresql+psycopg://isohypse:{SECRET}%zz@127.0.0.1:1/isohypse"
    (tmp_path / "data").mkdir()
    assert_refused(tmp_path / "data", "--database-url", url,
                   says=("postgresql+psycopg://isohypse:***@127.0.0.1:1/isohypse",
                         "Connection refused"))


def test_redact_url() -> None:
    assert redact_url("postgresql+psycopg://u:p@h/db") == "postgresql+psycopg://u:***@h/db"
    assert redact_url("postgresql+psycopg://u@h/db") == "postgresql+psycopg://u@h/db"
    assert redact_url("sqlite:////x/y.db") == "sqlite:////x/y.db"
    assert redact_url("garbage u:p/@:x@h") == "garbage u:***@h"


# -- PostgreSQL ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    with postgres_cluster(free_port()) as url:
        yield url


def _with_password(url: str, password: str, database: str | None = None) -> str:
    head, _, tail = url.partition("postgres@")
    if database is not None:
        tail = tail.rsplit("/", 1)[0] + "/" + database
    return f"{head}postgres:{password}@{tail}"


def test_postgres_unknown_database_is_one_line_without_password(
        tmp_path: Path, postgres_url: str) -> None:
    (tmp_path / "data").mkdir()
    url = _with_password(postgres_url, SECRET, database="nosuch")
    assert_refused(tmp_path / "data", "--database-url", url,
                   says=('database "nosuch" does not exist', "postgres:***@"))


def test_postgres_password_with_percent_starts(tmp_path: Path, postgres_url: str) -> None:
    # ConfigParser interpolation used to turn this into a traceback showing the URL
    url = _with_password(postgres_url, f"{SECRET}%25zz")
    with server(tmp_path / "data", free_port(), extra=["--no-demo", "--database-url", url]) as s:
        assert httpx.get(f"{s.base}/api/datasets", timeout=10).status_code == 200
        out = s.output()
    assert "postgres:***@" in out and SECRET not in out


def test_postgres_fresh_database_beside_stored_data_refuses(
        tmp_path: Path, postgres_url: str) -> None:
    data = tmp_path / "data"
    seed(data)  # a service that ran on SQLite, now pointed at an empty PostgreSQL database
    engine = make_engine(postgres_url)
    with engine.begin() as conn:  # empty the module's cluster (other tests migrated it)
        conn.execute(text("DROP SCHEMA public CASCADE"))
        conn.execute(text("CREATE SCHEMA public"))
    engine.dispose()
    with pytest.raises(DatabaseUnavailable, match=r"postgres@127\.0\.0\.1:\d+/isohypse lists no "
                                                  "datasets, but the data directory"):
        check_stores(test_settings(tmp_path, database_url=postgres_url))


def test_command_line_tools_check_the_file_too(tmp_path: Path) -> None:
    data = tmp_path / "data"
    seed(data)
    damage_page(data / "isohypse.db")
    proc = subprocess.run([sys.executable, "-m", "isohypse", "share", ID1, "--label", "x",
                           "--data-dir", str(data)], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    lines = (proc.stdout + proc.stderr).splitlines()
    assert proc.returncode == 2 and len(lines) == 1, lines
    assert "is damaged (quick check:" in lines[0]
