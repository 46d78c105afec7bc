"""Seam-consistent shading data in the tiles: ``NORMAL`` and ``_SLOPE`` over the whole level.

A plane with a slope break exactly on the quadtree's first split line
(x = 1000 m of a 2 km square, with gentle bumps so that the root cannot
stand in for the leaves) is built three ways: as one tile, as four leaves
with the stored shading data, and as four leaves without it (the tiles of
before, whose readers rebuild normals from each tile alone). Where the
leaves are drawn, the tiled picture must shade as the one-tile picture does;
without the stored data it steps along the seams.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from isohypse.build import build
from isohypse.render.glb import read_glb
from isohypse.render.normals import max_incident_slope, smooth_normals
from isohypse.render.renderer import Scene, TerrainRenderer
from isohypse.render.tileset import Tileset, TileStore
from isohypse.shading import params as shading_params
from isohypse.shading.viewstate import decode_view_state
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions
from isohypse.tiling.quantise import make_grid
from picture_metrics import seam_jump
from test_build_tileset import node_js

ORIGIN = (780000.0, 3260000.0)
SIZE = 2000.0
GRAY_LUT = "l:classic,s," + ",".join(["b0b0b0"] * 20)
# Centred on the seams' crossing, close enough that the leaves are drawn.
SEAM_VIEW = f"v1;p:m;t:{ORIGIN[0] + SIZE / 2},{ORIGIN[1] + SIZE / 2},0;d:100;c:0;{GRAY_LUT}"
PX = 400


def slope_break_plane(n: int = 64, slope: float = 0.3) -> Surface:
    """Flat west of x = SIZE / 2, rising at ``slope`` east of it, with 2 m bumps everywhere."""
    xs = np.linspace(0.0, SIZE, n + 1)
    X, Y = np.meshgrid(xs, xs)
    Z = np.where(X > SIZE / 2, slope * (X - SIZE / 2), 0.0) + 2.0 * np.sin(X / 61.0) * np.sin(Y / 47.0)
    v = np.c_[X.ravel() + ORIGIN[0], Y.ravel() + ORIGIN[1], Z.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return Surface(vertices=v, faces=f.astype(np.int64), name="slope-break").validate()


@pytest.fixture(scope="module")
def plane() -> Surface:
    return slope_break_plane()


@pytest.fixture(scope="module")
def builds(plane: Surface, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("seams")
    ways = {
        "one": TilingOptions(tile_triangles=1 << 20),
        "tiled": TilingOptions(tile_triangles=2048),
        "tiled_old": TilingOptions(tile_triangles=2048, vertex_shading=False),
    }
    out = {}
    for name, opts in ways.items():
        build(plane, root / name, options=opts)
        out[name] = root / name
    return out


@pytest.fixture(scope="module")
def renders(builds: dict[str, Path]) -> dict[str, npt.NDArray[np.int64]]:
    r = TerrainRenderer(TileStore())
    out = {}
    try:
        for name, folder in builds.items():
            ts = Tileset(folder)
            defaults = {"view": shading_params.default_view(ts.meta), "params": shading_params.default_params(ts.meta)}
            st = decode_view_state(SEAM_VIEW, defaults)
            img = r.render(Scene(ts, st["view"], st["params"], PX, PX, (255, 255, 255)))
            out[name] = img[..., :3].astype(np.int64).mean(axis=2)
            out[f"{name}:levels"] = np.array(r.last.levels)
    finally:
        r.close()
    return out


def leaves(folder: Path) -> list[Path]:
    depth = max(int(p.name) for p in (folder / "tiles").iterdir())
    return sorted((folder / "tiles" / str(depth)).glob("*.glb"))


def test_leaves_store_normal_and_slope_and_old_builds_do_not(builds: dict[str, Path]) -> None:
    for p in leaves(builds["tiled"]):
        g = read_glb(p.read_bytes())
        assert g.normal is not None and g.slope is not None
        assert g.extras["slopeAngle"] == [math.pi / 2, 0.0]
    for p in leaves(builds["tiled_old"]):
        g = read_glb(p.read_bytes())
        assert g.normal is None and g.slope is None and "slopeAngle" not in g.extras


def test_seam_vertices_decode_alike_in_every_tile(builds: dict[str, Path], plane: Surface) -> None:
    """Every vertex on a border: bit-equal stored values, equal decoded normal and slope in all its tiles,
    and these are the whole mesh's (not one tile's) to the precision of the encoding."""
    seen: dict[tuple[float, float], list[tuple[bytes, bytes, np.ndarray, float]]] = {}
    for p in leaves(builds["tiled"]):
        g = read_glb(p.read_bytes())
        assert g.normal is not None and g.slope is not None
        pos = g.positions_local()
        n = g.stored_normals()
        s = g.stored_slopes()
        assert n is not None and s is not None
        for i in range(len(pos)):
            key = (round(float(pos[i, 0]), 4), round(float(pos[i, 1]), 4))
            seen.setdefault(key, []).append((g.normal.values[i].tobytes(), g.slope.values[i].tobytes(), n[i], float(s[i])))
    shared = {k: v for k, v in seen.items() if len(v) > 1}
    # the two seams of a 64 x 64 grid: 65 + 65 - 1 vertices
    assert len(shared) == 129, len(shared)
    for k, copies in shared.items():
        assert len({c[0] for c in copies}) == 1, f"NORMAL differs at {k}"
        assert len({c[1] for c in copies}) == 1, f"_SLOPE differs at {k}"
        assert all(np.array_equal(c[2], copies[0][2]) and c[3] == copies[0][3] for c in copies)

    # against the whole mesh on the decoded grid positions, in float64
    grid = make_grid(plane.vertices, TilingOptions().horizontal_step, TilingOptions().vertical_step)
    dec = grid.local(grid.quantise(plane.vertices))
    true_n = smooth_normals(dec, plane.faces).astype(np.float64)
    true_s = max_incident_slope(dec, plane.faces).astype(np.float64)
    index = {(round(float(x), 4), round(float(y), 4)): i for i, (x, y) in enumerate(dec[:, :2])}
    worst_deg = worst_rel = 0.0
    for k, copies in shared.items():
        i = index[k]
        cos = float(np.clip(np.dot(copies[0][2], true_n[i]), -1.0, 1.0))
        worst_deg = max(worst_deg, math.degrees(math.acos(cos)))
        worst_rel = max(worst_rel, abs(copies[0][3] - true_s[i]) / max(true_s[i], 1e-3))
    assert worst_deg < 0.05, worst_deg
    assert worst_rel < 1e-3, worst_rel


def test_npm_meshopt_decoder_reads_the_same_normals(builds: dict[str, Path], tmp_path: Path) -> None:
    """The browser's decoder (npm meshoptimizer, OCTAHEDRAL filter) gives the bytes the server reads."""
    glbs = leaves(builds["tiled"])
    decoded = node_js("decode_glb.mjs", str(tmp_path), *map(str, glbs))
    for path, t in zip(glbs, decoded, strict=True):
        g = read_glb(path.read_bytes())
        assert g.normal is not None and g.slope is not None
        gl = t["json"]
        attrs = gl["meshes"][0]["primitives"][0]["attributes"]
        for name, ours, dtype in (("NORMAL", g.normal.values, "<i2"), ("_SLOPE", g.slope.values, "<u2")):
            acc = gl["accessors"][attrs[name]]
            bv = gl["bufferViews"][acc["bufferView"]]
            raw = np.frombuffer(Path(t["views"][acc["bufferView"]]).read_bytes(), dtype=np.uint8)
            rows = raw.reshape(acc["count"], bv["byteStride"])[:, : ours.shape[1] * 2]
            assert np.array_equal(rows.copy().view(dtype).reshape(ours.shape), ours), name


def test_tiles_with_normals_pass_gltf_validator(builds: dict[str, Path]) -> None:
    glbs = sorted(builds["tiled"].glob("tiles/*/*.glb"))
    report = node_js("validate_glb.mjs", *map(str, glbs))
    bad = {p: r for p, r in report.items() if r["errors"] or r["warnings"]}
    assert not bad, json.dumps(bad)[:2000]


def test_tiled_picture_shades_as_one_tile(renders: dict[str, npt.NDArray[Any]]) -> None:
    """Leaves drawn; with stored normals the picture is the one-tile picture, without them it steps at the seams."""
    assert set(renders["tiled:levels"].tolist()) == {1}
    assert set(renders["one:levels"].tolist()) == {0}
    new = np.abs(renders["tiled"] - renders["one"])
    old = np.abs(renders["tiled_old"] - renders["one"])
    assert new.max() <= 2.0, new.max()
    # the old tiles differ along the seams, by several grey levels
    assert old.max() >= 8.0, old.max()
    # measured across each seam (picture_metrics.seam_jump), against the same lines of the one-tile picture
    c = PX / 2
    seams = {"x": ((c, 20.0), (c, PX - 20.0)), "y": ((20.0, c), (PX - 20.0, c))}
    for p0, p1 in seams.values():
        one, new_j, old_j = (seam_jump(renders[k], p0, p1) for k in ("one", "tiled", "tiled_old"))
        assert abs(new_j.mean - one.mean) <= 0.25 and new_j.max <= one.max + 1.0, (new_j, one)
        assert old_j.mean >= one.mean + 0.5, (old_j, one)
    # the break itself: the old tiles step by 22 grey levels on average there
    assert seam_jump(renders["tiled_old"], *seams["x"]).mean >= 10.0


def test_steep_ground_normals_keep_their_angle(tmp_path: Path) -> None:
    """The stored normal lives in the squeezed space of the quantised positions (horizontal step
    / vertical step = 35): on cliffs up to 10:1 the decoded normal stays within 0.1 degree."""
    n = 24
    xs = np.linspace(0.0, 240.0, n + 1)
    X, Y = np.meshgrid(xs, xs)
    Z = 10.0 * np.clip(X - 100.0, 0.0, 40.0) + 3.0 * np.sin(Y / 13.0) + 0.5 * X
    v = np.c_[X.ravel() + ORIGIN[0], Y.ravel() + ORIGIN[1], Z.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    s = Surface(vertices=v, faces=np.r_[np.c_[a, b, c], np.c_[a, c, d]].astype(np.int64), name="cliff").validate()
    build(s, tmp_path / "cliff")
    g = read_glb(next((tmp_path / "cliff" / "tiles" / "0").glob("*.glb")).read_bytes())
    pos = g.positions_local()
    true_n = smooth_normals(pos, g.indices).astype(np.float64)  # one tile: the whole mesh
    true_s = max_incident_slope(pos, g.indices).astype(np.float64)
    stored_n, stored_s = g.stored_normals(), g.stored_slopes()
    assert stored_n is not None and stored_s is not None
    assert true_s.max() > 9.0
    cos = np.clip(np.einsum("ij,ij->i", stored_n.astype(np.float64), true_n), -1.0, 1.0)
    assert math.degrees(float(np.arccos(cos).max())) < 0.1
    assert float((np.abs(stored_s - true_s) / np.maximum(true_s, 1e-3)).max()) < 2e-3


def test_eight_bit_normals_take_four_bytes_and_still_decode(plane: Surface, tmp_path: Path) -> None:
    """``normal_bits=8``: signed byte NORMAL in 4-byte elements, valid, within a few degrees."""
    build(plane, tmp_path / "b8", options=TilingOptions(tile_triangles=1 << 20, normal_bits=8))
    glb = next((tmp_path / "b8" / "tiles" / "0").glob("*.glb"))
    g = read_glb(glb.read_bytes())
    assert g.normal is not None and g.normal.values.dtype == np.int8
    n = g.stored_normals()
    assert n is not None
    true_n = smooth_normals(g.positions_local(), g.indices).astype(np.float64)
    worst = math.degrees(float(np.arccos(np.clip(np.einsum("ij,ij->i", n.astype(np.float64), true_n), -1, 1)).max()))
    assert 0.05 < worst < 5.0, worst  # coarser than 16 bits, and still the same normals
    report = node_js("validate_glb.mjs", str(glb))
    assert all(r["errors"] == 0 and r["warnings"] == 0 for r in report.values()), report


@pytest.mark.parametrize("every_vertex", [True, False])
@pytest.mark.parametrize("dtype", [np.int32, np.int64])
def test_level_shading_is_the_renderers_functions_to_the_bit(every_vertex: bool, dtype: type) -> None:
    """The build's low-memory pass stores exactly what smooth_normals / max_incident_slope give.

    A jittered Delaunay mesh with folded triangles (reversed), degenerate
    ones (a repeated corner), vertical ones (coincident x, y) and, for a
    coarse level, only a third of the faces (its own vertices compacted).
    """
    from scipy.spatial import Delaunay

    from isohypse.tiling import meshopt
    from isohypse.tiling.shading import attribute_normals, encode_slopes, level_shading
    from isohypse.tiling.simplify import compact

    rng = np.random.default_rng(7)
    xy = rng.random((30000, 2)) * 1000.0
    z = rng.random(30000) * 50.0
    faces = Delaunay(xy).simplices.astype(np.int64)
    fold = rng.choice(len(faces), len(faces) // 50, replace=False)
    faces[fold] = faces[fold][:, ::-1]
    faces = np.vstack([faces, np.c_[faces[:100, 0], faces[:100, 0], faces[:100, 1]]])
    step = np.array([0.01, 0.01, 0.001])
    decoded = np.rint(np.c_[xy, z] / step) * step
    decoded[:300, :2] = decoded[300:600, :2]
    if not every_vertex:
        faces = faces[: len(faces) // 3]
    for bits in (8, 16):
        got = level_shading(decoded, faces.astype(dtype), step, bits, every_vertex=every_vertex)
        ids, local, pos = None, faces, decoded
        if not every_vertex:
            ids, local = compact(faces)
            pos = decoded[ids]
        rows = meshopt.encode_filter_oct(attribute_normals(smooth_normals(pos, local), step), bits)
        slope = encode_slopes(max_incident_slope(pos, local))
        assert (got.ids is None) == every_vertex
        if ids is not None:
            assert np.array_equal(got.ids, ids)
        assert np.array_equal(got.normal, rows)
        assert np.array_equal(got.slope, slope)
