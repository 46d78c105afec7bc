"""The render service around the renderer: pool, cache, HTTP route, CLI, bad parameters."""

from __future__ import annotations

import asyncio
import io
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import numpy as np
import pytest
from PIL import Image

from conftest import REPO
from isohypse.errors import InvalidParameter, NotFound, Unavailable
from isohypse.render.cache import PngCache
from isohypse.render.pool import RenderPool
from isohypse.render.service import RenderService
from isohypse.store import open_stores
from service_support import run_with_client, test_settings
from test_render_fixtures import build_tileset, hill

VIEWS = ["v1;p:m", "v1;p:3;i:60;h:45", "v1;p:m;q:0", "v1;p:3;i:30;h:200;s:20"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tileset(hill(129), tmp_path_factory.mktemp("hill") / "tileset")


def png_size(png: bytes) -> tuple[int, int]:
    with Image.open(io.BytesIO(png)) as im:
        assert im.format == "PNG"
        return im.size


def test_concurrent_requests_get_their_own_pictures(folder: Path) -> None:
    with RenderService(workers=2) as svc:
        jobs = [svc.job(folder, 96 + 8 * i, 64 + 4 * i, v) for i, v in enumerate(VIEWS)]
        reference = [svc.render(j) for j in jobs]
        assert len(set(reference)) == len(reference), "the views should give different pictures"
        # 16 requests from 8 threads, interleaved, through 2 GL contexts
        results: dict[int, bytes] = {}
        errors: list[BaseException] = []

        def client(k: int) -> None:
            try:
                for r in range(2):
                    i = (k + r) % len(jobs)
                    results[k * 2 + r] = svc.submit(jobs[i]).result(60)
            except BaseException as exc:  # pragma: no cover - reported below
                errors.append(exc)

        threads = [threading.Thread(target=client, args=(k,)) for k in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
        assert not errors, errors
        for slot, png in results.items():
            k, r = divmod(slot, 2)
            i = (k + r) % len(jobs)
            assert png == reference[i], f"request {slot} got another request's picture"
            assert png_size(png) == (jobs[i].width, jobs[i].height)


def test_a_failing_job_fails_alone() -> None:
    class W:
        def run(self, job: int) -> int:
            if job < 0:
                raise RuntimeError("boom")
            return job * 2

        def close(self) -> None:
            pass

    made = []

    def factory() -> W:
        made.append(1)
        return W()

    with RenderPool(factory, workers=2, max_queue=4) as pool:
        futs = [pool.submit(j) for j in (1, -1, 3)]
        assert futs[0].result(5) == 2 and futs[2].result(5) == 6
        with pytest.raises(RuntimeError, match="boom"):
            futs[1].result(5)
        assert pool.run(5, 5) == 10  # the pool still works after a failure
    assert len(made) >= 2


def test_queue_limit_is_refused_not_crashed() -> None:
    gate = threading.Event()

    class Slow:
        def run(self, job: int) -> int:
            gate.wait(10)
            return job

        def close(self) -> None:
            pass

    with RenderPool(Slow, workers=1, max_queue=2) as pool:
        futs = [pool.submit(0)]
        futs_more = []
        with pytest.raises(Unavailable) as refused:
            for k in range(10):
                futs_more.append(pool.submit(k))
        assert refused.value.retry_after
        gate.set()
        assert futs[0].result(10) == 0


def test_cache_hits_and_keys(folder: Path, tmp_path: Path) -> None:
    cache = PngCache(tmp_path / "cache")
    with RenderService(workers=1) as svc:
        a = svc.job(folder, 64, 48, "v1;p:m")
        png, hit = svc.cached(a, cache, "ds")
        assert not hit and png_size(png) == (64, 48)
        png2, hit2 = svc.cached(svc.job(folder, 64, 48, "v1;p:m"), cache, "ds")
        assert hit2 and png2 == png
        # any parameter, the size, the dataset and the build change the key
        keys = {
            svc.key(a, "ds"),
            svc.key(svc.job(folder, 64, 48, "v1;p:m;s:1"), "ds"),
            svc.key(svc.job(folder, 64, 49, "v1;p:m"), "ds"),
            svc.key(a, "other"),
            svc.key(svc.job(folder, 64, 48, "v1;p:m;3:0,a,a,e01010,a"), "ds"),
        }
        assert len(keys) == 5
        # the default view and its explicit encoding are the same picture, the same key
        from isohypse.shading.viewstate import encode_view_state

        explicit = svc.job(folder, 64, 48, encode_view_state(a.view, a.params))
        assert svc.key(explicit, "ds") == svc.key(svc.job(folder, 64, 48, None), "ds")
        assert len(list((tmp_path / "cache").rglob("*.png"))) == 1
        # a damaged entry is dropped and re-rendered
        entry = next((tmp_path / "cache").rglob("*.png"))
        entry.write_bytes(b"not a png")
        png3, hit3 = svc.cached(a, cache, "ds")
        assert not hit3 and png3 == png


@pytest.mark.parametrize(
    ("w", "h", "view", "words"),
    [
        (4097, 100, None, "4096"),
        (100, 0, None, "4096"),
        (100, 100, "v2;p:m", "version"),
        (100, 100, "v1;p:x", "p"),
        (100, 100, "v1;q:2", "range"),
        (100, 100, "v1;zz:1", "unknown key"),
        (100, 100, "hello", "v1"),
    ],
)
def test_bad_parameters_are_invalid_parameter(folder: Path, w: int, h: int, view: str | None, words: str) -> None:
    with RenderService(workers=1) as svc, pytest.raises(InvalidParameter, match=words):
        svc.job(folder, w, h, view)


def test_missing_tileset_is_not_found(tmp_path: Path) -> None:
    with RenderService(workers=1) as svc, pytest.raises(NotFound):
        svc.job(tmp_path / "nothing", 10, 10)


# ----------------------------------------------------------------------------- HTTP


def ready_dataset(settings: object, status: str = "ready") -> str:
    stores = open_stores(settings, run_migrations=True)  # type: ignore[arg-type]
    try:
        dataset_id = ("cd" if status == "ready" else "ef") * 16
        stores.datasets.create(dataset_id, name="hill", filename="hill.ply", size_bytes=1)
        ds = stores.datasets.claim_next()
        assert ds is not None
        out = stores.files.build_dir(dataset_id)
        build_tileset(hill(65), out)
        stores.files.publish(dataset_id, out)
        if status == "ready":
            assert stores.datasets.mark_ready(dataset_id, ds.attempt, {"triangles": 1})
        return dataset_id
    finally:
        stores.close()


def test_thumbnail_route(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)
    building = ready_dataset(settings, status="building")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        url = f"/api/datasets/{ds}/thumbnail.png"
        r = await client.get(url, params={"w": 120, "h": 90})
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "image/png"
        assert r.headers["x-isohypse-cache"] == "miss"
        assert png_size(r.content) == (120, 90)
        r2 = await client.get(url, params={"w": 120, "h": 90})
        assert r2.headers["x-isohypse-cache"] == "hit" and r2.content == r.content
        r3 = await client.get(url, params={"w": 120, "h": 90}, headers={"If-None-Match": r.headers["etag"]})
        assert r3.status_code == 304
        # a view from the viewer's hash (leading # allowed), concurrently with others
        views = ["#v1;p:3;i:45", "v1;p:m;q:0", "v1;p:m;s:20"]
        rs = await asyncio.gather(*[client.get(url, params={"w": 80, "h": 60, "view": v}) for v in views])
        assert [x.status_code for x in rs] == [200, 200, 200]
        assert len({x.content for x in rs}) == 3
        # bad parameters: 422 with the reason
        for params, words in [({"w": 5000}, "4096"), ({"h": 0}, "4096"),
                              ({"view": "v1;q:5"}, "range"), ({"view": "v9"}, "version")]:
            bad = await client.get(url, params=params)
            assert bad.status_code == 422, (params, bad.text)
            assert words in bad.json()["detail"], bad.json()
        assert (await client.get(url, params={"w": "wide"})).status_code == 422
        assert (await client.get(f"/api/datasets/{'0' * 32}/thumbnail.png")).status_code == 404
        assert (await client.get(f"/api/datasets/{building}/thumbnail.png")).status_code == 409

    run_with_client(settings, check)
    assert len(list((settings.data_dir / "cache" / ds).rglob("*.png"))) == 4


# ----------------------------------------------------------------------------- CLI


def test_cli_renders_a_mesh_and_a_tileset(tmp_path: Path, folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import trimesh

    s = hill(33)
    ply = tmp_path / "hill.ply"
    trimesh.Trimesh(s.vertices, s.faces, process=False).export(ply)
    out = tmp_path / "mesh.png"
    run = [sys.executable, "-m", "isohypse", "render"]
    p = subprocess.run([*run, str(ply), "-o", str(out), "--size", "160x100", "--view", "v1;p:3;i:50"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert png_size(out.read_bytes()) == (160, 100)
    out2 = tmp_path / "tileset.png"
    p = subprocess.run([*run, str(folder / "tileset.json"), "-o", str(out2), "--size", "64x64", "--transparent"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    with Image.open(out2) as im:
        assert im.mode == "RGBA"
        alpha = np.asarray(im)[..., 3]
    assert alpha.min() == 0 and alpha.max() == 255  # margin transparent, surface opaque
    from isohypse.cli import main

    for args, words in [(["--size", "5000x10"], "4096"), (["--size", "big"], "WIDTHxHEIGHT"),
                        (["--view", "v1;q:9"], "range"), (["--view", "v2"], "version")]:
        with pytest.raises(SystemExit) as exc:
            main(["render", str(folder), "-o", str(tmp_path / "x.png"), *args])
        err = capsys.readouterr().err
        assert exc.value.code == 2, err
        assert words in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()
