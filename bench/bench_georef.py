"""Georeferencing benchmark (issue 11): what placing tiles on the earth costs and how exact it is.

For each georeferenced real sample (read in place from ../shared/data/real)
and a synthetic terrain far from the origin, built twice in this process,
``TilingOptions(georeference=False)`` (the projected-frame tiles of before)
and ``True`` (earth-centred positions + ``_H``):

- build seconds (median of ``--repeats``), bytes per leaf triangle (leaf tiles
  only, and all levels), ``_H`` bytes;
- the back-map's degree and largest residual (m);
- placement of every decoded vertex of every tile through the root transform
  to EPSG:4978 and on to longitude/latitude/height, against its source node:
  horizontal distance on the ellipsoid (max and p99) for the outer 5 % of
  vertices by distance from the centre ("corners") and the inner 5 %
  ("centre"), and height difference (max). For the projected-frame build the
  same measure applies its root translation under one tangent-plane frame at
  the centre (what a reader that assumed earth-centred tiles, with the
  transform rewritten by hand, would show): the error the issue describes.

    .venv/bin/python bench/bench_georef.py [--repeats 3] [--samples galveston-bay-adcirc/fort.14,...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from isohypse import readers  # noqa: E402
from isohypse.build import build  # noqa: E402
from isohypse.tiling import TilingOptions  # noqa: E402
from isohypse.tiling.georef import GEOCENTRIC, GEODETIC_3D, enu_rotation  # noqa: E402

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
SAMPLES = [
    ("galveston-bay-adcirc/fort.14", 4000),
    ("albemarle-pamlico-adcirc/fort.14", 8000),
    ("columbia-river-corie-schism/hgrid.gr3", 8000),
    ("mississippi-river-adcirc/ms-riv.grd", 8000),
    ("shediac-nb-topobathy-geotiff/TopoBathy.tif", 4000),
    ("minnesota-lidar-dem-geotiff/dem.tif", 32000),
    ("pennsylvania-terrain-stl/example.tif", 1000),
    ("france-italy-etopo2-netcdf/FR+IT.nc", 65536),
]


def flat_placement(folder: Path, surface: readers.Surface) -> dict[str, np.ndarray]:
    """The projected-frame tileset under one tangent-plane frame at its centre (east = grid x)."""
    from pyproj import Transformer

    from isohypse.crs import to_lonlat
    from test_georef import placement_errors

    doc = json.loads((folder / "tileset.json").read_text())
    origin = np.asarray(doc["asset"]["extras"]["isohypse"]["origin"])
    src = surface.vertices
    centre = 0.5 * (src.min(axis=0) + src.max(axis=0))
    lon0, lat0 = (float(a[0]) for a in to_lonlat(np.array([centre[0]]), np.array([centre[1]]), surface.crs))
    fwd = Transformer.from_crs(GEODETIC_3D, GEOCENTRIC, always_xy=True)
    o = np.array(fwd.transform(lon0, lat0, 0.0))
    r = enu_rotation(lon0, lat0)
    m = np.eye(4)
    m[:3, :3] = r.T
    m[:3, 3] = o - r.T @ np.r_[centre[:2], 0.0] + r.T @ np.r_[origin[:2], 0.0]
    fake = dict(doc)
    fake["root"] = dict(doc["root"], transform=[float(v) for v in m.T.reshape(-1)])
    tmp = folder / "tileset.json"
    keep = tmp.read_text()
    tmp.write_text(json.dumps(fake))
    try:
        return placement_errors(folder, surface)
    finally:
        tmp.write_text(keep)


def figures(e: dict[str, np.ndarray]) -> dict[str, float]:
    h, v, r = np.abs(e["horizontal"]), np.abs(e["vertical"]), e["radius"]
    far, near = r >= np.quantile(r, 0.95), r <= np.quantile(r, 0.05)
    return {
        "corner_max": float(h[far].max()), "corner_p99": float(np.quantile(h[far], 0.99)),
        "centre_max": float(h[near].max()), "centre_p99": float(np.quantile(h[near], 0.99)),
        "vertical_max": float(v.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--samples", default="")
    args = ap.parse_args()
    from test_georef import placement_errors

    pick = [s for s in SAMPLES if not args.samples or s[0] in args.samples.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for rel, tt in pick:
            surface = readers.read(REAL / rel)
            row: dict[str, object] = {"sample": rel.split("/")[0], "triangles": len(surface.faces)}
            for geo in (False, True):
                secs = []
                out = Path(tmp) / f"{row['sample']}-{geo}"
                for _ in range(args.repeats if len(surface.faces) < 200_000 else 1):
                    t = time.perf_counter()
                    s = build(REAL / rel, out, options=TilingOptions(tile_triangles=tt, georeference=geo))
                    secs.append(time.perf_counter() - t)
                k = "geo" if geo else "flat"
                row[f"{k}_s"] = statistics.median(secs)
                row[f"{k}_bpt"] = s.bytes_per_leaf_triangle
                row[f"{k}_bpt_all"] = s.bytes_per_leaf_triangle_all_levels
                if geo:
                    row["h_bytes"] = s.height_bytes
                    gdoc = json.loads((out / "tileset.json").read_text())["asset"]["extras"]["isohypse"]["georef"]
                    row["degree"] = gdoc["backMap"]["degree"]
                    row["residual"] = gdoc["backMap"]["residual"]
                    row["geo_err"] = figures(placement_errors(out, surface))
                else:
                    row["flat_err"] = figures(flat_placement(out, surface))
            rows.append(row)
            print(json.dumps(row), file=sys.stderr)

    print("| sample | triangles | build s before | after | B/leaf tri before | after | all levels before | after | _H bytes | back-map degree, residual |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['sample']} | {r['triangles']:,} | {r['flat_s']:.2f} | {r['geo_s']:.2f} | {r['flat_bpt']:.3f} | {r['geo_bpt']:.3f} "
              f"| {r['flat_bpt_all']:.3f} | {r['geo_bpt_all']:.3f} | {r['h_bytes']:,} | {r['degree']}, {r['residual'] * 1000:.3f} mm |")
    print()
    print("| sample | tangent plane: corners max / p99 (m) | centre max / p99 (m) | georeferenced: corners max / p99 (m) | centre max / p99 (m) | height max (m) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        f, g = r["flat_err"], r["geo_err"]
        assert isinstance(f, dict) and isinstance(g, dict)
        print(f"| {r['sample']} | {f['corner_max']:.2f} / {f['corner_p99']:.2f} | {f['centre_max']:.3f} / {f['centre_p99']:.3f} "
              f"| {g['corner_max']:.3f} / {g['corner_p99']:.3f} | {g['centre_max']:.3f} / {g['centre_p99']:.3f} | {g['vertical_max']:.4f} |")


if __name__ == "__main__":
    main()
