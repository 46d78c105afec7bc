"""``isohypse export``: plain meshes and GeoJSON contours that other readers take as they are.

A synthetic terrain with small tiles (several levels, many tiles) is built
once; each format is exported and read back with a real reader (trimesh
for glb, obj and ply, the Khronos glTF-Validator, shapely for GeoJSON)
and compared with the source surface, and the contour lines with
matplotlib's ``tricontour`` on the same stitched mesh.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import isohypse
from conftest import REPO, terrain_module
from isohypse.errors import InvalidParameter
from isohypse.export.contours import contour_lines
from isohypse.export.mesh import open_tileset, stitch
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions

ORIGIN = (312000.0, 3240000.0)
CRS = {"kind": "projected", "epsg": 32615}


def _terrain() -> Surface:
    pts, faces = terrain_module().build(12000, 6000.0, -20.0, 30.0, ORIGIN, 0.35, 3.2, 11)
    return Surface(pts.astype(np.float64), faces.astype(np.int64), name="terrain", crs=dict(CRS)).validate()


@pytest.fixture(scope="module")
def surface() -> Surface:
    return _terrain()


@pytest.fixture(scope="module")
def tileset(surface: Surface, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export") / "terrain"
    summary = isohypse.build(surface, out, options=TilingOptions(tile_triangles=800))
    assert summary.levels >= 3 and summary.tiles > 10
    return out


def _edges(faces: np.ndarray) -> dict[tuple[int, int], int]:
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(e, axis=0, return_counts=True)
    return {(int(a), int(b)): int(c) for (a, b), c in zip(keys, counts, strict=True)}


def test_leaves_stitch_into_the_source_mesh(tileset: Path, surface: Surface) -> None:
    mesh = stitch(open_tileset(tileset))
    assert mesh.tiles > 10
    # Every source vertex once (shared border vertices merged), every triangle once.
    assert len(mesh.positions) == surface.n_vertices
    assert len(np.unique(mesh.positions, axis=0)) == len(mesh.positions)
    assert len(mesh.faces) == surface.n_faces
    d, i = cKDTree(surface.vertices[:, :2]).query(mesh.positions[:, :2])
    assert d.max() <= 0.05  # the build's horizontal tolerance, in absolute projected metres
    assert np.abs(mesh.positions[:, 2] - surface.vertices[i, 2]).max() <= 0.001
    assert len(np.unique(i)) == surface.n_vertices
    # No cracks: the stitched mesh's border is the source's border, edge for edge.
    src_border = {tuple(sorted((int(i[a]), int(i[b])))) for (a, b), c in _edges(mesh.faces).items() if c == 1}
    want = {k for k, c in _edges(surface.faces).items() if c == 1}
    assert src_border == want
    assert max(_edges(mesh.faces).values()) == 2


def test_a_coarser_level_is_the_root_cut(tileset: Path) -> None:
    ts = open_tileset(tileset)
    root = stitch(ts, 0)
    assert root.tiles == 1 and root.level == 0
    leaves = stitch(ts)
    assert len(root.faces) < len(leaves.faces) / 4
    # Root vertices are a subset of the leaves' (simplification keeps grid vertices).
    d, _ = cKDTree(leaves.positions).query(root.positions)
    assert d.max() == 0.0
    with pytest.raises(InvalidParameter, match="outside 0.."):
        stitch(ts, leaves.level + 1)


def _validate_glb(path: Path) -> dict[str, Any]:
    r = subprocess.run(["node", str(REPO / "tests" / "js" / "validate_glb.mjs"), str(path)],
                       capture_output=True, text=True, cwd=REPO, timeout=240, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    report: dict[str, Any] = json.loads(r.stdout)[str(path)]
    return report


def test_glb_is_plain_gltf_that_trimesh_and_the_validator_read(tileset: Path, tmp_path: Path) -> None:
    out = tmp_path / "t.glb"
    s = isohypse.export(tileset, out)
    assert (s.format, s.bytes) == ("glb", out.stat().st_size)
    doc = json.loads(out.read_bytes()[20:20 + int.from_bytes(out.read_bytes()[12:16], "little")])
    assert "extensionsUsed" not in doc and len(doc["buffers"]) == 1
    assert doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["componentType"] == 5126
    assert doc["asset"]["extras"]["isohypse"]["crs"]["epsg"] == 32615
    report = _validate_glb(out)
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"][:5]
    scene = trimesh.load(out, process=False)
    (geom,) = scene.dump()  # node translation applied
    gl = np.asarray(geom.vertices, dtype=np.float64)
    xyz = np.stack([gl[:, 0], -gl[:, 2], gl[:, 1]], axis=1)  # glTF y up -> projected z up
    mesh = stitch(open_tileset(tileset))
    assert xyz.shape == mesh.positions.shape
    # float32 offsets from the centre of a 6 km mesh: well under a millimetre.
    assert np.abs(xyz - mesh.positions).max() < 0.001
    assert np.array_equal(np.asarray(geom.faces), mesh.faces)


@pytest.mark.parametrize("fmt", ["obj", "ply"])
def test_obj_and_ply_keep_absolute_coordinates(tileset: Path, tmp_path: Path, fmt: str) -> None:
    out = tmp_path / f"t.{fmt}"
    s = isohypse.export(tileset, out)
    mesh = stitch(open_tileset(tileset))
    got = trimesh.load(out, process=False)
    assert isinstance(got, trimesh.Trimesh)
    v = np.asarray(got.vertices, dtype=np.float64)
    assert v.shape == mesh.positions.shape and s.vertices == len(v)
    assert v[:, 0].min() > ORIGIN[0] - 1 and v[:, 1].min() > ORIGIN[1] - 1  # the origin is added back
    tol = 0.0 if fmt == "ply" else 5e-7  # PLY doubles exactly; OBJ text to a micrometre
    assert np.abs(v - mesh.positions).max() <= tol
    assert np.array_equal(np.asarray(got.faces), mesh.faces)
    head = out.read_bytes()[:2000].decode("ascii", "replace")
    assert "EPSG:32615" in head


def _mpl_lines(mesh: Any, level: float) -> list[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    p = mesh.positions - mesh.origin  # matplotlib works in float64 too; small numbers read better
    fig, ax = plt.subplots()
    try:
        cs = ax.tricontour(Triangulation(p[:, 0], p[:, 1], mesh.faces), p[:, 2], levels=[level])
        return [np.asarray(s) + mesh.origin[:2] for s in cs.allsegs[0]]
    finally:
        plt.close(fig)


def _length(xy: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def test_contour_lines_match_matplotlib_tricontour(tileset: Path) -> None:
    mesh = stitch(open_tileset(tileset))
    for level in (-7.5, 0.25, 12.0):
        ours = contour_lines(mesh, [level])
        theirs = _mpl_lines(mesh, level)
        assert ours and theirs
        assert sum(_length(c.points[:, :2]) for c in ours) == pytest.approx(
            sum(_length(t) for t in theirs), rel=1e-9)
        assert len(ours) == len(theirs)
        mine = np.concatenate([c.points[:, :2] for c in ours])
        ref = np.concatenate(theirs)
        d, _ = cKDTree(ref).query(mine)
        assert d.max() < 1e-6  # the same crossing points, to float64 rounding
        assert all(np.all(c.points[:, 2] == level) for c in ours)


def test_geojson_contours_are_valid_lon_lat_linestrings(tileset: Path, tmp_path: Path) -> None:
    from shapely.geometry import LineString, shape

    out = tmp_path / "c.geojson"
    s = isohypse.export(tileset, out, interval=5.0)
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection" and doc["isohypse:frame"] == "wgs84"
    assert doc["isohypse:crs"]["epsg"] == 32615
    assert s.contours["lines"] == len(doc["features"]) > 10
    levels = set()
    for f in doc["features"]:
        g = shape(f["geometry"])
        assert isinstance(g, LineString) and g.is_valid and g.length > 0
        assert g.has_z
        lon, lat = np.asarray(f["geometry"]["coordinates"])[:, :2].T
        # UTM zone 15 north near 29 degrees N: -94.9..-94.7 E
        assert (lon > -96).all() and (lon < -93).all() and (lat > 29).all() and (lat < 30).all()
        assert f["properties"]["closed"] == bool(g.is_ring)
        levels.add(f["properties"]["elevation"])
        assert {c[2] for c in f["geometry"]["coordinates"]} == {f["properties"]["elevation"]}
    assert levels <= {5.0 * k for k in range(-10, 10)} and len(levels) >= 5


def test_geojson_contours_in_the_projected_frame_name_their_crs(tileset: Path, tmp_path: Path) -> None:
    out = tmp_path / "c.json"
    s = isohypse.export(tileset, out, "geojson-contours", levels=[0.0, 10.0], frame="projected")
    doc = json.loads(out.read_text())
    assert s.contours["levels"] == 2
    assert doc["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32615"
    xy = np.concatenate([np.asarray(f["geometry"]["coordinates"])[:, :2] for f in doc["features"]])
    assert (xy[:, 0] > ORIGIN[0] - 1).all() and (xy[:, 1] > ORIGIN[1] - 1).all()


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "isohypse", "export", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120, check=False)


def test_cli_exports_and_refuses_bad_input_in_one_line(tileset: Path, tmp_path: Path) -> None:
    r = _cli(str(tileset), "-o", str(tmp_path / "x.ply"), "--level", "0", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "x.ply" in r.stdout and (tmp_path / "x.ply").is_file()
    bad = [
        ([str(tileset), "-o", str(tmp_path / "x.stl")], "cannot tell the format"),
        ([str(tileset), "-o", str(tmp_path / "x.glb"), "--format", "fbx"], "unknown export format"),
        ([str(tmp_path / "nothing"), "-o", str(tmp_path / "x.glb")], "no tileset"),
        ([str(tileset), "-o", str(tmp_path / "no" / "x.glb")], "does not exist"),
        ([str(tileset), "-o", str(tmp_path / "x.glb"), "--level", "99"], "outside 0.."),
        ([str(tileset), "-o", str(tmp_path / "x.glb"), "--interval", "5"], "geojson-contours only"),
        ([str(tileset), "-o", str(tmp_path / "x.geojson"), "--interval", "-1"], "positive"),
        ([str(tileset), "-o", str(tmp_path / "x.geojson"), "--interval", "0.000001"], "at most"),
        ([str(tileset), "-o", str(tmp_path / "x.geojson"), "--levels", "1,x"], "--levels must be"),
        ([str(tileset), "-o", str(tmp_path / "x.geojson"), "--frame", "mercator"], "frame must be"),
    ]
    for args, reason in bad:
        r = _cli(*args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert reason in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert not list(tmp_path.glob(".*.partial")) and not (tmp_path / "x.glb").exists()


def test_a_damaged_tile_is_one_line_and_leaves_nothing(tileset: Path, tmp_path: Path) -> None:
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(tileset, broken)
    (leaf,) = sorted(broken.glob("tiles/*/*.glb"))[-1:]
    leaf.write_bytes(leaf.read_bytes()[:100])
    r = _cli(str(broken), "-o", str(tmp_path / "x.obj"), cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.obj").exists() and not list(tmp_path.glob(".*.partial"))


def test_galveston_exports_its_source_nodes(real_data: Path, tmp_path: Path) -> None:
    """The real ADCIRC mesh: every exported vertex is a source node, in UTM metres, heights to the millimetre."""
    src = real_data / "galveston-bay-adcirc" / "fort.14"
    if not src.is_file():
        pytest.skip(f"no {src}")
    surface = isohypse.read(src)
    isohypse.build(surface, tmp_path / "galveston")
    ply = isohypse.export(tmp_path / "galveston", tmp_path / "g.ply")
    glb = isohypse.export(tmp_path / "galveston", tmp_path / "g.glb")
    v = np.asarray(trimesh.load(tmp_path / "g.ply", process=False).vertices, dtype=np.float64)
    assert ply.vertices == len(v) == surface.n_vertices
    d, i = cKDTree(surface.vertices[:, :2]).query(v[:, :2])
    assert d.max() <= 0.05 and np.abs(v[:, 2] - surface.vertices[i, 2]).max() <= 0.001
    (geom,) = trimesh.load(tmp_path / "g.glb", process=False).dump()
    gl = np.asarray(geom.vertices, dtype=np.float64)
    # float32 offsets across the 90 x 99 km mesh: a few millimetres at the edges.
    assert glb.vertices == len(gl) and np.abs(np.stack([gl[:, 0], -gl[:, 2], gl[:, 1]], axis=1) - v).max() < 0.005


def test_fields_travel_as_vertex_properties(tmp_path: Path) -> None:
    s = _terrain()
    s.fields["salinity"] = 30.0 + (s.vertices[:, 0] - ORIGIN[0]) / 1000.0  # 30..36
    isohypse.build(s, tmp_path / "ts", options=TilingOptions(tile_triangles=3000))
    isohypse.export(tmp_path / "ts", tmp_path / "f.ply")
    isohypse.export(tmp_path / "ts", tmp_path / "f.glb")
    got = trimesh.load(tmp_path / "f.ply", process=False)
    values = np.asarray(got.metadata["_ply_raw"]["vertex"]["data"]["salinity"], dtype=np.float64)
    _, i = cKDTree(s.vertices[:, :2]).query(np.asarray(got.vertices)[:, :2])
    # the build stores fields as u16 on the dataset's range: half a step of error
    assert np.abs(values - s.fields["salinity"][i]).max() <= 6.0 / 65535
    doc = json.loads((tmp_path / "f.glb").read_bytes()[20:20 + int.from_bytes((tmp_path / "f.glb").read_bytes()[12:16], "little")])
    assert "_SALINITY" in doc["meshes"][0]["primitives"][0]["attributes"]
    report = _validate_glb(tmp_path / "f.glb")
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"][:5]
