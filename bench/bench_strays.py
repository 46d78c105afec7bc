"""Stray marks on planes (issue 9 item 5): ink that lies on no exact contour.

A plane must show its lines and nothing else. This builds planar ramps the
ways a plane can go wrong and draws each with the server renderer, counting
ink pixels farther than ``--distance`` px (a line's half-width plus
placement slack) from every exact contour of every drawn level:

- orientations and gradients: east, north-east, 30 and 101 degrees; slopes
  from 1e-4 (a 10 cm ramp over a kilometre) to 20 (a wall);
- levels through vertices and along triangle diagonals (z = x - y on a unit
  grid: every level runs exactly along a row of diagonals), levels at exact
  float boundaries (heights crossing 1024 and 2048 m with 1 m lines);
- large coordinates (UTM, x ~ 500,000 m, y ~ 4,000,000 m) and quantisation
  (a 257 x 257 grid, whose coarse levels the build simplifies into a few
  large triangles);
- an irregular (jittered Delaunay) triangulation;
- tiles with the stored normals and slopes, and old tiles without them;
- map and 3D (tilt 50, heading 30), 1x to 64x, contours only, and at 1x with
  tints too (the ink then told from the same view drawn with contours off).

    .venv/bin/python bench/bench_strays.py [--size 800] [--quick] [--shaders DIR]

``--shaders DIR`` draws with another copy of ``shaders/`` (a broken variant,
or an older commit's) to show the count can fail. Prints one row per surface
and storage with the worst case's count and where it was.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "server"))
sys.path.insert(0, str(REPO / "tests"))

from lines_support import PLANES, build_plane, count_strays, plane_view  # noqa: E402

F64 = npt.NDArray[np.float64]
ZOOMS = (1, 4, 16, 64)


def views(v0: dict[str, Any], centre: F64, span: float, zooms: tuple[int, ...] = ZOOMS) -> list[tuple[str, dict[str, Any]]]:
    """Map and 3D views at each zoom (:func:`lines_support.plane_view`)."""
    return [(f"{proj} {z}x", plane_view(v0, centre, span, proj, z)) for proj in ("map", "3d") for z in zooms]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=800, help="picture side, px (default 800, a thumbnail's)")
    ap.add_argument("--distance", type=float, default=3.0, help="px from an exact contour beyond which ink is stray")
    ap.add_argument("--quick", action="store_true", help="stored tiles only, contours only")
    ap.add_argument("--zooms", type=int, nargs="+", default=list(ZOOMS), help="zooms (default 1 4 16 64)")
    ap.add_argument("--only", action="append", default=[], help="plane name (part of it); repeatable")
    ap.add_argument("--shaders", type=Path, help="draw with this shaders/ folder instead of the repository's")
    ap.add_argument("--save", type=Path, help="folder for the pictures that have strays")
    a = ap.parse_args()

    from isohypse.render.renderer import TerrainRenderer, scene_defaults
    from isohypse.render.tileset import TileStore
    from isohypse.shading.includes import SHADERS_DIR

    names = [n for n in PLANES if not a.only or any(s in n for s in a.only)]
    storages = (True,) if a.quick else (True, False)
    r = TerrainRenderer(TileStore(), shaders_dir=(a.shaders or SHADERS_DIR).resolve())
    total = 0
    rows = []
    t_all = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for name in names:
                for stored in storages:
                    ts, v, _ = build_plane(name, Path(tmp), stored)
                    v0, _ = scene_defaults(ts)
                    centre = np.asarray(v0["target"], dtype=np.float64)
                    span = float(np.ptp(v[:, :2], axis=0).max())
                    worst = (0, "", 0)
                    count = 0
                    for label, view in views(v0, centre, span, tuple(a.zooms)):
                        # with tints at 1x (the thumbnail's view): the ink is then told from the tints
                        for tints in ((False,) if a.quick or not label.endswith(" 1x") else (False, True)):
                            n, ink, img = count_strays(r, ts, view, tints, a.size, a.distance)
                            count += n
                            if n > worst[0]:
                                worst = (n, f"{label}{' tints' if tints else ''}", ink)
                            if img is not None and a.save is not None:
                                from isohypse.render.renderer import encode_png

                                a.save.mkdir(parents=True, exist_ok=True)
                                tag = f"{name}-{'stored' if stored else 'old'}-{label.replace(' ', '-')}{'-tints' if tints else ''}"
                                (a.save / f"{tag}.png").write_bytes(encode_png(img))
                    total += count
                    rows.append((name, "stored" if stored else "old", count, worst))
                    print(f"{name} ({'stored' if stored else 'old'}): {count} strays", file=sys.stderr)
    finally:
        r.close()
    print(f"pictures {a.size}x{a.size}; stray = ink (>= 0.25) farther than {a.distance} px from every exact contour")
    print()
    print("| plane | tiles | strays, all views | worst view (strays / ink px) |\n|---|---|---|---|")
    for name, st, count, (n, where, ink) in rows:
        print(f"| {name} | {st} | {count} | {where + f' ({n} / {ink})' if n else '-'} |")
    print(f"\ntotal strays {total}; wall time {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
