"""Contour lines on the real samples: weights per tier, abrupt ends, blobs, per zoom.

Builds the samples of ``../shared/data/real/`` (or ``--data``) into
``bench/out/lines/`` (reused), renders each through the server renderer in
the map view at 1x, 4x, 16x and 64x (the default view, then the distance
divided, about the centre), contours only over white, each tier in its own
colour, and prints one table per fading mode:

- ``w1`` .. ``w5``: median line width in pixels of each tier across its
  exact contours (``picture_metrics.line_width_across``), ``-`` where the
  tier has no ink in view (faded out or no level there);
- ``ends``: abrupt line ends per 1000 px along the exact contours of every
  drawn level (``picture_metrics.abrupt_ends``, all tiers together), and
  ``e1`` .. ``e5`` per tier;
- ``blob``: share of the ink deeper inside the ink than the widest line allows.

    .venv/bin/python bench/bench_lines.py [--modes paper,map] [--shaders DIR] [--only NAME] [--save DIR]

``--shaders`` renders with another copy of ``shaders/`` (e.g. main's, for
the figures before a change); ``--save`` writes every picture there.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "server"))
sys.path.insert(0, str(REPO / "tests"))

SAMPLES = {
    "albemarle": "albemarle-pamlico-adcirc/fort.14",
    "columbia": "columbia-river-corie-schism/hgrid.gr3",
    "france-italy": "france-italy-etopo2-netcdf/FR+IT.nc",
    "galveston": "galveston-bay-adcirc/fort.14",
    "minnesota": "minnesota-lidar-dem-geotiff/dem.tif",
    "mississippi": "mississippi-river-adcirc/ms-riv.grd",
    "pennsylvania": "pennsylvania-terrain-stl/example.stl",
    "shediac": "shediac-nb-topobathy-geotiff/TopoBathy.tif",
    "salish": "",
}
#: One colour per tier, so that each tier's ink can be told apart.
COLOURS = ["#e01010", "#141414", "#1030e0", "#109010", "#a010a0"]
ZOOMS = (1, 4, 16, 64)
SIZE = 800


def tier_levels_drawn(resolved: list[dict[str, Any]], i: int, lo: float, hi: float, sea: float) -> np.ndarray:
    """Levels of tier ``i`` not covered by a coarser tier's lines (those draw over it)."""
    from picture_metrics import tier_levels

    t = resolved[i]
    lv = tier_levels(t["interval"], t["offset"], lo, hi, sea)
    if len(lv) > 3000:
        return np.zeros(0)
    for u in resolved[:i]:
        if not u["enabled"]:
            continue
        q = (lv - sea - u["offset"]) / u["interval"]
        lv = lv[np.abs(q - np.round(q)) > 1e-6]
    return lv


def measure(renderer: Any, ts: Any, surface: Any, mode: str, zoom: float, alone: int = 0) -> dict[str, Any]:
    import picture_metrics as pm
    from isohypse.render.renderer import Scene, camera_for, scene_defaults
    from isohypse.shading.params import merge_params
    from isohypse.shading.tiers import resolve_tiers

    view, params = scene_defaults(ts)
    view = {**view, "distance": view["distance"] / zoom}
    params = merge_params(params, {
        "opacity": 0.0, "fading": {"mode": mode},
        "tiers": [{"color": c, "enabled": not alone or i + 1 == alone} for i, c in enumerate(COLOURS)],
    })
    scene = Scene(ts, view, params, SIZE, SIZE, (255, 255, 255))
    img = renderer.render(scene)
    cam, group = camera_for(scene)
    project = pm.pixel_mapping(cam.projection @ cam.view @ group, SIZE, SIZE)
    v, f = surface.vertices, surface.faces
    lo, hi = float(v[:, 2].min()), float(v[:, 2].max())
    resolved = resolve_tiers(params, ts.meta)
    widths: list[float] = []
    tier_ends: list[float] = []
    ends = length = 0.0
    inks = np.zeros(img.shape[:2])
    for i, t in enumerate(resolved):
        if not t["enabled"]:
            widths.append(math.nan)
            tier_ends.append(math.nan)
            continue
        levels = tier_levels_drawn(resolved, i, lo, hi, float(params["seaLevel"]))
        strength = pm.ink_strength(img, COLOURS[i], background=(255, 255, 255))
        inks = np.maximum(inks, strength)
        if not len(levels):
            widths.append(math.nan)
            tier_ends.append(math.nan)
            continue
        lines = [line for ls in pm.exact_contours(v, f, levels).values() for line in ls]
        w = pm.walk(pm.project_polylines(lines, project), img.shape[:2])
        widths.append(pm.line_width_across(strength, w))
        e = pm.abrupt_ends(strength, w)
        tier_ends.append(e.per_1000)
        ends += e.count
        length += e.length
    blob = pm.blob_fraction(pm.ink_mask(inks), 2.0)
    return {"img": img, "widths": widths, "tier_ends": tier_ends, "ends": 1000 * ends / length if length else math.nan, "blob": blob}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "real")
    ap.add_argument("--modes", default="paper,map")
    ap.add_argument("--shaders", type=Path, default=REPO / "shaders")
    ap.add_argument("--only", default="")
    ap.add_argument("--save", type=Path, default=None)
    ap.add_argument("--alone", type=int, default=0, help="draw only this tier (1..5)")
    args = ap.parse_args()

    from isohypse.build import build
    from isohypse.readers import read
    from isohypse.render.renderer import TerrainRenderer, encode_png
    from isohypse.render.tileset import Tileset, TileStore

    out = REPO / "bench" / "out" / "lines"
    renderer = TerrainRenderer(TileStore(), shaders_dir=args.shaders)
    names = [n for n in SAMPLES if not args.only or n in args.only.split(",")]
    for mode in args.modes.split(","):
        print(f"\nfading {mode}, shaders {args.shaders}")
        print(f"{'sample':14s} {'zoom':>4s} " + " ".join(f"{'w' + str(i + 1):>5s}" for i in range(5))
              + f" {'ends':>6s} {'blob':>6s}  " + " ".join(f"{'e' + str(i + 1):>5s}" for i in range(5)))
        for name in names:
            src = args.data / SAMPLES[name]
            if name == "salish":  # the demo grid, written from matplotlib's sample data
                from isohypse.demo import write_salish_sea

                src = out / "salish.nc"
                if not src.exists():
                    out.mkdir(parents=True, exist_ok=True)
                    write_salish_sea(src)
            if not src.exists():
                continue
            surface = read(src)
            folder = out / name
            if not (folder / "tileset.json").exists():
                build(surface, folder)
            ts = Tileset(folder)
            for z in ZOOMS:
                r = measure(renderer, ts, surface, mode, z, args.alone)
                ws = " ".join("    -" if math.isnan(w) else f"{w:5.2f}" for w in r["widths"])
                es = " ".join("    -" if math.isnan(e) else f"{e:5.1f}" for e in r["tier_ends"])
                print(f"{name:14s} {z:4d} {ws} {r['ends']:6.2f} {r['blob']:6.3f}  {es}", flush=True)
                if args.save:
                    args.save.mkdir(parents=True, exist_ok=True)
                    (args.save / f"{name}-{mode}-{z}x.png").write_bytes(encode_png(r["img"]))
    renderer.close()


if __name__ == "__main__":
    main()
