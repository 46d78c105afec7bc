"""The picture metrics on the server renderer's own pictures: the data -> pixel mapping is the
renderer's (its exact contours fall on its lines), and the measures read plausible numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import picture_metrics as pm
from isohypse.render.renderer import Scene, TerrainRenderer, camera_for
from isohypse.render.service import RenderService
from isohypse.render.tileset import TileStore
from isohypse.shading import tiers
from test_render_fixtures import build_tileset, hill

PAPER = (244, 242, 238)
ONLY_TIER_1 = "2:0,a,a,141414,a;3:0,a,a,e01010,a;4:0,a,a,141414,a;5:0,a,a,808080,a"


@pytest.fixture(scope="module")
def hill_tiles(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, np.ndarray]:
    s = hill(65)
    return build_tileset(s, tmp_path_factory.mktemp("hill") / "tileset"), s.vertices, s.faces


def test_exact_contours_fall_on_the_rendered_lines(hill_tiles: tuple[Path, np.ndarray, np.ndarray]) -> None:
    folder, verts, faces = hill_tiles
    with RenderService(workers=1) as svc:
        job = svc.job(folder, 320, 320, f"v1;p:m;q:0;{ONLY_TIER_1}", PAPER)
    scene = Scene(job.tileset, job.view, job.params, job.width, job.height, background=PAPER)
    r = TerrainRenderer(TileStore())
    try:
        img = r.render(scene)
    finally:
        r.close()
    cam, group = camera_for(scene)
    project = pm.pixel_mapping(cam.projection @ cam.view @ group, job.width, job.height)
    t = tiers.resolve_tiers(job.params, job.tileset.meta)[0]
    levels = pm.tier_levels(t["interval"], t["offset"], float(verts[:, 2].min()), float(verts[:, 2].max()),
                            float(job.params["seaLevel"]))
    lines = [project(p) for ls in pm.exact_contours(verts, faces, levels).values() for p in ls]
    strength = pm.ink_strength(img, "#e01010", background=PAPER)
    w = pm.walk(lines, img.shape[:2], visible=None)
    assert w.length > 500
    ends = pm.abrupt_ends(strength, w)
    assert ends.coverage > 0.95, ends  # a wrong mapping (a pixel shift, y up) misses the lines
    width = pm.line_width_across(strength, w)
    assert 1.0 < width < 8.0
    mask = pm.ink_mask(strength)
    assert pm.stray_pixels(mask, lines, distance=width / 2 + 2).count <= 0.01 * mask.sum()
    # the same contours shifted by 6 px do not match: the check above can fail
    shifted = pm.walk([p + np.array([6.0, 0.0, 0.0]) for p in lines], img.shape[:2])
    assert pm.abrupt_ends(strength, shifted).coverage < 0.5
