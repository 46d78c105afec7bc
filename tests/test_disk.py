"""The disk: a bounded thumbnail cache, scratch swept at start, DELETE on a full disk.

* The PNG cache stays under its byte limit across every dataset, evicting
  the least recently used (a hit counts as a use, also after a restart), and
  never writes into the last free space of its disk; a picture it cannot
  store is answered anyway.
* ``.partial-*`` uploads and ``*.tmp-*`` build and cache scratch left by a
  ``kill -9`` are removed when the server starts, and nothing else is (a
  committed upload named ``*.tmp-*``, the tileset, links out of the data
  directory and what they point to stay).
* DELETE removes the files before it writes the database, so it works on a
  full disk: on a real one (a tmpfs of a few MiB, where the test may mount
  one) and with the database's disk-full error simulated at its write call
  (everywhere). If even then the database has no room, 507 with one line.
* A build that fills the disk fails with one line saying so, no traceback.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import logging
import os
import shutil
import socket
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from sqlalchemy import event

from conftest import free_port
from isohypse.render import cache as cache_module
from isohypse.render.cache import PNG_SIGNATURE, CacheBudget, PngCache
from isohypse.store.files import LocalFileStore
from service_support import ServerProcess, run_with_client, test_settings, write_asc
from test_render_service import ready_dataset

KIB = 1024
HEX = "0123456789abcdef"


def key(i: int) -> str:
    return f"{i:064x}"


def png(nbytes: int) -> bytes:
    return PNG_SIGNATURE + b"\0" * (nbytes - len(PNG_SIGNATURE))


def pngs_under(root: Path) -> tuple[int, list[Path]]:
    files = sorted(p for p in root.rglob("*.png") if not p.name.startswith("."))
    return sum(p.stat().st_size for p in files), files


# -- the cache ------------------------------------------------------------------


def test_cache_is_bounded_across_datasets_least_recently_used_out(tmp_path: Path) -> None:
    root = tmp_path / "cache"
    budget = CacheBudget(root, 350 * KIB, keep_free=0)
    a = PngCache(root / "a" / "thumbnails", budget)
    b = PngCache(root / "b" / "thumbnails", budget)
    for i in range(3):
        assert a.put(key(i), png(100 * KIB)) is not None
    assert a.get(key(0)) is not None  # key 0 is now the most recently used
    for i in range(3, 5):  # another dataset's pictures count against the same bound
        assert b.put(key(i), png(100 * KIB)) is not None
        assert pngs_under(root)[0] <= 350 * KIB
    assert a.get(key(1)) is None and a.get(key(2)) is None, "older pictures outlived a read one"
    assert a.get(key(0)) is not None, "the recently read picture was evicted first"
    for i in range(5, 12):
        assert b.put(key(i), png(100 * KIB)) is not None
        total, _files = pngs_under(root)
        assert total <= 350 * KIB, f"{total} bytes cached over a 350 KiB limit"
    assert b.get(key(11)) is not None and a.get(key(0)) is None
    assert budget.evicted == 12 - len(pngs_under(root)[1])
    assert budget.bytes == pngs_under(root)[0]
    assert not list(root.rglob(".tmp-*"))


def test_cache_order_survives_a_restart_and_counts_what_is_there(tmp_path: Path) -> None:
    root = tmp_path / "cache"
    first = PngCache(root / "a" / "thumbnails", CacheBudget(root, 1 << 20, keep_free=0))
    for i in range(4):
        first.put(key(i), png(100 * KIB))
        os.utime(first.path(key(i)), ns=(i * 10**9, i * 10**9))  # written one second apart
    # a new server: its budget reads the folder; a hit refreshes the file's mtime
    budget = CacheBudget(root, 350 * KIB, keep_free=0)
    again = PngCache(root / "a" / "thumbnails", budget)
    assert again.get(key(0)) is not None
    assert budget.bytes == 400 * KIB
    assert again.put(key(9), png(100 * KIB)) is not None
    assert pngs_under(root)[0] <= 350 * KIB
    assert again.get(key(0)) is not None and again.get(key(9)) is not None
    assert again.get(key(1)) is None, "the least recently used went first"
    # files removed behind its back (a deleted dataset) are noticed at the next eviction
    shutil.rmtree(root / "a")
    for i in range(10, 13):
        assert again.put(key(i), png(100 * KIB)) is not None
    assert len(pngs_under(root)[1]) == 3, "the removed files still counted"


def test_cache_stores_nothing_too_large_or_into_the_disk_reserve(tmp_path: Path) -> None:
    root = tmp_path / "cache"
    free = shutil.disk_usage(tmp_path).free
    full = PngCache(root / "a", CacheBudget(root, 1 << 30, keep_free=free + (1 << 30)))
    assert full.put(key(1), png(10 * KIB)) is None
    small = PngCache(root / "a", CacheBudget(root, 64 * KIB, keep_free=0))
    assert small.put(key(2), png(65 * KIB)) is None
    off = PngCache(root / "a", CacheBudget(root, 0))
    assert off.put(key(3), png(1 * KIB)) is None
    assert pngs_under(root) == (0, [])
    # the default reserve: 256 MiB of a real disk, 5 % of a small one
    assert CacheBudget(root, 1).keep_free() == min(256 << 20, shutil.disk_usage(tmp_path).total // 20)


def test_a_failed_cache_write_is_one_line_and_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             caplog: pytest.LogCaptureFixture) -> None:
    root = tmp_path / "cache"
    budget = CacheBudget(root, 1 << 20, keep_free=0)
    cache = PngCache(root / "a", budget)
    real_fdopen = os.fdopen

    class FullFile:
        def __init__(self, fd: int, mode: str) -> None:
            self.fh = real_fdopen(fd, mode)

        def __enter__(self) -> FullFile:
            return self

        def __exit__(self, *exc: object) -> None:
            self.fh.close()

        def write(self, _data: bytes) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(cache_module.os, "fdopen", FullFile)
    with caplog.at_level(logging.WARNING, "isohypse.render.cache"):
        assert cache.put(key(1), png(10 * KIB)) is None
    assert [r.getMessage() for r in caplog.records] == ["picture not cached: ENOSPC"]
    assert not [p for p in root.rglob("*") if p.is_file()], "a temporary file was left"
    assert budget.bytes == 0, "the reservation of the failed write was kept"


def test_thumbnails_through_the_api_stay_under_the_setting(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, thumbnail_cache_mb=1)
    ds = ready_dataset(settings)
    cache_root = settings.data_dir / "cache"

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        url = f"/api/datasets/{ds}/thumbnail.png"
        asked = 0
        t = time.monotonic()
        for i in range(40):
            r = await client.get(url, params={"w": 480, "h": 480, "view": f"v1;p:3;i:40;h:{i * 9}"})
            assert r.status_code == 200 and r.headers["x-isohypse-cache"] == "miss", r.text
            asked += len(r.content)
            total, _files = pngs_under(cache_root)
            assert total <= 1 << 20, f"{total} bytes cached over the 1 MiB setting"
            if asked > 3 << 20:
                break
        assert asked > 3 << 20, "the pictures were too small to fill the cache three times"
        assert time.monotonic() - t < 120
        # the newest picture is served from the cache, the first one was evicted
        newest = await client.get(url, params={"w": 480, "h": 480, "view": f"v1;p:3;i:40;h:{i * 9}"})
        assert newest.headers["x-isohypse-cache"] == "hit"
        first = await client.get(url, params={"w": 480, "h": 480, "view": "v1;p:3;i:40;h:0"})
        assert first.status_code == 200 and first.headers["x-isohypse-cache"] == "miss"

    run_with_client(settings, check)


# -- scratch at start -------------------------------------------------------------


def write(path: Path, nbytes: int = 100) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"x" * nbytes)
    return path


def test_sweep_removes_scratch_and_nothing_else(tmp_path: Path) -> None:
    data = tmp_path / "data"
    outside = write(tmp_path / "outside" / "precious.txt")
    store = LocalFileStore(data)
    a, b, c, d, e = (ch * 32 for ch in "abcde")
    scratch = [
        write(data / "uploads" / a / ".partial-hill.ply", 1000),  # a killed upload: its folder goes too
        write(data / "uploads" / b / ".partial-again.ply", 10),  # beside a committed one
        write(data / "tilesets" / c / ".tileset.tmp-0badc0de" / "tiles" / "0" / "0_0.glb", 2000),
        write(data / "cache" / c / "thumbnails" / "ab" / ".tmp-x1y2.png", 300),
        write(data / "tmp" / "salish-sea-topobathy.nc", 500),
    ]
    os.symlink(outside, data / "uploads" / b / ".partial-link")  # removed as a link, never followed
    (data / "tilesets" / d).mkdir()  # a build that died before writing anything
    kept = [
        write(data / "uploads" / b / "again.ply"),
        write(data / "uploads" / e / "survey.tmp-2.ply"),  # a user's name, not scratch
        write(data / "tilesets" / c / "tileset" / "tileset.json"),
        write(data / "tilesets" / c / "tileset" / "tiles" / "0" / ".tmp-not-looked-at"),
        write(data / "cache" / c / "thumbnails" / "ab" / ("ab" + "0" * 62 + ".png")),
        write(data / "numba" / "kernel.nbi"),
    ]
    os.symlink(tmp_path / "outside", data / "tilesets" / e)  # a link to a folder is not entered
    write(tmp_path / "outside" / ".tileset.tmp-feed")
    t = time.perf_counter()
    swept = store.sweep()
    took = time.perf_counter() - t
    assert (swept.entries, swept.bytes) == (6, 1000 + 10 + 2000 + 300 + 500 + len(str(outside)))
    assert not [p for p in scratch if p.exists()]
    assert not (data / "uploads" / a).exists() and not (data / "tilesets" / d).exists()
    assert not (data / "uploads" / b / ".partial-link").is_symlink()
    assert all(p.exists() for p in kept), [p for p in kept if not p.exists()]
    assert outside.read_bytes() == b"x" * 100 and (tmp_path / "outside" / ".tileset.tmp-feed").exists()
    assert (data / "tmp").is_dir() and took < 5
    assert store.sweep().entries == 0


def stall_upload(base: str) -> socket.socket:
    """An upload whose body stops after 2 MiB (so its ``.partial`` file has data)."""
    host, port = base.removeprefix("http://").split(":")
    s = socket.create_connection((host, int(port)))
    head = (b'--bb\r\nContent-Disposition: form-data; name="file"; filename="big.asc"\r\n\r\n')
    s.sendall(f"POST /api/datasets HTTP/1.1\r\nHost: {host}:{port}\r\n".encode() + b"Content-Type: multipart/form-data; boundary=bb\r\n"
              + f"Content-Length: {len(head) + (64 << 20)}\r\n\r\n".encode() + head + b"1 " * (1 << 20))
    return s


def test_restart_after_kill_removes_partial_uploads_and_build_scratch(tmp_path: Path) -> None:
    data = tmp_path / "data"
    first = ServerProcess(data, free_port(), extra=["--no-demo"])
    sock = stall_upload(first.base)
    deadline = time.monotonic() + 30
    while not list(data.glob("uploads/*/.partial-big.asc")) and time.monotonic() < deadline:
        time.sleep(0.1)
    partial = list(data.glob("uploads/*/.partial-big.asc"))
    assert partial, first.output()
    # What a build killed in its tiles stage leaves (the kill itself is tests/hostile's and
    # bench/bench_disk.py's case: here the folder is planted, so the test takes seconds).
    dead_build = write(data / "tilesets" / ("f" * 32) / ".tileset.tmp-deadbeef" / "tiles" / "0" / "0_0.glb")
    dead_png = write(data / "cache" / ("f" * 32) / "thumbnails" / "00" / ".tmp-abc.png")
    first.kill()
    sock.close()
    t = time.monotonic()
    second = ServerProcess(data, free_port(), extra=["--no-demo"])
    try:
        took = time.monotonic() - t
        left = [p for p in data.rglob("*") if p.name.startswith(".partial-") or ".tmp-" in p.name]
        assert not left, left
        assert not partial[0].parent.exists() and not dead_build.parent.parent.parent.exists()
        assert not dead_png.exists()
        assert httpx.get(f"{second.base}/api/datasets", timeout=10).json()["datasets"] == []
        out = second.output()
        assert "removed 3 scratch entries" in out and "Traceback" not in out, out
        assert str(data) not in out.split("serving", 1)[-1].split("\n", 1)[-1], "a server path in the log"
        assert took < 60
    finally:
        second.stop()


# -- DELETE on a full disk ----------------------------------------------------


@contextlib.contextmanager
def small_tmpfs(where: Path, mib: int) -> Iterator[Path]:
    where.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={mib}m", "tmpfs", str(where)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}); "
                    "test_delete_writes_the_database_last covers the order")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(folder: Path) -> None:
    """Write until the disk is full (64 KiB blocks, then 512 bytes)."""
    for n, block in enumerate((64 * KIB, 512)):
        with contextlib.suppress(OSError), open(folder / f"filler-{n}.bin", "wb", buffering=0) as fh:
            while True:
                fh.write(b"\0" * block)


def test_delete_frees_a_full_disk(tmp_path: Path) -> None:
    with small_tmpfs(tmp_path / "mnt", 24) as mnt:
        data = mnt / "data"
        # no upload margin: the whole 24 MiB disk is the point
        srv = ServerProcess(data, free_port(), extra=["--no-demo", "--min-free-disk-mb", "0"])
        try:
            grid = write_asc(tmp_path / "hill.asc", np.add.outer(np.arange(120.0), np.arange(120.0)).tolist(),
                             500000, 4000000, 10)
            with open(grid, "rb") as fh:
                ds = httpx.post(f"{srv.base}/api/datasets", files={"file": ("hill.asc", fh)},
                                timeout=30).json()["id"]
            deadline = time.monotonic() + 120
            while httpx.get(f"{srv.base}/api/datasets/{ds}", timeout=10).json()["status"] != "ready":
                assert time.monotonic() < deadline, srv.output()
                time.sleep(0.2)
            thumb = f"{srv.base}/api/datasets/{ds}/thumbnail.png"
            assert httpx.get(thumb, params={"w": 200, "h": 150}, timeout=120).status_code == 200
            fill(data)
            assert shutil.disk_usage(mnt).free < 64 * KIB
            # a new picture is still drawn, just not kept
            r = httpx.get(thumb, params={"w": 200, "h": 150, "view": "v1;p:3;i:30;h:40"}, timeout=120)
            assert r.status_code == 200 and r.headers["content-type"] == "image/png", r.text
            held = sum(p.stat().st_size for kind in ("uploads", "tilesets", "cache")
                       for p in (data / kind / ds).rglob("*") if p.is_file())
            free = shutil.disk_usage(mnt).free
            t = time.monotonic()
            r = httpx.delete(f"{srv.base}/api/datasets/{ds}", timeout=30)
            took = time.monotonic() - t
            assert r.status_code == 204, r.text
            assert took < 10
            assert httpx.get(f"{srv.base}/api/datasets/{ds}", timeout=10).status_code == 404
            for kind in ("uploads", "tilesets", "cache"):
                assert not (data / kind / ds).exists()
            # what the dataset held is free again, less a few pages of the database's journal
            assert shutil.disk_usage(mnt).free >= free + held // 2, (free, held)
            assert "Traceback" not in srv.output(), srv.output()
        finally:
            srv.stop()


def disk_full_error() -> sqlite3.OperationalError:
    """A genuine SQLITE_FULL from SQLite (a database capped at two pages)."""
    conn = sqlite3.connect(":memory:")
    try:
        conn.execute("PRAGMA max_page_count=2")
        conn.execute("CREATE TABLE t (b BLOB)")
        conn.execute("INSERT INTO t VALUES (?)", (b"x" * 100_000,))
    except sqlite3.OperationalError as exc:
        return exc
    finally:
        conn.close()
    raise AssertionError("SQLite took 100 kB in two pages")


@pytest.mark.parametrize("full_for", [1, 2])
def test_delete_writes_the_database_last(tmp_path: Path, full_for: int) -> None:
    """The database is full for the first ``full_for`` writes of the delete."""
    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)
    folders = [settings.data_dir / kind / ds for kind in ("uploads", "tilesets", "cache")]
    write(folders[0] / "hill.ply")
    write(folders[2] / "thumbnails" / "00" / ("0" * 64 + ".png"))
    full = disk_full_error()
    assert full.sqlite_errorcode == sqlite3.SQLITE_FULL

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        engine = app.state.services.stores.datasets.engine
        seen: list[list[bool]] = []

        def on_execute(_conn: Any, _cursor: Any, statement: str, *_rest: Any) -> None:
            if statement.lstrip().upper().startswith("DELETE FROM DATASETS"):
                seen.append([f.exists() for f in folders])
                if len(seen) <= full_for:
                    raise full

        event.listen(engine, "before_cursor_execute", on_execute)
        t = time.monotonic()
        r = await client.delete(f"/api/datasets/{ds}")
        assert time.monotonic() - t < 10
        event.remove(engine, "before_cursor_execute", on_execute)
        # tiles and pictures went before the first write; the upload only when that failed
        assert seen == [[True, False, False], [False, False, False]], seen
        assert not any(f.exists() for f in folders)
        if full_for == 1:
            assert r.status_code == 204, r.text
            assert (await client.get(f"/api/datasets/{ds}")).status_code == 404
            return
        assert r.status_code == 507, r.text
        body = r.json()
        assert body["error"] == "InsufficientStorage" and "\n" not in body["detail"]
        assert "the disk is full" in body["detail"] and "delete it again" in body["detail"]
        assert str(settings.data_dir) not in r.text
        # once there is room, the same DELETE finishes the job
        again = await client.delete(f"/api/datasets/{ds}")
        assert again.status_code == 204, again.text
        assert (await client.get(f"/api/datasets/{ds}")).status_code == 404

    run_with_client(settings, check)


def test_a_thumbnail_on_a_full_disk_is_drawn_uncached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)

    def no_space(*_a: Any, **_k: Any) -> Any:
        raise OSError(errno.ENOSPC, "No space left on device")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        monkeypatch.setattr(cache_module.tempfile, "mkstemp", no_space)
        url = f"/api/datasets/{ds}/thumbnail.png"
        for _ in range(2):
            r = await client.get(url, params={"w": 100, "h": 80})
            assert r.status_code == 200 and r.content.startswith(PNG_SIGNATURE), r.text
            assert r.headers["x-isohypse-cache"] == "miss"
        assert pngs_under(settings.data_dir / "cache") == (0, [])

    run_with_client(settings, check)


def test_disk_full_is_told_apart_on_sqlite_and_postgresql() -> None:
    from sqlalchemy.exc import OperationalError

    from isohypse.store.datasets import is_disk_full

    class PgDiskFull(Exception):
        sqlstate = "53100"  # what psycopg's errors.DiskFull carries

    class PgCannotConnect(Exception):
        sqlstate = "08006"

    assert is_disk_full(OperationalError("DELETE", {}, disk_full_error()))
    assert is_disk_full(OperationalError("DELETE", {}, PgDiskFull()))
    assert not is_disk_full(OperationalError("DELETE", {}, sqlite3.OperationalError("database is locked")))
    assert not is_disk_full(OperationalError("DELETE", {}, PgCannotConnect()))


@pytest.mark.parametrize("where", ["tiles", "progress"])
def test_a_build_that_fills_the_disk_fails_with_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                        caplog: pytest.LogCaptureFixture, where: str) -> None:
    """The disk fills while tiles are written (ENOSPC) or the database records progress (SQLITE_FULL)."""
    from isohypse.jobs import DISK_FULL_REASON, run_job
    from isohypse.store import open_stores

    settings = test_settings(tmp_path)
    stores = open_stores(settings, run_migrations=True)
    try:
        ds_id = "12" * 16
        writer = stores.files.open_upload(ds_id, "hill.asc")
        writer.write(b"ncols 2\n")
        writer.commit()
        stores.datasets.create(ds_id, name="hill", filename="hill.asc", size_bytes=8)
        ds = stores.datasets.claim_next()
        assert ds is not None
    finally:
        stores.close()
    from sqlalchemy.exc import OperationalError

    def full_build(_source: Path, out: Path, *, progress: Any, **_kw: Any) -> None:
        if where == "progress":
            raise OperationalError("UPDATE datasets", {}, disk_full_error())
        raise OSError(errno.ENOSPC, "No space left on device")

    # The pipeline module: the package's ``isohypse.build`` is the public function.
    monkeypatch.setattr(importlib.import_module("isohypse.build"), "build", full_build)
    with caplog.at_level(logging.INFO, "isohypse.jobs"):
        assert run_job(settings, ds_id, ds.attempt) == "failed"
    assert [r.getMessage() for r in caplog.records] == [f"build of {ds_id} failed: the disk is full"]
    assert not any(r.exc_info for r in caplog.records)
    stores = open_stores(settings)
    try:
        row = stores.datasets.require(ds_id)
    finally:
        stores.close()
    assert (row.status, row.error) == ("failed", DISK_FULL_REASON)
    assert (settings.data_dir / "uploads" / ds_id / "hill.asc").is_file(), "the upload stays (DELETE removes it)"
