"""GeoJSON export/import of marks and the surface height sampler, on real small tilesets.

Tilesets are built with ``isohypse.build.build`` from a gridded hill: one in
UTM zone 15 N (EPSG:32615, so exports are lon/lat) and one in an unknown
local frame (exports stay projected).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import uuid
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from isohypse import crs as crs_mod
from isohypse.annotations.heights import HeightSampler, sample_heights
from isohypse.build import build
from isohypse.cli import main as cli_main
from isohypse.errors import InvalidParameter, NotFound
from isohypse.render.tileset import Tileset
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions
from service_support import REPO, run_with_client, test_settings

UTM = {"kind": "projected", "epsg": 32615}
ORIGIN = (780000.0, 3260000.0)


def hill(crs: dict[str, Any], n: int = 41, size: float = 800.0) -> Surface:
    xs = np.linspace(0, size, n)
    X, Y = np.meshgrid(xs, xs)
    Z = 60 * np.exp(-((X - size * 0.4) ** 2 + (Y - size * 0.6) ** 2) / (size * 0.3) ** 2) - 10
    Z += 3 * np.sin(X / 37.0) * np.cos(Y / 23.0)
    verts = np.c_[X.ravel() + ORIGIN[0], Y.ravel() + ORIGIN[1], Z.ravel()]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]].astype(np.int64)
    return Surface(vertices=verts, faces=faces, name="hill", crs=crs).validate()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Surface, Path, dict[str, Any]]]:
    root = tmp_path_factory.mktemp("geojson")
    out = {}
    for name, crs in (("utm", UTM), ("local", {"kind": "local"})):
        surface = hill(crs)
        folder = root / name
        summary = build(surface, folder, options=TilingOptions(tile_triangles=800))
        out[name] = (surface, folder, summary.to_dict())
    return out


def test_heights_follow_the_full_resolution_surface(built: dict[str, Any]) -> None:
    surface, folder, summary = built["utm"]
    sampler = HeightSampler(folder)
    assert len(sampler.leaves) >= 4, "the test wants several leaf tiles"
    # On the decoded leaves themselves the sampler is exact: at their vertices
    # and at random points of their triangles (the plane through the three).
    rng = np.random.default_rng(3)
    for i in range(len(sampler.leaves)):
        pos, tri = sampler._geometry(i)
        assert np.abs(sampler.sample(pos[:, :2]) - pos[:, 2]).max() < 1e-9
        w = rng.dirichlet([1, 1, 1], size=len(tri))
        inside = np.einsum("ij,ijk->ik", w, pos[tri])
        assert np.abs(sample_heights(folder, inside[:, :2]) - inside[:, 2]).max() < 1e-9
    # Against the source: the leaf error plus the slope times half the
    # horizontal quantisation step (vertices move by up to that much).
    step = Tileset(folder).meta["quantization"]["step"]
    slope = 1.0  # the hill's steepest rise over run is below 1
    # A georeferenced tileset's vertices round on its earth-centred grid, so the
    # decoded rim may lie up to a step inside the source's: sample each source
    # vertex moved by up to one step towards the centre (and allow for that).
    s = max(step[0], step[1], *Tileset(folder).meta.get("georef", {}).get("frameStep", [0, 0])[:2])
    tol = summary["max_leaf_error_m"] + slope * 1.5 * s + 1e-6
    v = surface.vertices
    centre = 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))
    z = sampler.sample(v[:, :2] + np.clip(centre - v[:, :2], -s, s))
    assert not np.isnan(z).any() and np.abs(z - v[:, 2]).max() <= tol
    # off the surface: NaN
    off = np.array([[ORIGIN[0] - 5, ORIGIN[1] + 100], [ORIGIN[0] + 100, ORIGIN[1] + 801.0], [0, 0]])
    assert np.isnan(sample_heights(folder, off)).all()
    assert sample_heights(folder, np.empty((0, 2))).shape == (0,)
    with pytest.raises(InvalidParameter, match=r"\(n, 2\)"):
        sample_heights(folder, np.zeros((3, 3)))
    with pytest.raises(NotFound):
        sample_heights(folder.parent / "nothing-here", np.zeros((1, 2)))


def _install(app: Any, folder: Path) -> str:
    """A dataset whose published tileset is a copy of ``folder``."""
    stores = app.state.services.stores
    ds = uuid.uuid4().hex
    stores.datasets.create(ds, name="hill", filename="hill.asc", size_bytes=1)
    target = stores.files.build_dir(ds)
    shutil.copytree(folder, target)
    stores.files.publish(ds, target)
    return ds


MARKS = [
    {"kind": "point", "coordinates": [[780321.123456789, 3260480.987654321, 41.23456789]],
     "title": "scour hole <img src=x onerror=alert(1)>", "note": "deeper\nthan the grid",
     "category": "error", "properties": {"survey": "2019", "depth_m": 12.5}},
    {"kind": "polyline", "coordinates": [[780100.0, 3260100.0, 0.5], [780400.5, 3260300.25, 7.0],
                                         [780700.0, 3260650.0, -2.0]],
     "title": "channel centreline", "category": "refine"},
    {"kind": "polygon", "coordinates": [[780200.0, 3260200.0, 1.0], [780300.0, 3260200.0, 1.0],
                                        [780300.0, 3260300.0, 1.0], [780200.0, 3260300.0, 1.0]],
     "title": "marsh", "note": "elevations look wrong"},
]


def _without_ids(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return [{k: v for k, v in f.items() if k != "id"} for f in doc["features"]]


@pytest.mark.parametrize("frame", ["utm", "local"])
def test_export_import_export_gives_the_same_features(built: dict[str, Any], tmp_path: Path,
                                                      frame: str) -> None:
    _, folder, _ = built[frame]

    async def check(c: httpx.AsyncClient, app: Any) -> None:
        a, b = _install(app, folder), _install(app, folder)
        for m in MARKS:
            r = await c.post(f"/api/datasets/{a}/annotations", json=m,
                             headers={"X-Isohypse-User": "Ana"})
            assert r.status_code == 201, r.text
        r = await c.get(f"/api/datasets/{a}/annotations.geojson")
        assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
        assert "attachment" in r.headers["content-disposition"]
        first = r.json()
        assert first["type"] == "FeatureCollection" and len(first["features"]) == 3
        point, line, polygon = first["features"]
        assert [f["geometry"]["type"] for f in first["features"]] == ["Point", "LineString", "Polygon"]
        ring = polygon["geometry"]["coordinates"][0]
        assert len(ring) == 5 and ring[0] == ring[-1], "GeoJSON rings are closed"
        assert point["properties"] == {
            "survey": "2019", "depth_m": 12.5, "title": MARKS[0]["title"], "note": MARKS[0]["note"],
            "category": "error", "colour": "#d1242f", "author": "Ana",
            "created_at": point["properties"]["created_at"],
            "updated_at": point["properties"]["updated_at"]}
        x, y, z = point["geometry"]["coordinates"]
        if frame == "utm":
            assert first["isohypse:frame"] == "wgs84" and first["isohypse:crs"] == UTM
            lon, lat = crs_mod.to_lonlat(np.array([780321.123456789]), np.array([3260480.987654321]), UTM)
            assert (x, y) == (round(float(lon[0]), 9), round(float(lat[0]), 9))
            assert -91 < x < -89 and 29 < y < 30
        else:
            assert first["isohypse:frame"] == "projected"
            assert first["isohypse:crs"] == {"kind": "local"}
            assert (x, y) == (780321.1235, 3260480.9877)
        assert z == 41.2346

        r = await c.post(f"/api/datasets/{b}/annotations.geojson", content=json.dumps(first),
                         headers={"Content-Type": "application/geo+json", "X-Isohypse-User": "Ben"})
        assert r.status_code == 201, r.text
        body = r.json()
        assert body["imported"] == 3 and body["skipped"] == []
        assert all(m["author"] == "Ana" for m in body["annotations"]), "the file's authors are kept"
        second = (await c.get(f"/api/datasets/{b}/annotations.geojson")).json()
        assert _without_ids(second) == _without_ids(first)
        assert {f["id"] for f in second["features"]}.isdisjoint(f["id"] for f in first["features"])
        # positions come back within the rounding (0.1 mm)
        stored = app.state.services.stores.annotations.list_marks(b)
        for got, want in zip(stored, MARKS, strict=True):
            assert np.abs(np.array(got.coordinates) - np.array(want["coordinates"])).max() < 2e-4
        # the import was logged under who imported it
        changes = app.state.services.stores.annotations.changes_since(b, 0)
        assert [(ch.kind, ch.author) for ch in changes] == [("mark.created", "Ben")] * 3

    run_with_client(test_settings(tmp_path), check)


def test_plain_geojson_from_a_gis(built: dict[str, Any], tmp_path: Path) -> None:
    """Lon/lat without z, Multi* parts, what cannot be a mark, and the limits."""
    _, folder, _ = built["utm"]
    inside_xy = np.array([[780250.0, 3260333.0], [780600.0, 3260100.0]])
    lon, lat = crs_mod.to_lonlat(inside_xy[:, 0], inside_xy[:, 1], UTM)
    p0, p1 = [float(lon[0]), float(lat[0])], [float(lon[1]), float(lat[1])]
    far = [-80.0, 25.0]
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": p0},
         "properties": {"name": "Well 7", "depth_m": 12, "category": "feature"}},
        {"type": "Feature", "geometry": {"type": "MultiPoint", "coordinates": [p0, p1]},
         "properties": None},
        {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[*p0, 5.0], [*p1, 6.0]]},
         "properties": {"title": "line", "note": "from QGIS"}},
        {"type": "Feature", "geometry": None, "properties": {"title": "no geometry"}},
        {"type": "Feature", "geometry": {"type": "GeometryCollection", "geometries": []},
         "properties": {}},
        {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [
            [p0, p1, [p1[0], p0[1]], p0], [p0, p1, p0]]}, "properties": {}},
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": far}, "properties": {}},
    ]}

    async def check(c: httpx.AsyncClient, app: Any) -> None:
        ds = _install(app, folder)
        url = f"/api/datasets/{ds}/annotations.geojson"
        r = await c.post(url, json=doc)
        assert r.status_code == 201, r.text
        body = r.json()
        assert body["imported"] == 4
        assert body["skipped"] == [
            {"index": 3, "reason": "no geometry"},
            {"index": 4, "reason": "unsupported geometry GeometryCollection"},
            {"index": 5, "reason": "polygon with holes (marks have one ring)"},
            {"index": 6, "reason": "a position without z lies off the surface"}]
        well, part0, part1, line = body["annotations"]
        assert (well["title"], well["category"]) == ("Well 7", "feature")
        assert well["properties"] == {"name": "Well 7", "depth_m": 12}
        want = sample_heights(folder, inside_xy)
        assert np.allclose([well["coordinates"][0][:2]], inside_xy[:1], atol=1e-6)
        assert well["coordinates"][0][2] == pytest.approx(float(want[0]), abs=1e-9)
        assert [part0["kind"], part1["kind"]] == ["point", "point"]
        assert part1["coordinates"][0][2] == pytest.approx(float(want[1]), abs=1e-9)
        assert line["kind"] == "polyline" and [p[2] for p in line["coordinates"]] == [5.0, 6.0]
        assert line["note"] == "from QGIS" and line["author"] == "anonymous"

        for bad, status, reason in [
            ({"type": "FeatureCollection"}, 422, "FeatureCollection without a features list"),
            ([1, 2], 422, "body must be a GeoJSON FeatureCollection"),
            ({"type": "FeatureCollection", "features": [
                {"type": "Feature", "geometry": {"type": "Point", "coordinates": p0},
                 "properties": {"category": "gossip"}}]}, 422, "feature 0: category: must be one of"),
            ({"type": "FeatureCollection", "features": [
                {"type": "Feature", "geometry": {"type": "Point", "coordinates": [500000.0, 3e6]},
                 "properties": {}}]}, 422, "feature 0: longitude/latitude out of range"),
            ({"type": "FeatureCollection", "features": [
                {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [p0] * 5001},
                 "properties": {}}]}, 422, "feature 0: at most 5000 vertices"),
        ]:
            r = await c.post(url, json=bad)
            assert r.status_code == status and r.json()["detail"].startswith(reason), (bad, r.text)
        r = await c.post(url, json={"type": "Feature", "geometry": None})  # one Feature: fine
        assert r.status_code == 201 and r.json()["imported"] == 0
        assert r.json()["skipped"] == [{"index": 0, "reason": "no geometry"}]
        as_json = {"Content-Type": "application/geo+json"}
        r = await c.post(url, content=b"{not json", headers=as_json)
        assert r.status_code == 422 and r.json()["detail"].startswith("not JSON")
        r = await c.post(url, content=b" " * (16 * 1024 * 1024 + 1), headers=as_json)
        assert r.status_code == 413
        assert len(app.state.services.stores.annotations.list_marks(ds)) == 4, "refusals add nothing"

        # degrees into a dataset without a CRS: refused; plain files there are taken as projected
        local = _install(app, built["local"][1])
        lurl = f"/api/datasets/{local}/annotations.geojson"
        r = await c.post(lurl, json={**doc, "isohypse:frame": "wgs84"})
        assert r.status_code == 422 and "no known CRS" in r.json()["detail"]
        r = await c.post(lurl, json={"type": "FeatureCollection", "features": [
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [780250.0, 3260333.0]},
             "properties": {"title": "x"}}]})
        assert r.status_code == 201 and r.json()["imported"] == 1
        z = r.json()["annotations"][0]["coordinates"][0][2]
        assert z == pytest.approx(float(sample_heights(built["local"][1], inside_xy[:1])[0]))

    run_with_client(test_settings(tmp_path), check)


def test_cli_export_and_import(built: dict[str, Any], tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    ids: dict[str, str] = {}

    async def setup(c: httpx.AsyncClient, app: Any) -> None:
        ids["a"], ids["b"] = _install(app, built["utm"][1]), _install(app, built["utm"][1])
        for m in MARKS:
            assert (await c.post(f"/api/datasets/{ids['a']}/annotations", json=m)).status_code == 201
        ids["api"] = (await c.get(f"/api/datasets/{ids['a']}/annotations.geojson")).text

    run_with_client(settings, setup)
    data = str(settings.data_dir)
    out = tmp_path / "marks.geojson"
    cli_main(["annotations", "export", ids["a"], "--data-dir", data, "-o", str(out)])
    exported = json.loads(out.read_text())
    assert exported == json.loads(ids["api"])
    cli_main(["annotations", "import", ids["b"], str(out), "--data-dir", data])

    async def after(c: httpx.AsyncClient, _app: Any) -> None:
        again = (await c.get(f"/api/datasets/{ids['b']}/annotations.geojson")).json()
        assert _without_ids(again) == _without_ids(exported)

    run_with_client(settings, after)

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "isohypse", "annotations", *args], cwd=REPO,
                              capture_output=True, text=True, timeout=120)

    for args, reason in [
        (["export", "f" * 32, "--data-dir", data], "no dataset"),
        (["export", "../etc", "--data-dir", data], "no dataset"),
        (["export", ids["a"], "--data-dir", str(tmp_path / "nope")], "no data directory"),
        (["import", ids["a"], str(tmp_path / "missing.geojson"), "--data-dir", data], "no file"),
    ]:
        done = run(*args)
        assert done.returncode == 2, (args, done.stdout, done.stderr)
        assert done.stderr.count("\n") == 1 and reason in done.stderr and "Traceback" not in done.stderr
    (tmp_path / "bad.geojson").write_text('{"type": "Point"}')
    done = run("import", ids["a"], str(tmp_path / "bad.geojson"), "--data-dir", data)
    assert done.returncode == 2 and "FeatureCollection" in done.stderr
