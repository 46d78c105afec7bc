"""Reader benchmark: ``isohypse.readers.read`` on the real grid samples and a large masked grid.

Prints one table: for each file, the vertices and triangles read, the
median wall and CPU milliseconds over the repeats (the file is read once
first, so imports and the page cache are warm; CPU time is the steadier
figure on a shared machine), and the z range in metres. The large
grid (written once to bench/out/) is a 2000 x 2000 int16 GeoTIFF whose sea
is coded 0 through GDAL_NODATA, so the nodata mask and the triangulation of
the coast (two triangles per cell of four valid corners, one per cell of
three) carry most of the time.

    .venv/bin/python bench/bench_readers.py [--repeats 7]

Run with ``PYTHONPATH=<other checkout>/server`` to time another version of
the readers on the same files.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "bench" / "out"
REAL = Path(os.environ.get("ISOHYPSE_REAL_DATA") or REPO.parent / "shared" / "data" / "real")
SAMPLES = [
    "france-italy-etopo2-netcdf/FR+IT.nc",
    "minnesota-lidar-dem-geotiff/dem.tif",
    "shediac-nb-topobathy-geotiff/TopoBathy.tif",
    "pennsylvania-terrain-stl/example.tif",
]


def masked_island(path: Path, n: int = 2000) -> Path:
    """An n x n int16 island GeoTIFF, sea coded 0 and tagged GDAL_NODATA 0."""
    if path.exists():
        return path
    import tifffile

    yy, xx = np.mgrid[0:n, 0:n].astype(np.float64) / n
    cone = 1500 - 3000 * np.hypot(xx - 0.5, (yy - 0.5) * 1.3) + 80 * np.sin(xx * 70) * np.cos(yy * 50)
    z = np.where(cone > 0, cone, 0).astype(np.int16)
    keys = (1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32615)
    path.parent.mkdir(parents=True, exist_ok=True)
    tifffile.imwrite(path, z, compression="zlib", extratags=[
        (33550, 12, 3, (10.0, 10.0, 0.0), False),
        (33922, 12, 6, (0.0, 0.0, 0.0, 500000.0, 4000000.0, 0.0), False),
        (34735, 3, len(keys), keys, False),
        (42113, 2, 0, "0", False)])  # fmt: skip
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    from isohypse.readers import read

    files = [REAL / rel for rel in SAMPLES if (REAL / rel).is_file()]
    files.append(masked_island(OUT / "readers" / "island-2000-nodata0.tif"))
    print(f"readers from {Path(sys.modules['isohypse.readers'].__file__ or '').parent}")
    print(f"{'file':44s} {'vertices':>10s} {'triangles':>10s} {'wall ms':>8s} {'CPU ms':>8s}"
          "  z range (m)")  # fmt: skip
    for path in files:
        s = read(path)
        wall, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            s = read(path)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        z = s.vertices[:, 2]
        label = path.relative_to(REAL) if path.is_relative_to(REAL) else path.name
        print(f"{str(label):44s} {s.n_vertices:10,d} {s.n_faces:10,d} "
              f"{statistics.median(wall) * 1000:8.1f} {statistics.median(cpu) * 1000:8.1f}"
              f"  {z.min():.2f} .. {z.max():.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
