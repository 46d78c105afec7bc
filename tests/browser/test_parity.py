"""Server renderer vs the browser viewer: the same view and parameters give the same picture.

For each golden case of the viewer (``test_viewer.py``) the page is put in
that state through ``window.isohypse`` (``setParams``, ``setView``,
``ready``); its exact view and parameters are read back with ``getView`` and
``getParams`` and handed to the server renderer (moderngl, EGL) at the
canvas's size, over the page background. Tolerance (issue 5): mean absolute
difference at most 4/255 in every channel, and at least 99 % of the pixels
within 16/255 in every channel. On failure the server image, the browser
image and the difference go to ``tests/output/parity-<case>.*.png``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from .conftest import OUTPUT, add_css, icosahedron_surface, real_sample, save_png, terrain_surface

pytestmark = pytest.mark.browser

PAGE_BACKGROUND = (0xF4, 0xF2, 0xEE)  # #view in web/src/view.css, behind the transparent canvas
MAX_MEAN = 4.0  # of 255, per channel
MIN_WITHIN = 0.99
WITHIN = 16


def _fine():
    from isohypse.tiling import TilingOptions

    return TilingOptions(horizontal_tolerance=0.0005, vertical_tolerance=0.0005)


@pytest.fixture(scope="module")
def ico(tileset) -> str:
    # the same tileset id and options as test_viewer.py: built once per session
    return tileset("ico", lambda: icosahedron_surface(5), options=_fine())


@pytest.fixture(scope="module")
def shediac(tileset) -> str:
    path = real_sample("shediac-nb-topobathy-geotiff/TopoBathy.tif")
    return tileset("shediac", lambda: path)


@pytest.fixture(scope="module")
def terrain(tileset) -> str:
    """A several-level terrain far from the origin (its own id: finer tolerances than test_viewer.py's)."""
    from isohypse.tiling import TilingOptions

    opts = TilingOptions(tile_triangles=1024, horizontal_tolerance=0.001, vertical_tolerance=0.0005)
    return tileset("parity-terrain", lambda: terrain_surface(24000, origin=(780000.0, 3260000.0)), options=opts)


@pytest.fixture(scope="module")
def server_renderer():
    from isohypse.render.renderer import TerrainRenderer
    from isohypse.render.tileset import TileStore

    r = TerrainRenderer(TileStore())
    yield r
    r.close()


def _icosahedron_3d(viewer) -> None:
    off = [None] + [{"enabled": False}] * 4
    viewer.set_params({"tiers": off, "light": {"ambient": 1.0}, "water": {"specular": 0}, "land": {"specular": 0}})
    viewer.set_view({"projection": "3d", "tilt": 90, "heading": 0, "distance": 6.0})


def _contours_only(viewer) -> None:
    viewer.set_params({"opacity": 0})


def _oblique(viewer) -> None:
    viewer.set_view({"projection": "3d", "tilt": 55, "heading": 30})


def _zoomed_3d(viewer) -> None:
    """Close and oblique: tiles of several levels at once, chosen by the LOD rule on both sides."""
    v = viewer.js("() => window.isohypse.getView()")
    viewer.set_view({"projection": "3d", "tilt": 60, "heading": 40, "distance": v["distance"] * 0.25})


def _zoomed_map(viewer) -> None:
    v = viewer.js("() => window.isohypse.getView()")
    t = v["target"]
    viewer.set_view({"target": [t[0] + 2000, t[1] - 1500, t[2]], "distance": v["distance"] * 0.15})


def _coarse_3d(viewer) -> None:
    """Contours off: screen-space error alone picks coarse tiles far away, fine ones near."""
    viewer.set_params({"contours": False})
    v = viewer.js("() => window.isohypse.getView()")
    viewer.set_view({"projection": "3d", "tilt": 75, "heading": 10, "distance": v["distance"] * 0.4})


CASES: dict[str, tuple[str, Callable[[Any], None] | None]] = {
    "icosahedron_map": ("ico", None),
    "icosahedron_3d": ("ico", _icosahedron_3d),
    "icosahedron_contours_only": ("ico", _contours_only),
    "shediac_map": ("shediac", None),
    "shediac_oblique": ("shediac", _oblique),
    "terrain_map": ("terrain", None),
    "terrain_zoomed_map": ("terrain", _zoomed_map),
    "terrain_zoomed_3d": ("terrain", _zoomed_3d),
    "terrain_coarse_3d": ("terrain", _coarse_3d),
}


def compare(name: str, server: np.ndarray, browser: np.ndarray) -> tuple[np.ndarray, float]:
    assert server.shape == browser.shape, (server.shape, browser.shape)
    diff = np.abs(server.astype(np.int16) - browser.astype(np.int16))
    mean = diff.reshape(-1, 3).mean(axis=0)
    within = float((diff.max(axis=2) <= WITHIN).mean())
    return mean, within


@pytest.mark.parametrize("case", list(CASES))
def test_server_matches_browser(case: str, request, viewer, tiles_root, server_renderer) -> None:
    from isohypse.render.renderer import Scene
    from isohypse.render.tileset import Tileset

    fixture, setup = CASES[case]
    dataset = request.getfixturevalue(fixture)
    viewer.open(f"/view/{dataset}")
    if setup is not None:
        setup(viewer)
    # the map furniture (north arrow, scale bar, read-off) sits over the canvas: not part of the picture
    add_css(viewer.page, "#view > :not(canvas#map) { visibility: hidden !important; }")
    browser = viewer.canvas_image()
    view = viewer.js("() => window.isohypse.getView()")
    params = viewer.js("() => window.isohypse.getParams()")
    h, w = browser.shape[:2]
    ts = Tileset(tiles_root / dataset)
    server = server_renderer.render(Scene(ts, view, params, w, h, PAGE_BACKGROUND))
    mean, within = compare(case, server, browser)
    if mean.max() > MAX_MEAN or within < MIN_WITHIN:
        save_png(OUTPUT / f"parity-{case}.server.png", server)
        save_png(OUTPUT / f"parity-{case}.browser.png", browser)
        d = np.abs(server.astype(np.int16) - browser.astype(np.int16))
        save_png(OUTPUT / f"parity-{case}.diff.png", np.clip(d * 4, 0, 255).astype(np.uint8))
    levels = sorted(set(server_renderer.last.levels))
    print(f"parity {case}: mean abs diff {np.round(mean, 2).tolist()} /255, "
          f"{within:.2%} within {WITHIN}/255, {server_renderer.last.tiles} tiles of levels {levels}")
    assert mean.max() <= MAX_MEAN, f"{case}: mean absolute difference {mean.round(2)} > {MAX_MEAN}/255"
    assert within >= MIN_WITHIN, f"{case}: only {within:.2%} of pixels within {WITHIN}/255"
