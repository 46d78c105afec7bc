"""Tile borders in the viewer: the stored level normals reach the shader, equal on both sides.

The slope-break plane of ``tests/test_tiling_shading.py`` (a crease on the
quadtree's first split line) is built with the stored shading data, without
it (the tiles of before) and as one tile. Zoomed onto the crossing of the
borders, the viewer's ``a_normal`` and ``a_slope`` of a vertex must be the
same in every leaf that holds it, and the hill-shaded picture must be the
one-tile picture; without the stored data the normals differ at the borders
and the picture steps there.
"""

from __future__ import annotations

import numpy as np
import pytest

from picture_metrics import seam_jump
from test_tiling_shading import ORIGIN, SIZE, slope_break_plane

pytestmark = pytest.mark.browser

GRAY = ["#b0b0b0"] * 20

COLLECT = """() => {
  const v = window.isohypseViewer;
  v.tiles.group.updateMatrixWorld(true);
  const out = [];
  v.tiles.group.traverse((o) => {
    if (!o.isMesh || !o.visible || !o.geometry.getAttribute("a_normal")) return;
    const g = o.geometry, p = g.getAttribute("position"), n = g.getAttribute("a_normal"), s = g.getAttribute("a_slope");
    const e = o.matrixWorld.elements;
    for (let i = 0; i < p.count; i++) {
      const x = p.getX(i), y = p.getY(i), z = p.getZ(i);
      out.push([o.userData.isohypse.level, o.userData.isohypse.x, o.userData.isohypse.y,
                e[0] * x + e[4] * y + e[8] * z + e[12], e[1] * x + e[5] * y + e[9] * z + e[13],
                n.getX(i), n.getY(i), n.getZ(i), s ? s.getX(i) : null]);
    }
  });
  return out;
}"""


def _opts(**kw):
    from isohypse.tiling import TilingOptions

    return TilingOptions(**kw)


@pytest.fixture(scope="module")
def planes(tileset) -> dict[str, str]:
    return {
        "tiled": tileset("seam-tiled", slope_break_plane, options=_opts(tile_triangles=2048)),
        "tiled_old": tileset("seam-old", slope_break_plane, options=_opts(tile_triangles=2048, vertex_shading=False)),
        "one": tileset("seam-one", slope_break_plane, options=_opts(tile_triangles=1 << 20)),
    }


def _look(viewer, dataset: str) -> tuple[np.ndarray, np.ndarray]:
    viewer.open(f"/view/{dataset}")
    viewer.js("""() => { for (const s of ['#north', '#scalebar', '#readout']) {
        const e = document.querySelector(s); if (e) e.style.visibility = 'hidden'; } }""")
    viewer.set_params({"contours": False, "lut": {"colors": GRAY, "stepped": True}})
    viewer.set_view({"projection": "map", "target": [ORIGIN[0] + SIZE / 2, ORIGIN[1] + SIZE / 2, 0.0], "distance": 100.0})
    return np.asarray(viewer.js(COLLECT), dtype=np.float64), viewer.canvas_image()


def _shared(rows: np.ndarray) -> dict[tuple[float, float], np.ndarray]:
    """Vertices drawn in more than one leaf tile: world (x, y) -> their rows."""
    leaf = rows[rows[:, 0] == rows[:, 0].max()]
    groups: dict[tuple[float, float], list[np.ndarray]] = {}
    for r in leaf:
        groups.setdefault((round(r[3], 3), round(r[4], 3)), []).append(r)
    return {k: np.array(v) for k, v in groups.items() if len({(int(a[1]), int(a[2])) for a in v}) > 1}


def test_border_normals_are_equal_in_every_tile(viewer, planes):
    rows, _ = _look(viewer, planes["tiled"])
    assert rows[:, 0].max() == 1, "the leaves are drawn"
    shared = _shared(rows)
    assert len(shared) >= 100, len(shared)
    for k, r in shared.items():
        assert np.array_equal(r[:, 5:9], np.repeat(r[:1, 5:9], len(r), axis=0)), f"a_normal/a_slope differ at {k}"

    old, _ = _look(viewer, planes["tiled_old"])
    shared_old = _shared(old)
    differ = sum(1 for r in shared_old.values() if np.abs(r[:, 5:8] - r[:1, 5:8]).max() > 0.05)
    # rebuilt from each tile alone: the crease's side is missing on every border vertex of the break
    assert differ >= 60, differ
    assert np.isfinite(old[:, 8]).all(), "a_slope rebuilt from the tile where none is stored"


def test_tiled_picture_shades_as_one_tile(viewer, planes):
    _, one = _look(viewer, planes["one"])
    _, new = _look(viewer, planes["tiled"])
    _, old = _look(viewer, planes["tiled_old"])
    g = [img.astype(np.float64).mean(axis=2) for img in (one, new, old)]
    assert np.abs(g[1] - g[0]).max() <= 3.0, np.abs(g[1] - g[0]).max()
    assert np.abs(g[2] - g[0]).max() >= 8.0, np.abs(g[2] - g[0]).max()
    # across the slope break's border (the canvas's centre column)
    h, w = g[0].shape
    p0, p1 = (w / 2, 20.0), (w / 2, h - 20.0)
    j_one, j_new, j_old = (seam_jump(x, p0, p1) for x in g)
    assert abs(j_new.mean - j_one.mean) <= 0.5, (j_new, j_one)
    assert j_old.mean >= j_one.mean + 5.0, (j_old, j_one)
