"""``isohypse.show``: the notebook widget driven in headless Chromium through a widget test harness.

The harness stands in for Jupyter on both sides of the widget protocol:
the Python widget gets a comm whose messages go to the page, and the page
gets an anywidget-style model (``get``/``set``/``save_changes``/``on``/
``send``) whose changes and custom messages come back to the Python
widget's own ``_handle_msg``, exactly as ipywidgets' comm would carry
them. The widget module is loaded from the widget's ``_esm`` trait as
anywidget does (a Blob URL import); tiles come from the kernel-side tile
server on another port (cross-origin, as from a notebook page).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.notebook import IsohypseWidget, TileServer, show

from .conftest import terrain_surface

HARNESS = """<!doctype html><html><head><meta charset="utf-8"><title>widget harness</title></head>
<body style="margin:0"><div id="cell" style="width:640px"></div>
<script type="module">
const listeners = {};
const state = {};
const outbox = [];
const model = {
  get: (k) => state[k],
  set: (k, v) => { state[k] = v; model._dirty[k] = v; },
  _dirty: {},
  save_changes: () => { if (Object.keys(model._dirty).length) outbox.push({method: "update", state: model._dirty}); model._dirty = {}; },
  on: (ev, cb) => { (listeners[ev] ??= []).push(cb); },
  off: (ev, cb) => { if (ev) listeners[ev] = (listeners[ev] ?? []).filter((f) => cb && f !== cb); },
  send: (content) => outbox.push({method: "custom", content}),
};
const fire = (ev, ...args) => (listeners[ev] ?? []).forEach((f) => f(...args));
window.harness = {
  outbox,
  state,
  async open(initial) {
    Object.assign(state, initial);
    const url = URL.createObjectURL(new Blob([initial._esm], {type: "text/javascript"}));
    const mod = await import(url);
    window.harness.cleanup = mod.default.render({model, el: document.getElementById("cell")});
  },
  // ipywidgets' kernel -> front-end messages
  receive(msg) {
    if (msg.method === "update") {
      for (const [k, v] of Object.entries(msg.state)) { state[k] = v; fire(`change:${k}`); }
    } else if (msg.method === "custom") fire("msg:custom", msg.content);
  },
  take() { return outbox.splice(0, outbox.length); },
};
</script></body></html>
"""


class Bridge:
    """The comm between a Python widget and the harness page."""

    def __init__(self, widget: IsohypseWidget, page: Any) -> None:
        self.widget, self.page = widget, page
        self.kernel = object()  # ipywidgets sends only through a comm with a kernel
        self.comm_id = widget.comm.comm_id if widget.comm is not None else "harness"
        self.sent: list[dict[str, Any]] = []
        self._on_msg: Any = None
        widget.comm = self

    # the comm interface ipywidgets uses
    def on_msg(self, callback: Any) -> None:
        self._on_msg = callback

    def send(self, data: dict[str, Any], buffers: Any = None) -> None:
        self.sent.append(json.loads(json.dumps(data)))

    def close(self, *a: Any, **k: Any) -> None:
        pass

    def open(self) -> None:
        state = self.widget.get_state()
        self.page.evaluate("s => window.harness.open(s)", state)

    def pump(self) -> None:
        """Deliver what each side sent to the other."""
        for msg in self.sent:
            self.page.evaluate("m => window.harness.receive(m)", msg)
        self.sent.clear()
        for msg in self.page.evaluate("() => window.harness.take()"):
            self._on_msg({"content": {"data": msg}})

    def until(self, predicate: Any, timeout: float = 90.0) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f"timed out; widget error {self.widget.error!r}")
            self.pump()
            time.sleep(0.1)


@pytest.fixture()
def harness_page(browser: Any, tmp_path: Path) -> Any:
    (tmp_path / "harness").mkdir()
    (tmp_path / "harness" / "tileset.json").write_text("{}")  # TileServer serves a tileset folder
    (tmp_path / "harness" / "index.html").write_text(HARNESS)
    server = TileServer(tmp_path / "harness")
    page = browser.new_page(viewport={"width": 700, "height": 560})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(server.url.replace("tileset.json", "index.html"))
    yield page
    page.close()
    server.close()
    assert not errors, errors


def test_show_drives_the_viewer_both_ways(harness_page: Any) -> None:
    widget = show(terrain_surface(4000), height=400, exaggeration=3.0)
    bridge = Bridge(widget, harness_page)
    try:
        assert widget.url.startswith("http://127.0.0.1:") and widget.url.endswith("/tileset.json")
        bridge.open()
        # Loaded: the page reports the tileset's metadata, every parameter and the camera.
        bridge.until(lambda: bool(widget.meta) and bool(widget.params) and bool(widget.view))
        assert widget.error == ""
        assert widget.get_params()["exaggeration"] == 3.0  # the initial keyword reached the viewer
        assert widget.get_view()["projection"] == "map" and widget.state.startswith("v1;")
        box = harness_page.evaluate("() => { const r = document.querySelector('#cell canvas').getBoundingClientRect(); return [r.width, r.height]; }")
        assert box == [640, 400]

        # Python -> viewer: parameters and camera set in the kernel are drawn, and come back in the state.
        widget.set_params(seaLevel=2.5, light={"azimuth": 300})
        widget.set_view(projection="3d", tilt=50, heading=20)
        bridge.until(lambda: "p:3" in widget.state and widget.get_params()["seaLevel"] == 2.5)
        assert widget.get_params()["light"]["azimuth"] == 300
        assert widget.get_view()["tilt"] == 50 and widget.get_view()["heading"] == 20

        # A bad value is refused in the cell, and nothing is sent.
        from isohypse.shading.schema import ParamError

        with pytest.raises(ParamError, match="exaggeration"):
            widget.set_params(exaggeration=-1)
        assert widget.get_params()["exaggeration"] == 3.0

        # pick: the read-off at the canvas centre, answered by the page into `picked`.
        widget.set_view(projection="map", tilt=0)
        bridge.until(lambda: "p:m" in widget.state)
        harness_page.evaluate("() => new Promise((r) => setTimeout(r, 1500))")  # tiles of the new view
        widget.pick(320, 200)
        bridge.until(lambda: bool(widget.picked))
        result = widget.picked["result"]
        assert result is not None, widget.picked
        lo, hi = np.asarray(widget.meta["bounds"])
        assert lo[0] <= result["x"] <= hi[0] and lo[1] <= result["y"] <= hi[1]
        assert lo[2] - 0.01 <= result["z"] <= hi[2] + 0.01
        assert result["h"] == pytest.approx(result["z"] - 2.5, abs=1e-6)

        # The user pans in the page: the camera comes back to Python.
        before = widget.get_view()["target"]
        harness_page.mouse.move(320, 200)
        harness_page.mouse.down()
        harness_page.mouse.move(220, 150, steps=5)
        harness_page.mouse.up()
        bridge.until(lambda: widget.get_view()["target"] != before)
    finally:
        widget.close()


def test_show_relays_a_private_dataset_of_a_running_service(harness_page: Any, tmp_path: Path) -> None:
    """A share link's dataset: the kernel relays its tiles with the link's key (the service sends no CORS)."""
    import httpx

    from conftest import free_port
    from service_support import server, write_asc

    z = np.add.outer(np.linspace(0, 40, 60), np.linspace(0, 25, 50))
    src = write_asc(tmp_path / "hill.asc", z, 500000.0, 4000000.0, 10.0)
    with server(tmp_path / "data", free_port(), extra=["--no-demo"], private=True) as svc:
        with open(src, "rb") as fh:
            r = httpx.post(f"{svc.base}/api/datasets", files={"file": ("hill.asc", fh)}, timeout=30)
        assert r.status_code == 202, r.text
        ds, key = r.json()["id"], r.json()["owner_key"]
        end = time.monotonic() + 120
        while httpx.get(f"{svc.base}/api/datasets/{ds}", headers={"X-Isohypse-Key": key}).json()["status"] != "ready":
            assert time.monotonic() < end, svc.output()
            time.sleep(0.5)
        # Without the key the relay hears what the browser would: 404, said in the widget's error.
        shut = show(f"{svc.base}/view/{ds}")
        bridge = Bridge(shut, harness_page)
        try:
            bridge.open()
            bridge.until(lambda: bool(shut.error))
            assert "404" in shut.error and not shut.meta
        finally:
            harness_page.evaluate("() => window.harness.cleanup()")
            shut.close()
        widget = show(f"{svc.base}/view/{ds}#key={key}&v1;p:m", height=300)
        bridge = Bridge(widget, harness_page)
        try:
            bridge.open()
            bridge.until(lambda: bool(widget.meta) and bool(widget.view))
            assert widget.error == "" and widget.meta["bounds"][0][0] == pytest.approx(500000.0, abs=6)
        finally:
            widget.close()


def test_show_refuses_what_it_cannot_open(tmp_path: Path) -> None:
    from isohypse.errors import InputError, InvalidParameter
    from isohypse.notebook import service_tiles

    with pytest.raises(InvalidParameter, match="neither"):
        show("https://example.org/somewhere")
    assert service_tiles("https://maps.example.org/isohypse/view/abc123#key=K%2B1&v1;p:3") == (
        "https://maps.example.org/isohypse/tiles/abc123/", "K+1")
    assert service_tiles("https://h.example/tiles/x/tileset.json") == ("https://h.example/tiles/x/", None)
    with pytest.raises(InputError, match="nothing.tif: no such file"):
        show(tmp_path / "nothing.tif")
    assert not list(tmp_path.iterdir())
