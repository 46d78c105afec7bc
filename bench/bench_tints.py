"""Tints on the real samples: snow-white pixels, tint bands shown, base interval, cost of the mapping.

For every sample of the real data folder (``ISOHYPSE_REAL_DATA`` or
``../shared/data/real``), built once into ``bench/out/tints/<sample>/``,
the server renderer draws the default parameters at 1x and 16x about the
centre, map view and 3D (tilt 55, heading 20), 480x360. Per picture:

- ``white %``: surface pixels within 20/255 of white (the highest land
  colour of the classic LUT) on every channel; on a surface lower than
  3,000 m these are the water's specular streaks or a stretched ramp's
  "snow" peaks, never real snow;
- ``tints``: distinct stepped-LUT colours among the surface pixels (before
  lighting: the picture is drawn again with ambient light only, no
  specular, no contours);
- ``B``: the base interval the renderer drew with, and the parameter
  (``visible``: from the heights in view; ``None``: the paper's, from the
  dataset's range);
- ``ms``: median time of 7 renders of the map picture with tiles warm,
  linear mapping and the default mapping interleaved (what the absolute
  branch and the visible interval cost on this GL).

    .venv/bin/python bench/bench_tints.py [--only galveston]

``BENCH_USE_INSTALLED=1`` runs the installed ``isohypse`` package instead of
this checkout's ``server/`` (to measure another checkout with the same script).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from io import BytesIO
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
if not os.environ.get("BENCH_USE_INSTALLED"):
    sys.path.insert(0, str(REPO / "server"))

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

SAMPLES = {
    "albemarle-pamlico-adcirc": "fort.14",
    "columbia-river-corie-schism": "hgrid.gr3",
    "france-italy-etopo2-netcdf": "FR+IT.nc",
    "galveston-bay-adcirc": "fort.14",
    "minnesota-lidar-dem-geotiff": "dem.tif",
    "mississippi-river-adcirc": "ms-riv.grd",
    "pennsylvania-terrain-stl": "example.stl",
    "shediac-nb-topobathy-geotiff": "TopoBathy.tif",
}
W, H = 480, 360
PLAIN = "c:0;a:315,45,1;w:60,0;e:8,0"


def real_data() -> Path:
    return Path(os.environ.get("ISOHYPSE_REAL_DATA", REPO.parent / "shared" / "data" / "real"))


def built(name: str, out_root: Path) -> Path:
    from isohypse.build import build

    out = out_root / name
    if not (out / "tileset.json").is_file():
        build(real_data() / name / SAMPLES[name], out)
    return out


def rgb(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(np.int64)


def surface(img: np.ndarray) -> np.ndarray:
    px = img.reshape(-1, 3)
    return px[~np.all(px == (255, 0, 255), axis=1)]


def distance(meta: dict[str, Any]) -> float:
    lo, hi = meta["bounds"]
    return 1.1 * max(hi[0] - lo[0], hi[1] - lo[1]) / (2 * math.tan(math.pi / 8))


def base_interval(renderer: Any, service: Any, folder: Path, state: str) -> tuple[float, str]:
    """The base interval the server renderer drew with, and the parameter's value."""
    from isohypse.render.renderer import Scene

    job = service.job(folder, W, H, state, (255, 0, 255))
    renderer.render(Scene(job.tileset, job.view, job.params, W, H))
    b = getattr(renderer.last, "base_interval", None)
    if b is None:  # a checkout without the "visible" interval: the paper's
        return float(job.tileset.meta.get("baseInterval") or 0), str(job.params.get("baseInterval"))
    return float(b), str(job.params.get("baseInterval"))


def timed(service: Any, folder: Path, states: list[str], repeats: int = 7) -> list[float]:
    """Median ms per picture of each state, the states interleaved (tiles warm, never the PNG cache)."""
    times: list[list[float]] = [[] for _ in states]
    for r in range(repeats + 1):
        for k, state in enumerate(states):
            job = service.job(folder, W, H, state + f";o:{0.25 + 1e-6 * (r + 1)}", (255, 0, 255))
            t0 = time.perf_counter()
            service.render(job)
            if r:  # the first round warms tiles and program
                times[k].append(time.perf_counter() - t0)
    return [1000 * statistics.median(t) for t in times]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", default=[], help="sample folder name (part of it); repeatable")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "out" / "tints", help="build cache")
    args = ap.parse_args()
    from isohypse.render.renderer import TerrainRenderer
    from isohypse.render.service import RenderService
    from isohypse.render.tileset import TileStore

    names = [n for n in SAMPLES if not args.only or any(o in n for o in args.only)]
    service = RenderService(workers=1)
    renderer = TerrainRenderer(TileStore())
    print(f"{'sample':30} {'view':7} {'zoom':>4} {'white %':>8} {'tints':>5} {'B':>7} {'mode':>8}")
    timing = []
    try:
        for name in names:
            folder = built(name, args.out)
            meta = service.job(folder, 8, 8, "v1", None).tileset.meta
            d = distance(meta)
            for view in ("map", "3d"):
                for zoom in (1, 16):
                    cam = f"d:{d / zoom}" if view == "map" else f"p:3;i:55;h:20;d:{d / zoom}"
                    img = surface(rgb(service.render(service.job(folder, W, H, f"v1;{cam}", (255, 0, 255)))))
                    plain = surface(rgb(service.render(service.job(folder, W, H, f"v1;{cam};{PLAIN}", (255, 0, 255)))))
                    white = 100 * float(np.all(img >= 235, axis=1).mean()) if len(img) else 0.0
                    colours = {tuple(c) for c in plain}
                    tints = sum(1 for c in colours if (plain == c).all(axis=1).sum() > 0.002 * len(plain))
                    b, mode = base_interval(renderer, service, folder, f"v1;{cam}")
                    print(f"{name:30} {view:7} {zoom:>3}x {white:8.2f} {tints:5d} {b:7g} {mode:>8}", flush=True)
            lin, default = timed(service, folder, ["v1;m:l,1,0.25", "v1"])
            timing.append((name, lin, default))
    finally:
        renderer.close()
        service.close()
    print()
    print(f"{'sample':30} {'linear ms':>10} {'default ms':>10} {'ratio':>6}")
    for name, lin, default in timing:
        print(f"{name:30} {lin:10.1f} {default:10.1f} {default / lin:6.2f}")


if __name__ == "__main__":
    main()
