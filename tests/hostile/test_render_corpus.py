"""The server renderer's cases of issue 10, through a real ``isohypse serve`` and the CLI.

- ``thumbnail-cache-bound``: distinct views, one after another, ask for three
  times the 1 MiB thumbnail cache; the cache never holds more than its limit.
- ``render-queue-full``: more thumbnails at once than the render queue (64)
  and its workers hold; those over are answered 503 with ``Retry-After`` at
  once, the others are drawn.
- ``egl-missing``: a server (and ``isohypse render``) whose libEGL cannot be
  loaded (``GLCONTEXT_LINUX_LIBEGL`` names a file that is not there, as on a
  machine without ``libegl1``): 503, one line of JSON, no ``Retry-After``
  (waiting will not help); the CLI exits 2 with one line and writes nothing.

Each records its status, its one line, the time to answer and the server's
memory growth (the render threads draw in the server process), and checks
that nothing is left behind (no temporary files, the server still healthy).
"""

from __future__ import annotations

import asyncio
import os
import time
from collections.abc import Iterator

import httpx
import pytest

from .make_corpus import asc_good
from .support import Outcome, one_line, record, run_forked, scratch_left
from .test_api_corpus import PeakSampler, Server, assert_error_json, data_scratch, upload, wait_done

#: Set for the server's cache bound (ISOHYPSE_THUMBNAIL_CACHE_MB).
CACHE_MB = 1
#: More thumbnails at once than the render queue (64) and its two workers take.
BURST = 120
NO_EGL = {"GLCONTEXT_LINUX_LIBEGL": "/nonexistent/libEGL.so.1"}
ANSWER_S = 10.0


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = Server(tmp_path_factory.mktemp("render"), {"ISOHYPSE_THUMBNAIL_CACHE_MB": str(CACHE_MB)})
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture(scope="module")
def dataset(srv: Server) -> dict[str, str]:
    up: dict[str, str] = upload(srv.base, "g.asc", asc_good()).json()
    assert wait_done(srv.base, up["id"], up["owner_key"])["status"] == "ready"
    return up


def thumbnail_url(srv: Server, up: dict[str, str]) -> str:
    return f"{srv.base}/api/datasets/{up['id']}/thumbnail.png"


def cached_pngs(srv: Server) -> int:
    return sum(p.stat().st_size for p in (srv.data / "cache").rglob("*.png"))


@pytest.mark.timeout(240)
def test_thumbnail_cache_bound(srv: Server, dataset: dict[str, str]) -> None:
    url, key = thumbnail_url(srv, dataset), dataset["owner_key"]
    asked, largest, slowest, views = 0, 0, 0.0, 0
    with PeakSampler(srv, server_growth=True) as peak:
        t0 = time.monotonic()
        while asked <= 3 * (CACHE_MB << 20) and views < 200:
            t = time.monotonic()
            r = httpx.get(url, params={"w": 480, "h": 480, "view": f"v1;p:3;i:40;h:{views * 7 % 360}",
                                       "key": key}, timeout=60)
            slowest = max(slowest, time.monotonic() - t)
            assert r.status_code == 200, r.text[:300]
            asked += len(r.content)
            largest = max(largest, cached_pngs(srv))
            views += 1
        seconds = time.monotonic() - t0
    left = data_scratch(srv)
    message = (f"{views} distinct views, {asked / 2**20:.1f} MiB of PNG asked, cache at most "
               f"{largest / 2**20:.2f} MiB of its {CACHE_MB} MiB")
    record(Outcome("thumbnail-cache-bound", "api", 200, message, round(seconds, 3), peak.mib, left),
           issue=True)
    assert asked > 3 * (CACHE_MB << 20), "the pictures were too small to fill the cache three times"
    assert largest <= CACHE_MB << 20, message
    assert slowest < ANSWER_S, f"a thumbnail took {slowest:.1f} s"
    assert not left, left


@pytest.mark.timeout(240)
def test_render_queue_full(srv: Server, dataset: dict[str, str]) -> None:
    url, key = thumbnail_url(srv, dataset), dataset["owner_key"]

    async def burst() -> list[tuple[httpx.Response, float]]:
        limits = httpx.Limits(max_connections=BURST, max_keepalive_connections=0)
        async with httpx.AsyncClient(timeout=180, limits=limits) as client:
            async def one(i: int) -> tuple[httpx.Response, float]:
                t = time.monotonic()
                # distinct sizes: every one a cache miss, a render of its own
                r = await client.get(url, params={"w": 300 + i, "h": 300, "key": key})
                return r, time.monotonic() - t
            return await asyncio.gather(*[one(i) for i in range(BURST)])

    with PeakSampler(srv, server_growth=True) as peak:
        answers = asyncio.run(burst())
    refused = [(r, s) for r, s in answers if r.status_code == 503]
    drawn = [r for r, _ in answers if r.status_code == 200]
    message = assert_error_json(refused[0][0]) if refused else ""
    slowest_refusal = max((s for _, s in refused), default=0.0)
    left = data_scratch(srv)
    health = httpx.get(srv.base + "/api/health", timeout=10).status_code
    record(Outcome("render-queue-full", "api", 503 if refused else 200,
                   f"{message} ({len(refused)} of {BURST} refused, {len(drawn)} drawn)",
                   round(slowest_refusal, 3), peak.mib, left), issue=True)
    assert refused, f"no 503 among {BURST} renders at once: {sorted({r.status_code for r, _ in answers})}"
    assert len(refused) + len(drawn) == BURST, sorted({r.status_code for r, _ in answers})
    for r, s in refused:
        assert "too many renders queued" in assert_error_json(r), r.text
        assert int(r.headers["retry-after"]) >= 1
        assert s < ANSWER_S, f"a refusal took {s:.1f} s: it must not wait for the renders ahead"
    assert health == 200
    assert not left, left


@pytest.mark.timeout(240)
def test_egl_missing(tmp_path_factory: pytest.TempPathFactory) -> None:
    root = tmp_path_factory.mktemp("no-egl")
    s = Server(root, NO_EGL)
    try:
        up = upload(s.base, "g.asc", asc_good()).json()
        assert wait_done(s.base, up["id"], up["owner_key"])["status"] == "ready"
        log_before = s.log.read_text(errors="replace")
        with PeakSampler(s, server_growth=True) as peak:
            t0 = time.monotonic()
            r = httpx.get(f"{s.base}/api/datasets/{up['id']}/thumbnail.png",
                          params={"key": up["owner_key"]}, timeout=30)
            seconds = time.monotonic() - t0
        again = httpx.get(f"{s.base}/api/datasets/{up['id']}/thumbnail.png",
                          params={"key": up["owner_key"], "w": 64}, timeout=30)
        health = httpx.get(s.base + "/api/health", timeout=10).status_code
        logged = s.log.read_text(errors="replace")[len(log_before):]
        left = data_scratch(s) + [str(p.relative_to(s.data)) for p in (s.data / "cache").rglob("*.png")]
        detail = assert_error_json(r) if r.status_code == 503 else r.text[:200]
        record(Outcome("egl-missing", "api", r.status_code, detail, round(seconds, 3), peak.mib, left),
               issue=True)
        assert r.status_code == 503 and again.status_code == 503, r.text[:300]
        assert "no EGL OpenGL context" in detail and "install" in detail, detail
        assert "/nonexistent" not in r.text, "a server path in the answer"
        assert "retry-after" not in r.headers  # waiting will not help
        assert seconds < ANSWER_S
        assert health == 200
        assert "Traceback" not in logged, logged[-2000:]
        assert not left, left
    finally:
        s.stop()

    # the CLI: exit 2, one line, no picture
    out = root / "cli"
    out.mkdir()
    source = out / "g.asc"
    source.write_bytes(asc_good())
    code, err, _, _ = run_forked(["build", str(source), "-o", str(out / "tileset")], timeout=120)
    assert code == 0, err
    png = out / "x.png"
    saved = {k: os.environ.get(k) for k in NO_EGL}
    os.environ.update(NO_EGL)
    try:
        code, err, seconds, peak_mib = run_forked(
            ["render", str(out / "tileset"), "-o", str(png), "--size", "32x32"], timeout=60)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    line = one_line(err)
    left = scratch_left(out) + ([png.name] if png.exists() else [])
    record(Outcome("egl-missing", "cli", code, line, round(seconds, 3), round(peak_mib, 1), left),
           issue=True)
    assert code == 2, err
    assert "no EGL OpenGL context" in line, line
    assert seconds < ANSWER_S
    assert not left, left


def test_nothing_cached_past_the_bound_after_the_burst(srv: Server) -> None:
    # the queued renders of the burst, once drawn, went into the same bounded cache
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and any(p.name.startswith(".tmp") for p in
                                              (srv.data / "cache").rglob("*")):
        time.sleep(0.2)
    assert cached_pngs(srv) <= CACHE_MB << 20
    assert not data_scratch(srv)
