"""The contact-sheet bench's own geometry: where it zooms, that the zoom keeps that spot in place,
and that a tier's measured levels leave out those a coarser tier draws over."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import picture_metrics as pm
from isohypse.render.camera import CameraView, build_camera
from isohypse.render.renderer import group_matrix

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import bench_pictures as bp  # noqa: E402


def grid(n: int = 41, size: float = 1000.0) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(n * n)]), faces


def test_the_zoom_goes_to_the_steepest_spot() -> None:
    v, f = grid()
    # gentle ramp everywhere, a steep ridge around (750, 250)
    v[:, 2] = 0.01 * v[:, 0] + 80 * np.exp(-((v[:, 0] - 750) ** 2 + (v[:, 1] - 250) ** 2) / 60.0**2)
    p = bp.interesting_point(v, f)
    assert np.hypot(p[0] - 750, p[1] - 250) < 120
    assert p[2] == v[np.argmin(np.hypot(v[:, 0] - p[0], v[:, 1] - p[1])), 2]


def test_zooming_keeps_the_spot_where_it_was_on_the_screen() -> None:
    default = {"projection": "map", "target": [500.0, 500.0, 0.0], "distance": 1300.0, "heading": 0.0, "tilt": 0.0}
    spot = np.array([800.0, 300.0, 0.0])
    seen = []
    for zoom in (1, 4, 64):
        v = bp.zoomed_view(default, spot, zoom, "map")
        cam = build_camera(CameraView(tuple(v["target"]), v["distance"]), 400, 400, (0.0, 0.0, 0.0), 1000.0,
                           (0.0, 1.0), 1.0)
        project = pm.pixel_mapping(cam.projection @ cam.view @ group_matrix((0.0, 0.0, 0.0), 1.0), 400, 400)
        seen.append(project(spot[None, :])[0, :2])
        assert v["distance"] == 1300.0 / zoom
    np.testing.assert_allclose(seen[1], seen[0], atol=1e-6)
    np.testing.assert_allclose(seen[2], seen[0], atol=1e-6)
    assert bp.zoomed_view(default, spot, 4, "3d")["tilt"] == bp.TILT


def test_levels_under_a_coarser_tier_are_not_measured_twice() -> None:
    v, f = grid(21, 100.0)
    v[:, 2] = v[:, 0] + 5  # a ramp 5..105 m
    built = bp.Built("ramp", Path("ramp"), Path("ramp"), v, f.astype(np.int64), 0.0, True)
    resolved = [
        {"enabled": True, "interval": 50.0, "offset": 0.0},
        {"enabled": True, "interval": 10.0, "offset": 0.0},
        {"enabled": False, "interval": 1.0, "offset": 0.0},
    ]
    lines = bp.tier_lines(built, f, resolved, 0.0, lambda p: p)
    xs = {i: sorted({round(float(p[0, 0])) + 5 for p in ls}) for i, ls in lines.items()}  # the level at x
    assert xs[0] == [50, 100]
    assert xs[1] == [10, 20, 30, 40, 60, 70, 80, 90]
    assert 2 not in lines
