"""Server pictures with marks: 800x600 PNGs of a terrain with 0, 10, 100 and 1,000 marks.

Prints one table: per number of marks, the median wall time (and CPU time,
all threads, which the machine's load does not inflate) of a warm render
through :class:`~isohypse.render.service.RenderService` (GL pass, marks,
PNG), in map view and in an oblique 3D view (draped on the surface sampler,
hidden parts tested against the depth buffer). A third of the marks are
points, a third polylines of 8 vertices, a third polygons of 6, all titled,
scattered over the surface.

    .venv/bin/python bench/bench_render_marks.py [--triangles 200000] [--repeats 5]

The terrain is ``bench/terrain.py --triangles N --origin 780000,3260000``
(bench/out/, reused), built once to bench/out/render/.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from _server import REPO, describe_gl, terrain_tileset

sys.path.insert(0, str(REPO / "server"))

VIEWS = {"map": "v1;p:m", "3D": "v1;p:3;i:55;h:30"}
COUNTS = (0, 10, 100, 1000)
CATEGORIES = ("note", "question", "error", "feature", "refine")


def marks(folder: Path, n: int, seed: int = 3) -> list[dict[str, Any]]:
    """n marks on the surface of the tileset in ``folder`` (z from the surface sampler)."""
    from isohypse.annotations.heights import HeightSampler
    from isohypse.render.tileset import Tileset

    lo, hi = Tileset(folder).bounds()
    rng = np.random.default_rng(seed)
    sampler = HeightSampler(folder)
    span = float(min(hi[0] - lo[0], hi[1] - lo[1]))
    out = []
    for i in range(n):
        kind = ("point", "polyline", "polygon")[i % 3]
        k = {"point": 1, "polyline": 8, "polygon": 6}[kind]
        c = rng.uniform(lo[:2] + 0.1 * span, hi[:2] - 0.1 * span)
        if kind == "polygon":
            a = np.sort(rng.uniform(0, 2 * np.pi, k))
            xy = c + 0.03 * span * np.c_[np.cos(a), np.sin(a)]
        else:
            xy = c + np.cumsum(rng.normal(0, 0.02 * span, (k, 2)), axis=0)
        z = sampler.sample(xy)
        z = np.where(np.isfinite(z), z, float(lo[2]))
        out.append({"id": f"{i:032x}", "version": 1, "kind": kind, "title": f"mark {i}",
                    "category": CATEGORIES[i % 5], "coordinates": np.c_[xy, z].tolist()})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triangles", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()

    folder = terrain_tileset(a.triangles)
    name = folder.name

    from isohypse.render.service import RenderService

    gl, load = describe_gl()
    sets = {n: marks(folder, n) for n in COUNTS}
    rows: dict[tuple[str, int], tuple[float, float]] = {}
    with RenderService(workers=1) as svc:
        for label, view in VIEWS.items():
            for n in COUNTS:
                job = svc.job(folder, 800, 600, view, marks=sets[n])
                svc.render(job)  # tiles decoded and uploaded, font loaded
                wall, cpu = [], []
                for _ in range(a.repeats):
                    t0, c0 = time.perf_counter(), time.process_time()
                    svc.render(job)
                    wall.append(time.perf_counter() - t0)
                    cpu.append(time.process_time() - c0)
                rows[(label, n)] = (statistics.median(wall), statistics.median(cpu))

    print(f"## Server pictures with marks (`bench/bench_render_marks.py`), {name}, 800x600 PNG, "
          f"median of {a.repeats} warm renders")
    print(f"GL: {gl['renderer']} / {gl['version']}; {os.cpu_count()} CPUs, load average {load:.1f} at start, "
          f"{os.getloadavg()[0]:.1f} at end")
    print()
    head = " | ".join(f"{n:,} marks" for n in COUNTS)
    print(f"| view | {head} |")
    print("|---|" + "---|" * len(COUNTS))
    for label in VIEWS:
        cells = " | ".join(f"{rows[(label, n)][0] * 1000:.0f} ms ({rows[(label, n)][1] * 1000:.0f} ms CPU)"
                           for n in COUNTS)
        print(f"| {label} | {cells} |")
    for label in VIEWS:
        base = rows[(label, 0)][1]
        ratios = " | ".join(f"{rows[(label, n)][1] / base:.2f}" for n in COUNTS)
        print(f"| {label}: CPU ratio to no marks | {ratios} |")


if __name__ == "__main__":
    main()
