"""Faults of the service as a whole: kill -9, scratch at start, a full disk, a damaged database.

One data directory goes through the module in order, as an operator's would:
a build is killed with the server (kill -9), scratch is planted beside it,
the restart must sweep it and must not serve a half-written tileset; uploads
are refused when free space is under the margin while DELETE still frees a
dataset; then the database file is damaged in each way of issue 10 and
``isohypse serve`` must refuse to start with one line and exit code 2.
And ``isohypse build`` ended by SIGTERM must leave nothing behind.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

import isohypse.cli  # noqa: F401 - imported once, before serve_once forks
from conftest import free_port
from service_support import REPO, ServerProcess, make_web_dir

from .support import Outcome, record, run_forked

SLOW_N = 500  # a grid whose build takes a few seconds here


def slow_grid(path: Path, n: int = SLOW_N) -> Path:
    rows = "\n".join(" ".join(str((i * 7 + j * 13) % 31) for j in range(n)) for i in range(n))
    path.write_text(f"ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize 1\n{rows}\n")
    return path


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    r = tmp_path_factory.mktemp("svc")
    make_web_dir(r)
    return r


def start(root: Path, env: dict[str, str] | None = None) -> ServerProcess:
    return ServerProcess(root / "data", free_port(), extra=["--no-demo", "--workers", "1"],
                         env={"ISOHYPSE_WEB_DIR": str(root / "web"), **(env or {})})


@pytest.fixture(scope="module")
def killed(root: Path) -> Iterator[dict[str, str]]:
    """A dataset whose build was under way when the server got SIGKILL, and scratch beside it."""
    s = start(root)
    grid = slow_grid(root / "slow.asc")
    up = httpx.post(s.base + "/api/datasets", files={"file": ("slow.asc", grid.read_bytes())},
                    timeout=60).json()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if httpx.get(f"{s.base}/api/datasets/{up['id']}", timeout=10).json()["status"] != "queued":
            break
        time.sleep(0.05)
    os.killpg(s.proc.pid, signal.SIGKILL)  # the server and its workers, as a crash would
    s.proc.wait(10)
    data = root / "data"
    (data / "uploads" / "deadbeef").mkdir(parents=True, exist_ok=True)
    (data / "uploads" / "deadbeef" / ".partial-x.ply").write_bytes(b"ply\n" * 100)
    (data / "tilesets" / up["id"]).mkdir(parents=True, exist_ok=True)
    (data / "tilesets" / up["id"] / ".tileset.tmp-killed").mkdir(exist_ok=True)
    yield up


def scratch(data: Path) -> list[str]:
    return sorted(str(p.relative_to(data)) for p in data.rglob("*")
                  if p.name.startswith(".partial") or ".tmp-" in p.name)


@pytest.mark.timeout(180)
def test_restart_after_kill_9(root: Path, killed: dict[str, str]) -> None:
    t0 = time.monotonic()
    s = start(root, {"ISOHYPSE_MIN_FREE_DISK_MB": str(1 << 30)})
    try:
        up_s = time.monotonic() - t0
        left = scratch(root / "data")
        st = httpx.get(f"{s.base}/api/datasets/{killed['id']}", timeout=10).json()
        record(Outcome("kill-9-during-build", "api", 200, st["status"], round(up_s, 3)))
        assert st["status"] in ("queued", "building", "ready", "failed"), st
        if st["status"] == "ready":  # re-run to the end: the tileset must be whole
            r = httpx.get(f"{s.base}/tiles/{killed['id']}/tileset.json", timeout=10)
            assert r.status_code == 200 and r.json()["root"]
        record(Outcome("partial-swept-at-start", "serve", 0, "", round(up_s, 3), None,
                       [x for x in left if "partial" in x]), issue=True)
        record(Outcome("scratch-swept-at-start", "serve", 0, "", round(up_s, 3), None,
                       [x for x in left if "tmp-" in x]), issue=True)
        assert not left, f"scratch left after restart: {left}"

        t0 = time.monotonic()
        r = httpx.post(s.base + "/api/datasets", files={"file": ("g.asc", b"ncols 2\n")},
                       timeout=30)
        record(Outcome("disk-free-margin", "api", r.status_code, r.text[:200],
                       round(time.monotonic() - t0, 3)), issue=True)
        assert r.status_code == 507, r.text[:300]
        body = r.json()
        assert {"detail", "error"} <= set(body) and "\n" not in body["detail"]
        assert "disk" in body["detail"].lower() or "space" in body["detail"].lower()

        t0 = time.monotonic()
        r = httpx.delete(f"{s.base}/api/datasets/{killed['id']}", timeout=30)
        record(Outcome("delete-when-refusing", "api", r.status_code, r.text[:200],
                       round(time.monotonic() - t0, 3)), issue=True)
        assert r.status_code == 204, r.text[:300]
        assert not (root / "data" / "uploads" / killed["id"]).exists()
        assert not (root / "data" / "tilesets" / killed["id"]).exists()
    finally:
        s.stop()


def serve_once(root: Path, *extra: str) -> tuple[int, str, float, float]:
    """``isohypse serve`` forked from this process (imports paid once); killed after 20 s."""
    os.environ["ISOHYPSE_WEB_DIR"] = str(root / "web")
    try:
        code, out, seconds, peak = run_forked(
            ["serve", "--host", "127.0.0.1", "--port", str(free_port()),
             "--data-dir", str(root / "data"), "--no-demo", *extra],
            timeout=20, merge_stdout=True)
    finally:
        del os.environ["ISOHYPSE_WEB_DIR"]
    return code, out.strip(), seconds, peak


def damage(db: Path, how: str) -> None:
    if how == "db-corrupt":
        db.write_bytes(b"\x00garbage, not SQLite\x00" * 300)
    elif how == "db-foreign":
        db.unlink()
        with sqlite3.connect(db) as c:
            c.execute("create table customers (id integer primary key, name text)")
            c.execute("insert into customers (name) values ('someone')")
    elif how == "db-zero-bytes":
        db.write_bytes(b"")
    elif how == "db-damaged-page":
        data = bytearray(db.read_bytes())
        page = 4096
        for at in range(2 * page, len(data) - page, page):  # every page past the schema's
            data[at + 8: at + 40] = b"\xff" * 32
        db.write_bytes(bytes(data))


@pytest.mark.timeout(240)
@pytest.mark.parametrize("how", ["db-corrupt", "db-foreign", "db-zero-bytes", "db-damaged-page",
                                 "db-url-password"])
def test_database_faults(root: Path, killed: dict[str, str], how: str) -> None:
    db = root / "data" / "isohypse.db"
    if not any((root / "data" / "uploads").glob("*/*.xyz")):  # a database with some data
        s = start(root)
        for i in range(40):
            httpx.post(s.base + "/api/datasets",
                       files={"file": (f"n{i}.xyz", b"0 0 1\n10 0 2\n0 10 3\n5 5 4\n")},
                       timeout=30)
        s.stop()
    saved = root / "good.db"
    shutil.copyfile(db, saved)
    def files() -> list[str]:  # SQLite's own -shm/-wal side files are not data
        return sorted(str(p.relative_to(root / "data")) for p in (root / "data").rglob("*")
                      if not p.name.endswith(("-shm", "-wal", "-journal")))

    before = files()
    try:
        if how == "db-url-password":
            code, out, seconds, peak = serve_once(
                root, "--database-url", "postgresql://isohypse:s3cr3t-pw@127.0.0.1:1/nope")
        else:
            damage(db, how)
            code, out, seconds, peak = serve_once(root)
        after = files()
        lines = [ln for ln in out.splitlines() if ln.strip()]
        record(Outcome(how, "serve", code, lines[-1] if lines else "", round(seconds, 3),
                       round(peak, 1), sorted(set(after) - set(before))), issue=True)
        assert code == 2, out[-3000:]
        assert len(lines) == 1 and "Traceback" not in out, out[-3000:]
        assert "s3cr3t-pw" not in out
        if how != "db-url-password":
            assert "isohypse.db" in lines[0], lines[0]
        assert after == before, "serve wrote to a data directory it refused"
    finally:
        shutil.copyfile(saved, db)


@pytest.mark.timeout(120)
def test_cli_sigterm(tmp_path: Path) -> None:
    grid = slow_grid(tmp_path / "big.asc", 700)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "isohypse", "build", str(grid), "-o", str(out), "--workers", "2"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(tmp_path.glob(".out.tmp-*")):
            time.sleep(0.05)
        time.sleep(0.3)  # inside the build: its scratch exists, its pool is up
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            err = b"still running 20 s after SIGTERM"
        seconds = time.monotonic() - t0
        time.sleep(1.0)
        orphans = [p.name for p in Path("/proc").iterdir() if p.name.isdigit()
                   and _sid(p) == proc.pid]
    finally:  # never leave the build or its pool to the machine, even when the test fails
        for pid in [proc.pid] + [int(p.name) for p in Path("/proc").iterdir()
                                 if p.name.isdigit() and _sid(p) == proc.pid]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.wait(10)
    left = sorted(p.name for p in tmp_path.iterdir() if ".tmp-" in p.name)
    text = err.decode(errors="replace").strip()
    record(Outcome("cli-sigterm", "cli", proc.returncode, text.splitlines()[-1] if text else "",
                   round(seconds, 3), None, left + [f"pid {o}" for o in orphans]), issue=True)
    assert proc.returncode not in (0, None, -9), proc.returncode
    assert not left, left
    assert not orphans, f"pool workers left running: {orphans}"
    assert "Traceback" not in text, text[-2000:]


def _sid(proc_dir: Path) -> int:
    try:
        fields = (proc_dir / "stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[3])
    except (OSError, IndexError, ValueError):
        return -1
