"""A broken database at start: what ``isohypse serve`` answers, and at what cost.

Each case prepares a data directory (one stored dataset, as a running
service leaves it) with one fault, starts ``isohypse serve`` of the checkout
given by ``--repo`` (default: this one; ``--repo /work/main`` shows the
behaviour before the start-up checks), waits up to 90 s for it to answer or
exit, and prints one row: exit code (``up`` when it served), lines printed,
tracebacks, whether the password shows, wall and CPU seconds, peak RSS of
the server process, and what the attempt changed in the data directory (the
database file's size before -> after, files added or changed). The last
line of output is quoted below the table.

    .venv/bin/python bench/bench_database_faults.py [--repo PATH] [--cases corrupt,zero]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import shutil
import signal
import socket
import sqlite3
import struct
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
SECRET = "s3cret-pw"
ID = "a" * 32

SEED = """
import sys
from pathlib import Path
from isohypse.store.datasets import DatasetRepository
from isohypse.store.db import make_engine, migrate
data = Path(sys.argv[1])
engine = make_engine(f"sqlite:///{data / 'isohypse.db'}")
migrate(engine)
DatasetRepository(engine).create(sys.argv[2], name="hill", filename="hill.asc", size_bytes=10)
engine.dispose()
"""


def seed(python: Path, data: Path) -> None:
    data.mkdir(parents=True)
    subprocess.run([str(python), "-c", SEED, str(data), ID], check=True, timeout=120)
    (data / "uploads" / ID).mkdir(parents=True, exist_ok=True)
    (data / "uploads" / ID / "hill.asc").write_text("ncols 2\n")
    (data / "tilesets" / ID / "tileset").mkdir(parents=True)
    (data / "tilesets" / ID / "tileset" / "tileset.json").write_text("{}")
    conn = sqlite3.connect(data / "isohypse.db")
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    conn.close()


def corrupt(data: Path) -> list[str]:
    (data / "isohypse.db").write_bytes(os.urandom(65536))
    return []


def foreign(data: Path) -> list[str]:
    (data / "isohypse.db").unlink()
    conn = sqlite3.connect(data / "isohypse.db")
    conn.execute("CREATE TABLE moz_places (id INTEGER PRIMARY KEY, url TEXT)")
    conn.commit()
    conn.close()
    return []


def zero_bytes(data: Path) -> list[str]:
    (data / "isohypse.db").write_bytes(b"")
    return []


def missing(data: Path) -> list[str]:
    (data / "isohypse.db").unlink()
    return []


def no_data(data: Path) -> list[str]:
    shutil.rmtree(data / "uploads" / ID)
    shutil.rmtree(data / "tilesets" / ID)
    return []


def damaged_page(data: Path) -> list[str]:
    db = data / "isohypse.db"
    conn = sqlite3.connect(db)
    root = conn.execute("SELECT rootpage FROM sqlite_master WHERE name = 'datasets'").fetchone()[0]
    size = conn.execute("PRAGMA page_size").fetchone()[0]
    conn.close()
    raw = bytearray(db.read_bytes())
    raw[(root - 1) * size + 8:(root - 1) * size + 10] = struct.pack(">H", size - 6)
    db.write_bytes(bytes(raw))
    return []


def url(value: str) -> Callable[[Path], list[str]]:
    def fault(data: Path) -> list[str]:
        return ["--database-url", value]
    return fault


CASES: dict[str, Callable[[Path], list[str]]] = {
    "healthy": lambda data: [],
    "corrupt": corrupt,
    "foreign": foreign,
    "zero-bytes": zero_bytes,
    "missing": missing,
    "no-data": no_data,
    "damaged-page": damaged_page,
    "url-percent-pw": url(f"postgresql+psycopg://u:{SECRET}%zz@127.0.0.1:1/db"),
    "url-refused": url(f"postgresql+psycopg://u:{SECRET}@127.0.0.1:1/db"),
    "url-dialect": url(f"postgres://u:{SECRET}@127.0.0.1/db"),
    "url-no-scheme": url(f"u:{SECRET}@127.0.0.1/db"),
}


def snapshot(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_case(repo: Path, name: str, root: Path) -> dict[str, object]:
    python = repo / ".venv" / "bin" / "python"
    data = root / name / "data"
    seed(python, data)
    extra = CASES[name](data)
    db = data / "isohypse.db"
    size_before = db.stat().st_size if db.exists() else None
    before = snapshot(data)
    port = free_port()
    log = root / name / "out.log"
    t0 = time.monotonic()
    with open(log, "wb") as fh:
        proc = subprocess.Popen(
            [str(python), "-m", "isohypse", "serve", "--no-demo", "--public", "--port", str(port),
             "--data-dir", str(data), *extra],
            cwd=repo, stdout=fh, stderr=subprocess.STDOUT,
            env={**os.environ, "NUMBA_CACHE_DIR": str(root / "numba")})
        served = ""
        # wait4 (not Popen.poll, which would reap it) keeps the exit's rusage
        done: tuple[int, int, resource.struct_rusage] | None = None
        while time.monotonic() - t0 < 90:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                done = (pid, status, usage)
                break
            try:
                if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200:
                    r = httpx.get(f"http://127.0.0.1:{port}/api/datasets", timeout=10)
                    served = (f"up, listing {r.status_code}"
                              + (f" ({len(r.json()['datasets'])})" if r.status_code == 200 else ""))
                    proc.send_signal(signal.SIGTERM)
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        else:
            proc.send_signal(signal.SIGTERM)
        _, status, usage = done or os.wait4(proc.pid, 0)
        wall = time.monotonic() - t0
    code = os.waitstatus_to_exitcode(status)
    out = log.read_text(errors="replace").splitlines()
    after = snapshot(data)
    changed = sorted(k for k in after if before.get(k) != after[k] and not k.endswith(("-wal", "-shm")))
    size_after = db.stat().st_size if db.exists() else None
    return {
        "case": name,
        "exit": served or str(code),
        "lines": len(out),
        "tracebacks": sum("Traceback" in line for line in out),
        "password": "shown" if any(SECRET in line for line in out) else "-",
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "rss_mb": usage.ru_maxrss / 1024,
        "db_bytes": f"{size_before} -> {size_after}",
        "changed": ", ".join(changed) or "-",
        "said": next((line for line in reversed(out) if line.strip()
                      and not line.startswith("INFO")), "")[:240],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repo", type=Path, default=REPO, help="checkout whose server is tried")
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="isohypse-dbfaults-") as tmp:
        for name in args.cases.split(","):
            rows.append(run_case(args.repo.resolve(), name, Path(tmp)))
    print(f"isohypse serve of {args.repo} (wall time includes imports on a shared machine; "
          "CPU and RSS are the server process's)")
    print(f"{'case':15} {'exit':16} {'lines':>5} {'tb':>3} {'password':8} {'wall s':>6} "
          f"{'cpu s':>5} {'rss MB':>6}  {'db bytes':18} changed")
    for r in rows:
        print(f"{r['case']:15} {r['exit']:16} {r['lines']:>5} {r['tracebacks']:>3} "
              f"{r['password']:8} {r['wall_s']:>6.1f} {r['cpu_s']:>5.1f} {r['rss_mb']:>6.0f}  "
              f"{r['db_bytes']:18} {r['changed']}")
    print()
    for r in rows:
        print(f"{r['case']}: {r['said']}")


if __name__ == "__main__":
    main()
