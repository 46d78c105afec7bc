"""Georeferenced tilesets (issue 11): every vertex on the WGS 84 ellipsoid where
the source puts it, and Isohypse's own projected frame kept exactly.

Real samples are read in place from ../shared/data/real; each one that has a
CRS is built and every tile of every level is decoded: its earth-centred
positions, through the root transform to EPSG:4978 and on to longitude,
latitude and ellipsoidal height, must lie within 1 m horizontally of the
source node (measured on the ellipsoid) and at the source height (no geoid is
applied, as the tileset states: the stated vertical offset is 0).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pyproj import Geod, Transformer
from scipy.spatial import cKDTree

from isohypse import readers
from isohypse.build import build
from isohypse.crs import from_lonlat, to_lonlat
from isohypse.render.glb import read_glb
from isohypse.render.tileset import Tileset, projected_positions
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions
from isohypse.tiling.georef import monomials
from tileset_rules import check_tileset, schema_errors

# (sample, tile_triangles): small tiles so that each gets several levels
GEOREFERENCED = [
    ("galveston-bay-adcirc/fort.14", 4000),
    ("albemarle-pamlico-adcirc/fort.14", 8000),
    ("columbia-river-corie-schism/hgrid.gr3", 8000),
    ("mississippi-river-adcirc/ms-riv.grd", 8000),
    ("shediac-nb-topobathy-geotiff/TopoBathy.tif", 4000),
    ("minnesota-lidar-dem-geotiff/dem.tif", 32000),
    ("pennsylvania-terrain-stl/example.tif", 1000),
    ("france-italy-etopo2-netcdf/FR+IT.nc", 65536),
]
TO_GEODETIC = Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
GEOD = Geod(ellps="WGS84")


def tiles(folder: Path) -> list[tuple[dict[str, Any], Any]]:
    doc = json.loads((folder / "tileset.json").read_text())
    out = []

    def walk(t: dict[str, Any]) -> None:
        out.append((t, read_glb((folder / t["content"]["uri"]).read_bytes())))
        for c in t.get("children", []):
            walk(c)

    walk(doc["root"])
    return out


def placement_errors(folder: Path, surface: Surface) -> dict[str, np.ndarray]:
    """Per decoded vertex of every tile: horizontal distance (m, on the ellipsoid) to its
    source node, height difference (m), distance from the surface centre (m), level."""
    doc = json.loads((folder / "tileset.json").read_text())
    m = np.asarray(doc["root"]["transform"], dtype=np.float64).reshape(4, 4).T
    src = surface.vertices
    tree = cKDTree(src[:, :2])
    src_lon, src_lat = to_lonlat(src[:, 0], src[:, 1], surface.crs)
    centre = 0.5 * (src[:, :2].min(axis=0) + src[:, :2].max(axis=0))
    dist, dh, rc, lv = [], [], [], []
    for _, g in tiles(folder):
        f = g.positions_local()
        ecef = f @ m[:3, :3].T + m[:3, 3]
        lon, lat, h = TO_GEODETIC.transform(ecef[:, 0], ecef[:, 1], ecef[:, 2])
        x, y = from_lonlat(lon, lat, surface.crs)
        _, i = tree.query(np.column_stack([x, y]))
        _, _, d = GEOD.inv(lon, lat, src_lon[i], src_lat[i])
        dist.append(np.asarray(d))
        dh.append(np.asarray(h) - src[i, 2])
        rc.append(np.hypot(src[i, 0] - centre[0], src[i, 1] - centre[1]))
        lv.append(np.full(len(f), g.extras["level"]))
    return {k: np.concatenate(v) for k, v in (("horizontal", dist), ("vertical", dh), ("radius", rc), ("level", lv))}


@pytest.mark.parametrize(("rel", "tile_triangles"), GEOREFERENCED, ids=[r.split("/")[0] for r, _ in GEOREFERENCED])
def test_real_sample_is_placed_on_the_ellipsoid_within_1m(real_data: Path, tmp_path: Path, rel: str, tile_triangles: int) -> None:
    src = real_data / rel
    surface = readers.read(src)
    out = tmp_path / "ts"
    summary = build(src, out, options=TilingOptions(tile_triangles=tile_triangles))
    assert summary.levels >= 2
    assert check_tileset(out) == []
    doc = json.loads((out / "tileset.json").read_text())
    meta = doc["metadata"]["properties"]
    assert meta["crsGeocentric"] == "EPSG:4978" and meta["frame"] == "earth-centred"
    geo = doc["asset"]["extras"]["isohypse"]["georef"]
    step = np.asarray(geo["frameStep"])
    # the map back to projected metres adds less than the frame grid's rounding
    assert geo["backMap"]["residual"] <= max(0.005, step[0] / 4)
    e = placement_errors(out, surface)
    # every vertex of every level, corners as well as the centre
    assert np.abs(e["horizontal"]).max() <= 1.0
    # heights: the source's as ellipsoidal heights (the stated vertical offset is 0),
    # within half the frame's vertical step and what its horizontal step adds
    # where the local vertical tilts away from the frame's (by radius / R)
    tilt = np.sin(e["radius"].max() / 6.3e6)
    assert np.abs(e["vertical"]).max() <= step[2] / 2 + step[0] * tilt + 1e-4
    # Isohypse's own frame: projected metres within the tolerance of before, heights exact
    ts = Tileset(out)
    origin = np.asarray(doc["asset"]["extras"]["isohypse"]["origin"])
    tree = cKDTree(surface.vertices[:, :2] - origin[:2])
    for t, g in tiles(out):
        if t.get("children"):
            continue
        p = projected_positions(g, ts.backmap)
        d, i = tree.query(p[:, :2])
        # the frame grid's rounding (0.05 m unless a huge surface grew it) plus the map's residual
        assert d.max() <= max(0.05, step[0] / np.sqrt(2)) + geo["backMap"]["residual"] + 1e-6
        assert np.abs(p[:, 2] - surface.vertices[i, 2]).max() <= 0.001


def test_seam_vertices_decode_alike_in_every_tile(real_data: Path, tmp_path: Path) -> None:
    """A vertex shared by tiles (of any levels) has one earth-centred position: no cracks."""
    out = tmp_path / "ts"
    build(real_data / "galveston-bay-adcirc/fort.14", out, options=TilingOptions(tile_triangles=2000))
    seen: dict[tuple[int, int], np.ndarray] = {}
    shared = 0
    doc = json.loads((out / "tileset.json").read_text())
    step = np.asarray(doc["asset"]["extras"]["isohypse"]["georef"]["frameStep"])
    for _, g in tiles(out):
        f = g.positions_local()
        q = np.rint(f / step).astype(np.int64)
        for k, p in zip(map(tuple, q[:, :2]), f, strict=True):
            if k in seen:
                shared += 1
                assert np.abs(seen[k] - p).max() <= 1e-6
            else:
                seen[k] = p
    assert shared > 100


def test_local_surface_stays_local_and_says_so(tmp_path: Path) -> None:
    xs, ys = np.meshgrid(np.arange(40.0), np.arange(30.0))
    v = np.column_stack([xs.ravel(), ys.ravel(), np.sin(xs.ravel() / 5) * 3])
    i = np.arange(39)[None, :] + 40 * np.arange(29)[:, None]
    a = i.ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + 41]), np.column_stack([a, a + 41, a + 40])])
    out = tmp_path / "local"
    build(Surface(v, faces), out, options=TilingOptions(tile_triangles=500))
    assert check_tileset(out) == []
    doc = json.loads((out / "tileset.json").read_text())
    assert doc["metadata"]["properties"]["frame"] == "local"
    assert "crsGeocentric" not in doc["metadata"]["properties"]
    assert "georef" not in doc["asset"]["extras"]["isohypse"]
    assert doc["root"]["transform"][:12] == [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert all(g.height is None for _, g in tiles(out))


def test_schema_check_catches_what_it_should() -> None:
    """The validator is live: a negative error and a missing root are reported."""
    assert schema_errors({"asset": {"version": "1.1"}, "geometricError": -1, "root": {}})
    assert schema_errors({"asset": {"version": "1.1"}, "geometricError": 1})


def test_geometric_error_has_the_specification_meaning(real_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "ts"
    build(real_data / "galveston-bay-adcirc/fort.14", out, options=TilingOptions(tile_triangles=2000))
    doc = json.loads((out / "tileset.json").read_text())
    b = doc["asset"]["extras"]["isohypse"]["bounds"]
    # the tileset's error is missing the whole surface: its diagonal, not its relief
    assert doc["geometricError"] >= np.hypot(b[1][0] - b[0][0], b[1][1] - b[0][1]) - 1e-6

    def walk(t: dict[str, Any]) -> float:
        own = t["extras"]["isohypse"]["verticalError"]
        below = max((walk(c) for c in t.get("children", [])), default=0.0)
        assert t["geometricError"] == pytest.approx(max(own, below))
        return float(t["geometricError"])

    walk(doc["root"])


def test_back_map_terms_match_the_browser_twin() -> None:
    """monomials' order is the one web/src/core/georef.ts sums (vectors in tests/vectors/georef.json)."""
    vec = json.loads((Path(__file__).parent / "vectors" / "georef.json").read_text())
    for case in vec["cases"]:
        f = np.asarray(case["f"], dtype=np.float64)
        coef = np.column_stack([case["map"]["x"], case["map"]["y"]])
        got = monomials(f, case["map"]["degree"], case["map"]["unit"]) @ coef
        assert np.allclose(got, np.asarray(case["xy"]), rtol=0, atol=1e-9)


def test_loadersgl_places_every_vertex_within_1m(real_data: Path, tmp_path: Path) -> None:
    """loaders.gl in Node (its own tileset parser, meshopt decoding and tile
    transforms; tests/js/loadersgl_place.mjs) puts every decoded vertex of every
    tile within 1 m of its Galveston source node, at its source height."""
    from test_build_tileset import node_js

    src = real_data / "galveston-bay-adcirc/fort.14"
    surface = readers.read(src)
    out = tmp_path / "ts"
    build(src, out, options=TilingOptions(tile_triangles=2000))
    res = node_js("loadersgl_place.mjs", str(out))
    assert res["tiles"] == len(list(out.glob("tiles/*/*.glb")))
    llh = np.asarray(res["vertices"], dtype=np.float64)
    x, y = from_lonlat(llh[:, 0], llh[:, 1], surface.crs)
    _, i = cKDTree(surface.vertices[:, :2]).query(np.column_stack([x, y]))
    slon, slat = to_lonlat(surface.vertices[i, 0], surface.vertices[i, 1], surface.crs)
    _, _, d = GEOD.inv(llh[:, 0], llh[:, 1], slon, slat)
    assert np.abs(d).max() <= 1.0
    assert np.abs(llh[:, 2] - surface.vertices[i, 2]).max() <= 0.01
