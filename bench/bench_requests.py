"""Hostile requests against a real ``isohypse serve``: what each costs the server.

    .venv/bin/python bench/bench_requests.py [--cases fields,header,headers,stall,disk,list]
        [--fields 200000] [--stalls 50] [--datasets 120] [--seconds 10]

Each case starts its own server on a fresh data directory (``--no-demo``,
``--public``) and prints one row: the answer (status line or "no answer"),
its one-line message, the time to answer, the server's resident memory
growth, and what was left behind (open descriptors, ``.partial`` files).

- ``fields``: a multipart upload with ``--fields`` small text fields before
  the file (the issue saw 2 M fields grow the server by 475 MB).
- ``header``: one 20 MiB header; ``headers``: 20,000 headers.
- ``stall``: ``--stalls`` uploads that declare ``Content-Length: 2147483648``,
  send 59 KB and stop; after the body timeout (plus slack) how many got an
  answer, how many descriptors and ``.partial`` files the server still holds.
- ``disk``: an upload while free space is below the margin (the margin is
  set above the free space of the data directory's disk).
- ``list``: ``GET /api/datasets`` with ``--datasets`` ready datasets, by
  ``wrk`` at 64 connections for ``--seconds`` (plain, then with the answer's
  ETag in ``If-None-Match``), while ``/api/health`` is probed every 50 ms to
  show whether the event loop stalls. Requests per second, p99, timeouts.

Prints a markdown table per part, for BENCHMARKS.md ("Requests").
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

REPO = Path(__file__).resolve().parents[1]
ISOHYPSE = [sys.executable, "-m", "isohypse"]
BOUNDARY = "xXbenchXx"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``isohypse serve`` on a free port in its own data directory."""

    #: ``server/`` of the code under test; None: the checkout's (set by ``--baseline``)
    code: Path | None = None

    def __init__(self, data_dir: Path, env: dict[str, str] | None = None) -> None:
        self.data_dir = data_dir
        env = dict(env or {})
        if Server.code is not None:
            env["PYTHONPATH"] = str(Server.code)
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.proc = subprocess.Popen(
            [*ISOHYPSE, "serve", "--host", "127.0.0.1", "--port", str(self.port),
             "--data-dir", str(data_dir), "--no-demo", "--public", "--workers", "1"],
            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env={**os.environ, **env}, start_new_session=True,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.base}/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        else:
            raise SystemExit("server did not start")

    def rss_mb(self) -> float:
        status = Path(f"/proc/{self.proc.pid}/status").read_text()
        m = re.search(r"VmRSS:\s+(\d+) kB", status)
        return int(m.group(1)) / 1024 if m else float("nan")

    def fds(self) -> int:
        return len(os.listdir(f"/proc/{self.proc.pid}/fd"))

    def partials(self) -> int:
        return sum(1 for _ in self.data_dir.rglob(".partial-*"))

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


def raw_request(port: int, head: bytes, body: bytes = b"", timeout: float = 60.0) -> tuple[str, str, float]:
    """Send ``head`` + ``body`` on a fresh socket; (status line, body line, seconds)."""
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        try:
            s.sendall(head)
            if body:
                s.sendall(body)
        except OSError:
            pass  # the server may close before it has read everything: read its answer
        data = b""
        try:
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                data += chunk
                if b"\r\n\r\n" in data:
                    hdr, _, rest = data.partition(b"\r\n\r\n")
                    m = re.search(rb"content-length: (\d+)", hdr, re.I)
                    if m and len(rest) >= int(m.group(1)):
                        break
        except TimeoutError:
            return "no answer", "", time.monotonic() - t0
        except OSError as exc:
            if not data:
                return f"connection error ({type(exc).__name__})", "", time.monotonic() - t0
    seconds = time.monotonic() - t0
    if not data:
        return "closed without an answer", "", seconds
    hdr, _, rest = data.partition(b"\r\n\r\n")
    return hdr.split(b"\r\n", 1)[0].decode("latin-1"), rest[:200].decode("latin-1"), seconds


def multipart_head(port: int, length: int) -> bytes:
    return (f"POST /api/datasets HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
            f"Content-Type: multipart/form-data; boundary={BOUNDARY}\r\n"
            f"Content-Length: {length}\r\n\r\n").encode()


def file_part(content: bytes, filename: str = "t.obj") -> bytes:
    return (f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"file\"; "
            f"filename=\"{filename}\"\r\nContent-Type: application/octet-stream\r\n\r\n"
            ).encode() + content + b"\r\n"


OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n"


def code_label() -> str:
    return "before" if Server.code is not None else "after"


def row(case: str, status: str, message: str, seconds: float, extra: str) -> str:
    message = message.replace("|", "/").replace("\n", " ")[:90]
    return f"| {case} | {code_label()} | {status} | {message} | {seconds:.2f} | {extra} |"


def case_fields(tmp: Path, n: int) -> str:
    srv = Server(tmp / "fields")
    try:
        rss0 = srv.rss_mb()
        body = b"".join(
            f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"f{i}\"\r\n\r\nx\r\n".encode()
            for i in range(n)) + file_part(OBJ) + f"--{BOUNDARY}--\r\n".encode()
        peak = [rss0]
        stop = threading.Event()

        def watch() -> None:
            while not stop.is_set():
                peak[0] = max(peak[0], srv.rss_mb())
                time.sleep(0.05)

        lat: list[float] = []
        threads = [threading.Thread(target=watch),
                   threading.Thread(target=probe, args=(srv.base, stop, lat))]
        for t in threads:
            t.start()
        status, msg, secs = raw_request(srv.port, multipart_head(srv.port, len(body)), body)
        stop.set()
        for t in threads:
            t.join()
        return row(f"{n} text fields ({len(body) >> 20} MiB)", status, msg, secs,
                   f"server RSS +{peak[0] - rss0:.0f} MB; /api/health worst "
                   f"{max(lat, default=0) * 1000:.0f} ms meanwhile")
    finally:
        srv.stop()


def case_header(tmp: Path, big: bool) -> str:
    srv = Server(tmp / ("header" if big else "headers"))
    try:
        rss0 = srv.rss_mb()
        if big:
            extra = b"X-Big: " + b"a" * (20 << 20) + b"\r\n"
            label = "one 20 MiB header"
        else:
            extra = b"".join(b"X-H%d: v\r\n" % i for i in range(20000))
            label = "20,000 headers"
        head = (f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\n").encode() + extra + b"\r\n"
        status, msg, secs = raw_request(srv.port, head)
        return row(label, status, msg, secs, f"server RSS +{srv.rss_mb() - rss0:.0f} MB")
    finally:
        srv.stop()


def case_stall(tmp: Path, n: int, wait: float) -> str:
    srv = Server(tmp / "stall")
    socks: list[socket.socket] = []
    try:
        fd0 = srv.fds()
        sent = file_part(b"v 0 0 0\n" * 7400)[: 59 * 1024]
        t0 = time.monotonic()
        for _ in range(n):
            s = socket.create_connection(("127.0.0.1", srv.port))
            s.sendall(multipart_head(srv.port, 2147483648) + sent)
            socks.append(s)
        time.sleep(2.0)
        held = f"after 2 s: {srv.fds() - fd0} fds, {srv.partials()} .partial"
        answered, first, first_msg = 0, "", ""
        deadline = t0 + wait
        for s in socks:
            s.settimeout(max(0.1, deadline - time.monotonic()))
            try:
                data = s.recv(4096)
            except (TimeoutError, OSError):
                continue
            if data:
                answered += 1
                first = first or data.split(b"\r\n", 1)[0].decode("latin-1")
                body = data.partition(b"\r\n\r\n")[2]
                first_msg = body[:120].decode("latin-1")
        secs = time.monotonic() - t0
        left = f"after {secs:.0f} s: {srv.fds() - fd0} fds, {srv.partials()} .partial"
        status = f"{answered}/{n} answered {first}".strip()
        return row(f"{n} stalled bodies (Content-Length 2 GiB, 59 KB sent)", status,
                   first_msg if answered else "", secs, f"{held}; {left}")
    finally:
        for s in socks:
            s.close()
        srv.stop()


def case_disk(tmp: Path) -> str:
    data = tmp / "disk"
    data.mkdir(parents=True, exist_ok=True)
    free_mb = shutil.disk_usage(data).free >> 20
    # the margin above the free space makes this disk "nearly full" for the server
    srv = Server(data, env={"ISOHYPSE_MIN_FREE_DISK_MB": str(free_mb + 1024)})
    try:
        body = file_part(OBJ) + f"--{BOUNDARY}--\r\n".encode()
        status, msg, secs = raw_request(srv.port, multipart_head(srv.port, len(body)), body)
        left = sum(1 for p in (data / "uploads").rglob("*") if p.is_file())
        return row("upload, free space below the margin", status, msg, secs,
                   f"{left} upload files left")
    finally:
        srv.stop()


def seed(data_dir: Path, n: int) -> None:
    """``n`` ready datasets with a realistic summary, written through the store."""
    from isohypse.settings import load_settings
    from isohypse.store import open_stores

    stores = open_stores(load_settings(data_dir=data_dir, demo=False), run_migrations=True)
    summary = {"vertices": 1_234_567, "triangles": 2_468_000, "levels": 7, "tiles": 341,
               "bytes": 45_678_901, "bytes_per_leaf_triangle": 14.2,
               "bytes_per_leaf_triangle_all_levels": 18.9, "max_leaf_error_m": 0.0123,
               "seconds": 42.1, "elevation_min": -1437.0, "elevation_max": 2205.0,
               "stages": {"read": 1.2, "prepare": 3.4, "partition": 5.6, "tiles": 30.1}}
    for i in range(n):
        ds_id = f"{i:032x}"
        stores.datasets.create(ds_id, name=f"Survey area {i}", filename=f"area_{i}.tif",
                               size_bytes=10_000_000 + i, visibility="public")
        claimed = stores.datasets.claim_next()
        assert claimed is not None
        stores.datasets.mark_ready(claimed.id, claimed.attempt, summary)
    stores.close()


def wrk(url: str, seconds: int, headers: list[str]) -> dict[str, Any]:
    cmd = ["wrk", "-t2", "-c64", f"-d{seconds}s", "--latency", "--timeout", "2s"]
    for h in headers:
        cmd += ["-H", h]
    out = subprocess.run([*cmd, url], capture_output=True, text=True, check=True).stdout

    def seconds_of(text: str) -> float:
        value, unit = re.match(r"([\d.]+)(\w+)", text).groups()  # type: ignore[union-attr]
        return float(value) * {"us": 1e-6, "ms": 1e-3, "s": 1.0, "m": 60.0}[unit]

    p99 = re.search(r"99%\s+(\S+)", out)
    rps = re.search(r"Requests/sec:\s+([\d.]+)", out)
    tmo = re.search(r"timeout (\d+)", out)
    non2xx = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    return {"rps": float(rps.group(1)) if rps else 0.0,
            "p99": seconds_of(p99.group(1)) if p99 else float("nan"),
            "timeouts": int(tmo.group(1)) if tmo else 0,
            "errors": int(non2xx.group(1)) if non2xx else 0}


def probe(base: str, stop: threading.Event, out: list[float]) -> None:
    with httpx.Client(timeout=5) as c:
        while not stop.is_set():
            t0 = time.monotonic()
            try:
                c.get(f"{base}/api/health")
                out.append(time.monotonic() - t0)
            except httpx.HTTPError:
                out.append(5.0)
            time.sleep(0.05)


def case_list(tmp: Path, n: int, seconds: int) -> list[str]:
    data = tmp / "list"
    seed(data, n)
    srv = Server(data)
    rows = []
    try:
        first = httpx.get(f"{srv.base}/api/datasets", timeout=10)
        etag = first.headers.get("etag")
        runs: list[tuple[str, list[str]]] = [("plain", [])]
        if etag:
            runs.append(("If-None-Match (304)", [f"If-None-Match: {etag}"]))
        for label, headers in runs:
            stop = threading.Event()
            lat: list[float] = []
            t = threading.Thread(target=probe, args=(srv.base, stop, lat))
            t.start()
            res = wrk(f"{srv.base}/api/datasets", seconds, headers)
            stop.set()
            t.join()
            lat.sort()
            p50 = statistics.median(lat) if lat else float("nan")
            p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else float("nan")
            rows.append(f"| {label} | {code_label()} | {n} | {len(first.content) / 1024:.0f} | "
                        f"{res['rps']:.0f} | "
                        f"{res['p99'] * 1000:.0f} | {res['timeouts']} | {res['errors']} | "
                        f"{p50 * 1000:.0f} / {p99 * 1000:.0f} |")
    finally:
        srv.stop()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="fields,header,headers,stall,disk,list")
    ap.add_argument("--fields", type=int, default=200_000)
    ap.add_argument("--stalls", type=int, default=50)
    ap.add_argument("--stall-wait", type=float, default=45.0,
                    help="seconds to wait for the stalled uploads' answers")
    ap.add_argument("--datasets", type=int, default=120)
    ap.add_argument("--seconds", type=int, default=10)
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a 'server' folder of the code before (git archive main server | "
                         "tar -x -C DIR; pass DIR/server): each case runs on it first")
    args = ap.parse_args()
    cases = [c for c in ("fields", "header", "headers", "stall", "disk")
             if c in args.cases.split(",")]
    codes = [args.baseline.resolve(), None] if args.baseline else [None]
    with tempfile.TemporaryDirectory(prefix="bench-requests-") as d:
        rows: list[str] = []
        lists: list[str] = []
        for case in cases:
            for code in codes:
                Server.code = code
                tmp = Path(d) / f"{case}-{code_label()}"
                if case == "fields":
                    rows.append(case_fields(tmp, args.fields))
                elif case in ("header", "headers"):
                    rows.append(case_header(tmp, big=case == "header"))
                elif case == "stall":
                    rows.append(case_stall(tmp, args.stalls, args.stall_wait))
                elif case == "disk":
                    rows.append(case_disk(tmp))
        if rows:
            print("| case | code | answer | message | seconds | server cost / left behind |")
            print("|---|---|---|---|---|---|")
            print("\n".join(rows), flush=True)
        if "list" in args.cases.split(","):
            for code in codes:
                Server.code = code
                lists += case_list(Path(d) / f"list-{code_label()}", args.datasets, args.seconds)
            print()
            print("| GET /api/datasets | code | datasets | KB per answer | req/s | p99 ms | "
                  "timeouts | non-2xx/3xx | /api/health p50 / p99 ms meanwhile |")
            print("|---|---|---|---|---|---|---|---|---|")
            print("\n".join(lists))


if __name__ == "__main__":
    main()
