"""The viewer draws a georeferenced tileset (earth-centred POSITIONs, `_H`) in
projected metres and loses nothing: picking a decoded vertex of the real
Shediac sample reads its position through the back-map and its height to the
millimetre (issue 11; the same tileset id and options as test_viewer.py)."""

from __future__ import annotations

import numpy as np
import pytest

from isohypse import readers
from isohypse.render.glb import read_glb
from isohypse.render.tileset import Tileset, projected_positions

from .conftest import real_sample


@pytest.fixture(scope="module")
def shediac(tileset) -> str:
    path = real_sample("shediac-nb-topobathy-geotiff/TopoBathy.tif")
    return tileset("shediac", lambda: path)


def test_pick_reads_a_georeferenced_vertex_to_the_millimetre(viewer, shediac, tiles_root) -> None:
    ts = Tileset(tiles_root / shediac)
    assert ts.backmap is not None, "Shediac has a CRS: its tileset must be georeferenced"
    origin = np.asarray(ts.meta["origin"])
    src = readers.read(real_sample("shediac-nb-topobathy-geotiff/TopoBathy.tif")).vertices
    centre = 0.5 * (src[:, :2].min(axis=0) + src[:, :2].max(axis=0))
    # the decoded leaf vertex nearest the centre, as Isohypse's readers decode it
    best = None
    for node in ts.root.walk():
        if node.children or not node.content:
            continue
        p = projected_positions(read_glb((ts.folder / node.content).read_bytes()), ts.backmap) + origin
        k = int(np.argmin(np.hypot(*(p[:, :2] - centre).T)))
        if best is None or np.hypot(*(p[k, :2] - centre)) < np.hypot(*(best[:2] - centre)):
            best = p[k]
    assert best is not None
    xd, yd, zd = (float(c) for c in best)
    i = int(np.argmin(np.hypot(src[:, 0] - xd, src[:, 1] - yd)))
    # the back-map puts it within the grid's rounding of its source node
    assert np.hypot(src[i, 0] - xd, src[i, 1] - yd) <= 0.05
    viewer.open(f"/view/{shediac}")
    viewer.set_view({"projection": "map", "target": [xd, yd, zd], "distance": 60.0})
    px = viewer.js("(p) => window.isohypse.project(...p)", [xd, yd, zd])
    r = viewer.js("([a, b]) => window.isohypse.pick(a, b)", px)
    assert r is not None
    assert r["error"] < 0.002, f"picked a coarse tile (level {r['level']}, error {r['error']} m)"
    assert abs(r["x"] - xd) < 1e-3 and abs(r["y"] - yd) < 1e-3
    assert abs(r["z"] - zd) < 1e-4, f"read {r['z']!r}, decoded vertex {zd!r}"
    assert abs(r["z"] - float(src[i, 2])) < 0.001, f"read {r['z']!r}, source vertex {src[i, 2]!r}"
