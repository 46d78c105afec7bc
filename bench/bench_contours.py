#!/usr/bin/env python3
"""Explicit contours: ``isohypse.contours.contour`` against matplotlib's ``TriContourGenerator``.

The issue's case by default: 1 m contours (101 levels) of the 2M-triangle
terrain of ``bench/terrain.py --triangles 2000000 --zmin -60 --zmax 40``.
Both start from the same arrays (x, y, z, triangles) and end with every
line of every level: matplotlib's time includes its ``Triangulation`` (its
neighbour table is built on first use), ours the kernel's own edge table.
Rounds alternate the three runs (matplotlib, ours on one thread, ours on
all cores) so a busy machine slows them alike; medians are printed. The
whole ``isohypse contours`` command (read the PLY, contour, write GeoJSON)
is timed last.

    .venv/bin/python bench/bench_contours.py
    .venv/bin/python bench/bench_contours.py --triangles 200000 --rounds 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import terrain  # noqa: E402
from isohypse.contours import choose_levels, contour, warm_up  # noqa: E402


def matplotlib_contours(v: np.ndarray, f: np.ndarray, levels: np.ndarray) -> tuple[int, float]:
    from matplotlib import _tri
    from matplotlib.tri import Triangulation

    gen = _tri.TriContourGenerator(Triangulation(v[:, 0], v[:, 1], f).get_cpp_triangulation(), v[:, 2])
    lines, length = 0, 0.0
    for level in levels:
        segs, _ = gen.create_contour(float(level))
        lines += len(segs)
        length += sum(float(np.hypot(*np.diff(q, axis=0).T).sum()) for q in segs)
    return lines, length


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--triangles", type=int, default=2_000_000)
    ap.add_argument("--zmin", type=float, default=-60.0)
    ap.add_argument("--zmax", type=float, default=40.0)
    ap.add_argument("--interval", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--ply", type=Path, default=None, help="contour this PLY instead of making the terrain")
    a = ap.parse_args()

    if a.ply is None:
        v, f = terrain.build(a.triangles, zmin=a.zmin, zmax=a.zmax)
    else:
        from isohypse.readers import read

        s = read(a.ply)
        v, f = s.vertices, s.faces
    # every interval from --zmin to --zmax, as the issue counts them (101 levels for 1 m)
    lo, hi = (a.zmin, a.zmax) if a.ply is None else (float(v[:, 2].min()), float(v[:, 2].max()))
    levels = choose_levels(lo - 1e-9, hi + 1e-9, interval=a.interval)
    warm_up()
    cores = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    times: dict[str, list[float]] = {"matplotlib": [], "ours, 1 thread": [], f"ours, {cores} threads": []}
    result: dict[str, tuple[int, float]] = {}
    for _ in range(a.rounds):
        t = time.perf_counter()
        result["matplotlib"] = matplotlib_contours(v, f, levels)
        times["matplotlib"].append(time.perf_counter() - t)
        for name, threads in (("ours, 1 thread", 1), (f"ours, {cores} threads", cores)):
            t = time.perf_counter()
            c = contour(v, f, levels, threads=threads)
            times[name].append(time.perf_counter() - t)
            result[name] = (len(c), float(c.lengths().sum()))

    print(f"{len(f):,} triangles, {len(levels)} levels every {a.interval:g} m, "
          f"median of {a.rounds} alternating rounds, {os.cpu_count()} CPUs "
          f"(load {os.getloadavg()[0]:.1f})")
    base = statistics.median(times["matplotlib"])
    print(f"| {'':22} | {'median s':>9} | {'min s':>7} | {'speed-up':>8} | {'lines':>7} | {'length km':>11} |")
    print(f"|{'-' * 24}|{'-' * 11}|{'-' * 9}|{'-' * 10}|{'-' * 9}|{'-' * 13}|")
    for name, ts in times.items():
        med = statistics.median(ts)
        lines, length = result[name]
        print(f"| {name:22} | {med:9.3f} | {min(ts):7.3f} | {base / med:7.1f}x | {lines:7,} | {length / 1000:11,.3f} |")

    with tempfile.TemporaryDirectory() as tmp:
        ply = a.ply or Path(tmp) / "terrain.ply"
        if a.ply is None:
            terrain.write_ply(ply, v, f)
        out = Path(tmp) / "lines.geojson"
        exe = Path(sys.executable).with_name("isohypse")
        cmd = [str(exe), "contours", str(ply), "--levels", ",".join(f"{v:.12g}" for v in levels),
               "-o", str(out)]
        t = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
        print(f"\nisohypse contours {ply.name} --levels <the {len(levels)} levels> -o lines.geojson: {wall:.2f} s "
              f"wall, {out.stat().st_size / 1e6:.1f} MB written\n  {r.stdout.strip()}")


if __name__ == "__main__":
    main()
