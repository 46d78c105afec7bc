"""Real samples build into valid tilesets (read in place from ../shared/data/real)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from isohypse import readers
from isohypse.build import build
from isohypse.render.tileset import Tileset
from isohypse.tiling import TilingOptions
from test_build_tileset import decoded_tile, node_js  # noqa: E402  (sibling test module)


@pytest.mark.parametrize(
    ("rel", "tile_triangles"),
    # small tiles, so that even the 3,330-triangle STL gets a pyramid of levels
    [("galveston-bay-adcirc/fort.14", 4000), ("pennsylvania-terrain-stl/example.stl", 1000)],
)
def test_real_sample_builds_valid_precise_tiles(real_data: Path, tmp_path: Path, rel: str, tile_triangles: int) -> None:
    src = real_data / rel
    surface = readers.read(src)
    out = tmp_path / "ts"
    summary = build(src, out, options=TilingOptions(tile_triangles=tile_triangles))
    assert summary.levels >= 2
    glbs = sorted(out.glob("tiles/*/*.glb"))
    report = node_js("validate_glb.mjs", *map(str, glbs))
    assert all(r["errors"] == 0 and r["warnings"] == 0 for r in report.values()), json.dumps(report)[:1500]
    leaf = summary.levels - 1
    dec = node_js("decode_glb.mjs", str(tmp_path), *[str(p) for p in glbs if p.parent.name == str(leaf)])
    backmap = Tileset(out).backmap  # georeferenced samples: F back to projected metres
    tiles = [decoded_tile(t, backmap) for t in dec]
    assert sum(len(t["faces"]) for t in tiles) == summary.triangles
    origin = np.array(json.loads((out / "tileset.json").read_text())["asset"]["extras"]["isohypse"]["origin"])
    tree = cKDTree(surface.vertices[:, :2] - origin[:2])
    for t in tiles:
        d, i = tree.query(t["xyz"][:, :2])
        assert d.max() <= 0.05
        assert np.abs(t["xyz"][:, 2] - (surface.vertices[i, 2] - origin[2])).max() <= 0.001
