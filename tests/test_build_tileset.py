"""End-to-end checks of a built tileset, by decoding what was written.

A small synthetic terrain (the benchmark generator, 20 km square at
780000, 3260000 so that float32 traps would show) is built once with small
tiles, so that several levels and both position encodings (16-bit and exp
float) appear. Then: glTF-Validator on every GLB, every tile decoded by the
npm meshopt decoder, leaf precision against the source, seams between tiles
of mixed levels, honest geometric errors, node extras, tileset metadata.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import terrain_module
from isohypse.build import build
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions

REPO = Path(__file__).resolve().parents[1]

ORIGIN = (780000.0, 3260000.0)
TILE = 1000  # triangles per tile: 20k triangles give 4 levels


def terrain(triangles: int, size: float = 20000.0, seed: int = 7) -> Surface:
    """The benchmark generator's terrain as a Surface, in memory."""
    mod = terrain_module()
    pts, faces = mod.build(triangles, size, -60.0, 40.0, ORIGIN, 0.35, 3.2, seed)
    return Surface(pts.astype(np.float64), faces.astype(np.int64), name="terrain").validate()


def node_js(script: str, *args: str) -> Any:
    if shutil.which("node") is None or not (REPO / "node_modules" / "gltf-validator").is_dir():
        pytest.fail("node and the npm packages are needed: run scripts/setup.sh")
    res = subprocess.run(
        ["node", str(REPO / "tests" / "js" / script), *args],
        capture_output=True, text=True, cwd=REPO, timeout=240, check=False,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout)


COMPONENT = {5123: np.uint16, 5125: np.uint32, 5126: np.float32}
NCOMP = {"SCALAR": 1, "VEC3": 3}


def accessor(tile: dict[str, Any], index: int) -> np.ndarray:
    """Values of an accessor from the decoded bufferView bytes, as stored."""
    gl = tile["json"]
    acc = gl["accessors"][index]
    bv = gl["bufferViews"][acc["bufferView"]]
    raw = Path(tile["views"][acc["bufferView"]]).read_bytes()
    dtype = COMPONENT[acc["componentType"]]
    n = NCOMP[acc["type"]]
    stride = bv.get("byteStride", np.dtype(dtype).itemsize * n)
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(acc["count"], stride)
    width = np.dtype(dtype).itemsize * n
    return rows[:, :width].copy().view(dtype).reshape(acc["count"], n)


def decoded_tile(tile: dict[str, Any], backmap: Any = None) -> dict[str, Any]:
    """Positions in the tileset-local frame (float64, z up), faces, fields.

    A georeferenced tile (``_H`` stored) is mapped to the projected frame by
    ``backmap`` (``isohypse.render.tileset.BackMap``) with elevation from ``_H``.
    """
    gl = tile["json"]
    prim = gl["meshes"][0]["primitives"][0]
    pos_acc = gl["accessors"][prim["attributes"]["POSITION"]]
    a = accessor(tile, prim["attributes"]["POSITION"]).astype(np.float64)
    if pos_acc.get("normalized"):
        a /= 65535.0
    node = gl["nodes"][0]
    t = np.array(node["translation"])
    s = np.array(node["scale"])
    g = t + s * a
    xyz = np.column_stack([g[:, 0], -g[:, 2], g[:, 1]])
    faces = accessor(tile, prim["indices"]).astype(np.int64).reshape(-1, 3)
    ex = node["extras"]["isohypse"]
    if "_H" in prim["attributes"]:
        h_acc = gl["accessors"][prim["attributes"]["_H"]]
        hq = accessor(tile, prim["attributes"]["_H"]).astype(np.float64)[:, 0]
        if h_acc.get("normalized"):
            hq /= 65535.0
        xyz = np.column_stack([backmap.apply(xyz), ex["hScale"] * hq + ex["hOffset"]])
        a = np.column_stack([a[:, 0], hq, a[:, 2]])
    fields = []
    for i, (fa, fb) in enumerate(ex["fields"]):
        acc = gl["accessors"][prim["attributes"][f"_F{i}"]]
        raw = accessor(tile, prim["attributes"][f"_F{i}"]).astype(np.float64)[:, 0]
        if acc.get("normalized"):
            raw /= 65535.0
        fields.append(fa * raw + fb)
    return {"xyz": xyz, "faces": faces, "extras": ex, "attr_y": a[:, 1], "fields": fields, "json": gl}


@pytest.fixture(scope="module")
def surface() -> Surface:
    s = terrain(20000)
    rng = np.random.default_rng(3)
    s.fields["salinity"] = 30.0 + rng.normal(0.0, 2.0, s.n_vertices)
    return s


@pytest.fixture(scope="module")
def built(surface: Surface, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("build") / "tileset"
    calls: list[tuple[float, str]] = []
    summary = build(
        surface, out, sea_level=1.5, options=TilingOptions(tile_triangles=TILE),
        progress=lambda f, s: calls.append((f, s)),
    )
    doc = json.loads((out / "tileset.json").read_text())
    glbs = sorted(out.glob("tiles/*/*.glb"))
    dec_dir = tmp_path_factory.mktemp("decoded")
    raw = node_js("decode_glb.mjs", str(dec_dir), *map(str, glbs))
    tiles = {}
    for t in raw:
        p = Path(t["path"])
        tiles[(int(p.parent.name), p.stem)] = decoded_tile(t)
    return {"out": out, "summary": summary, "doc": doc, "glbs": glbs, "tiles": tiles, "progress": calls}


def walk(node: dict[str, Any], depth: int = 0) -> list[tuple[int, dict[str, Any]]]:
    found = [(depth, node)]
    for c in node.get("children", []):
        found += walk(c, depth + 1)
    return found


def test_tileset_shape_and_metadata(built: dict[str, Any], surface: Surface) -> None:
    doc, summary = built["doc"], built["summary"]
    assert doc["asset"]["version"] == "1.1"
    root = doc["root"]
    assert root["transform"][12:15] == [np.floor(surface.vertices[:, 0].min()), np.floor(surface.vertices[:, 1].min()), 0.0]
    nodes = walk(root)
    assert summary.levels >= 3 and len(nodes) == summary.tiles == len(built["glbs"])
    assert {n["refine"] for _, n in nodes} == {"REPLACE"}
    for depth, n in nodes:
        uri = n["content"]["uri"]
        assert uri.startswith(f"tiles/{depth}/") and (built["out"] / uri).is_file()
        assert len(n["boundingVolume"]["box"]) == 12
        for c in n.get("children", []):
            assert c["geometricError"] <= n["geometricError"]
    leaves = [n for d, n in nodes if d == summary.levels - 1]
    assert sum(built["tiles"][(summary.levels - 1, Path(n["content"]["uri"]).stem)]["faces"].shape[0] for n in leaves) == surface.n_faces
    root_tris = built["tiles"][(0, "0_0")]["faces"].shape[0]
    assert root_tris <= TILE * 1.25
    ex = doc["asset"]["extras"]["isohypse"]
    z = surface.vertices[:, 2]
    assert ex["origin"] == root["transform"][12:15]
    assert ex["elevation"] == {"min": z.min(), "max": z.max()}
    assert ex["seaLevel"] == 1.5
    assert ex["baseInterval"] == 10.0 ** np.floor(np.log10(z.max() - z.min()))
    assert sum(ex["histogram"]["counts"]) == surface.n_vertices
    assert len(ex["histogram"]["edges"]) == len(ex["histogram"]["counts"]) + 1
    assert [f["name"] for f in ex["fields"]] == ["salinity"]
    assert ex["levels"] == summary.levels and ex["leafTriangles"] == surface.n_faces
    assert ex["summary"]["tiles"] == summary.tiles
    assert ex["bounds"][0] == list(surface.vertices.min(axis=0))


def test_every_glb_passes_gltf_validator(built: dict[str, Any]) -> None:
    report = node_js("validate_glb.mjs", *map(str, built["glbs"]))
    assert len(report) == len(built["glbs"])
    bad = {p: r for p, r in report.items() if r["errors"] or r["warnings"]}
    assert not bad, json.dumps(bad)[:2000]


def test_both_position_encodings_occur(built: dict[str, Any]) -> None:
    kinds = Counter(t["json"]["accessors"][0]["componentType"] for t in built["tiles"].values())
    # 20 km root spans more than 16 bits of 7 cm steps; 2.5 km leaves do not.
    assert kinds[5126] >= 1 and kinds[5123] >= 1, kinds
    assert built["summary"].tiles_float_positions == kinds[5126]


def test_leaf_vertices_within_1mm_vertical_5cm_horizontal(built: dict[str, Any], surface: Surface) -> None:
    depth = built["summary"].levels - 1
    origin = np.array(built["doc"]["root"]["transform"][12:15])
    src = surface.vertices - origin
    tree = cKDTree(src[:, :2])
    seen = np.zeros(surface.n_vertices, dtype=bool)
    worst_v = worst_h = 0.0
    for (level, _), t in built["tiles"].items():
        if level != depth:
            continue
        d, i = tree.query(t["xyz"][:, :2])
        worst_h = max(worst_h, float(d.max()))
        worst_v = max(worst_v, float(np.abs(t["xyz"][:, 2] - src[i, 2]).max()))
        seen[i] = True
    assert seen.all(), "every source vertex is in some leaf"
    assert worst_v <= 0.001, worst_v
    assert worst_h <= 0.05, worst_h
    assert built["summary"].max_leaf_error_m <= 0.001
    assert abs(built["summary"].max_leaf_error_m - worst_v) < 1e-6


def test_extras_give_elevation_in_float64(built: dict[str, Any]) -> None:
    for t in built["tiles"].values():
        ex = t["extras"]
        z = ex["hScale"] * t["attr_y"] + ex["hOffset"]
        assert np.abs(z - t["xyz"][:, 2]).max() < 1e-9
        assert set(ex) == {"level", "x", "y", "geometricError", "hScale", "hOffset", "fields", "slopeAngle"}
        assert all(s > 0 for s in t["json"]["nodes"][0]["scale"])


def test_fields_decode_to_source_values(built: dict[str, Any], surface: Surface) -> None:
    origin = np.array(built["doc"]["root"]["transform"][12:15])
    tree = cKDTree((surface.vertices - origin)[:, :2])
    sal = surface.fields["salinity"]
    tol = (sal.max() - sal.min()) / 65535.0
    for t in built["tiles"].values():
        _, i = tree.query(t["xyz"][:, :2])
        assert np.abs(t["fields"][0] - sal[i]).max() <= tol


def boundary_edges(xyz: np.ndarray, faces: np.ndarray) -> Counter[tuple[tuple[float, ...], tuple[float, ...]]]:
    """Edges used by one triangle only, as unordered pairs of exact positions."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    out: Counter[tuple[tuple[float, ...], tuple[float, ...]]] = Counter()
    for a, b in uniq[count == 1]:
        pa, pb = tuple(np.round(xyz[a], 7)), tuple(np.round(xyz[b], 7))
        out[(min(pa, pb), max(pa, pb))] += 1
    return out


def cut(tiles: dict[tuple[int, str], Any], depth: int, rng: np.random.Generator) -> list[tuple[int, str]]:
    """A random set of tiles that covers the footprint once, at mixed levels."""
    chosen: list[tuple[int, str]] = []

    def visit(level: int, x: int, y: int) -> None:
        key = (level, f"{x}_{y}")
        if key not in tiles:
            return
        kids = [(level + 1, 2 * x + dx, 2 * y + dy) for dy in (0, 1) for dx in (0, 1)]
        if level < depth and (level == 0 or rng.random() < 0.6):
            for k in kids:
                visit(*k)
        else:
            chosen.append(key)

    visit(0, 0, 0)
    return chosen


def test_mixed_level_cuts_have_no_cracks(built: dict[str, Any], surface: Surface) -> None:
    """Seams cancel exactly: only the surface's outer boundary stays open.

    In any set of tiles covering the footprint once (levels mixed), every
    tile-border edge must meet the same edge, at bit-identical decoded
    positions, in a neighbour; what is left is the source's own boundary.
    """
    tiles = built["tiles"]
    depth = built["summary"].levels - 1
    leaves = [k for k in tiles if k[0] == depth]
    full = Counter[tuple[tuple[float, ...], tuple[float, ...]]]()
    for k in leaves:
        full.update(boundary_edges(tiles[k]["xyz"], tiles[k]["faces"]))
    outer = {e for e, c in full.items() if c == 1}
    assert len(outer) > 0
    rng = np.random.default_rng(11)
    levels_seen = set()
    for _ in range(6):
        keys = cut(tiles, depth, rng)
        levels_seen |= {k[0] for k in keys}
        edges = Counter[tuple[tuple[float, ...], tuple[float, ...]]]()
        for k in keys:
            edges.update(boundary_edges(tiles[k]["xyz"], tiles[k]["faces"]))
        open_edges = {e for e, c in edges.items() if c == 1}
        assert all(c <= 2 for c in edges.values())
        assert open_edges == outer, f"{len(open_edges ^ outer)} edges open at seams in cut {keys}"
    assert len(levels_seen) >= 3


def brute_error(node_xyz: np.ndarray, faces: np.ndarray, pts: np.ndarray) -> float:
    """Vertical error by testing every point against every triangle (slow, obvious)."""
    worst = 0.0
    tri = node_xyz[faces]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    for p in pts:
        l1 = ((p[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (p[1] - a[:, 1])) / det
        l2 = ((b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (p[0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        inside = np.minimum(np.minimum(l1, l2), 1 - l1 - l2)
        j = int(np.argmax(inside))
        z = a[j, 2] + l1[j] * (b[j, 2] - a[j, 2]) + l2[j] * (c[j, 2] - a[j, 2])
        worst = max(worst, abs(z - p[2]))
    return worst


def test_geometric_error_is_measured_vertical_deviation(built: dict[str, Any], surface: Surface) -> None:
    tiles = built["tiles"]
    depth = built["summary"].levels - 1
    origin = np.array(built["doc"]["root"]["transform"][12:15])
    src = surface.vertices - origin
    checked = 0
    for level in range(depth - 1, -1, -1):
        for (lv, name), t in sorted(tiles.items()):
            if lv != level:
                continue
            x, y = map(int, name.split("_"))
            s = 1 << (depth - level)
            # Full-resolution vertices of the node: those of its leaves.
            idx = []
            tree = cKDTree(src[:, :2])
            for (ll, ln), lt in tiles.items():
                lx, ly = map(int, ln.split("_"))
                if ll == depth and lx // s == x and ly // s == y:
                    idx.append(tree.query(lt["xyz"][:, :2])[1])
            pts = src[np.unique(np.concatenate(idx))]
            sample = pts[:: max(1, len(pts) // 800)]
            brute = brute_error(t["xyz"], t["faces"], sample)
            reported = t["extras"]["geometricError"]
            assert brute <= reported + 1e-9, (level, name, brute, reported)
            checked += 1
            if checked >= 6:
                break
    root = tiles[(0, "0_0")]
    full = brute_error(root["xyz"], root["faces"], src[::7])
    # Honest, not inflated: the root's reported error is near the true maximum
    # (a seventh of the points sampled here), and positive.
    assert 0.6 * root["extras"]["geometricError"] <= full <= root["extras"]["geometricError"] + 1e-9


def test_progress_is_monotone_and_complete(built: dict[str, Any]) -> None:
    fr = [f for f, _ in built["progress"]]
    assert len(fr) > 10
    assert all(b >= a for a, b in zip(fr, fr[1:], strict=False))
    assert fr[-1] == pytest.approx(1.0)
    assert {"read", "tiles", "publish"} <= {s for _, s in built["progress"]}


def test_summary_figures_match_disk(built: dict[str, Any]) -> None:
    s = built["summary"]
    on_disk = sum(p.stat().st_size for p in built["out"].rglob("*") if p.is_file())
    assert s.bytes == on_disk
    depth = s.levels - 1
    leaf = sum(p.stat().st_size for p in (built["out"] / "tiles" / str(depth)).glob("*.glb"))
    assert s.bytes_per_leaf_triangle == pytest.approx(leaf / s.triangles)
    d = s.to_dict()
    for key in ("vertices", "triangles", "levels", "tiles", "bytes", "bytes_per_leaf_triangle",
                "max_leaf_error_m", "seconds", "elevation_min", "elevation_max"):
        assert key in d
    assert not list(built["out"].parent.glob(".tileset.*")), "no temporary folders left"


def test_every_tile_records_its_median_slope(built: dict[str, Any], surface: Surface, tmp_path: Path) -> None:
    """Refinement in both renderers reads it; it must describe the tile's own triangles."""
    from isohypse.render.tileset import Tileset
    from isohypse.tiling.tileset import median_slope

    nodes = [n for _, n in walk(built["doc"]["root"])]
    slopes = [n["extras"]["isohypse"]["slope"] for n in nodes]
    assert all(s > 0 for s in slopes)
    whole = median_slope(surface.vertices, surface.faces)
    assert 0.5 * whole < float(np.median(slopes)) < 2 * whole
    # the server renderer reads the same numbers
    ts = Tileset(built["out"])
    stack, read = [ts.root], []
    while stack:
        n = stack.pop()
        read.append(n.slope)
        stack += n.children
    assert sorted(read) == pytest.approx(sorted(slopes))
    # a plane of known slope: 0.3 rise over run, whatever the triangles
    x, y = np.meshgrid(np.linspace(0, 90, 31), np.linspace(0, 60, 21))
    v = np.c_[x.ravel(), y.ravel(), 0.3 * x.ravel()]
    i = np.arange(31 * 21).reshape(21, 31)[:-1, :-1].ravel()
    f = np.r_[np.c_[i, i + 1, i + 32], np.c_[i, i + 32, i + 31]]
    assert median_slope(v, f) == pytest.approx(0.3, rel=0.03)
    assert median_slope(v * [1, 1, 0], f) < 1e-5
