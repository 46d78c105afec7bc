"""Tile and web-app serving: content types, strong ETags, 304, gzip, caching, traversal."""

from __future__ import annotations

import json
import re
from pathlib import Path

import httpx
import pytest

from isohypse.store import open_stores
from service_support import run_with_client, test_settings

TILESET = {"asset": {"version": "1.1"}, "geometricError": 10.0,
           "root": {"boundingVolume": {"box": [0] * 12}, "geometricError": 1.0,
                    "content": {"uri": "tiles/0/0_0.glb"}, "refine": "REPLACE"},
           "padding": ["x" * 40] * 50}
GLB = b"glTF" + bytes(range(256)) * 8


def ready_dataset(settings, *, status: str = "ready") -> str:
    """A dataset whose tileset is in the store, in state ``status``.

    Written through the same repository and file store the worker uses, so
    the serving side is tested without depending on a build.
    """
    stores = open_stores(settings, run_migrations=True)
    try:
        dataset_id = "ab" * 16
        stores.datasets.create(dataset_id, name="t", filename="t.ply", size_bytes=1)
        ds = stores.datasets.claim_next()
        assert ds is not None
        out = stores.files.build_dir(dataset_id)
        (out / "tiles" / "0").mkdir(parents=True)
        (out / "tileset.json").write_text(json.dumps(TILESET))
        (out / "tiles" / "0" / "0_0.glb").write_bytes(GLB)
        stores.files.publish(dataset_id, out)
        if status == "ready":
            assert stores.datasets.mark_ready(dataset_id, ds.attempt, {"triangles": 2})
        return dataset_id
    finally:
        stores.close()


def test_tiles_have_types_etags_and_cache_headers(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    dataset_id = ready_dataset(settings)
    (settings.data_dir / "secret.txt").write_text("do not serve")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        base = f"/tiles/{dataset_id}"
        r = await client.get(f"{base}/tiles/0/0_0.glb")
        assert r.status_code == 200 and r.content == GLB
        assert r.headers["content-type"] == "model/gltf-binary"
        etag = r.headers["etag"]
        assert re.fullmatch(r'"[0-9a-f]{32}"', etag), etag  # strong: no W/
        assert "immutable" in r.headers["cache-control"]
        assert "content-encoding" not in r.headers

        r304 = await client.get(f"{base}/tiles/0/0_0.glb", headers={"If-None-Match": etag})
        assert r304.status_code == 304 and r304.content == b""
        assert r304.headers["etag"] == etag
        other = await client.get(f"{base}/tiles/0/0_0.glb", headers={"If-None-Match": '"nope"'})
        assert other.status_code == 200

        r = await client.get(f"{base}/tileset.json", headers={"Accept-Encoding": "gzip"})
        assert r.status_code == 200
        assert r.headers["content-type"] == "application/json"
        assert r.headers["content-encoding"] == "gzip"
        assert "accept-encoding" in r.headers["vary"].lower()
        assert r.json() == TILESET  # httpx decoded the gzip body
        gz_etag = r.headers["etag"]
        plain = await client.get(f"{base}/tileset.json", headers={"Accept-Encoding": "identity"})
        assert "content-encoding" not in plain.headers and plain.json() == TILESET
        assert plain.headers["etag"] != gz_etag  # each representation has its own tag
        again = await client.get(f"{base}/tileset.json",
                                 headers={"Accept-Encoding": "gzip", "If-None-Match": gz_etag})
        assert again.status_code == 304
        raw = await client.get(f"{base}/tileset.json", headers={"Accept-Encoding": "gzip"})
        assert len(raw.headers.get("content-length", "0")) and int(raw.headers["content-length"]) < len(
            json.dumps(TILESET))

        head = await client.head(f"{base}/tiles/0/0_0.glb")
        assert head.status_code == 200 and head.headers["etag"] == etag

        for bad in (f"{base}/../../secret.txt", f"{base}/..%2F..%2Fsecret.txt",
                    f"{base}/tiles/..%2F..%2F..%2Fsecret.txt", f"{base}/%2Fetc%2Fpasswd",
                    f"{base}/.hidden", f"{base}/tiles/0/missing.glb", f"{base}/tiles",
                    "/tiles/..%2F..%2F/secret.txt", f"/tiles/{'cd' * 16}/tileset.json"):
            r = await client.get(bad)
            assert r.status_code == 404, (bad, r.status_code)
            assert b"do not serve" not in r.content

    run_with_client(settings, check)


def test_tiles_of_an_unfinished_dataset_are_not_served(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    dataset_id = ready_dataset(settings, status="building")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.get(f"/tiles/{dataset_id}/tileset.json")
        # The server restarted (lifespan) and requeued the build: still not ready.
        assert r.status_code == 409, r.text
        assert "not ready" in r.json()["detail"]

    run_with_client(settings, check)


@pytest.mark.parametrize("path", ["/", "/view/" + "ef" * 16, "/view/anything"])
def test_pages_are_served_from_web_dir(tmp_path: Path, path: str) -> None:
    settings = test_settings(tmp_path)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.get(path, headers={"Accept-Encoding": "gzip"})
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/html")
        want = "start" if path == "/" else "viewer"
        assert f"<title>{want}</title>" in r.text
        assert r.headers["cache-control"] == "no-cache" and r.headers["etag"]
        js = await client.get("/assets/index-abc123.js")
        assert js.status_code == 200 and js.headers["content-type"].startswith("text/javascript")
        assert "immutable" in js.headers["cache-control"]
        assert (await client.get("/assets/../index.html")).status_code == 404
        assert (await client.get("/assets/nope.js")).status_code == 404

    run_with_client(settings, check)
