"""Contour lines in the viewer (Chromium/SwiftShader): map-mode weights per tier and zoom, flats.

The same generated surfaces as ``tests/test_render_lines.py`` (``lines_support``),
drawn by the viewer page; the exact contours are mapped to the canvas through
the server renderer's camera for the view the page reports (the parity tests
hold the two cameras to the same pixels).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import picture_metrics as pm
from lines_support import COLOURS, ORIGIN, SURFACES, WHITE, contours_px, own_levels

from .conftest import OUTPUT, add_css, save_png

pytestmark = pytest.mark.browser

PAGE = (0xF4, 0xF2, 0xEE)  # behind the transparent canvas: contours only shows it between lines


@pytest.fixture(scope="module")
def ramp(tileset) -> str:
    return tileset("lines-ramp", SURFACES["ramp"])


@pytest.fixture(scope="module")
def basin(tileset) -> str:
    return tileset("lines-basin", SURFACES["basin"])


def contours_only(viewer: Any) -> None:
    # the paper's base interval: these tests measure each tier, which must not change with the view
    viewer.set_params({"opacity": 0, "baseInterval": None, "tiers": [{"color": c} for c in COLOURS]})
    # the map furniture sits over the canvas: not part of the picture
    add_css(viewer.page, "#view > :not(canvas#map) { visibility: hidden !important; }")


def page_scene(viewer: Any, tiles_root: Any, dataset: str, img: np.ndarray) -> Any:
    from isohypse.render.renderer import Scene
    from isohypse.render.tileset import Tileset

    view = viewer.js("() => window.isohypse.getView()")
    params = viewer.js("() => window.isohypse.getParams()")
    return Scene(Tileset(tiles_root / dataset), view, params, img.shape[1], img.shape[0], WHITE)


def test_map_weights_hold_from_1x_to_64x_in_the_browser(viewer, ramp, tiles_root) -> None:
    surface = SURFACES["ramp"]()
    viewer.open(f"/view/{ramp}")
    assert viewer.js("() => window.isohypse.getParams().fading.mode") == "map"
    contours_only(viewer)
    base = viewer.js("() => window.isohypse.getView()")
    widths: dict[tuple[int, int], float] = {}
    for zoom in (1, 16, 64):
        # centred between a tier-1 line (100 m, x = 450 m) and a tier-3 one (110 m)
        target = [ORIGIN[0] + 475.0, ORIGIN[1] + 500.0, 105.0] if zoom < 64 else None
        for i, x in ((0, 450.0), (2, 500.0)):
            if zoom == 64:
                target = [ORIGIN[0] + x + 2.0, ORIGIN[1] + 500.0, 100.0]
            viewer.set_view({"target": target, "distance": base["distance"] / zoom})
            img = viewer.canvas_image()
            scene = page_scene(viewer, tiles_root, ramp, img)
            lines = contours_px(scene, surface, own_levels(scene, i, 1.0, 219.0))
            strength = pm.ink_strength(img, COLOURS[i], background=PAGE)
            w = pm.line_width_across(strength, pm.walk(lines, img.shape[:2]))
            widths[(i, zoom)] = w
            if math.isnan(w) or not (0.9 <= w <= 3.0):
                save_png(OUTPUT / f"browser-lines-t{i + 1}-{zoom}x.png", img)
    for zoom in (1, 16, 64):
        major, minor = widths[(0, zoom)], widths[(2, zoom)]
        assert 2.0 <= major <= 3.0, widths
        assert 1.0 <= minor <= 1.5, widths
        assert major / minor >= 1.7, widths


def test_a_flat_on_a_level_is_not_painted_in_the_browser(viewer, basin) -> None:
    viewer.open(f"/view/{basin}")
    viewer.set_params({"opacity": 0, "density": {"enabled": False},
                       "tiers": [{"color": "#000000"}] + [{"enabled": False}] * 4})
    add_css(viewer.page, "#view > :not(canvas#map) { visibility: hidden !important; }")
    for projection, tilt in (("map", 0), ("3d", 55)):
        viewer.set_view({"projection": projection, "tilt": tilt})
        img = viewer.canvas_image()
        ink = pm.ink_strength(img, "#000000", background=PAGE)
        mask = pm.ink_mask(ink, 0.25)
        # the floor (about a third of the basin) painted would be a blob many line widths deep
        assert pm.blob_fraction(mask, 1.5) < 0.01, projection
        assert 0 < mask.mean() < 0.1, (projection, mask.mean())
