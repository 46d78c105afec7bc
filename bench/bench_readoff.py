"""Read-off at full resolution: time of a profile and of an area/volume measurement.

A grid terrain of ``--cells``² cells (two triangles each, 1 m apart, far
from the origin) is measured in one process with the Python kernels
(``isohypse.readoff``): a profile along a 20-vertex zig-zag across it, and
the area and cut/fill of a 200-vertex star polygon over a quarter of it.
The first call compiles (or loads) the numba kernels and is reported apart;
then the median of ``--repeat`` runs.

    .venv/bin/python bench/bench_readoff.py [--cells 700] [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from isohypse.readoff import MeshSet, measure_line, measure_polygon


def terrain(cells: int) -> tuple[np.ndarray, np.ndarray]:
    s = np.arange(cells + 1, dtype=np.float64)
    u, v = np.meshgrid(s, s)
    z = 40 * np.sin(u / 37.0) * np.cos(v / 23.0) + 0.1 * u
    pos = np.c_[u.ravel() + 2_600_000.0, v.ravel() + 1_200_000.0, z.ravel()]
    idx = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return pos, np.r_[np.c_[a, b, c], np.c_[a, c, d]].astype(np.int64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=700)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    pos, tri = terrain(args.cells)
    n = args.cells
    x0, y0 = 2_600_000.0, 1_200_000.0
    t = time.perf_counter()
    mesh = MeshSet([(pos, tri)])
    index_s = time.perf_counter() - t
    zig = np.array([[x0 + 0.5 + k * (n - 1) / 19, y0 + (0.1 if k % 2 else 0.9) * n] for k in range(20)])
    ang = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    r = np.where(np.arange(200) % 2, 0.25, 0.12) * n
    star = np.c_[x0 + 0.5 * n + r * np.cos(ang), y0 + 0.5 * n + r * np.sin(ang)]
    rows = []
    for name, fn in (("profile, 20 vertices", lambda: measure_line(mesh, zig)),
                     ("area + cut/fill, 200 vertices", lambda: measure_polygon(mesh, star, 0.0))):
        t = time.perf_counter()
        out = fn()
        first = time.perf_counter() - t
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        what = (f"{sum(len(r) for r in out['runs'])} points, {out['surface']:.1f} m" if "runs" in out
                else f"{out['covered']:.0f} m², cut {out['above']:.0f} m³, fill {out['below']:.0f} m³")
        rows.append((name, first, statistics.median(times), what))
    print(f"{len(tri):,} triangles; joined and boxed in {index_s:.2f} s")
    print(f"| {'measurement':<30} | {'first call s':>12} | {'median s':>9} | result |")
    print(f"|{'-' * 32}|{'-' * 14}|{'-' * 11}|--------|")
    for name, first, med, what in rows:
        print(f"| {name:<30} | {first:>12.2f} | {med:>9.3f} | {what} |")


if __name__ == "__main__":
    main()
