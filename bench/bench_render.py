"""Server-side rendering benchmark: 800x600 thumbnails of the 2M-triangle terrain.

Prints one table:

- cold: a fresh process, from creating the render service (EGL context,
  shader compile) to the first PNG of the default view (tiles read, meshopt
  decoded, normals rebuilt, uploaded); module imports timed separately;
- warm: the same request again with tiles decoded and on the GPU (no PNG
  cache), median of repeats; plus another view (tiles warm, new picture) and
  a PNG cache hit;
- throughput: 8 concurrent requests of 8 different views, through pools of 1
  and 2 GL contexts measured side by side in the same run.

    .venv/bin/python bench/bench_render.py [--triangles 2000000] [--repeats 7]

The terrain is ``bench/terrain.py --triangles N --origin 780000,3260000``
(bench/out/, reused), built once to bench/out/render/.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import wait
from pathlib import Path

from _server import REPO, describe_gl, terrain_tileset

sys.path.insert(0, str(REPO / "server"))

COLD = r"""
import json, sys, time
t0 = time.perf_counter()
from isohypse.render.service import RenderService
t1 = time.perf_counter()
svc = RenderService(workers=1)
job = svc.job(sys.argv[1], 800, 600, None)
png = svc.render(job)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "cold_s": t2 - t1, "bytes": len(png)}))
svc.close()
"""


def views(n: int) -> list[str]:
    """n different views: map at several zooms, 3D at several headings."""
    out = ["", "v1;p:3;i:50;h:30"]
    k = 0
    while len(out) < n:
        out.append(f"v1;p:3;i:{40 + 5 * (k % 4)};h:{(45 * k) % 360}" if k % 2 else f"v1;p:m;h:{15 * k}")
        k += 1
    return out[:n]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triangles", type=int, default=2_000_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--cold-runs", type=int, default=3)
    ap.add_argument("--concurrent", type=int, default=8)
    a = ap.parse_args()

    folder = terrain_tileset(a.triangles)
    name = folder.name

    from isohypse.render.cache import PngCache
    from isohypse.render.renderer import Scene, TerrainRenderer
    from isohypse.render.service import RenderService
    from isohypse.render.tileset import TileStore

    gl, load = describe_gl()

    # cold: fresh processes
    colds = []
    for _ in range(a.cold_runs):
        p = subprocess.run([sys.executable, "-c", COLD, str(folder)], capture_output=True, text=True,
                           cwd=REPO, check=True)
        colds.append(json.loads(p.stdout.strip().splitlines()[-1]))

    # what the default 800x600 view draws
    store = TileStore()
    r = TerrainRenderer(store)
    svc0 = RenderService(workers=1)
    job = svc0.job(folder, 800, 600, None)
    svc0.close()
    r.render(Scene(job.tileset, job.view, job.params, 800, 600))
    drawn = r.last
    r.close()

    # warm, PNG cache, throughput: pools of 1 and 2 contexts side by side
    rows: dict[int, dict[str, float]] = {}
    vs = views(a.concurrent)
    for workers in (1, 2):
        with RenderService(workers=workers) as svc:
            base = svc.job(folder, 800, 600, None)
            svc.render(base)  # decode and upload the tiles of this view
            jobs = [svc.job(folder, 800, 600, v) for v in vs]
            for j in jobs:  # every view's tiles warm on at least one context
                svc.render(j)
            warm = []
            cpu = []
            for _ in range(a.repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                svc.render(base)
                warm.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            other = []
            for j in jobs[1:4]:
                t0 = time.perf_counter()
                svc.render(j)
                other.append(time.perf_counter() - t0)
            with tempfile.TemporaryDirectory() as tmp:
                cache = PngCache(Path(tmp))
                svc.cached(base, cache, "bench")
                hits = []
                for _ in range(a.repeats):
                    t0 = time.perf_counter()
                    _, hit = svc.cached(base, cache, "bench")
                    hits.append(time.perf_counter() - t0)
                    assert hit
            rounds = []
            lat = []
            for _ in range(3):
                t0 = time.perf_counter()
                futs = [svc.submit(j) for j in jobs]
                done_at: list[float] = []
                for f in futs:
                    f.add_done_callback(lambda _f, acc=done_at: acc.append(time.perf_counter()))
                wait(futs)
                t1 = time.perf_counter()
                for f in futs:
                    f.result()
                rounds.append(t1 - t0)
                lat.extend(d - t0 for d in done_at)
            wall = statistics.median(rounds)
            rows[workers] = {
                "warm": statistics.median(warm), "cpu": statistics.median(cpu), "other": statistics.median(other),
                "hit": statistics.median(hits), "wall": wall, "rps": len(jobs) / wall,
                "lat_med": statistics.median(lat), "lat_max": max(lat),
            }

    print(f"## Server-side rendering (`bench/bench_render.py`), {name}: {drawn.triangles:,} triangles drawn "
          f"in {drawn.tiles} tiles (levels {sorted(set(drawn.levels))}) for the default 800x600 view")
    print(f"GL: {gl['renderer']} / {gl['version']}; {os.cpu_count()} CPUs, load average {load:.1f} at start, "
          f"{os.getloadavg()[0]:.1f} at end")
    print()
    print("| measure | target | 1 context | 2 contexts |")
    print("|---|---|---|---|")
    cold = statistics.median(c["cold_s"] for c in colds)
    imp = statistics.median(c["import_s"] for c in colds)
    print(f"| cold: service start to first PNG, median of {a.cold_runs} fresh processes | <= 3 s | {cold:.2f} s | |")
    print(f"| (module imports before it) | | {imp:.2f} s | |")
    print(f"| warm: same view again, median of {a.repeats} | <= 0.5 s | {rows[1]['warm']:.3f} s | {rows[2]['warm']:.3f} s |")
    print(f"| (CPU seconds of that render, all threads: load-independent) | | {rows[1]['cpu']:.3f} s | {rows[2]['cpu']:.3f} s |")
    print(f"| warm tiles, another view | | {rows[1]['other']:.3f} s | {rows[2]['other']:.3f} s |")
    print(f"| PNG cache hit | | {rows[1]['hit'] * 1000:.1f} ms | {rows[2]['hit'] * 1000:.1f} ms |")
    n = a.concurrent
    print(f"| {n} concurrent requests ({n} views): wall, median of 3 | | {rows[1]['wall']:.2f} s | {rows[2]['wall']:.2f} s |")
    print(f"| throughput | | {rows[1]['rps']:.2f} req/s | {rows[2]['rps']:.2f} req/s |")
    print(f"| latency under that load: median / max | | {rows[1]['lat_med']:.2f} / {rows[1]['lat_max']:.2f} s "
          f"| {rows[2]['lat_med']:.2f} / {rows[2]['lat_max']:.2f} s |")
    print(f"| ratio 2 contexts / 1 context, wall | | | {rows[2]['wall'] / rows[1]['wall']:.2f} |")


if __name__ == "__main__":
    main()
