"""``isohypse export`` on the real samples: seconds and bytes per format, beside the tileset's own size.

Each sample is built once into a temporary folder (``isohypse.build``,
default options), then exported to every format ``--repeat`` times in this
process; the table gives the median wall seconds, the file size, the stitched
mesh's vertices and triangles, and the tiles stitched (the leaves). The
tileset's bytes on disk (meshopt-compressed, every level) are the reference.

    .venv/bin/python bench/bench_export.py [--samples galveston-bay-adcirc,...] [--repeat 3]
        [--interval 1.0]

Samples are read in place from ``ISOHYPSE_REAL_DATA`` (default ``../shared/data/real``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "server"))

import isohypse  # noqa: E402

REAL = Path(os.environ.get("ISOHYPSE_REAL_DATA", REPO.parent / "shared" / "data" / "real"))
FILES = {
    "galveston-bay-adcirc": "fort.14",
    "albemarle-pamlico-adcirc": "fort.14",
    "columbia-river-corie-schism": "hgrid.gr3",
    "france-italy-etopo2-netcdf": "FR+IT.nc",
    "minnesota-lidar-dem-geotiff": "dem.tif",
    "mississippi-river-adcirc": "ms-riv.grd",
    "pennsylvania-terrain-stl": "example.stl",
    "shediac-nb-topobathy-geotiff": "TopoBathy.tif",
}
SUFFIX = {"glb": ".glb", "obj": ".obj", "ply": ".ply", "geojson-contours": ".geojson"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", default="galveston-bay-adcirc")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--interval", type=float, default=None,
                    help="contour interval (m) [the tileset's base interval]")
    args = ap.parse_args()
    print("| sample | tileset bytes | format | median s | bytes | vertices | triangles | tiles | lines |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|")
    for name in args.samples.split(","):
        src = REAL / name / FILES[name]
        with tempfile.TemporaryDirectory(prefix="bench-export-") as tmp:
            ts = Path(tmp) / "tileset"
            built = isohypse.build(src, ts, workers=1)
            for fmt, suffix in SUFFIX.items():
                times = []
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    opts = {"interval": args.interval} if fmt == "geojson-contours" and args.interval else {}
                    s = isohypse.export(ts, Path(tmp) / f"out{suffix}", fmt, **opts)
                    times.append(time.perf_counter() - t0)
                lines = s.contours.get("lines", "")
                print(f"| {name} | {built.bytes:,} | {fmt} | {statistics.median(times):.3f} | {s.bytes:,} | "
                      f"{s.vertices:,} | {s.triangles:,} | {s.tiles} | {lines} |", flush=True)


if __name__ == "__main__":
    main()
