"""End to end: the real ``isohypse serve`` process, a real upload, SSE to ready, the viewer.

The server starts on a free port with an empty data directory, a real mesh
from ``../shared/data/real/`` is uploaded with multipart, the events stream
is followed until ``ready``, the tiles are fetched, and Chromium opens
``/view/{id}`` until ``window.isohypse.ready`` resolves.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import httpx
import pytest

from conftest import CHROMIUM_ARGS, REPO, free_port
from service_support import server

MESH = "pennsylvania-terrain-stl/example.stl"
SECOND = "shediac-nb-topobathy-geotiff/TopoBathy.tif"


def follow_events(base: str, dataset_id: str, timeout: float = 120.0) -> list[tuple[str, dict]]:
    """Read the SSE stream of a dataset until it closes; (event, data) pairs."""
    events: list[tuple[str, dict]] = []
    name = "message"
    with httpx.stream("GET", f"{base}/api/datasets/{dataset_id}/events",
                      timeout=httpx.Timeout(timeout, connect=5)) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("event:"):
                name = line[6:].strip()
            elif line.startswith("data:"):
                events.append((name, json.loads(line[5:])))
    return events


def viewer_exposes_api() -> str | None:
    """None when the built viewer sets window.isohypse, else why not (for the skip)."""
    dist = REPO / "web" / "dist"
    html = dist / "view.html"
    if not html.is_file():
        return "web/dist/view.html is not built"
    text = html.read_text()
    scripts = re.findall(r'src="/(assets/[^"]+\.js)"', text)
    bundle = text + "".join((dist / s).read_text() for s in scripts if (dist / s).is_file())
    if "isohypse=" not in bundle.replace(" ", "") and "window.isohypse" not in bundle:
        return "the built viewer (web/dist/view.html) does not expose window.isohypse yet"
    return None


def test_upload_events_tiles_and_viewer(tmp_path: Path, real_data: Path, chromium: str) -> None:
    port = free_port()
    with server(tmp_path / "data", port, extra=["--no-demo"]) as srv:
        base = srv.base
        assert httpx.get(f"{base}/api/datasets").json()["datasets"] == []
        mesh = real_data / MESH
        with open(mesh, "rb") as fh:
            r = httpx.post(f"{base}/api/datasets", files={"file": (mesh.name, fh)},
                           data={"name": "Pennsylvania"}, timeout=60)
        assert r.status_code == 202, r.text
        dataset_id = r.json()["id"]

        events = follow_events(base, dataset_id)
        names = [n for n, _ in events]
        assert names[-1] == "ready", (names, events[-1], srv.output())
        progress = [d["progress"] for n, d in events if n == "progress"]
        assert progress == sorted(progress), "progress must not go backwards"
        final = events[-1][1]
        assert final["summary"]["triangles"] > 0 and final["progress"] == 1.0

        tileset = httpx.get(f"{base}/tiles/{dataset_id}/tileset.json")
        assert tileset.status_code == 200 and tileset.headers["content-encoding"] == "gzip"
        uri = tileset.json()["root"]["content"]["uri"]
        glb = httpx.get(f"{base}/tiles/{dataset_id}/{uri}")
        assert glb.status_code == 200 and glb.content[:4] == b"glTF"
        assert glb.headers["content-type"] == "model/gltf-binary"
        assert httpx.get(f"{base}/tiles/{dataset_id}/{uri}",
                         headers={"If-None-Match": glb.headers["etag"]}).status_code == 304

        page = httpx.get(f"{base}/view/{dataset_id}")
        assert page.status_code == 200 and "text/html" in page.headers["content-type"]
        start = httpx.get(f"{base}/")
        assert start.status_code == 200 and "text/html" in start.headers["content-type"]

        from playwright.sync_api import sync_playwright

        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            try:
                start_page_uploads_and_follows(browser, base, dataset_id,
                                               real_data / SECOND)
                why_not = viewer_exposes_api()
                if why_not:
                    pytest.skip(f"viewer part skipped until the viewer lands: {why_not}")
                page_ = browser.new_page(viewport={"width": 640, "height": 480})
                errors: list[str] = []
                page_.on("pageerror", lambda e: errors.append(str(e)))
                page_.goto(f"{base}/view/{dataset_id}")
                page_.wait_for_function("() => window.isohypse && window.isohypse.ready",
                                        timeout=60_000)
                page_.evaluate("async () => { await window.isohypse.ready; }")
                assert errors == [], errors
            finally:
                browser.close()


def start_page_uploads_and_follows(browser, base: str, ready_id: str, upload: Path) -> None:
    """The start page lists the ready dataset, uploads through the form, follows SSE to ready."""
    page = browser.new_page(viewport={"width": 1000, "height": 700})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{base}/")
    row = page.locator(f'li.dataset[data-id="{ready_id}"]')
    row.wait_for(timeout=20_000)
    assert row.get_attribute("data-status") == "ready"
    assert row.locator("a.title").get_attribute("href") == f"/view/{ready_id}"
    assert "ready" in row.locator(".status .text").inner_text()
    # its thumbnail, rendered by the server, is shown once loaded
    row.locator(".thumb:not(.loading) img").wait_for(timeout=60_000)
    assert row.locator(".thumb img").evaluate("(i) => i.naturalWidth") == 240
    page.set_input_files("#file", str(upload))
    page.fill("#name", "Uploaded from the page")
    page.click("#upload-button")
    new_row = page.locator("li.dataset", has_text="Uploaded from the page")
    new_row.wait_for(timeout=30_000)
    # The row turns ready without a reload: that is the event stream at work.
    page.wait_for_function(
        """() => [...document.querySelectorAll('li.dataset')].some(
             li => li.textContent.includes('Uploaded from the page') && li.dataset.status === 'ready')""",
        timeout=120_000,
    )
    listed = httpx.get(f"{base}/api/datasets").json()["datasets"]
    assert any(d["name"] == "Uploaded from the page" and d["status"] == "ready" for d in listed)
    assert errors == [], errors
    page.close()
