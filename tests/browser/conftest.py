"""Browser-test fixtures: the built web app, test tilesets, a static server, Chromium.

Everything is session scoped and built once: ``npm run build`` into a session
folder (so a concurrent build of ``web/dist`` by someone else cannot break a
run), tilesets built with ``isohypse.build.build`` into a session folder, one
static server serving both, one Chromium (Debian's, SwiftShader).

``ISOHYPSE_UPDATE_GOLDEN=1`` rewrites the golden images instead of comparing.
"""

from __future__ import annotations

import importlib.util
import io
import json
import os
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from .static_server import StaticServer

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden"
OUTPUT = REPO / "tests" / "output"
# the canvas is 640x400: the side panel takes 300 px
VIEWPORT = {"width": 940, "height": 400}
PHI = (1 + 5**0.5) / 2


def _load_tests_conftest():
    """tests/conftest.py, however pytest named that module."""
    spec = importlib.util.spec_from_file_location("_isohypse_tests_conftest", REPO / "tests" / "conftest.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_TESTS_CONFTEST = _load_tests_conftest()
real_sample = _TESTS_CONFTEST.real_sample
terrain_module = _TESTS_CONFTEST.terrain_module


def add_css(page, css: str) -> None:
    """Add a style sheet to the page through the CSSOM (a constructed sheet).

    The service's Content-Security-Policy (``style-src 'self'``) refuses
    inline ``<style>`` elements, which ``page.add_style_tag`` makes; the
    CSSOM is allowed, as it is to the app itself.
    """
    page.evaluate(
        "css => { const s = new CSSStyleSheet(); s.replaceSync(css);"
        " document.adoptedStyleSheets = [...document.adoptedStyleSheets, s]; }",
        css,
    )


def chromium_args() -> list[str]:
    """CHROMIUM_ARGS of tests/conftest.py."""
    return list(_TESTS_CONFTEST.CHROMIUM_ARGS)


# --------------------------------------------------------------------------- surfaces


def icosahedron_surface(subdivisions: int = 5):
    """The paper's icosahedron: vertices (0, +-1, +-phi) and cyclic, heights -phi..phi.

    Flat faces, subdivided so that contours are drawn on many small triangles.
    """
    import trimesh

    from isohypse.surface import Surface

    m = trimesh.creation.icosahedron()  # unit circumradius, vertices (+-1, +-phi, 0)/r
    v = m.vertices[:, [2, 0, 1]] * np.sqrt(1 + PHI**2)  # cyclic: a proper rotation, z = +-phi
    f = m.faces
    for _ in range(subdivisions):
        v, f = trimesh.remesh.subdivide(v, f)
    return Surface(vertices=np.asarray(v, float), faces=np.asarray(f, np.int64), name="icosahedron").validate()


def terrain_surface(triangles: int, origin=(780000.0, 3260000.0), size: float = 20000.0,
                    zmin: float = -60.0, zmax: float = 40.0, seed: int = 7):
    """The synthetic terrain of bench/terrain.py as a Surface."""
    from isohypse.surface import Surface

    terrain = terrain_module()
    pts, faces = terrain.build(triangles, size, zmin, zmax, list(origin), 0.35, 3.2, seed)
    faces = np.asarray(faces, np.int64)
    # Delaunay does not promise an orientation: make every face counter-clockwise from above.
    a, b, c = pts[faces[:, 0]], pts[faces[:, 1]], pts[faces[:, 2]]
    cw = ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) < 0
    faces[cw] = faces[cw][:, [0, 2, 1]]
    return Surface(vertices=np.asarray(pts, float), faces=faces, name="terrain").validate()


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def web_dist(tmp_path_factory) -> Path:
    """The web app built once per session into a private folder."""
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run(
        ["npx", "vite", "build", "--outDir", str(out), "--emptyOutDir", "--logLevel", "error"],
        cwd=REPO, capture_output=True, text=True, timeout=240,
    )
    if proc.returncode != 0 or not (out / "view.html").exists():
        pytest.fail(f"web build failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return out


@pytest.fixture(scope="session")
def tiles_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("tiles")


@pytest.fixture(scope="session")
def tileset(tiles_root) -> Callable[[str, Callable[[], Any]], str]:
    """``tileset(id, make_source)``: build once per session, return the dataset id.

    ``make_source`` returns a Surface or a path for ``isohypse.build.build``.
    """
    from isohypse.build import build

    built: dict[str, str] = {}

    def get(dataset_id: str, make_source: Callable[[], Any], **kwargs: Any) -> str:
        # One id asked for with other options would silently get the first
        # caller's tiles (it happened): refuse.
        key = repr(sorted(kwargs.items()))
        if dataset_id not in built:
            build(make_source(), tiles_root / dataset_id, **kwargs)
            built[dataset_id] = key
        elif built[dataset_id] != key:
            raise AssertionError(f"tileset id {dataset_id!r} already built with other options: {built[dataset_id]}")
        return dataset_id

    return get


@pytest.fixture(scope="session")
def server(web_dist, tiles_root) -> Iterator[StaticServer]:
    with StaticServer(web_dist, tiles_root) as s:
        yield s


@pytest.fixture(scope="session")
def browser(chromium) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=chromium_args())
        yield b
        b.close()


class Viewer:
    """One page of the viewer with its console log, and helpers for tests."""

    def __init__(self, page: Any, base_url: str):
        self.page = page
        self.base_url = base_url
        self.problems: list[str] = []
        self.allowed: list[str] = []
        page.on("console", self._console)
        page.on("pageerror", lambda e: self.problems.append(f"pageerror: {e}"))

    def allow(self, fragment: str) -> None:
        """Expect console errors containing ``fragment`` (e.g. a 404 on purpose)."""
        self.allowed.append(fragment)

    def _console(self, msg: Any) -> None:
        text = msg.text
        if any(a in text for a in self.allowed):
            return
        # The static server has no API: a viewer page asks /api/datasets/<id> for its
        # marks, hears 404 and goes on without them (a console warning says so).
        if "404" in text and "/api/datasets/" in (msg.location or {}).get("url", ""):
            return
        # WebGL problems arrive as warnings ("[.WebGL-...] GL_INVALID_...", "WebGL: ...").
        if msg.type == "error" or (msg.type == "warning" and ("WebGL" in text or "GL_" in text or "THREE" in text)):
            self.problems.append(f"{msg.type}: {text}")

    def open(self, path: str, wait: bool = True) -> Viewer:
        self.page.goto(self.base_url + path)
        self.page.wait_for_function("() => window.isohypse !== undefined", timeout=30_000)
        if wait:
            self.ready()
        return self

    def ready(self) -> None:
        self.page.evaluate("() => window.isohypse.ready")

    def js(self, expr: str, arg: Any = None) -> Any:
        return self.page.evaluate(expr, arg)

    def set_params(self, partial: dict) -> None:
        self.js("(p) => window.isohypse.setParams(p)", partial)
        self.ready()

    def set_view(self, view: dict) -> None:
        self.js("(v) => window.isohypse.setView(v)", view)
        self.ready()

    def canvas_image(self) -> np.ndarray:
        """(h, w, 3) uint8 screenshot of the map canvas alone."""
        from PIL import Image

        png = self.page.locator("canvas#map").screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


@pytest.fixture
def viewer(browser, server) -> Iterator[Viewer]:
    """A fresh page with a 640x400 canvas; fails the test on console errors or WebGL warnings."""
    ctx = browser.new_context(viewport=VIEWPORT, device_scale_factor=1)
    page = ctx.new_page()
    v = Viewer(page, server.url)
    yield v
    problems = list(v.problems)
    ctx.close()
    assert not problems, "console problems:\n" + "\n".join(problems)


# --------------------------------------------------------------------------- images


def save_png(path: Path, img: np.ndarray) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(path)


def compare_golden(name: str, img: np.ndarray, *, max_bad_fraction: float = 0.005,
                   bad_level: int = 40, max_mean: float = 2.0) -> None:
    """Compare with tests/golden/<name>.png.

    Tolerance: at most ``max_bad_fraction`` of the pixels may differ by more
    than ``bad_level`` (of 255) in some channel, and the mean absolute
    difference over all channels must stay below ``max_mean``. SwiftShader is
    deterministic on one machine; the slack covers other CPUs' rounding.
    On failure tests/output/<name>.actual.png and .diff.png are written.
    """
    from PIL import Image

    golden_path = GOLDEN / f"{name}.png"
    if os.environ.get("ISOHYPSE_UPDATE_GOLDEN") == "1":
        save_png(golden_path, img)
        return
    if not golden_path.exists():
        save_png(OUTPUT / f"{name}.actual.png", img)
        pytest.fail(f"no golden image {golden_path}; run with ISOHYPSE_UPDATE_GOLDEN=1 (actual in tests/output)")
    golden = np.asarray(Image.open(golden_path).convert("RGB"))
    if golden.shape != img.shape:
        save_png(OUTPUT / f"{name}.actual.png", img)
        pytest.fail(f"{name}: size {img.shape} differs from golden {golden.shape}")
    diff = np.abs(img.astype(np.int16) - golden.astype(np.int16))
    bad = float((diff.max(axis=2) > bad_level).mean())
    mean = float(diff.mean())
    if bad > max_bad_fraction or mean > max_mean:
        save_png(OUTPUT / f"{name}.actual.png", img)
        save_png(OUTPUT / f"{name}.diff.png", np.clip(diff * 4, 0, 255).astype(np.uint8))
        pytest.fail(
            f"{name}: {bad:.2%} pixels differ by > {bad_level} (allowed {max_bad_fraction:.2%}), "
            f"mean difference {mean:.2f} (allowed {max_mean}); see tests/output/{name}.*.png"
        )


def dump(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True)
