"""The viewer and the start page on a phone: 390 x 844 CSS px, touch input.

Touch is real input: Chrome DevTools Protocol ``Input.dispatchTouchEvent``
(touchStart/touchMove/touchEnd with several touch points), which the page
receives as pointer events of type "touch", like a finger on a phone.
Playwright's own ``page.touchscreen`` only taps; it taps the drawer button.
Screenshots go to tests/output/mobile_*.png.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from conftest import free_port
from service_support import server

from .conftest import OUTPUT, Viewer, terrain_surface
from .start_support import Page, make_link, small_grid, upload

pytestmark = pytest.mark.browser

PHONE = {"width": 390, "height": 844}


def phone_context(browser: Any) -> Any:
    return browser.new_context(viewport=PHONE, device_scale_factor=1, has_touch=True, is_mobile=True)


@pytest.fixture(scope="module")
def phone_tiles(tileset) -> str:
    return tileset("phone", lambda: terrain_surface(6000, origin=(780000.0, 3260000.0)))


@pytest.fixture
def phone(browser, server) -> Iterator[Viewer]:
    ctx = phone_context(browser)
    page = ctx.new_page()
    v = Viewer(page, server.url)
    yield v
    problems = list(v.problems)
    ctx.close()
    assert not problems, "console problems:\n" + "\n".join(problems)


class Fingers:
    """Touch points through CDP: ``down``, ``move`` (in steps) and ``up``."""

    def __init__(self, page: Any):
        self.cdp = page.context.new_cdp_session(page)
        self.points: dict[int, tuple[float, float]] = {}

    def _send(self, kind: str) -> None:
        pts = [{"x": x, "y": y, "id": i, "radiusX": 4, "radiusY": 4, "force": 1}
               for i, (x, y) in self.points.items()]
        self.cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": pts})

    def down(self, **fingers: tuple[float, float]) -> None:
        for name, p in fingers.items():
            self.points[int(name[1:])] = p
            self._send("touchStart")

    def move(self, steps: int = 8, **targets: tuple[float, float]) -> None:
        start = {int(n[1:]): self.points[int(n[1:])] for n in targets}
        for k in range(1, steps + 1):
            for name, (tx, ty) in targets.items():
                i = int(name[1:])
                sx, sy = start[i]
                self.points[i] = (sx + (tx - sx) * k / steps, sy + (ty - sy) * k / steps)
            self._send("touchMove")

    def up(self) -> None:
        self.points.clear()
        self._send("touchEnd")


def shot(page: Any, name: str, full_page: bool = False) -> None:
    OUTPUT.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(OUTPUT / f"mobile_{name}.png"), full_page=full_page)


def box(page: Any, sel: str) -> dict:
    b = page.locator(sel).bounding_box()
    assert b is not None, f"{sel} is not laid out"
    return b


def view(v: Viewer) -> dict:
    return v.js("() => window.isohypse.getView()")


# ------------------------------------------------------------------ layout


def test_map_fills_the_phone_screen_and_the_legend_sits_in_a_corner(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    page = phone.page
    assert box(page, "canvas#map") == {"x": 0, "y": 0, "width": 390, "height": 844}
    assert phone.js("() => document.documentElement.scrollWidth") <= 390
    # the panel is folded away, the button to open it is on the map
    assert not page.locator("#side #panel").is_visible()
    assert page.locator("#drawer-toggle").get_attribute("aria-expanded") == "false"
    toggle = box(page, "#drawer-toggle")
    assert toggle["x"] + toggle["width"] <= 390 and toggle["height"] >= 36
    # the legend: its colour bar small in the top right corner, the tier list folded
    legend = box(page, "#legend")
    assert legend["width"] <= 180 and legend["x"] + legend["width"] <= 390 and legend["y"] < 120
    assert page.locator("#legend canvas").is_visible()
    assert not page.locator("#legend .tiers").is_visible()
    # map furniture inside the screen, not under one another
    for sel in ("#north", "#scalebar"):
        b = box(page, sel)
        assert b["x"] >= 0 and b["y"] >= 0
        assert b["x"] + b["width"] <= 390 and b["y"] + b["height"] <= 844
    shot(page, "viewer_closed")


def test_drawer_opens_and_closes(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    page = phone.page
    toggle = page.locator("#drawer-toggle")
    b = box(page, "#drawer-toggle")
    page.touchscreen.tap(b["x"] + b["width"] / 2, b["y"] + b["height"] / 2)
    page.wait_for_function("() => document.querySelector('#side').getBoundingClientRect().right <= 390.5")
    assert toggle.get_attribute("aria-expanded") == "true"
    side = box(page, "#side")
    assert side["x"] >= 0 and side["width"] >= 280 and side["height"] == 844
    assert page.locator("#panel").is_visible() and page.locator("#legend .tiers").is_visible()
    assert phone.js("() => document.getElementById('side').contains(document.activeElement)")
    # the button stays on top to close it again; the title is not under it
    t = box(page, "#drawer-toggle")
    title = box(page, "#title")
    assert title["x"] + title["width"] <= t["x"] + 1
    shot(page, "viewer_drawer")
    page.keyboard.press("Escape")
    # closed: slid off the screen, then hidden (out of the tab order too)
    page.wait_for_function("""() => getComputedStyle(document.querySelector('#side')).visibility === 'hidden'
        && document.querySelector('#side').getBoundingClientRect().left >= 390""")
    assert toggle.get_attribute("aria-expanded") == "false"
    assert phone.js("() => document.activeElement.id") == "drawer-toggle"
    assert not page.locator("#panel").is_visible()
    # open again; a tap on the map beside the drawer closes it
    page.touchscreen.tap(b["x"] + b["width"] / 2, b["y"] + b["height"] / 2)
    page.wait_for_function("() => document.body.classList.contains('drawer-open')")
    page.touchscreen.tap(20, 600)
    page.wait_for_function("() => !document.body.classList.contains('drawer-open')")
    assert toggle.get_attribute("aria-expanded") == "false"


# ------------------------------------------------------------------ touch


def test_one_finger_pans_with_the_ground_under_it(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    hit = phone.js("() => window.isohypse.pick(150, 380)")
    assert hit is not None
    before = view(phone)
    f = Fingers(phone.page)
    f.down(f0=(150, 380))
    f.move(f0=(230, 470))
    f.up()
    after = view(phone)
    assert math.hypot(after["target"][0] - before["target"][0], after["target"][1] - before["target"][1]) > 1
    assert after["distance"] == pytest.approx(before["distance"])
    # the ground point that was under the finger is under it now
    px = phone.js("(p) => window.isohypse.project(...p)", [hit["x"], hit["y"], hit["z"]])
    assert px == pytest.approx([230, 470], abs=1.5)


def test_pinch_zooms_about_the_fingers(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    mid = (200, 420)
    hit = phone.js("(m) => window.isohypse.pick(...m)", list(mid))
    before = view(phone)
    f = Fingers(phone.page)
    f.down(f0=(150, 420), f1=(250, 420))
    f.move(f0=(100, 420), f1=(300, 420))
    f.up()
    after = view(phone)
    assert after["distance"] == pytest.approx(before["distance"] / 2, rel=0.02)
    px = phone.js("(p) => window.isohypse.project(...p)", [hit["x"], hit["y"], hit["z"]])
    assert px == pytest.approx(list(mid), abs=1.5)
    # and back out
    f.down(f0=(100, 420), f1=(300, 420))
    f.move(f0=(175, 420), f1=(225, 420))
    f.up()
    assert view(phone)["distance"] == pytest.approx(before["distance"] * 2, rel=0.02)


def test_two_fingers_twist_and_tilt_in_3d(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    phone.set_view({"projection": "3d", "tilt": 30, "heading": 0})
    f = Fingers(phone.page)
    # twist: the line between the fingers turns 40 degrees clockwise about (195, 420)
    c, r = (195.0, 420.0), 90.0

    def at(deg: float) -> tuple[float, float]:
        a = math.radians(deg)
        return (c[0] + r * math.cos(a), c[1] + r * math.sin(a))

    f.down(f0=at(180), f1=at(0))
    for k in range(1, 11):
        f.move(steps=1, f0=at(180 + 4 * k), f1=at(4 * k))
    f.up()
    v = view(phone)
    # the map turns with the fingers: heading goes anticlockwise by the twist
    assert v["heading"] == pytest.approx(360 - 40, abs=1.0)
    assert v["tilt"] == pytest.approx(30, abs=0.5)
    # tilt: both fingers side by side drag up 100 px
    f.down(f0=(140, 500), f1=(250, 500))
    f.move(steps=10, f0=(140, 400), f1=(250, 400))
    f.up()
    v2 = view(phone)
    assert v2["tilt"] == pytest.approx(30 + 100 * 0.3, abs=1.0)
    assert v2["heading"] == pytest.approx(v["heading"], abs=0.5)
    assert v2["distance"] == pytest.approx(v["distance"], rel=1e-6)
    phone.ready()
    shot(phone.page, "viewer_3d_touch")


def test_in_map_view_the_vertical_drag_does_not_tilt(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    f = Fingers(phone.page)
    f.down(f0=(140, 500), f1=(250, 500))
    f.move(steps=10, f0=(140, 400), f1=(250, 400))
    f.up()
    v = view(phone)
    assert v["projection"] == "map" and v["tilt"] == 0


def test_long_press_fires_the_event_and_pins_a_read_off(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    page = phone.page
    phone.js("""() => { window.__presses = [];
        document.getElementById('map').addEventListener('isohypse:longpress',
            (e) => window.__presses.push(e.detail)); }""")
    f = Fingers(page)
    # a tap (Playwright's touchscreen) is no long press; it pins a read-off, as a click does
    page.touchscreen.tap(120, 300)
    page.wait_for_timeout(700)
    assert phone.js("() => window.__presses") == []
    pins = phone.js("() => document.querySelectorAll('#pins .pin').length")
    assert pins == 1
    # a press held still (a pixel of jitter allowed)
    f.down(f0=(200, 380))
    f.move(steps=1, f0=(201, 381))
    page.wait_for_function("() => window.__presses.length === 1", timeout=3000)
    f.up()
    assert phone.js("() => window.__presses") == [{"x": 201, "y": 381}]
    # the default: a read-off pinned there, once (the release is no tap)
    page.wait_for_timeout(300)
    assert phone.js("() => document.querySelectorAll('#pins .pin').length") == pins + 1
    # a press that moves is a pan, not a long press
    f.down(f0=(200, 500))
    f.move(steps=4, f0=(200, 540))
    page.wait_for_timeout(700)
    f.up()
    assert len(phone.js("() => window.__presses")) == 1


def test_a_tool_that_takes_the_long_press_stops_the_default_pin(phone, phone_tiles):
    phone.open(f"/view/{phone_tiles}")
    page = phone.page
    phone.js("""() => document.getElementById('map').addEventListener('isohypse:longpress',
        (e) => { e.preventDefault(); window.__taken = e.detail; })""")
    f = Fingers(page)
    f.down(f0=(200, 380))
    page.wait_for_function("() => window.__taken !== undefined", timeout=3000)
    f.up()
    page.wait_for_timeout(300)
    assert phone.js("() => document.querySelectorAll('#pins .pin').length") == 0


# ------------------------------------------------------------------ the start page


@pytest.fixture(scope="module")
def private_server(tmp_path_factory, web_dist) -> Iterator[Any]:
    root = tmp_path_factory.mktemp("phone-private")
    with server(root / "data", free_port(), extra=["--no-demo"], private=True,
                env={"ISOHYPSE_WEB_DIR": str(web_dist)}) as srv:
        yield srv


def overflow(page: Any) -> list[str]:
    """Elements reaching past the screen's right edge (their selectors), and the page's scroll width."""
    return page.evaluate("""() => {
        const out = [];
        if (document.documentElement.scrollWidth > 390) out.push(`scrollWidth ${document.documentElement.scrollWidth}`);
        for (const el of document.querySelectorAll('body *')) {
            const r = el.getBoundingClientRect();
            if (r.width && r.right > 390.5) out.push(`${el.tagName.toLowerCase()}.${el.className} right ${r.right}`);
        }
        return out; }""")


def test_start_page_fits_a_phone(browser, private_server, tmp_path):
    p = Page(browser, private_server.base, viewport=PHONE, device_scale_factor=1, has_touch=True, is_mobile=True)
    try:
        long_file = tmp_path / "Albemarle_Pamlico_Sound_estuary_bathymetry_2026_revision_final.asc"
        dataset_id = upload(p, small_grid(long_file), "Albemarle-Pamlico_estuary_grid_v12_FINAL_revised_by_the_coastal_team")
        row = p.page.locator(f'li.dataset[data-id="{dataset_id}"]')
        row.locator(".thumb:not(.loading) img").wait_for(timeout=60_000)
        assert overflow(p.page) == []
        assert p.page.evaluate("() => document.documentElement.scrollWidth") <= 390
        card = box(p.page, f'li.dataset[data-id="{dataset_id}"]')
        thumb = box(p.page, f'li.dataset[data-id="{dataset_id}"] .thumb')
        assert card["x"] >= 0 and card["x"] + card["width"] <= 390
        assert thumb["width"] > 250  # the picture takes the card's width, above the text
        for name in ("share", "delete"):
            b = box(p.page, f'li.dataset[data-id="{dataset_id}"] button.{name}')
            assert b["x"] + b["width"] <= 390 and b["height"] >= 30
        shot(p.page, "start", full_page=True)
        make_link(p.page, dataset_id, "the field team on the boat", "edit", "in 30 days")
        assert overflow(p.page) == []
        dlg = box(p.page, "#share-dialog")
        assert dlg["x"] >= 0 and dlg["x"] + dlg["width"] <= 390
        shot(p.page, "start_share")
    finally:
        p.close()


def test_a_phone_on_its_side_also_gets_the_whole_screen(browser, server, phone_tiles):
    ctx = browser.new_context(viewport={"width": 844, "height": 390}, device_scale_factor=1,
                              has_touch=True, is_mobile=True)
    try:
        page = ctx.new_page()
        v = Viewer(page, server.url).open(f"/view/{phone_tiles}")
        assert v.js("() => matchMedia('(pointer: coarse)').matches")
        assert box(page, "canvas#map") == {"x": 0, "y": 0, "width": 844, "height": 390}
        assert page.locator("#drawer-toggle").is_visible()
        shot(page, "viewer_landscape")
        assert not v.problems, v.problems
    finally:
        ctx.close()
