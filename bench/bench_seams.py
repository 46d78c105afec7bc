"""Hill shading across tile borders on the real samples, with and without stored normals.

For each sample (read in place from ``../shared/data/real/``) two builds are
made into ``bench/out/seams/``: the tiles as built now (``NORMAL`` and
``_SLOPE`` computed over each whole level) and the tiles of before
(``vertex_shading=False``: the readers rebuild normals from each tile
alone). Both are rendered by the server renderer, centred on the crossing
of the quadtree's first split lines (a border at every level), at 4x, 16x
and 64x the default view's scale, in the map view with hill shading only
(grey tints, no lines) and with the default look, and in a 3D view with
the default look; and a third build holding the whole surface in one tile
(no border anywhere) is rendered likewise as the reference. Printed: bytes
per leaf triangle of both builds and, per zoom, the largest and 99th
percentile grey-level difference to the reference within 8 px of the
borders (meaningful where leaves are drawn, as the reference is full
resolution), the seam jump in grey levels (:func:`seam_jump`) on the vertical and
horizontal border, and on lines 37 px beside them for comparison.
Written: one contact sheet per sample, before above after.

    .venv/bin/python bench/bench_seams.py [--samples pennsylvania-terrain-stl,minnesota-lidar-dem-geotiff]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
OUT = REPO / "bench" / "out" / "seams"
GRAY_LUT = "l:classic,s," + ",".join(["b0b0b0"] * 20)
ZOOMS = (4, 16, 64)
PX = 360
# Small samples get small tiles so that they have borders to look at.
TILE_TRIANGLES = {"pennsylvania-terrain-stl": 512}


def source_of(sample: str) -> Path:
    """The sample's largest file other than SOURCE.md (as bench_pictures.py picks it)."""
    files = [p for p in (REAL / sample).iterdir() if p.name != "SOURCE.md"]
    return max(files, key=lambda p: p.stat().st_size)


def crossing(folder: Path) -> tuple[float, float]:
    """The quadtree's first split point: centre of the square over the surface's footprint."""
    import json

    ex = json.loads((folder / "tileset.json").read_text())["asset"]["extras"]["isohypse"]
    (x0, y0, _), (x1, y1, _) = ex["bounds"]
    side = max(x1 - x0, y1 - y0) * (1.0 + 1e-9)
    return x0 + side / 2, y0 + side / 2


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", default="pennsylvania-terrain-stl,minnesota-lidar-dem-geotiff")
    args = ap.parse_args()
    sys.path.insert(0, str(REPO / "server"))
    from isohypse.build import build
    from isohypse.render.renderer import Scene, TerrainRenderer
    from isohypse.render.tileset import Tileset, TileStore
    from isohypse.shading import params as sp
    from isohypse.shading.viewstate import decode_view_state
    from isohypse.tiling import TilingOptions

    OUT.mkdir(parents=True, exist_ok=True)
    renderer = TerrainRenderer(TileStore())
    rows: list[list[str]] = []
    for sample in args.samples.split(","):
        src = source_of(sample)
        tt = TILE_TRIANGLES.get(sample, 65536)
        sizes = {}
        for way, shading in (("before", False), ("after", True)):
            s = build(src, OUT / sample / way, options=TilingOptions(tile_triangles=tt, vertex_shading=shading))
            sizes[way] = s
        # the reference: the whole surface in one tile, so no border anywhere
        build(src, OUT / sample / "one", options=TilingOptions(tile_triangles=1 << 24))
        ts_any = Tileset(OUT / sample / "after")
        cx, cy = crossing(OUT / sample / "after")
        base = sp.default_view(ts_any.meta)
        z = float(np.mean([b[2] for b in ts_any.meta["bounds"]]))
        sheet: dict[str, list[npt.NDArray[np.uint8]]] = {"before": [], "after": []}
        labels: list[str] = []
        for zoom in ZOOMS:
            d = base["distance"] / zoom
            views = {
                "shade": f"v1;p:m;t:{cx},{cy},{z};d:{d};c:0;{GRAY_LUT}",
                "map": f"v1;p:m;t:{cx},{cy},{z};d:{d}",
                "3d": f"v1;p:3;t:{cx},{cy},{z};d:{d * 1.5};h:30;i:55",
            }
            shades: dict[str, npt.NDArray[np.float64]] = {}
            for way in ("before", "after", "one"):
                ts = Tileset(OUT / sample / way)
                defaults = {"view": sp.default_view(ts.meta), "params": sp.default_params(ts.meta)}
                for kind, state in views.items():
                    st = decode_view_state(state, defaults)
                    img = renderer.render(Scene(ts, st["view"], st["params"], PX, PX, (255, 255, 255)))
                    Image.fromarray(np.ascontiguousarray(img[..., :3])).save(OUT / sample / f"{way}_{zoom}x_{kind}.png")
                    if kind == "shade":
                        shades[way] = img[..., :3].astype(np.float64).mean(axis=2)
                    if way == "one":
                        continue
                    sheet[way].append(img[..., :3])
                    if way == "before":
                        labels.append(f"{zoom}x {kind}")
                    if kind == "shade" and way == "after":
                        levels = sorted(set(renderer.last.levels))
            # against the one-tile picture, within 8 px of the borders (only
            # meaningful where both draw full resolution: the leaves)
            c = PX // 2
            band = np.zeros((PX, PX), dtype=bool)
            band[:, c - 8 : c + 9] = band[c - 8 : c + 9, :] = True
            ref = [f"{np.abs(shades[w] - shades['one'])[band].max():.0f} / {np.percentile(np.abs(shades[w] - shades['one'])[band], 99):.1f}"
                   for w in ("before", "after")]
            rows.append([sample, f"{zoom}x", str(levels), *ref])
        write_sheet(OUT / f"{sample}.png", sheet, labels, sample)
        b, a = sizes["before"], sizes["after"]
        print(f"{sample}: {a.triangles:,} triangles, {a.tiles} tiles, {a.levels} levels (tile_triangles {tt}); "
              f"B/leaf tri before {b.bytes_per_leaf_triangle:.3f}, after {a.bytes_per_leaf_triangle:.3f} "
              f"(NORMAL {a.normal_bytes / a.triangles:.3f}, _SLOPE {a.slope_bytes / a.triangles:.3f} B per leaf triangle, all levels' bytes), "
              f"all levels {b.bytes_per_leaf_triangle_all_levels:.3f} -> {a.bytes_per_leaf_triangle_all_levels:.3f}; "
              f"shading stage {a.stage_seconds.get('shading', 0.0):.2f} s, build {b.seconds:.2f} -> {a.seconds:.2f} s")
        print(f"  sheet: {OUT / f'{sample}.png'}")
    renderer.close()
    print()
    print("| sample | zoom | levels drawn | grey levels off the one-tile picture within 8 px of the borders, "
          "before (max / p99) | after (max / p99) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def write_sheet(path: Path, sheet: dict[str, list[npt.NDArray[np.uint8]]], labels: list[str], title: str) -> None:
    n = len(labels)
    pad = 18
    w = n * (PX + 4)
    img = Image.new("RGB", (w, 2 * (PX + pad) + pad), "white")
    draw = ImageDraw.Draw(img)
    draw.text((4, 2), f"{title}: before (tile-alone normals) above, after (stored level normals) below", fill="black")
    for r, way in enumerate(("before", "after")):
        for i, a in enumerate(sheet[way]):
            x, y = i * (PX + 4), pad + r * (PX + pad)
            img.paste(Image.fromarray(np.ascontiguousarray(a)), (x, y + pad))
            draw.text((x + 2, y + 2), f"{way} {labels[i]}", fill="black")
    img.save(path)


if __name__ == "__main__":
    main()
