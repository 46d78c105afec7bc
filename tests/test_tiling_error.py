"""Vertical error measurement against brute force."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from isohypse.tiling.error import vertical_error


def brute(v: np.ndarray, f: np.ndarray, pts: np.ndarray) -> float:
    tri = v[f]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    worst = 0.0
    for p in pts:
        l1 = ((p[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (p[1] - a[:, 1])) / det
        l2 = ((b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (p[0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        j = int(np.argmax(np.minimum(np.minimum(l1, l2), 1 - l1 - l2)))
        z = a[j, 2] + l1[j] * (b[j, 2] - a[j, 2]) + l2[j] * (c[j, 2] - a[j, 2])
        worst = max(worst, abs(z - p[2]))
    return worst


def test_points_on_the_surface_have_zero_error() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (200, 2))
    v = np.column_stack([xy, 0.3 * xy[:, 0] - 0.1 * xy[:, 1] + 5])
    f = Delaunay(xy).simplices
    q = rng.uniform(10, 90, (500, 2))
    pts = np.column_stack([q, 0.3 * q[:, 0] - 0.1 * q[:, 1] + 5])
    assert vertical_error(v, f, pts) < 1e-9


def test_matches_brute_force_on_a_rough_surface() -> None:
    rng = np.random.default_rng(1)
    xy = np.vstack([rng.uniform(0, 1000, (300, 2)), [[0, 0], [1000, 0], [0, 1000], [1000, 1000]]])
    v = np.column_stack([xy, rng.normal(0, 3, len(xy))])
    f = Delaunay(xy).simplices
    q = rng.uniform(0, 1000, (3000, 2))
    pts = np.column_stack([q, rng.normal(0, 3, len(q))])
    got = vertical_error(v, f, pts)
    assert got > 1.0 and abs(got - brute(v, f, pts)) < 1e-9
    # One point far off the surface sets the maximum.
    pts[17, 2] += 100.0
    assert abs(vertical_error(v, f, pts) - brute(v, f, pts)) < 1e-9
    assert vertical_error(v, f, pts) > 90.0


def test_degenerate_triangles_and_points_outside_are_handled() -> None:
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [1, 1, 4.0]])
    f = np.array([[0, 1, 2], [0, 1, 3], [1, 4, 2]])  # [0, 1, 3] has no area
    inside = np.array([[0.25, 0.25, 1.0]])
    assert abs(vertical_error(v, f, inside) - 1.0) < 1e-12
    just_outside = np.array([[-1e-7, 0.5, 0.5]])
    assert abs(vertical_error(v, f, just_outside) - 0.5) < 1e-6
    # Bilinear bump over the second triangle: z = 4 at (1, 1).
    p = np.array([[0.75, 0.75, 0.0]])
    assert abs(vertical_error(v, f, p) - 2.0) < 1e-9
