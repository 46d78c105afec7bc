"""Read-off: exact measurement on meshes (analytic answers), the shared vectors, and the honest error bound."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.readoff import MeshSet, horizontal_error, measure_line, measure_polygon, readoff_error
from readoff_support import cone, grid_mesh, polygon_area, pyramid

VECTORS = Path(__file__).parent / "vectors" / "readoff.json"
REL = 1e-9
FAR = (2_600_000.0, 1_200_000.0)


def close(a: float, b: float, rel: float = REL) -> bool:
    return abs(a - b) <= rel * max(abs(b), 1e-300)


def square(cx: float, cy: float, s: float) -> np.ndarray:
    return np.array([[cx - s, cy - s], [cx + s, cy - s], [cx + s, cy + s], [cx - s, cy + s]])


# --------------------------------------------------------------------------- planes


@pytest.mark.parametrize("origin", [(0.0, 0.0), FAR])
def test_plane_profile_and_volumes(origin: tuple[float, float]) -> None:
    a, b, c = 0.3, -0.7, 12.0
    pos, tri = grid_mesh(13, 100.0, lambda u, v: a * u + b * v + c, origin)
    mesh = MeshSet([(pos, tri)])
    ox, oy = origin
    path = np.array([[ox + 3.1, oy + 7.7], [ox + 91.3, oy + 64.9], [ox + 20.2, oy + 88.8]])
    r = measure_line(mesh, path)
    d = np.diff(path, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    rise = a * d[:, 0] + b * d[:, 1]
    assert close(r["horizontal"], float(seg.sum()))
    assert close(r["covered"], float(seg.sum()))
    assert close(r["surface"], float(np.hypot(seg, rise).sum()))
    assert len(r["runs"]) == 1
    pts = r["runs"][0]
    # every point on the plane, distances increasing; split at every edge crossed: more than the 3 path vertices
    assert len(pts) > 3 * 13
    for p in pts:
        assert abs(p["z"] - (a * (p["x"] - ox) + b * (p["y"] - oy) + c)) < 1e-9
    assert all(q["d"] >= p["d"] for p, q in zip(pts, pts[1:], strict=False))
    # a polygon wholly above and wholly below: area x (height at centroid - level)
    ring = np.array([[ox + 10, oy + 10], [ox + 60, oy + 20], [ox + 30, oy + 70]])
    cx, cy = ring.mean(axis=0) - (ox, oy)
    area = 0.5 * abs(50 * 60 - 20 * 10)
    zc = a * cx + b * cy + c
    for level in (-50.0, 80.0):
        m = measure_polygon(mesh, ring, level)
        assert close(m["area"], area) and close(m["covered"], area)
        assert close(m["above"] - m["below"], area * (zc - level))
        assert min(m["above"], m["below"]) == 0.0
        assert close(m["surfaceArea"], area * math.sqrt(1 + a * a + b * b))


def test_plane_cut_by_the_level() -> None:
    # z = x on [0, 10]^2, level 4: above = 10 * 6^2 / 2, below = 10 * 4^2 / 2
    pos, tri = grid_mesh(7, 10.0, lambda u, v: u)
    m = measure_polygon(MeshSet([(pos, tri)]), square(5, 5, 5), 4.0)
    assert close(m["above"], 180.0) and close(m["below"], 80.0)


# --------------------------------------------------------------------------- pyramids


@pytest.mark.parametrize("level", [0.0, 0.5, 1.3, 1.999])
def test_pyramid_volume_above_level(level: float) -> None:
    h = 2.0
    pos, tri = pyramid(10, 1.0, h)
    m = measure_polygon(MeshSet([(pos, tri)]), square(0, 0, 2), level)
    assert close(m["above"], 4 / 3 * (h - level) * (1 - level / h) ** 2)
    # below the level inside the base: the box up to the level minus the pyramid part under it
    total = 4 / 3 * h
    assert abs(m["below"] - (4 * level - (total - m["above"]))) <= REL * total
    assert close(m["covered"], 4.0) and close(m["area"], 16.0)
    assert close(m["surfaceArea"], 4 * math.hypot(1, h))


def test_pyramid_clipped_by_squares_and_a_concave_polygon() -> None:
    h, s = 2.0, 0.37  # 0.37 is on no grid line: every boundary triangle is clipped
    pos, tri = pyramid(10, 1.0, h)
    mesh = MeshSet([(pos, tri)])
    full = h * (4 * s * s - 8 * s**3 / 3)
    assert close(measure_polygon(mesh, square(0, 0, s), 0.0)["above"], full)
    # an L (the square less its first quadrant), clockwise: three quarters by symmetry
    ell = np.array([[-s, -s], [-s, s], [0, s], [0, 0], [s, 0], [s, -s]])
    m = measure_polygon(mesh, ell, 0.0)
    assert close(m["above"], 0.75 * full) and close(m["area"], 3 * s * s)


def test_pyramid_profile_over_the_apex() -> None:
    h = 2.0
    pos, tri = pyramid(10, 1.0, h)
    r = measure_line(MeshSet([(pos, tri)]), np.array([[-1.5, 0.0], [1.5, 0.0]]))
    assert close(r["horizontal"], 3.0) and close(r["covered"], 2.0)
    assert close(r["surface"], 2 * math.hypot(1.0, h))
    top = max(p["z"] for p in r["runs"][0])
    assert close(top, h)


# --------------------------------------------------------------------------- cones


@pytest.mark.parametrize("level", [0.0, 1.0, 3.2])
def test_cone_fan_volume_and_profile(level: float) -> None:
    sides, radius, h = 24, 3.0, 4.0
    pos, tri = cone(sides, radius, h, FAR)
    mesh = MeshSet([(pos, tri)])
    base = polygon_area(sides, radius)
    m = measure_polygon(mesh, square(FAR[0], FAR[1], 4.0), level)
    assert close(m["covered"], base)
    assert close(m["above"], base * (h - level) * (1 - level / h) ** 2 / 3)
    # through the apex along +x (a rim vertex): two generatrices
    r = measure_line(mesh, np.array([[FAR[0] - 3.5, FAR[1]], [FAR[0] + 3.5, FAR[1]]]))
    assert close(r["covered"], 2 * radius) and close(r["surface"], 2 * math.hypot(radius, h))


def test_gaps_split_the_profile() -> None:
    p1, t1 = grid_mesh(2, 1.0, lambda u, v: u)
    p2, t2 = grid_mesh(2, 1.0, lambda u, v: v, (2.0, 0.0))
    r = measure_line(MeshSet([(p1, t1), (p2, t2)]), np.array([[-0.5, 0.5], [3.5, 0.5]]))
    assert len(r["runs"]) == 2
    assert close(r["covered"], 2.0) and close(r["horizontal"], 4.0)
    assert close(r["runs"][1][0]["d"], 2.5)


# --------------------------------------------------------------------------- shared vectors


def test_vectors_are_what_python_computes() -> None:
    doc = json.loads(VECTORS.read_text())
    for case in doc["meshes"]:
        mesh = MeshSet([(np.array(case["positions"]).reshape(-1, 3), np.array(case["triangles"]).reshape(-1, 3))])
        for line in case["lines"]:
            got = measure_line(mesh, np.array(line["path"], dtype=np.float64))
            assert _same(got, line["result"]), (case["name"], line["path"])
        for poly in case["polygons"]:
            got = measure_polygon(mesh, np.array(poly["ring"], dtype=np.float64), poly["level"])
            assert _same(got, poly["result"]), (case["name"], poly["ring"])
    for b in doc["bounds"]:
        h = horizontal_error(b["extras"])
        assert close(h, b["horizontal"])
        assert _same(readoff_error(b["level"], b["vertical"], h, b["slope"]).to_dict(), b["result"])


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return abs(float(a) - float(b)) <= 1e-9 * max(1.0, abs(float(b)))
