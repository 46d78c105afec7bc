"""Re-make the README's screenshots from a real ``isohypse serve`` with the demo datasets.

    .venv/bin/python scripts/readme_screenshots.py

Builds the web app (the server serves web/dist), starts the server on a free port with an empty temporary data directory,
waits until the demo datasets are ready, and writes docs/images/viewer.png
(the Salish Sea grid in the viewer, 1100x760) and docs/images/start-page.png.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from browser.conftest import chromium_args  # noqa: E402
from conftest import free_port  # noqa: E402
from service_support import server  # noqa: E402

IMAGES = REPO / "docs" / "images"


def wait_ready(base: str, timeout: float = 180.0) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        items = httpx.get(f"{base}/api/datasets", timeout=5).json()
        items = items.get("datasets", items) if isinstance(items, dict) else items
        if items and all(d["status"] == "ready" for d in items):
            return items
        if any(d["status"] == "failed" for d in items):
            raise SystemExit(f"a demo dataset failed: {items}")
        time.sleep(0.5)
    raise SystemExit("demo datasets not ready in time")


def main() -> None:
    from playwright.sync_api import sync_playwright

    IMAGES.mkdir(parents=True, exist_ok=True)
    subprocess.run(["npm", "run", "-s", "build"], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    with tempfile.TemporaryDirectory(prefix="isohypse-shots-") as tmp, server(Path(tmp) / "data", free_port()) as s:
        items = wait_ready(s.base)
        salish = next(d for d in items if "Salish" in d["name"])
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=chromium_args())
            page = browser.new_page(viewport={"width": 1100, "height": 760}, device_scale_factor=1)
            page.goto(f"{s.base}/view/{salish['id']}")
            page.wait_for_function("() => window.isohypse !== undefined")
            page.evaluate("() => window.isohypse.ready")
            page.screenshot(path=str(IMAGES / "viewer.png"))
            page.goto(f"{s.base}/")
            n = len(items)
            page.wait_for_function(f"() => document.querySelectorAll('img:not([hidden])').length >= {n}", timeout=90_000)
            time.sleep(0.5)
            page.screenshot(path=str(IMAGES / "start-page.png"))
            browser.close()
    print(f"wrote {IMAGES / 'viewer.png'} and {IMAGES / 'start-page.png'}")


if __name__ == "__main__":
    main()
