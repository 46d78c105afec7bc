"""The dataset API through an ASGI client: uploads, listing, errors, deletion, events."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from isohypse import errors
from isohypse.api.errors import STATUS, status_for
from service_support import parse_sse, run_with_client, test_settings, wait_status

STL = "pennsylvania-terrain-stl/example.stl"


def test_error_table_maps_every_error_type() -> None:
    assert status_for(errors.NotFound("x")) == 404
    assert status_for(errors.LimitExceeded("x")) == 413
    assert status_for(errors.Conflict("x")) == 409
    assert status_for(errors.InvalidParameter("x")) == 422
    assert status_for(errors.InputError("x")) == 422
    assert status_for(errors.UnsupportedFormat("x")) == 415
    assert status_for(errors.IsohypseError("x")) == 400

    class Custom(errors.NotFound):
        pass

    assert status_for(Custom("x")) == 404  # nearest base in the MRO
    public = {c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)}
    assert public <= set(STATUS), f"missing in the table: {public - set(STATUS)}"


def test_upload_is_streamed_to_disk_and_listed(tmp_path: Path, real_data: Path) -> None:
    settings = test_settings(tmp_path)
    payload = (real_data / STL).read_bytes()

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.post(
            "/api/datasets",
            files={"file": ("../../etc/example.stl", payload, "application/octet-stream")},
            data={"name": "Pennsylvania", "sea_level": "12.5"},
        )
        assert r.status_code == 202, r.text
        body = r.json()
        assert body["status"] == "queued" and len(body["id"]) == 32
        assert body["name"] == "Pennsylvania" and body["filename"] == "example.stl"
        assert body["size_bytes"] == len(payload)
        assert r.headers["location"] == f"/api/datasets/{body['id']}"
        stored = settings.data_dir / "uploads" / body["id"] / "example.stl"
        assert stored.read_bytes() == payload  # the directory part of the name was dropped

        one = (await client.get(f"/api/datasets/{body['id']}")).json()
        assert one["id"] == body["id"] and one["status"] in ("queued", "building", "ready", "failed")
        assert 0.0 <= one["progress"] <= 1.0
        assert one["links"]["view"] == f"/view/{body['id']}"
        listed = (await client.get("/api/datasets")).json()["datasets"]
        assert [d["id"] for d in listed] == [body["id"]]

    run_with_client(settings, check)


def test_upload_over_the_limit_is_413_and_leaves_nothing(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, max_upload_mb=1)
    big = b"ply\n" + b"0" * (1024 * 1024 + 10)

    async def chunks():  # no Content-Length: the limit must hold while streaming
        boundary = b"xYzZy"
        yield b"--" + boundary + b'\r\nContent-Disposition: form-data; name="file"; filename="big.ply"\r\n\r\n'
        for i in range(0, len(big), 65536):
            yield big[i : i + 65536]
        yield b"\r\n--" + boundary + b"--\r\n"

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.post("/api/datasets", files={"file": ("big.ply", big)})
        assert r.status_code == 413, r.text
        assert "limit of 1 MiB" in r.json()["detail"]
        r = await client.post(
            "/api/datasets", content=chunks(),
            headers={"Content-Type": "multipart/form-data; boundary=xYzZy"},
        )
        assert r.status_code == 413, r.text
        assert list((settings.data_dir / "uploads").iterdir()) == []
        assert (await client.get("/api/datasets")).json()["datasets"] == []

    run_with_client(settings, check)


@pytest.mark.parametrize(
    ("kwargs", "status", "words"),
    [
        ({"data": {"name": "x"}, "files": {"other": ("x.txt", b"hi")}}, 422, "no file"),
        ({"content": b"just bytes", "headers": {"Content-Type": "application/octet-stream"}}, 422,
         "multipart"),
        ({"files": {"file": ("empty.ply", b"")}}, 422, "empty"),
        ({"files": {"file": ("a.ply", b"ply\n")}, "data": {"sea_level": "high"}}, 422, "sea_level"),
        ({"files": {"file": ("notes.xyz123", b"hello, this is no surface")}}, 415, "not recognised"),
        ({"files": {"file": ("fake.tif", b"GIF89a not a tiff")}}, 422, "fake.tif"),
    ],
)
def test_bad_uploads_get_one_line_4xx(tmp_path: Path, kwargs: dict, status: int, words: str) -> None:
    settings = test_settings(tmp_path)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.post("/api/datasets", **kwargs)
        assert r.status_code == status, r.text
        detail = r.json()["detail"]
        assert isinstance(detail, str) and words in detail and "\n" not in detail
        assert list((settings.data_dir / "uploads").iterdir()) == []

    run_with_client(settings, check)


def test_unknown_and_malformed_ids_are_404(tmp_path: Path) -> None:
    async def check(client: httpx.AsyncClient, _app: object) -> None:
        for path in ("/api/datasets/" + "0" * 32, "/api/datasets/..%2F..%2Fetc",
                     "/api/datasets/nothex", "/api/datasets/" + "0" * 32 + "/events"):
            r = await client.get(path)
            assert r.status_code == 404, (path, r.text)
        r = await client.delete("/api/datasets/" + "0" * 32)
        assert r.status_code == 404 and r.json()["error"] == "NotFound"

    run_with_client(test_settings(tmp_path), check)


def test_delete_removes_row_and_files(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.post("/api/datasets", files={"file": ("junk.ply", b"ply\nnot really\n")})
        dataset_id = r.json()["id"]
        assert (settings.data_dir / "uploads" / dataset_id).is_dir()
        r = await client.delete(f"/api/datasets/{dataset_id}")
        assert r.status_code == 204
        assert (await client.get(f"/api/datasets/{dataset_id}")).status_code == 404
        for kind in ("uploads", "tilesets", "cache"):
            assert not (settings.data_dir / kind / dataset_id).exists()

    run_with_client(settings, check)


def test_bad_file_fails_with_reason_and_events_end(tmp_path: Path) -> None:
    """A file no reader takes ends ``failed`` with a message; SSE reports it and closes."""
    settings = test_settings(tmp_path)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.post("/api/datasets", files={"file": ("junk.ply", b"ply\nnonsense\n")})
        dataset_id = r.json()["id"]
        r = await client.get(f"/api/datasets/{dataset_id}/events", timeout=60)
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        events = parse_sse(r.text)
        names = [n for n, _ in events]
        assert names[-1] == "failed" and set(names[:-1]) <= {"progress"}, names
        final = events[-1][1]
        assert final["status"] == "failed" and final["error"]
        assert "Traceback" not in final["error"]
        body = await wait_status(client, dataset_id, ("failed",), timeout=5)
        assert body["error"] == final["error"]
        # A failed dataset's tiles are never served.
        assert (await client.get(f"/tiles/{dataset_id}/tileset.json")).status_code == 409

    run_with_client(settings, check)


def test_openapi_documents_the_api(tmp_path: Path) -> None:
    async def check(client: httpx.AsyncClient, _app: object) -> None:
        spec = (await client.get("/openapi.json")).json()
        paths = spec["paths"]
        for p in ("/api/datasets", "/api/datasets/{dataset_id}",
                  "/api/datasets/{dataset_id}/events", "/tiles/{dataset_id}/{path}"):
            assert p in paths, p
        post = paths["/api/datasets"]["post"]
        schema = post["requestBody"]["content"]["multipart/form-data"]["schema"]
        assert schema["required"] == ["file"] and "202" in post["responses"]
        assert "delete" in paths["/api/datasets/{dataset_id}"]

    run_with_client(test_settings(tmp_path), check)


def test_demo_datasets_are_built_once(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, demo=True)

    async def first(client: httpx.AsyncClient, _app: object) -> None:
        listed = (await client.get("/api/datasets")).json()["datasets"]
        assert sorted(d["name"] for d in listed) == ["Icosahedron", "Salish Sea topo-bathymetry"]
        assert {d["origin"] for d in listed} == {"demo"}
        for d in listed:
            body = await wait_status(client, d["id"], ("ready", "failed"), timeout=120)
            assert body["status"] == "ready", body
        salish = next(d for d in listed if d["name"].startswith("Salish"))
        meta = (await client.get(f"/tiles/{salish['id']}/tileset.json")).json()
        extras = meta["asset"]["extras"]["isohypse"]
        assert extras["elevation"] == {"min": -1437.0, "max": 2205.0}
        assert extras["crs"]["kind"] == "geographic-projected"
        ico = next(d for d in listed if d["name"] == "Icosahedron")
        assert (await client.delete(f"/api/datasets/{ico['id']}")).status_code == 204

    async def second(client: httpx.AsyncClient, _app: object) -> None:
        listed = (await client.get("/api/datasets")).json()["datasets"]
        assert [d["name"] for d in listed] == ["Salish Sea topo-bathymetry"], "seeded only once"

    run_with_client(settings, first)
    run_with_client(settings, second)
    assert list((settings.data_dir / "tmp").iterdir()) == []


def test_job_workers_keep_compiled_kernels_in_the_data_directory(tmp_path: Path) -> None:
    from isohypse.jobs import kernel_cache_dir

    settings = test_settings(tmp_path)
    assert kernel_cache_dir(settings) == settings.data_dir / "numba"
    assert kernel_cache_dir(settings).is_relative_to(settings.data_dir)
