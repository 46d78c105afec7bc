"""Marks drawn by the server renderer vs the viewer's overlay: the same view, the same marks, the same pixels.

For a map and an oblique 3D view of a terrain, marks of each kind (a point,
a polyline, a polygon, each titled) are placed on the surface with the
viewer's own ``pick`` at known canvas pixels, handed to the page
(``window.isohypse.marksLayer.setMarks``) and, with the page's view state
(``getState``), to the render service, as a saved view's thumbnail is made
(3D edges draped on the server's surface sampler). Each side's marks are where its picture with marks
differs from its picture without; the two footprints are compared.

Tolerance. Antialiasing (Skia's coverage vs 4x supersampling), the two font
rasterisers (Skia vs FreeType through Pillow) and the two height samplers
(the drawn tiles vs the full-resolution leaves) move edges by up to a pixel,
so the comparison forgives one pixel of displacement and no more:

- the footprints overlap with an intersection over union >= 0.88, and at
  least 97 % of each side's footprint lies within 1 px of the other's;
- over the union of the footprints, the colour difference of each pixel to
  the best match in the other picture's 3x3 neighbourhood (largest channel,
  the worse of the two directions) is on average <= 20/255, and <= 32/255
  for at least 80 % of the pixels (glyph edges are most of the rest);
- the point's disc is its category's colour in both pictures, where the
  page's ``project`` puts it.

Measured on SwiftShader and llvmpipe (Debian 12): IoU 0.93-0.94, 98.8-99.0 %
within 1 px, neighbourhood difference 14-17/255 on average, 85-88 % within
32/255. On failure the pictures and the difference go to
``tests/output/marks-parity-<case>.*.png``.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import pytest

from .conftest import OUTPUT, add_css, save_png, terrain_surface
from .marks_support import frames, pick

pytestmark = pytest.mark.browser

PAGE_BACKGROUND = (0xF4, 0xF2, 0xEE)  # #view in web/src/view.css, behind the transparent canvas
MIN_IOU = 0.88
MIN_WITHIN_1PX = 0.97
MAX_MEAN = 20.0  # of 255, to the best match in the other picture's 3x3 neighbourhood
WITHIN = 32
MIN_WITHIN = 0.80

# canvas pixels (640x400) where the marks' vertices are picked, in each view
SPOTS = {
    "map": ([(180, 120)], [(200, 300), (320, 250), (470, 290)], [(300, 80), (430, 70), (460, 170), (320, 180)]),
    "oblique_3d": ([(220, 200)], [(170, 330), (330, 280), (480, 300)], [(300, 140), (420, 120), (450, 200), (320, 220)]),
}


@pytest.fixture(scope="module")
def terrain(tileset) -> str:
    from isohypse.tiling import TilingOptions

    return tileset("marks-parity", lambda: terrain_surface(12000, origin=(780000.0, 3260000.0)),
                   options=TilingOptions(tile_triangles=2048))


def _oblique(viewer) -> None:
    viewer.set_view({"projection": "3d", "tilt": 50, "heading": 20})


CASES = {"map": None, "oblique_3d": _oblique}




def marks_of(viewer, case: str) -> list[dict[str, Any]]:
    point, line, ring = SPOTS[case]
    return [
        {"id": "1" * 32, "version": 1, "kind": "point", "title": "scour hole", "category": "error",
         "coordinates": [pick(viewer, *p) for p in point]},
        {"id": "2" * 32, "version": 1, "kind": "polyline", "title": "channel centreline", "category": "refine",
         "coordinates": [pick(viewer, *p) for p in line]},
        {"id": "3" * 32, "version": 1, "kind": "polygon", "title": "marsh <b>?</b>", "category": "feature",
         "coordinates": [pick(viewer, *p) for p in ring]},
    ]


def png_image(png: bytes) -> np.ndarray:
    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"))


def footprint(with_marks: np.ndarray, without: np.ndarray) -> np.ndarray:
    return np.any(np.abs(with_marks.astype(np.int16) - without.astype(np.int16)) > 8, axis=2)


def grow(mask: np.ndarray) -> np.ndarray:
    """The mask and its 8 neighbours (1 px dilation)."""
    p = np.pad(mask, 1)
    h, w = mask.shape
    return np.any([p[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=0)


def nearest_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel, the largest channel difference of ``a`` to the best match in ``b``'s 3x3 neighbourhood."""
    h, w = a.shape[:2]
    p = np.pad(b.astype(np.int16), ((1, 1), (1, 1), (0, 0)), mode="edge")
    ai = a.astype(np.int16)
    return np.min([np.abs(ai - p[dy:dy + h, dx:dx + w]).max(axis=2) for dy in range(3) for dx in range(3)], axis=0)


@pytest.mark.parametrize("case", list(CASES))
def test_server_marks_match_the_browser(case: str, request, viewer, tiles_root) -> None:
    from isohypse.render.service import RenderService

    dataset = request.getfixturevalue("terrain")
    viewer.open(f"/view/{dataset}")
    setup = CASES[case]
    if setup is not None:
        setup(viewer)
    add_css(viewer.page, "#view > :not(canvas#map):not(canvas.marks-overlay) { visibility: hidden !important; }")
    records = marks_of(viewer, case)
    frames(viewer)
    browser_without = viewer.canvas_image()
    viewer.js("(m) => window.isohypse.marksLayer.setMarks(m)", records)
    frames(viewer)
    browser = viewer.canvas_image()
    state = viewer.js("() => window.isohypse.getState()")

    # what a saved view is: the page's view state and its marks, through the service as the thumbnail route
    h, w = browser.shape[:2]
    folder = tiles_root / dataset
    with RenderService(workers=1) as svc:
        server_without = png_image(svc.render(svc.job(folder, w, h, state, PAGE_BACKGROUND)))
        server = png_image(svc.render(svc.job(folder, w, h, state, PAGE_BACKGROUND, marks=records)))
        style = svc.mark_style

    fb, fs = footprint(browser, browser_without), footprint(server, server_without)
    union = fb | fs
    iou = float((fb & fs).sum() / max(1, union.sum()))
    within_1px = min(float((fs & grow(fb)).sum() / max(1, fs.sum())), float((fb & grow(fs)).sum() / max(1, fb.sum())))
    near = np.maximum(nearest_difference(server, browser), nearest_difference(browser, server))[union]
    mean, within = float(near.mean()), float((near <= WITHIN).mean())
    print(f"marks parity {case}: footprints {int(fb.sum())} px (browser) / {int(fs.sum())} px (server), "
          f"IoU {iou:.3f}, {within_1px:.2%} within 1 px, neighbourhood difference {mean:.1f}/255 "
          f"on average, {within:.1%} within {WITHIN}/255")
    if iou < MIN_IOU or within_1px < MIN_WITHIN_1PX or mean > MAX_MEAN or within < MIN_WITHIN:
        diff = np.abs(server.astype(np.int16) - browser.astype(np.int16))
        save_png(OUTPUT / f"marks-parity-{case}.server.png", server)
        save_png(OUTPUT / f"marks-parity-{case}.browser.png", browser)
        save_png(OUTPUT / f"marks-parity-{case}.diff.png", np.clip(diff * 4, 0, 255).astype(np.uint8))
    assert fb.sum() > 500 and fs.sum() > 500, "marks missing from a picture"
    assert iou >= MIN_IOU, f"{case}: footprints overlap only {iou:.3f} (IoU), want >= {MIN_IOU}"
    assert within_1px >= MIN_WITHIN_1PX, f"{case}: only {within_1px:.2%} of a footprint within 1 px of the other"
    assert mean <= MAX_MEAN, f"{case}: neighbourhood difference {mean:.1f} > {MAX_MEAN}/255"
    assert within >= MIN_WITHIN, f"{case}: only {within:.1%} of the marks' pixels within {WITHIN}/255"
    # the point is where the page puts it, in its category's colour, on both sides
    at = viewer.js("(p) => window.isohypse.project(p[0], p[1], p[2])", records[0]["coordinates"][0])
    want = np.array([int(style.category_colour("error")[k]) for k in range(3)])
    for img in (server, browser):
        x, y = int(at[0]), int(at[1])
        assert np.abs(img[y - 1:y + 2, x - 1:x + 2].astype(int) - want).max(axis=2).min() <= 12
