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
- ``list``: ``GET /api/datasets`` with ``--datasets`` ready datasets (the
  first page of 100 is 103 KB) and one small built dataset, by ``wrk`` at 64
  connections for ``--seconds`` (plain, then with the answer's ETag in
  ``If-None-Match``, then ``/api/health`` as the floor any request costs),
  while that dataset's cached tiles are fetched in turn and ``/api/health``
  probed, each every 50 ms, to show whether tiles and the event loop wait
  behind the listing (the tiles also alone first, for comparison).
  Requests per second, p50/p99, timeouts, the server's CPU milliseconds
  per request (user and system, all threads: what the machine's load
  inflates least), and the probes' p50/p99.

Prints a markdown table per part, for BENCHMARKS.md ("Requests").
"""

from __future__ import annotations

import argparse
import re
import shutil
import socket
import statistics
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

from _server import Server

BOUNDARY = "xXbenchXx"


def serve(data_dir: Path, code: Path | None, env: dict[str, str] | None = None) -> Server:
    """``isohypse serve --public`` of ``code`` (a ``server/`` folder; None: this checkout)."""
    env = dict(env or {})
    if code is not None:
        env["PYTHONPATH"] = str(code)
    return Server(data_dir, public=True, env=env)


def partials(data_dir: Path) -> int:
    return sum(1 for _ in data_dir.rglob(".partial-*"))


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


def code_label(code: Path | None) -> str:
    return "before" if code is not None else "after"


def row(code: Path | None, case: str, status: str, message: str, seconds: float,
        extra: str) -> str:
    message = message.replace("|", "/").replace("\n", " ")[:90]
    return f"| {case} | {code_label(code)} | {status} | {message} | {seconds:.2f} | {extra} |"


def case_fields(tmp: Path, code: Path | None, n: int) -> str:
    srv = serve(tmp / "fields", code)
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
        return row(code, f"{n} text fields ({len(body) >> 20} MiB)", status, msg, secs,
                   f"server RSS +{peak[0] - rss0:.0f} MB; /api/health worst "
                   f"{max(lat, default=0) * 1000:.0f} ms meanwhile")
    finally:
        srv.stop()


def case_header(tmp: Path, code: Path | None, big: bool) -> str:
    srv = serve(tmp / ("header" if big else "headers"), code)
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
        return row(code, label, status, msg, secs, f"server RSS +{srv.rss_mb() - rss0:.0f} MB")
    finally:
        srv.stop()


def case_stall(tmp: Path, code: Path | None, n: int, wait: float) -> str:
    srv = serve(tmp / "stall", code)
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
        held = f"after 2 s: {srv.fds() - fd0} fds, {partials(srv.data_dir)} .partial"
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
        left = f"after {secs:.0f} s: {srv.fds() - fd0} fds, {partials(srv.data_dir)} .partial"
        status = f"{answered}/{n} answered {first}".strip()
        return row(code, f"{n} stalled bodies (Content-Length 2 GiB, 59 KB sent)", status,
                   first_msg if answered else "", secs, f"{held}; {left}")
    finally:
        for s in socks:
            s.close()
        srv.stop()


def case_disk(tmp: Path, code: Path | None) -> str:
    data = tmp / "disk"
    data.mkdir(parents=True, exist_ok=True)
    free_mb = shutil.disk_usage(data).free >> 20
    # the margin above the free space makes this disk "nearly full" for the server
    srv = serve(data, code, env={"ISOHYPSE_MIN_FREE_DISK_MB": str(free_mb + 1024)})
    try:
        body = file_part(OBJ) + f"--{BOUNDARY}--\r\n".encode()
        status, msg, secs = raw_request(srv.port, multipart_head(srv.port, len(body)), body)
        left = sum(1 for p in (data / "uploads").rglob("*") if p.is_file())
        return row(code, "upload, free space below the margin", status, msg, secs,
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
        # each dataset keeps its upload: the start-up check refuses a database without data
        upload = stores.files.open_upload(ds_id, f"area_{i}.tif")
        upload.write(b"seeded")
        upload.commit()
    stores.close()


def wrk(url: str, seconds: int, headers: list[str]) -> dict[str, Any]:
    cmd = ["wrk", "-t2", "-c64", f"-d{seconds}s", "--latency", "--timeout", "2s"]
    for h in headers:
        cmd += ["-H", h]
    out = subprocess.run([*cmd, url], capture_output=True, text=True, check=True).stdout

    def seconds_at(q: str) -> float:
        m = re.search(rf"{q}%\s+([\d.]+)(\w+)", out)
        if m is None:
            return float("nan")
        return float(m.group(1)) * {"us": 1e-6, "ms": 1e-3, "s": 1.0, "m": 60.0}[m.group(2)]

    rps = re.search(r"Requests/sec:\s+([\d.]+)", out)
    tmo = re.search(r"timeout (\d+)", out)
    non2xx = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    total = re.search(r"(\d+) requests in", out)
    return {"rps": float(rps.group(1)) if rps else 0.0,
            "requests": int(total.group(1)) if total else 0,
            "p50": seconds_at("50"), "p99": seconds_at("99"),
            "timeouts": int(tmo.group(1)) if tmo else 0,
            "errors": int(non2xx.group(1)) if non2xx else 0}


def probe(base: str, stop: threading.Event, out: list[float],
          paths: tuple[str, ...] = ("/api/health",)) -> None:
    """GET ``paths`` in turn, one every 50 ms, until ``stop``; seconds each (5.0: failed)."""
    with httpx.Client(timeout=5) as c:
        i = 0
        while not stop.is_set():
            t0 = time.monotonic()
            try:
                c.get(f"{base}{paths[i % len(paths)]}").raise_for_status()
                out.append(time.monotonic() - t0)
            except httpx.HTTPError:
                out.append(5.0)
            i += 1
            time.sleep(0.05)


def p50_p99_ms(values: list[float]) -> str:
    if not values:
        return "-"
    s = sorted(values)
    return f"{statistics.median(s) * 1000:.1f} / {s[min(len(s) - 1, int(0.99 * len(s)))] * 1000:.1f}"


#: A small grid uploaded and built, so that cached tiles can be timed beside the listing.
TILE_GRID = ("ncols 64\nnrows 64\nxllcorner 0\nyllcorner 0\ncellsize 10\n" + "".join(
    " ".join(f"{(i * 7 + j * 3) % 50 + i:.1f}" for j in range(64)) + "\n" for i in range(64)))


def tile_urls(base: str) -> list[str]:
    """Upload :data:`TILE_GRID`, wait for ``ready``, and fetch every tile once (now cached)."""
    r = httpx.post(f"{base}/api/datasets", files={"file": ("tiles.asc", TILE_GRID.encode())},
                   timeout=60)
    r.raise_for_status()
    ds = r.json()["id"]
    deadline = time.monotonic() + 180
    while httpx.get(f"{base}/api/datasets/{ds}", timeout=10).json()["status"] != "ready":
        if time.monotonic() > deadline:
            raise SystemExit("the tile dataset did not become ready")
        time.sleep(0.3)
    urls = [f"/tiles/{ds}/tileset.json"]

    def walk(tile: dict[str, Any]) -> None:
        if "content" in tile:
            urls.append(f"/tiles/{ds}/{tile['content']['uri']}")
        for child in tile.get("children", []):
            walk(child)

    walk(httpx.get(f"{base}{urls[0]}", timeout=10).json()["root"])
    with httpx.Client(base_url=base, timeout=10) as c:
        for u in urls:
            c.get(u).raise_for_status()
    return urls


def case_list(tmp: Path, code: Path | None, n: int, seconds: int) -> list[str]:
    data = tmp / "list"
    seed(data, n)
    srv = serve(data, code)
    rows = []
    try:
        tiles = tuple(tile_urls(srv.base))
        first = httpx.get(f"{srv.base}/api/datasets", timeout=10)
        etag = first.headers.get("etag")
        size = f"{len(first.json()['datasets'])}, {len(first.content) / 1024:.0f}"
        quiet: list[float] = []
        stop = threading.Event()
        t = threading.Thread(target=probe, args=(srv.base, stop, quiet, tiles))
        t.start()
        time.sleep(min(seconds, 5))
        stop.set()
        t.join()
        rows.append(f"| no listing load | {code_label(code)} | {n + 1} | {size} | - | - | - | - | - | "
                    f"- | {p50_p99_ms(quiet)} | - |")
        runs: list[tuple[str, str, list[str]]] = [("plain", "/api/datasets", [])]
        if etag:
            runs.append(("If-None-Match (304)", "/api/datasets", [f"If-None-Match: {etag}"]))
        # what any request costs this server: the floor of the listing's figures
        runs.append(("`/api/health` instead (the floor)", "/api/health", []))
        for label, url, headers in runs:
            stop = threading.Event()
            health: list[float] = []
            tile_lat: list[float] = []
            probes = [threading.Thread(target=probe, args=(srv.base, stop, health)),
                      threading.Thread(target=probe, args=(srv.base, stop, tile_lat, tiles))]
            for t in probes:
                t.start()
            cpu0 = srv.cpu_s()
            res = wrk(f"{srv.base}{url}", seconds, headers)
            cpu_ms = (srv.cpu_s() - cpu0) * 1000 / max(1, res["requests"])
            stop.set()
            for t in probes:
                t.join()
            rows.append(f"| {label} | {code_label(code)} | {n + 1} | {size} | {res['rps']:.0f} | "
                        f"{res['p50'] * 1000:.0f} | {res['p99'] * 1000:.0f} | {res['timeouts']} | "
                        f"{res['errors']} | {cpu_ms:.2f} | {p50_p99_ms(tile_lat)} | "
                        f"{p50_p99_ms(health)} |")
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
                tmp = Path(d) / f"{case}-{code_label(code)}"
                if case == "fields":
                    rows.append(case_fields(tmp, code, args.fields))
                elif case in ("header", "headers"):
                    rows.append(case_header(tmp, code, big=case == "header"))
                elif case == "stall":
                    rows.append(case_stall(tmp, code, args.stalls, args.stall_wait))
                elif case == "disk":
                    rows.append(case_disk(tmp, code))
        if rows:
            print("| case | code | answer | message | seconds | server cost / left behind |")
            print("|---|---|---|---|---|---|")
            print("\n".join(rows), flush=True)
        if "list" in args.cases.split(","):
            for code in codes:
                lists += case_list(Path(d) / f"list-{code_label(code)}", code, args.datasets,
                                   args.seconds)
            print()
            print("| GET /api/datasets, wrk -c64 | code | datasets | on the page, KB | req/s | "
                  "p50 ms | p99 ms | timeouts | non-2xx/3xx | server CPU ms per request | "
                  "cached tile p50 / p99 ms meanwhile | /api/health p50 / p99 ms meanwhile |")
            print("|---|---|---|---|---|---|---|---|---|---|---|---|")
            print("\n".join(lists))


if __name__ == "__main__":
    main()
