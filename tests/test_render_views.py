"""Pictures of saved views: the thumbnail route and ``isohypse render`` draw a view's marks."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import httpx
import numpy as np
import pytest
from PIL import Image

from conftest import REPO
from isohypse.render.tileset import Tileset
from isohypse.store import open_stores
from service_support import run_with_client, test_settings
from test_render_marks import STYLE, map_pixel, on_hill
from test_render_service import ready_dataset

W, H = 160, 120


def image(png: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"))


def has_colour_at(img: np.ndarray, xy: tuple[float, float], category: str, radius: int = 2) -> bool:
    want = np.array(STYLE.category_colour(category))
    x, y = int(xy[0]), int(xy[1])
    win = img[max(0, y - radius): y + radius + 1, max(0, x - radius): x + radius + 1].astype(int)
    return bool((np.abs(win - want).max(axis=2) <= 12).any())


POINT = {"kind": "point", "coordinates": [on_hill(450, 550)], "title": "Summit", "category": "question"}
LINE = {"kind": "polyline", "coordinates": [on_hill(100, 300), on_hill(800, 300)], "title": "Channel",
        "category": "refine"}


def test_thumbnail_of_a_saved_view_draws_its_marks(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)
    stores = open_stores(settings)
    try:
        folder = stores.files.tileset_path(ds)
    finally:
        stores.close()
    assert folder is not None
    at = map_pixel(Tileset(folder), POINT["coordinates"][0][0], POINT["coordinates"][0][1], (W, H))
    mid = map_pixel(Tileset(folder), (LINE["coordinates"][0][0] + LINE["coordinates"][1][0]) / 2,
                    LINE["coordinates"][0][1], (W, H))

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        base = f"/api/datasets/{ds}"
        made = [await client.post(f"{base}/annotations", json=m) for m in (POINT, LINE)]
        assert [r.status_code for r in made] == [201, 201], made[0].text
        point = made[0].json()
        views = {}
        for name, marks in [("all", None), ("point", [point["id"]]), ("none", [])]:
            r = await client.post(f"{base}/views", json={"name": name, "state": "v1;p:m", "marks": marks})
            assert r.status_code == 201, r.text
            views[name] = r.json()["id"]
        url = f"{base}/thumbnail.png"

        async def get(view: str) -> httpx.Response:
            r = await client.get(url, params={"w": W, "h": H, "view": view})
            assert r.status_code == 200, r.text
            return r

        plain, every, one, none = [await get(v) for v in ("v1;p:m", views["all"], views["point"], views["none"])]
        assert none.content == plain.content, "a view of no marks is the plain picture"
        assert len({plain.content, every.content, one.content}) == 3
        assert has_colour_at(image(every.content), at, "question")
        assert has_colour_at(image(every.content), mid, "refine")
        assert has_colour_at(image(one.content), at, "question")
        assert not has_colour_at(image(one.content), mid, "refine")
        # a changed mark is a new picture (new ETag, not served from the cache)
        moved = await client.patch(f"{base}/annotations/{point['id']}",
                                   json={"version": point["version"], "coordinates": [on_hill(300, 300)]})
        assert moved.status_code == 200, moved.text
        after = await get(views["all"])
        assert after.headers["etag"] != every.headers["etag"]
        assert after.headers["x-isohypse-cache"] == "miss"
        assert not has_colour_at(image(after.content), at, "question")
        # the same view again: cached
        again = await get(views["all"])
        assert again.headers["x-isohypse-cache"] == "hit" and again.content == after.content
        # a saved view id the dataset does not have: 404; neither an id nor a state: 422
        missing = await client.get(url, params={"view": "0" * 32})
        assert missing.status_code == 404 and missing.json()["error"] == "NotFound", missing.text
        bad = await client.get(url, params={"view": "f" * 31})
        assert bad.status_code == 422, bad.text

    run_with_client(settings, check)


def test_cli_renders_a_saved_view_and_a_geojson_of_marks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from isohypse.annotations.exchange import export_dataset
    from isohypse.annotations.models import MarkIn

    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)
    stores = open_stores(settings)
    try:
        point = stores.annotations.create_mark(ds, MarkIn(**POINT), author="test")
        stores.annotations.create_mark(ds, MarkIn(**LINE), author="test")
        view = stores.annotations.create_view(ds, name="report", state="v1;p:m", marks=[point.id], author="test")
        folder = stores.files.tileset_path(ds)
        assert folder is not None
        geojson = tmp_path / "marks.geojson"
        geojson.write_text(json.dumps(export_dataset(stores, ds)))
    finally:
        stores.close()
    run = [sys.executable, "-m", "isohypse", "render"]
    out = tmp_path / "view.png"
    p = subprocess.run([*run, ds, "--data-dir", str(settings.data_dir), "--view", view.id, "-o", str(out),
                        "--size", f"{W}x{H}"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "1 marks" in p.stdout
    at = map_pixel(Tileset(folder), POINT["coordinates"][0][0], POINT["coordinates"][0][1], (W, H))
    mid = map_pixel(Tileset(folder), (LINE["coordinates"][0][0] + LINE["coordinates"][1][0]) / 2,
                    LINE["coordinates"][0][1], (W, H))
    img = image(out.read_bytes())
    assert has_colour_at(img, at, "question") and not has_colour_at(img, mid, "refine")
    # a tileset folder and a GeoJSON file of marks (the export): both marks
    out2 = tmp_path / "geojson.png"
    p = subprocess.run([*run, str(folder), "--marks", str(geojson), "--view", "v1;p:m", "-o", str(out2),
                        "--size", f"{W}x{H}"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    img2 = image(out2.read_bytes())
    assert has_colour_at(img2, at, "question") and has_colour_at(img2, mid, "refine")
    from isohypse.cli import main

    for args, words in [
        ([ds, "--data-dir", str(settings.data_dir), "--view", "0" * 32], "no saved view"),
        ([ds, "--data-dir", str(settings.data_dir / "nothing")], "no data directory"),
        (["f" * 32, "--data-dir", str(settings.data_dir)], "no dataset"),
        ([ds], "needs --data-dir"),
        ([str(folder), "--view", view.id], "saved view id needs"),
        ([str(folder), "--marks", str(tmp_path / "none.geojson")], "no file"),
    ]:
        with pytest.raises(SystemExit) as exc:
            main(["render", *args, "-o", str(tmp_path / "x.png")])
        err = capsys.readouterr().err
        assert exc.value.code == 2, err
        assert words in err and "Traceback" not in err, err
        assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()
