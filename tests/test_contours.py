"""The contour kernel (``isohypse.contours``): against matplotlib's tricontour, and where levels touch vertices.

matplotlib's ``TriContourGenerator`` uses the same rule for a vertex on the
level (``z >= level`` is above), so its lines are ours point for point, up
to its rounding: it interpolates a vertex on the level from each edge
separately and can return the vertex twice, 1e-10 m apart, or a "line" of
two such points. Lines that are nothing but such repeats and immediate
returns (an edge walked out and back) are degenerate and not counted, and so is
an open line that is another's exact reverse (the two sides of a ridge
exactly on the level, which the kernel draws once); the lengths are
compared raw.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import real_sample, terrain_module
from isohypse.contours import Contours, ContourTooLarge, choose_levels, contour
from isohypse.errors import InvalidParameter

REAL = [
    "albemarle-pamlico-adcirc/fort.14",
    "columbia-river-corie-schism/hgrid.gr3",
    "france-italy-etopo2-netcdf/FR+IT.nc",
    "galveston-bay-adcirc/fort.14",
    "minnesota-lidar-dem-geotiff/dem.tif",
    "mississippi-river-adcirc/ms-riv.grd",
    "pennsylvania-terrain-stl/example.stl",
    "shediac-nb-topobathy-geotiff/TopoBathy.tif",
]


def _clean(q: np.ndarray, tol: float) -> list[np.ndarray]:
    """Points of a polyline without repeats (within ``tol``) and immediate returns."""
    out: list[np.ndarray] = []
    for p in q:
        if out and np.abs(out[-1] - p).max() <= tol:
            continue
        if len(out) >= 2 and np.abs(out[-2] - p).max() <= tol:
            out.pop()
            continue
        out.append(p)
    return out


def _matplotlib(v: np.ndarray, f: np.ndarray, levels: np.ndarray) -> tuple[int, float]:
    """matplotlib's non-degenerate line count and total length at ``levels``."""
    from matplotlib import _tri
    from matplotlib.tri import Triangulation

    x0, y0 = v[:, 0].mean(), v[:, 1].mean()  # small numbers, as matplotlib's own plots use
    gen = _tri.TriContourGenerator(Triangulation(v[:, 0] - x0, v[:, 1] - y0, f).get_cpp_triangulation(),
                                   v[:, 2])
    tol = 1e-9 * float(np.ptp(v[:, :2]))
    lines, length = 0, 0.0
    for level in levels:
        segs, _ = gen.create_contour(float(level))
        seen: set[tuple[float, ...]] = set()
        for q in segs:
            length += float(np.hypot(*np.diff(q, axis=0).T).sum())
            kept = _clean(q, tol)
            if len(kept) < 2:
                continue
            key = tuple(np.round(np.asarray(kept), 6).ravel().tolist())
            back = tuple(np.round(np.asarray(kept[::-1]), 6).ravel().tolist())
            if back in seen:
                continue  # the other side of a ridge exactly on the level: the same line reversed
            seen.add(key)
            lines += 1
    return lines, length


def _check_clean(c: Contours) -> None:
    """No repeated point, no immediate return, rings closed, every line longer than 0."""
    for i in range(len(c)):
        p = c.points(i)
        step = np.diff(p, axis=0)
        assert (np.abs(step).max(axis=1) > 0).all(), "a zero-length step"
        if len(p) >= 3:
            assert not (p[2:] == p[:-2]).all(axis=1).any(), "a line walks back on itself"
        if c.closed[i]:
            assert len(p) >= 4 and (p[0] == p[-1]).all()
        else:
            assert len(p) >= 2


def _levels_for(z: np.ndarray) -> np.ndarray:
    """20..60 round levels over the height range (whole numbers on integer data: ties)."""
    span = float(z.max() - z.min())
    step = 10 ** np.floor(np.log10(span / 20))
    interval = next(step * m for m in (1, 2, 5, 10) if span / (step * m) <= 60)
    return choose_levels(float(z.min()), float(z.max()), interval=interval)


@pytest.mark.parametrize("rel", REAL)
def test_real_samples_match_matplotlib(rel: str) -> None:
    from isohypse.readers import read

    s = read(real_sample(rel))
    levels = _levels_for(s.vertices[:, 2])
    c = contour(s.vertices, s.faces, levels)
    lines, length = _matplotlib(s.vertices, s.faces, levels)
    assert len(c) == lines > 0
    # equal but for the edges matplotlib walks twice (ridges exactly on a level)
    assert c.lengths().sum() == pytest.approx(length, rel=1e-3)
    _check_clean(c)


def test_synthetic_terrain_matches_matplotlib_exactly() -> None:
    v, f = terrain_module().build(120_000, zmin=-60.0, zmax=40.0)
    levels = choose_levels(-60.0, 40.0, interval=1.0, offset=0.5)
    c = contour(v, f, levels)
    lines, length = _matplotlib(v, f, levels)
    assert len(c) == lines > 1000
    assert c.lengths().sum() == pytest.approx(length, rel=1e-9)
    assert c.closed.any() and not c.closed.all()
    _check_clean(c)


def test_one_thread_and_two_give_the_same_lines() -> None:
    v, f = terrain_module().build(60_000, zmin=-60.0, zmax=40.0)
    levels = np.arange(-60.0, 41.0, 1.0)
    a, b = contour(v, f, levels, threads=1), contour(v, f, levels, threads=2)
    for name in ("x", "y", "offsets", "level_index", "closed"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def grid(n: int, fn: object, lo: float = -2.0, hi: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid over [lo, hi]^2 with heights ``fn(x, y)``, two ccw triangles per cell."""
    g = np.linspace(lo, hi, n)
    x, y = (a.ravel() for a in np.meshgrid(g, g, indexing="xy"))
    z = fn(x, y)  # type: ignore[operator]
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    faces = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
    return np.column_stack([x, y, z]), faces


def test_a_line_through_vertices_on_the_level_visits_each_once() -> None:
    v, f = grid(5, lambda x, y: x + y, 0.0, 4.0)  # vertices with x + y = 4 lie on the level
    c = contour(v, f, [4.0])
    assert len(c) == 1 and not c.closed[0]
    p = c.points(0)
    # the vertices (0, 4), (1, 3), ... (4, 0) themselves, once each, and the diagonals' midpoints
    assert len(p) == 9 and np.array_equal(p[::2], [[0, 4], [1, 3], [2, 2], [3, 1], [4, 0]])
    assert np.allclose(p.sum(axis=1), 4.0)
    assert c.lengths()[0] == pytest.approx(4 * np.sqrt(2))
    _check_clean(c)


def test_a_flat_triangle_on_the_level_gets_its_outline_once() -> None:
    # one triangle at height 1 amid lower ground: the ring runs round it, not along its edges twice
    v = np.array([[0, 0, 1], [2, 0, 1], [1, 2, 1],
                  [-2, -2, 0], [4, -2, 0], [1, 5, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [3, 4, 1], [3, 1, 0], [4, 5, 2], [4, 2, 1], [5, 3, 0], [5, 0, 2]])
    c = contour(v, f, [1.0])
    assert len(c) == 1 and c.closed[0]
    assert c.lengths()[0] == pytest.approx(2 + 2 * np.hypot(1, 2))
    _check_clean(c)


def test_a_plateau_on_the_level_between_slopes_gives_its_lower_edge_only() -> None:
    v, f = grid(9, lambda x, y: np.where(np.abs(x) <= 1.0, 0.0, x))
    c = contour(v, f, [0.0])  # flat strip |x| <= 1 at 0, rising to the east, falling to the west
    assert len(c) == 1 and not c.closed[0]
    p = c.points(0)
    assert np.allclose(p[:, 0], -1.0)  # the border towards lower ground
    assert c.lengths()[0] == pytest.approx(4.0)
    _check_clean(c)


def test_a_saddle_on_the_level_gives_one_line_per_lower_sector() -> None:
    v, f = grid(9, lambda x, y: x * y)  # z = 0 on both axes, the saddle vertex at the origin
    c = contour(v, f, [0.0])
    # The origin counts as above, and so do the flat triangles beside it: each lower
    # sector's line runs along the axes and cuts the corner through its one sloping triangle.
    assert len(c) == 2 and not c.closed.any()
    assert c.lengths() == pytest.approx([3.0 + np.sqrt(0.5)] * 2)
    lines, length = _matplotlib(v, f, np.array([0.0]))
    assert lines == 2 and c.lengths().sum() == pytest.approx(length, rel=1e-12)
    for i in range(2):
        p = c.points(i)
        assert (np.abs(p).min(axis=1) == 0).all() and not (p == 0).all(axis=1).any()
    _check_clean(c)
    c = contour(v, f, [0.5, -0.5])  # off the saddle: two hyperbola branches each
    assert len(c) == 4
    lines, length = _matplotlib(v, f, np.array([-0.5, 0.5]))
    assert len(c) == lines and c.lengths().sum() == pytest.approx(length, rel=1e-12)


def test_a_cone_gives_closed_rings_higher_ground_inside_on_the_left() -> None:
    v, f = grid(41, lambda x, y: 3.0 - np.hypot(x, y))
    c = contour(v, f, [1.5, 2.0, 2.5])
    assert len(c) == 3 and c.closed.all()
    for i, r in enumerate((1.5, 1.0, 0.5)):
        p = c.points(i)
        assert (p[0] == p[-1]).all()
        assert np.hypot(*p.T) == pytest.approx(r, abs=0.02)
        area = 0.5 * np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1])
        assert area > 0  # counter-clockwise round the summit: higher ground on the left
    _check_clean(c)


def test_lines_end_on_the_mesh_border() -> None:
    v, f = grid(11, lambda x, y: x + 0.3 * y)
    c = contour(v, f, [-1.0, 0.0, 1.0])
    assert len(c) == 3 and not c.closed.any()
    for i in range(3):
        p = c.points(i)
        assert abs(p[0, 1]) == 2.0 and abs(p[-1, 1]) == 2.0  # from one border to the other
        d = p[-1] - p[0]
        assert d[1] < 0  # higher ground (east) on the left: walking south
    _check_clean(c)


def test_peaks_and_ridges_that_only_touch_the_level_give_nothing() -> None:
    v, f = grid(5, lambda x, y: -np.abs(x) - np.abs(y))  # summit 0 at one vertex
    assert len(contour(v, f, [0.0])) == 0
    # a ridge at 0 from (0, -1) to (0, 1), ending inside the mesh: walked out and back, no length
    v, f = grid(9, lambda x, y: -np.abs(x) - np.maximum(np.abs(y) - 1.0, 0.0))
    assert len(contour(v, f, [0.0])) == 0
    # a ridge at 0 across the whole grid: a band of zero width, drawn once (not once per side)
    v, f = grid(9, lambda x, y: -np.abs(x))
    c = contour(v, f, [0.0])
    assert len(c) == 1 and np.array_equal(c.points(0)[:, 0], np.zeros(9))
    assert c.lengths()[0] == pytest.approx(4.0)
    v, f = grid(9, lambda x, y: -np.abs(x) - np.maximum(np.abs(y) - 1.0, 0.0))
    # just below the ridge: one ring round it
    c = contour(v, f, [-0.25])
    assert len(c) == 1 and c.closed[0]
    flat, ff = grid(4, lambda x, y: 0 * x)
    assert len(contour(flat, ff, [0.0, 1.0, -1.0])) == 0


def test_any_orientation_and_bad_meshes_end() -> None:
    v, f = grid(9, lambda x, y: x * x + y * y)
    ccw = contour(v, f, [1.0])
    mixed = f.copy()
    mixed[::3] = mixed[::3, ::-1]
    c = contour(v, mixed, [1.0])
    assert len(c) == len(ccw) == 1 and c.lengths().sum() == pytest.approx(ccw.lengths().sum())
    # an edge of three triangles and a triangle repeating a vertex: lines end there, nothing loops
    v = np.array([[0, 0, 0], [1, 0, 1], [0, 1, 1], [1, 1, 0], [-1, -1, 1]], dtype=np.float64)
    f = np.array([[0, 1, 2], [1, 3, 2], [2, 4, 1], [0, 0, 1]])
    c = contour(v, f, [0.5])
    assert len(c) >= 1
    _check_clean(c)


def test_levels_and_limits() -> None:
    assert choose_levels(0.2, 3.9, interval=1.0, offset=0.5).tolist() == [0.5, 1.5, 2.5, 3.5]
    assert choose_levels(0, 10, levels=[5, 2, 5]).tolist() == [2.0, 5.0]
    for kw, reason in [({}, "interval or a list"), ({"interval": -1.0}, "positive"),
                       ({"interval": 1e-6}, "at most"), ({"levels": [1.0, float("nan")]}, "finite"),
                       ({"interval": 1e-320}, "cannot count"), ({"interval": 1.0, "offset": 1e300}, "cannot count"),
                       ({"interval": 1.0, "offset": float("inf")}, "finite")]:
        with pytest.raises(InvalidParameter, match=reason):
            choose_levels(0.0, 100.0, **kw)  # type: ignore[arg-type]
    v, f = grid(21, lambda x, y: x)
    with pytest.raises(ContourTooLarge, match="at most 100"):
        contour(v, f, np.linspace(-1.9, 1.9, 40), max_segments=100)
    assert len(contour(v, f, [50.0])) == 0


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "isohypse", "contours", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300, check=False)


def test_cli_writes_rfc7946_lon_lat_and_the_source_frame(tmp_path: Path) -> None:
    src = real_sample("galveston-bay-adcirc/fort.14")  # lon/lat source, projected on reading
    out = tmp_path / "c.geojson"
    r = _cli(str(src), "--interval", "1", "--offset", "0.5", "-o", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection" and "crs" not in doc
    assert len(doc["features"]) > 100 and f"wrote {len(doc['features'])} lines" in r.stdout
    for feat in doc["features"]:
        q = np.asarray(feat["geometry"]["coordinates"])
        assert feat["geometry"]["type"] == "LineString" and len(q) >= 2
        assert (q[:, 0] > -96).all() and (q[:, 0] < -94).all() and (q[:, 1] > 28).all() and (q[:, 1] < 30).all()
        assert (q[:, 2] == feat["properties"]["elevation"]).all()
        assert (np.abs(np.diff(q[:, :2], axis=0)).max(axis=1) > 0).all()
        assert feat["properties"]["closed"] == bool((q[0] == q[-1]).all())
        assert (feat["properties"]["elevation"] - 0.5) % 1.0 == 0
    out2 = tmp_path / "p.json"
    r = _cli(str(src), "--levels", "-2,-1", "--crs", "source", "-o", str(out2), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out2.read_text())
    assert doc["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32615"
    assert {f["properties"]["elevation"] for f in doc["features"]} == {-2.0, -1.0}


def test_cli_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    src = real_sample("pennsylvania-terrain-stl/example.stl")  # no CRS
    bad = [
        ([str(src), "-o", str(tmp_path / "x.geojson")], "give --interval or --levels"),
        ([str(src), "-o", str(tmp_path / "x.txt"), "--interval", "1"], "must be a .geojson"),
        ([str(src), "-o", str(tmp_path / "no" / "x.geojson"), "--interval", "1"], "does not exist"),
        ([str(src), "-o", str(tmp_path / "x.geojson"), "--interval", "0"], "positive"),
        ([str(src), "-o", str(tmp_path / "x.geojson"), "--levels", "1,x"], "--levels must be"),
        ([str(src), "-o", str(tmp_path / "x.geojson"), "--interval", "1", "--crs", "lonlat"], "no known CRS"),
        ([str(tmp_path / "missing.tif"), "-o", str(tmp_path / "x.geojson"), "--interval", "1"], "missing.tif"),
    ]
    for args, reason in bad:
        r = _cli(*args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert reason in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert list(tmp_path.iterdir()) == []
    r = _cli(str(src), "-o", str(tmp_path / "x.geojson"), "--interval", "1", cwd=tmp_path)
    assert r.returncode == 0 and "the source's frame" in r.stdout


def test_cli_reads_a_built_tileset_at_its_leaves(tmp_path: Path) -> None:
    import isohypse
    from service_support import write_asc

    y, x = np.mgrid[0:60, 0:60] / 59
    src = write_asc(tmp_path / "hill.asc", 25 * np.exp(-((x - 0.4) ** 2 + (y - 0.5) ** 2) * 6) - 5, 1000, 2000, 10)
    isohypse.build(src, tmp_path / "hill")
    docs = []
    for name, what in (("s.geojson", src), ("t.geojson", tmp_path / "hill")):
        r = _cli(str(what), "--interval", "2", "-o", str(tmp_path / name), cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        docs.append(json.loads((tmp_path / name).read_text())["features"])
    assert len(docs[0]) == len(docs[1]) > 5

    def per_level(features: list[dict[str, Any]]) -> dict[float, list[float]]:
        out: dict[float, list[float]] = {}
        for f in features:  # lines in level order, within a level in the mesh's triangle order
            q = np.asarray(f["geometry"]["coordinates"])[:, :2]
            out.setdefault(f["properties"]["elevation"], []).append(float(np.hypot(*np.diff(q, axis=0).T).sum()))
        return {k: sorted(v) for k, v in out.items()}

    a, b = per_level(docs[0]), per_level(docs[1])
    assert a.keys() == b.keys()
    for k in a:  # the same lines, moved by the build's quantisation (horizontal steps of up to 5 cm)
        assert b[k] == pytest.approx(a[k], rel=5e-3)
