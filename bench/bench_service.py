"""Service benchmark: upload-to-ready overhead and cached tile throughput.

    .venv/bin/python bench/bench_service.py [--triangles 2000000] [--runs 3] [--seconds 10]

1. Upload to ``ready`` of the synthetic 2M-triangle terrain
   (``bench/terrain.py --triangles 2000000 --origin 780000,3260000``)
   through a real ``isohypse serve`` (multipart upload, SSE followed to the
   end), against ``isohypse build`` of the same file alone, run alternately
   so both see the same machine load; medians and their ratio. While the
   service builds, ``/api/health`` is polled to show the event loop stays
   responsive.
2. Cached tile GETs of that dataset over loopback with 64 concurrent
   connections: ``wrk`` (Debian package) cycling through every tile URL, or,
   without wrk, a bounded asyncio/httpx loop. Requests per second, p50/p99
   latency and the count of errors (non-200 answers, socket errors).

Prints one markdown table per part, for BENCHMARKS.md ("Service").
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

from _server import Server, terrain_mesh

REPO = Path(__file__).resolve().parents[1]
ISOHYPSE = [sys.executable, "-m", "isohypse"]


def cli_build(mesh: Path, out: Path) -> tuple[float, float]:
    """(wall seconds of the whole command, build() seconds it reports)."""
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    res = subprocess.run([*ISOHYPSE, "build", str(mesh), "-o", str(out)], cwd=REPO,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"isohypse build failed:\n{res.stderr[-2000:]}")
    m = re.search(r"seconds\s+([0-9.]+)", res.stdout)
    return wall, float(m.group(1)) if m else float("nan")


def service_build(srv: Server, mesh: Path) -> tuple[float, float, str, str, list[float]]:
    """(upload-to-ready seconds, build() seconds, dataset id, owner key, health latencies in ms).

    The server runs as users run it: private, so every request carries the owner key.
    """
    latencies: list[float] = []
    stop = threading.Event()

    def poll_health() -> None:
        with httpx.Client(timeout=10) as c:
            while not stop.is_set():
                t = time.perf_counter()
                c.get(f"{srv.base}/api/health").raise_for_status()
                latencies.append((time.perf_counter() - t) * 1000)
                time.sleep(0.05)

    t0 = time.perf_counter()
    with open(mesh, "rb") as fh:
        r = httpx.post(f"{srv.base}/api/datasets", files={"file": (mesh.name, fh)}, timeout=600)
    r.raise_for_status()
    dataset_id = r.json()["id"]
    key = r.json()["owner_key"]
    poller = threading.Thread(target=poll_health, daemon=True)
    poller.start()
    final: dict = {}
    name = ""
    with httpx.stream("GET", f"{srv.base}/api/datasets/{dataset_id}/events", timeout=600,
                      headers=auth(key)) as ev:
        for line in ev.iter_lines():
            if line.startswith("event:"):
                name = line[6:].strip()
            elif line.startswith("data:") and name in ("ready", "failed"):
                final = json.loads(line[5:])
    elapsed = time.perf_counter() - t0
    stop.set()
    poller.join()
    if final.get("status") != "ready":
        raise SystemExit(f"service build failed: {final}")
    return elapsed, float(final["summary"]["seconds"]), dataset_id, key, latencies


def auth(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def tile_paths(srv: Server, dataset_id: str, key: str) -> list[str]:
    tileset = httpx.get(f"{srv.base}/tiles/{dataset_id}/tileset.json", headers=auth(key)).json()
    paths = [f"/tiles/{dataset_id}/tileset.json"]

    def walk(tile: dict) -> None:
        if "content" in tile:
            paths.append(f"/tiles/{dataset_id}/{tile['content']['uri']}")
        for child in tile.get("children", []):
            walk(child)

    walk(tileset["root"])
    with httpx.Client(base_url=srv.base) as c:  # warm the server's cache
        for p in paths:
            c.get(p, headers={"Accept-Encoding": "gzip", **auth(key)}).raise_for_status()
    return paths


WRK_LUA = """
paths = {%s}
i = 0
request = function()
  i = i %% #paths + 1
  return wrk.format("GET", paths[i], {["Accept-Encoding"] = "gzip", ["Authorization"] = %s})
end
"""


def _ms(text: str) -> float:
    m = re.match(r"([0-9.]+)(us|ms|s)", text)
    assert m, text
    value, unit = float(m.group(1)), m.group(2)
    return value / 1000 if unit == "us" else value * 1000 if unit == "s" else value


def load_wrk(base: str, paths: list[str], seconds: int, key: str) -> dict:
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as fh:
        fh.write(WRK_LUA % (", ".join(json.dumps(p) for p in paths), json.dumps(f"Bearer {key}")))
        script = fh.name
    try:
        res = subprocess.run(["wrk", "-t2", "-c64", f"-d{seconds}s", "--latency", "-s", script,
                              base], check=True, capture_output=True, text=True)
    finally:
        os.unlink(script)
    out = res.stdout
    rps = float(re.search(r"Requests/sec:\s+([0-9.]+)", out).group(1))  # type: ignore[union-attr]
    p50 = _ms(re.search(r"50%\s+(\S+)", out).group(1))  # type: ignore[union-attr]
    p99 = _ms(re.search(r"99%\s+(\S+)", out).group(1))  # type: ignore[union-attr]
    total = int(re.search(r"(\d+) requests in", out).group(1))  # type: ignore[union-attr]
    errors = 0
    if m := re.search(r"Non-2xx or 3xx responses: (\d+)", out):
        errors += int(m.group(1))
    if m := re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out):
        errors += sum(int(g) for g in m.groups())
    return {"tool": "wrk -t2 -c64", "rps": rps, "p50": p50, "p99": p99, "requests": total,
            "errors": errors}


async def _load_python(base: str, paths: list[str], seconds: int, key: str,
                       conns: int = 64) -> dict:
    latencies: list[float] = []
    errors = 0
    end = time.perf_counter() + seconds
    limits = httpx.Limits(max_connections=conns, max_keepalive_connections=conns)
    async with httpx.AsyncClient(base_url=base, limits=limits, timeout=30) as client:

        async def one(k: int) -> None:
            nonlocal errors
            i = k
            while time.perf_counter() < end:
                i = (i + 1) % len(paths)
                t = time.perf_counter()
                try:
                    r = await client.get(paths[i], headers={"Accept-Encoding": "gzip", **auth(key)})
                    if r.status_code != 200:
                        errors += 1
                except httpx.HTTPError:
                    errors += 1
                latencies.append((time.perf_counter() - t) * 1000)

        t0 = time.perf_counter()
        await asyncio.gather(*(one(k) for k in range(conns)))
        took = time.perf_counter() - t0
    latencies.sort()
    return {"tool": "python httpx, 64 connections", "rps": len(latencies) / took,
            "p50": latencies[len(latencies) // 2], "p99": latencies[int(len(latencies) * 0.99)],
            "requests": len(latencies), "errors": errors}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--triangles", type=int, default=2_000_000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=int, default=10)
    ap.add_argument("--python-load", action="store_true", help="use the Python loop, not wrk")
    args = ap.parse_args()

    mesh = terrain_mesh(args.triangles)
    work = Path(tempfile.mkdtemp(prefix="isohypse-bench-"))
    srv = Server(work / "data")
    time.sleep(2.0)  # let the worker process finish importing the pipeline
    try:
        cli_walls, cli_builds, svc_walls, svc_builds, health = [], [], [], [], []
        dataset_id, key = "", ""
        for _ in range(args.runs):
            wall, inner = cli_build(mesh, work / "cli-out")
            cli_walls.append(wall)
            cli_builds.append(inner)
            wall, inner, dataset_id, key, lat = service_build(srv, mesh)
            svc_walls.append(wall)
            svc_builds.append(inner)
            health += lat
        med = statistics.median
        size_mb = mesh.stat().st_size / 2**20
        print(f"\nUpload to ready, {args.triangles:,}-triangle terrain ({size_mb:.0f} MiB PLY), "
              f"median of {args.runs}, runs alternating\n")
        print("| | wall s | build() s | wall - build() s |")
        print("|---|---|---|---|")
        cli_out = [w - b for w, b in zip(cli_walls, cli_builds, strict=True)]
        svc_out = [w - b for w, b in zip(svc_walls, svc_builds, strict=True)]
        print(f"| `isohypse build` (whole command) | {med(cli_walls):.2f} | {med(cli_builds):.2f} "
              f"| {med(cli_out):.2f} |")
        print(f"| service: upload, queue, build, SSE `ready` | {med(svc_walls):.2f} | "
              f"{med(svc_builds):.2f} | {med(svc_out):.2f} |")
        print(f"| service / command - 1 | {100 * (med(svc_walls) / med(cli_walls) - 1):+.1f} % | "
              f"{100 * (med(svc_builds) / med(cli_builds) - 1):+.1f} % | |")
        print(f"\nService overhead outside build() relative to the command: "
              f"{100 * (med(svc_out) - med(cli_out)) / med(cli_walls):+.1f} % "
              f"(all runs, s: command {', '.join(f'{w:.1f}' for w in cli_walls)}; "
              f"service {', '.join(f'{w:.1f}' for w in svc_walls)})")
        health.sort()
        if health:
            print(f"\n`/api/health` while building: {len(health)} requests, median "
                  f"{health[len(health) // 2]:.1f} ms, max {health[-1]:.1f} ms\n")

        paths = tile_paths(srv, dataset_id, key)
        if args.python_load or shutil.which("wrk") is None:
            result = asyncio.run(_load_python(srv.base, paths, args.seconds, key))
        else:
            result = load_wrk(srv.base, paths, args.seconds, key)
        print(f"Cached tile GETs ({len(paths)} URLs cycled, {args.seconds} s, loopback)\n")
        print("| load tool | req/s | p50 ms | p99 ms | requests | errors |")
        print("|---|---|---|---|---|---|")
        print(f"| {result['tool']} | {result['rps']:.0f} | {result['p50']:.2f} | "
              f"{result['p99']:.2f} | {result['requests']} | {result['errors']} |")
        if result["errors"]:
            raise SystemExit(f"{result['errors']} errors under load")
    finally:
        srv.stop()
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
