"""``GET /api/datasets/{id}/contours.geojson``: the kernel's lines of the stored source, bounded and private."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import numpy as np

from conftest import real_sample
from isohypse.api.routes import contours as route
from isohypse.contours import contour
from isohypse.readers import read
from isohypse.store import open_stores
from service_support import run_with_client, test_settings, write_asc


def stored_dataset(settings: Any, source: Path, dataset_id: str = "cd" * 16) -> str:
    """A ready dataset whose upload is ``source`` (the tileset itself is not read by the route)."""
    stores = open_stores(settings, run_migrations=True)
    try:
        stores.datasets.create(dataset_id, name="c", filename=source.name, size_bytes=source.stat().st_size)
        w = stores.files.open_upload(dataset_id, source.name)
        w.write(source.read_bytes())
        w.commit()
        ds = stores.datasets.claim_next()
        assert ds is not None
        out = stores.files.build_dir(dataset_id)
        out.mkdir(parents=True, exist_ok=True)
        (out / "tileset.json").write_text("{}")
        stores.files.publish(dataset_id, out)
        assert stores.datasets.mark_ready(dataset_id, ds.attempt, {"triangles": 1})
        return dataset_id
    finally:
        stores.close()


def hill(path: Path, n: int = 40) -> Path:
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    return write_asc(path, 25 * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) * 6) - 5, 1000, 2000, 10)


def test_lines_of_the_source_in_lon_lat_with_bbox(tmp_path: Path) -> None:
    src = real_sample("galveston-bay-adcirc/fort.14")
    settings = test_settings(tmp_path)
    ds = stored_dataset(settings, src)
    s = read(src)
    expect = contour(s.vertices, s.faces, [-3.0, -1.0])

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        url = f"/api/datasets/{ds}/contours.geojson"
        r = await client.get(url, params={"levels": "-3,-1"})
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "application/geo+json"
        doc = r.json()
        assert doc["type"] == "FeatureCollection" and "crs" not in doc
        assert len(doc["features"]) == len(expect) == int(r.headers["x-isohypse-lines"])
        q = np.concatenate([np.asarray(f["geometry"]["coordinates"]) for f in doc["features"]])
        assert (q[:, 0] > -96).all() and (q[:, 0] < -94).all() and (q[:, 1] > 28).all() and (q[:, 1] < 30).all()
        assert {f["properties"]["elevation"] for f in doc["features"]} == {-3.0, -1.0}
        # a box round part of the bay: fewer lines, each touching the box
        w, e = np.percentile(q[:, 0], [40, 60])
        so, n = np.percentile(q[:, 1], [40, 60])
        r = await client.get(url, params={"levels": "-3,-1", "bbox": f"{w},{so},{e},{n}"})
        assert r.status_code == 200, r.text
        part = r.json()["features"]
        assert 0 < len(part) < len(doc["features"])
        for f in part:
            c = np.asarray(f["geometry"]["coordinates"])
            near = (c[:, 0] > w - 0.05) & (c[:, 0] < e + 0.05) & (c[:, 1] > so - 0.05) & (c[:, 1] < n + 0.05)
            assert near.any()
        r = await client.get(url, params={"levels": "-1", "bbox": "100,95,120,120"})  # no such place
        assert r.status_code == 422 and "bbox lies outside" in r.json()["detail"], r.text
        r = await client.get(url, params={"interval": "1", "offset": "0.5", "crs": "source"})
        assert r.status_code == 200
        assert r.json()["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32615"

    run_with_client(settings, check)


def test_bad_parameters_limits_and_private_datasets(tmp_path: Path, monkeypatch: Any) -> None:
    settings = test_settings(tmp_path)
    ds = stored_dataset(settings, hill(tmp_path / "hill.asc"))

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        url = f"/api/datasets/{ds}/contours.geojson"
        r = await client.get(url, params={"interval": "5"})
        assert r.status_code == 200 and len(r.json()["features"]) >= 4
        for params, reason in [({}, "give an interval or levels"),
                               ({"interval": "-1"}, "positive"),
                               ({"interval": "0.0000001"}, "at most"),
                               ({"levels": "1,x"}, "--levels must be"),
                               ({"interval": "5", "crs": "lonlat"}, "no known CRS"),
                               ({"interval": "5", "crs": "utm"}, "crs must be"),
                               ({"interval": "5", "bbox": "1,2,3"}, "four numbers"),
                               ({"interval": "5", "bbox": "3,2,1,4"}, "west < east"),
                               ({"interval": "1e-320"}, "cannot count"),
                               ({"interval": "5", "offset": "nan"}, "finite")]:
            r = await client.get(url, params=params)
            assert r.status_code == 422, (params, r.text)
            body = r.json()
            assert reason in body["detail"] and "\n" not in body["detail"], body
            assert str(tmp_path) not in body["detail"]
        monkeypatch.setattr(route, "MAX_SEGMENTS", 50)
        r = await client.get(url, params={"interval": "0.5"})
        assert r.status_code == 413 and "at most 50 per answer" in r.json()["detail"]
        r = await client.get(f"/api/datasets/{'ef' * 16}/contours.geojson", params={"interval": "5"})
        assert r.status_code == 404

    run_with_client(settings, check)

    private = test_settings(tmp_path, public=False)

    async def hidden(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.get(f"/api/datasets/{ds}/contours.geojson", params={"interval": "5"})
        assert r.status_code == 404 and r.json()["error"] == "NotFound"

    run_with_client(private, hidden)


def test_a_large_answer_streams_in_pieces(tmp_path: Path, monkeypatch: Any) -> None:
    monkeypatch.setattr(route.geojson, "FEATURES_PER_PIECE", 10)
    sent: list[int] = []
    pieces = route.geojson.pieces

    def counted(*args: Any, **kw: Any) -> Any:
        for piece in pieces(*args, **kw):
            sent.append(len(piece))
            yield piece

    monkeypatch.setattr(route.geojson, "pieces", counted)
    settings = test_settings(tmp_path)
    ds = stored_dataset(settings, hill(tmp_path / "hill.asc", 120))

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.get(f"/api/datasets/{ds}/contours.geojson", params={"interval": "0.5"})
        assert r.status_code == 200
        assert "content-length" not in r.headers  # sent as it is written, not measured first
        doc = r.json()
        assert len(doc["features"]) > 20 and len(sent) > 2 and sum(sent) == len(r.content)

    run_with_client(settings, check)
