"""A saved view with marks of each kind: the page opened on its link vs ``thumbnail.png?view=<id>``.

End to end through a real ``isohypse serve``: a small hill is uploaded and
built, marks (a point, a polyline, a polygon, titled) are placed with the
viewer's ``pick`` and stored through the API with two saved views of the
same state, one showing every mark and one none. The page is opened on each
view's link (``/view/<id>#sv=<view id>``), its map canvas and marks overlay
captured; the server's thumbnail of each view at the canvas's size is
fetched. The marks are where each side's picture of the full view differs
from its picture of the empty one, compared with the tolerance of
``test_marks_parity.py`` (forgiving one pixel of displacement).

Map view only: in 3D this grid is drawn at a coarse level, and the page
drapes edges on the drawn tiles while the server drapes them on the
full-resolution leaves, so a polygon on the hill's flank sits a few pixels
apart (measured IoU 0.85); ``test_marks_parity.py`` compares 3D on a finely
tiled terrain where the two agree.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from conftest import free_port
from service_support import ServerProcess, write_asc

from .conftest import OUTPUT, VIEWPORT, add_css, save_png
from .test_marks_parity import (
    MAX_MEAN,
    MIN_IOU,
    MIN_WITHIN,
    MIN_WITHIN_1PX,
    WITHIN,
    footprint,
    frames,
    grow,
    nearest_difference,
    pick,
    png_image,
)

pytestmark = pytest.mark.browser

N = 64
CELL = 20.0
X0, Y0 = 640000.0, 5100000.0
HIDE_FURNITURE = "#view > :not(canvas#map):not(canvas.marks-overlay) { visibility: hidden !important; }"


def _grid(path: Path) -> Path:
    """A 64 x 64 ESRI ASCII grid: a hill over a rippled plain."""
    yy, xx = np.mgrid[0:N, 0:N]
    z = 120.0 * np.exp(-(((xx - 28) ** 2 + (yy - 34) ** 2) / 120.0)) + 4 * np.sin(xx / 5.0) * np.cos(yy / 7.0) - 10
    return write_asc(path, z, X0, Y0, CELL)


@pytest.fixture(scope="module")
def hill_service(tmp_path_factory, web_dist) -> Iterator[tuple[ServerProcess, str]]:
    root = tmp_path_factory.mktemp("saved-view")
    srv = ServerProcess(root / "data", free_port(), extra=["--no-demo"], env={"ISOHYPSE_WEB_DIR": str(web_dist)})
    try:
        grid = _grid(root / "hill.asc")
        with open(grid, "rb") as fh:
            r = httpx.post(f"{srv.base}/api/datasets", files={"file": (grid.name, fh)}, data={"name": "hill"},
                           timeout=60)
        assert r.status_code == 202, r.text
        dataset = r.json()["id"]
        deadline = time.monotonic() + 120
        while (d := httpx.get(f"{srv.base}/api/datasets/{dataset}").json())["status"] != "ready":
            assert d["status"] != "failed" and time.monotonic() < deadline, d
            time.sleep(0.3)
        yield srv, dataset
    finally:
        srv.stop()


CASES: dict[str, Any] = {"map": None}
SPOTS = {
    "map": ([(250, 110)], [(170, 300), (320, 240), (480, 300)], [(380, 70), (470, 80), (480, 160), (390, 150)]),
}


class _Viewer:
    """Enough of tests/browser/conftest.py's Viewer for ``pick`` and ``frames``."""

    def __init__(self, page: Any) -> None:
        self.page = page

    def js(self, expr: str, arg: Any = None) -> Any:
        return self.page.evaluate(expr, arg)


def _open(page: Any, url: str) -> np.ndarray:
    """The canvas and overlay of the page opened fresh on ``url``, once everything is drawn."""
    import io

    from PIL import Image

    page.goto("about:blank")
    page.goto(url)
    page.wait_for_function("() => window.isohypse && window.isohypse.annotations")
    page.evaluate("() => window.isohypse.annotations.ready")
    page.evaluate("() => window.isohypse.ready")
    add_css(page, HIDE_FURNITURE)
    frames(_Viewer(page), 6)
    png = page.locator("canvas#map").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


@pytest.mark.parametrize("case", list(CASES))
def test_thumbnail_of_a_saved_view_matches_the_page(case: str, browser, hill_service) -> None:
    srv, dataset = hill_service
    ctx = browser.new_context(viewport=VIEWPORT, device_scale_factor=1)
    try:
        page = ctx.new_page()
        page.goto(f"{srv.base}/view/{dataset}")
        page.wait_for_function("() => window.isohypse !== undefined")
        page.evaluate("() => window.isohypse.ready")
        if CASES[case] is not None:
            CASES[case](page)
        v = _Viewer(page)
        point, line, ring = SPOTS[case]
        marks = [
            {"kind": "point", "title": "scour hole", "category": "error", "coordinates": [pick(v, *p) for p in point]},
            {"kind": "polyline", "title": "channel centreline", "category": "refine",
             "coordinates": [pick(v, *p) for p in line]},
            {"kind": "polygon", "title": "marsh <img src=x onerror=alert(1)>", "category": "feature",
             "coordinates": [pick(v, *p) for p in ring]},
        ]
        state = page.evaluate("() => window.isohypse.getState()")
        api = f"{srv.base}/api/datasets/{dataset}"
        made = [httpx.post(f"{api}/annotations", json=m) for m in marks]
        assert all(r.status_code == 201 for r in made), [r.text for r in made]
        views = {}
        for name, shown in (("all", None), ("none", [])):
            r = httpx.post(f"{api}/views", json={"name": f"{case} {name}", "state": state, "marks": shown})
            assert r.status_code == 201, r.text
            views[name] = r.json()["id"]

        browser_all = _open(page, f"{srv.base}/view/{dataset}#sv={views['all']}")
        browser_none = _open(page, f"{srv.base}/view/{dataset}#sv={views['none']}")
        h, w = browser_all.shape[:2]

        def thumbnail(view_id: str) -> np.ndarray:
            r = httpx.get(f"{api}/thumbnail.png", params={"w": w, "h": h, "view": view_id}, timeout=120)
            assert r.status_code == 200, r.text
            return png_image(r.content)

        server_all, server_none = thumbnail(views["all"]), thumbnail(views["none"])
        for r in made:
            httpx.delete(f"{api}/annotations/{r.json()['id']}", params={"version": 1})
    finally:
        ctx.close()

    fb, fs = footprint(browser_all, browser_none), footprint(server_all, server_none)
    union = fb | fs
    iou = float((fb & fs).sum() / max(1, union.sum()))
    within_1px = min(float((fs & grow(fb)).sum() / max(1, fs.sum())), float((fb & grow(fs)).sum() / max(1, fb.sum())))
    near = np.maximum(nearest_difference(server_all, browser_all), nearest_difference(browser_all, server_all))[union]
    mean, within = float(near.mean()), float((near <= WITHIN).mean())
    print(f"saved view {case}: footprints {int(fb.sum())} px (page) / {int(fs.sum())} px (thumbnail), "
          f"IoU {iou:.3f}, {within_1px:.2%} within 1 px, neighbourhood difference {mean:.1f}/255, "
          f"{within:.1%} within {WITHIN}/255")
    if iou < MIN_IOU or within_1px < MIN_WITHIN_1PX or mean > MAX_MEAN or within < MIN_WITHIN:
        save_png(OUTPUT / f"saved-view-{case}.server.png", server_all)
        save_png(OUTPUT / f"saved-view-{case}.browser.png", browser_all)
    assert fb.sum() > 500 and fs.sum() > 500, "marks missing from a picture"
    assert iou >= MIN_IOU, f"{case}: footprints overlap only {iou:.3f} (IoU), want >= {MIN_IOU}"
    assert within_1px >= MIN_WITHIN_1PX, f"{case}: only {within_1px:.2%} of a footprint within 1 px of the other"
    assert mean <= MAX_MEAN, f"{case}: neighbourhood difference {mean:.1f} > {MAX_MEAN}/255"
    assert within >= MIN_WITHIN, f"{case}: only {within:.1%} of the marks' pixels within {WITHIN}/255"
