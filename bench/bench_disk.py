"""Disk benchmark: the thumbnail cache, scratch left by kills, DELETE on a full disk.

    .venv/bin/python bench/bench_disk.py [--views 40] [--size 1024] [--cache-mb 4]
        [--case thumbnails|scratch|full|all]

Each case runs a real ``isohypse serve`` (``--public --no-demo``) and prints
one markdown table (for BENCHMARKS.md, "Disk"):

1. ``thumbnails``: a small grid, then ``--views`` distinct views of it at
   ``--size`` pixels square (one heading each, so each is a new picture):
   bytes and files in ``DATA_DIR/cache`` after each tenth of them, the median
   time of a miss and of a repeated (hit) request. ``--cache-mb`` is passed
   as ``--thumbnail-cache-mb`` (leave it out to see the server's default).
2. ``scratch``: a ``kill -9`` of the server during an upload (the body stops
   half way) and twice during a build (in its ``tiles`` stage, after which the
   job is failed for good), then a clean restart: the ``.partial-*`` and
   ``*.tmp-*`` files and folders left in the data directory, and their bytes.
3. ``full``: the data directory on a tmpfs of ``--tmpfs-mb`` MiB (needs root
   and ``mount``; skipped otherwise), one ready dataset with a cached
   thumbnail, the rest of the disk filled; then a thumbnail of a new view
   and ``DELETE`` of the dataset: status, the answer's first line, time, and
   the free space before and after.
4. ``build``: a 600 x 600 grid uploaded to a 40 MiB tmpfs with room for the
   upload and 1 MiB more: the build's status and reason, whether the log
   has a traceback, the scratch it left.

Without ``--thumbnail-cache-mb`` support (a server before the cache was
bounded) the flag is simply not passed; the figures show what that server does.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
ISOHYPSE = [sys.executable, "-m", "isohypse"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def write_grid(path: Path, n: int, seed: int = 1) -> Path:
    """An ``n`` x ``n`` ESRI ASCII grid of smooth hills (1 m cells)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n] / max(n - 1, 1)
    z = 100 * np.sin(6 * x) * np.cos(5 * y) + rng.normal(0, 0.5, (n, n))
    with open(path, "w") as fh:
        fh.write(f"ncols {n}\nnrows {n}\nxllcorner 500000\nyllcorner 4000000\n"
                 "cellsize 1\nNODATA_value -9999\n")
        np.savetxt(fh, z, fmt="%.2f")
    return path


class Server:
    """``isohypse serve`` on a free port over ``data_dir``."""

    def __init__(self, data_dir: Path, extra: list[str] | None = None) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.log = data_dir.parent / f"server-{self.port}.log"
        self._fh = open(self.log, "wb")  # noqa: SIM115 - closed in stop/kill
        self.proc = subprocess.Popen(
            [*ISOHYPSE, "serve", "--host", "127.0.0.1", "--port", str(self.port),
             "--data-dir", str(data_dir), "--no-demo", "--public", "--workers", "1", *(extra or [])],
            cwd=REPO, stdout=self._fh, stderr=subprocess.STDOUT, start_new_session=True,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise SystemExit(f"server exited {self.proc.returncode}: {self.log.read_text()[-2000:]}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{self.base}/api/health", timeout=1).status_code == 200:
                    return
            time.sleep(0.2)
        raise SystemExit("server did not start")

    def peak_rss(self) -> int:
        """The server process's peak resident memory (bytes; VmHWM)."""
        with contextlib.suppress(OSError):
            for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
        return 0

    def kill(self) -> None:
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)
        self._fh.close()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        if not self._fh.closed:
            self._fh.close()


@contextlib.contextmanager
def serving(data_dir: Path, extra: list[str] | None = None) -> Iterator[Server]:
    s = Server(data_dir, extra)
    try:
        yield s
    finally:
        s.stop()


def upload(base: str, path: Path) -> str:
    with open(path, "rb") as fh:
        r = httpx.post(f"{base}/api/datasets", files={"file": (path.name, fh)}, timeout=120)
    r.raise_for_status()
    return str(r.json()["id"])


def wait_for(base: str, dataset_id: str, pred: Any, timeout: float = 300.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body: dict[str, Any] = httpx.get(f"{base}/api/datasets/{dataset_id}", timeout=10).json()
        if pred(body):
            return body
        time.sleep(0.1)
    raise SystemExit(f"timed out waiting on {dataset_id}")


def tree_bytes(root: Path) -> tuple[int, int]:
    """(bytes, files) under ``root``."""
    total = files = 0
    for dirpath, _dirs, names in os.walk(root):
        for n in names:
            with contextlib.suppress(OSError):
                total += os.lstat(os.path.join(dirpath, n)).st_size
                files += 1
    return total, files


def scratch_left(data_dir: Path) -> tuple[list[str], int]:
    """Relative paths of ``.partial-*`` and ``*.tmp-*`` entries under ``data_dir``, and their bytes."""
    found, total = [], 0
    for dirpath, dirs, names in os.walk(data_dir):
        for n in [*dirs, *names]:
            if n.startswith(".partial-") or ".tmp-" in n:
                p = Path(dirpath) / n
                found.append(str(p.relative_to(data_dir)))
                total += tree_bytes(p)[0] if p.is_dir() else p.lstat().st_size
        dirs[:] = [d for d in dirs if not (d.startswith(".partial-") or ".tmp-" in d)]
    return sorted(found), total


def supports(flag: str) -> bool:
    out = subprocess.run([*ISOHYPSE, "serve", "--help"], capture_output=True, text=True, cwd=REPO)
    return flag in out.stdout


def mib(n: float) -> str:
    return f"{n / (1 << 20):.1f} MiB"


# -- 1. thumbnails ------------------------------------------------------------


def case_thumbnails(work: Path, views: int, size: int, cache_mb: int | None) -> None:
    extra = []
    if cache_mb is not None and supports("--thumbnail-cache-mb"):
        extra = ["--thumbnail-cache-mb", str(cache_mb)]
    data = work / "thumbs-data"
    grid = write_grid(work / "hills.asc", 200)
    rows = []
    with serving(data, extra) as srv:
        ds = upload(srv.base, grid)
        wait_for(srv.base, ds, lambda b: b["status"] in ("ready", "failed"))
        miss, hit = [], []
        with httpx.Client(base_url=srv.base, timeout=300) as c:
            for i in range(views):
                url = f"/api/datasets/{ds}/thumbnail.png?w={size}&h={size}&view=v1;p:3;i:45;h:{i * 360 / views:.2f}"
                t = time.perf_counter()
                r = c.get(url)
                miss.append(time.perf_counter() - t)
                assert r.status_code == 200, r.text
                t = time.perf_counter()
                r = c.get(url)
                hit.append(time.perf_counter() - t)
                if (i + 1) % max(1, views // 10) == 0 or i + 1 == views:
                    b, f = tree_bytes(data / "cache")
                    rows.append((i + 1, b, f))
        peak = srv.peak_rss()
    print(f"\n### Thumbnail cache: {views} views of {size}x{size}, "
          f"{'flags ' + ' '.join(extra) if extra else 'server defaults'}\n")
    print("| views asked | cache bytes | cache files |\n|---:|---:|---:|")
    for n, b, f in rows:
        print(f"| {n} | {mib(b)} | {f} |")
    print(f"\nmedian miss {statistics.median(miss) * 1000:.0f} ms, "
          f"median repeat {statistics.median(hit) * 1000:.0f} ms, "
          f"{mib(rows[-1][1] / views)} per view asked, server peak RSS {mib(peak)}")


# -- 2. scratch after kills -----------------------------------------------------


def stalled_upload(base: str) -> socket.socket:
    """Start a multipart upload, send half of it, and leave the socket open."""
    host, port = base.removeprefix("http://").split(":")
    s = socket.create_connection((host, int(port)))
    boundary = "b0undary"
    head = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"big.asc\"\r\n"
            "Content-Type: application/octet-stream\r\n\r\n").encode()
    body_len = 50 << 20
    s.sendall((f"POST /api/datasets HTTP/1.1\r\nHost: {host}\r\n"
               f"Content-Type: multipart/form-data; boundary={boundary}\r\n"
               f"Content-Length: {len(head) + body_len}\r\n\r\n").encode() + head)
    s.sendall(b"1 " * (3 << 20))  # 6 MiB: several 1 MiB flushes reach the .partial file
    return s


def case_scratch(work: Path) -> None:
    data = work / "scratch-data"
    big = write_grid(work / "big.asc", 1400, seed=2)
    events = []
    srv = Server(data)
    sock = stalled_upload(srv.base)
    time.sleep(2.0)
    left, _ = scratch_left(data)
    events.append(("kill -9 during an upload", left))
    srv.kill()
    sock.close()
    ds = None
    for attempt in (1, 2):
        srv = Server(data)
        if ds is None:
            ds = upload(srv.base, big)
        wait_for(srv.base, ds, lambda b: b["stage"] == "tiles" or b["status"] in ("ready", "failed"))
        time.sleep(1.0)
        left, _ = scratch_left(data)
        events.append((f"kill -9 during a build (attempt {attempt})", left))
        srv.kill()
    t = time.perf_counter()
    with serving(data) as srv:
        started = time.perf_counter() - t
        status = wait_for(srv.base, ds, lambda b: b["status"] in ("ready", "failed"), 60)["status"]
        left, nbytes = scratch_left(data)
        said = [ln for ln in srv.log.read_text(errors="replace").splitlines() if "scratch entries" in ln]
    print("\n### Scratch left by kill -9, after a clean restart\n")
    print("| event | scratch entries just before the kill |\n|---|---|")
    for name, entries in events:
        print(f"| {name} | {', '.join(e.split('/')[-1] for e in entries) or 'none'} |")
    print(f"\nafter the restart (up in {started:.1f} s; the twice-killed build is {status}): "
          f"{len(left)} entries, {mib(nbytes)}: {', '.join(left) or 'none'}")
    print(f"\nthe server's log: {' / '.join(said) or 'nothing about scratch'}")


# -- 3. full disk -------------------------------------------------------------


def case_full(work: Path, tmpfs_mb: int, size: int) -> None:
    mnt = work / "tmpfs"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={tmpfs_mb}m", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(f"\n### Full disk: skipped (cannot mount a tmpfs: {r.stderr.strip()})")
        return
    try:
        data = mnt / "data"
        rows = []
        with serving(data) as srv:
            ds = upload(srv.base, write_grid(work / "small.asc", 120))
            wait_for(srv.base, ds, lambda b: b["status"] in ("ready", "failed"))
            base_url = f"{srv.base}/api/datasets/{ds}/thumbnail.png?w={size}&h={size}"
            assert httpx.get(base_url, timeout=120).status_code == 200
            filler = data / "filler.bin"
            with open(filler, "wb") as fh, contextlib.suppress(OSError):
                while True:
                    fh.write(b"\0" * (64 << 10))
                    fh.flush()
            with contextlib.suppress(OSError), open(data / "filler2.bin", "wb") as fh:
                while True:  # the last few blocks
                    fh.write(b"\0" * 512)
                    fh.flush()
            free0 = shutil.disk_usage(mnt).free
            for what, method, url in (
                ("thumbnail, new view", "GET", f"{base_url}&view=v1;p:3;i:30;h:77"),
                ("DELETE the dataset", "DELETE", f"{srv.base}/api/datasets/{ds}"),
                ("GET the deleted dataset", "GET", f"{srv.base}/api/datasets/{ds}"),
            ):
                t = time.perf_counter()
                resp = httpx.request(method, url, timeout=120)
                dt = time.perf_counter() - t
                line = resp.text.splitlines()[0][:90] if resp.text and resp.headers.get(
                    "content-type", "").startswith(("application/json", "text")) else resp.headers.get(
                    "content-type", "")
                rows.append((what, resp.status_code, line, dt, shutil.disk_usage(mnt).free))
            left = sorted(str(p.relative_to(data)) for sub in ("uploads", "tilesets", "cache")
                          for p in (data / sub).glob(f"{ds}*"))
            peak = srv.peak_rss()
            traceback = "Traceback" in srv.log.read_text(errors="replace")
        print(f"\n### Full disk: data directory on a {tmpfs_mb} MiB tmpfs, {free0} bytes free\n")
        print("| request | status | answer | time | free after |\n|---|---:|---|---:|---:|")
        for what, st, line, dt, free in rows:
            print(f"| {what} | {st} | `{line}` | {dt * 1000:.0f} ms | {mib(free)} |")
        print(f"\nfiles of the dataset left: {', '.join(left) or 'none'}; server peak RSS {mib(peak)}; "
              f"traceback in the server's log: {'yes' if traceback else 'no'}")
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def case_build_full(work: Path, tmpfs_mb: int) -> None:
    """A build that runs out of disk: its status, reason, the log, what it left."""
    mnt = work / "tmpfs-build"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={tmpfs_mb}m", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(f"\n### Build on a full disk: skipped (cannot mount a tmpfs: {r.stderr.strip()})")
        return
    try:
        grid = write_grid(work / "build.asc", 600, seed=3)
        data = mnt / "data"
        with serving(data) as srv:
            time.sleep(8.0)  # the worker loads (or compiles) its kernels into the data directory first
            keep = grid.stat().st_size + (1 << 20)  # room for the upload, not for its tiles
            with open(data / "filler.bin", "wb", buffering=0) as fh:
                fh.write(b"\0" * max(0, shutil.disk_usage(mnt).free - keep))
            t = time.perf_counter()
            ds = upload(srv.base, grid)
            body = wait_for(srv.base, ds, lambda b: b["status"] in ("ready", "failed"), 300)
            took = time.perf_counter() - t
            log_text = srv.log.read_text(errors="replace")
            scratch, nbytes = scratch_left(data)
        print(f"\n### Build on a full disk: {grid.stat().st_size >> 10} KiB grid (600 x 600), "
              f"1 MiB free beside it on a {tmpfs_mb} MiB tmpfs\n")
        print(f"status `{body['status']}` after {took:.1f} s, error: `{body['error']}`")
        print(f"\ntraceback in the server's log: {'yes' if 'Traceback' in log_text else 'no'}; "
              f"scratch left: {len(scratch)} entries, {mib(nbytes)}")
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", choices=("thumbnails", "scratch", "full", "build", "all"), default="all")
    ap.add_argument("--views", type=int, default=40)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--cache-mb", type=int, default=None)
    ap.add_argument("--tmpfs-mb", type=int, default=24)
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="isohypse-bench-disk-"))
    try:
        if args.case in ("thumbnails", "all"):
            case_thumbnails(work, args.views, args.size, args.cache_mb)
        if args.case in ("scratch", "all"):
            case_scratch(work)
        if args.case in ("full", "all"):
            case_full(work, args.tmpfs_mb, min(args.size, 512))
        if args.case in ("build", "all"):
            case_build_full(work, 40)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
