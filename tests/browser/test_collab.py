"""The viewer's collaboration side against the real service in private mode.

One server (``isohypse serve`` without ``--public``) and one tiny uploaded
grid for the module; browser contexts open it through share links, as people
would: an edit link, a view link, a revoked one. What is shown:

- two contexts on one dataset: the editor adds, edits, replies to and deletes
  marks of each kind; the other sees each change within one second. The
  bound is a behaviour (the contract promises delivery within 1 s), measured
  from just before the editor's request to when the other page applied the
  event, so it includes the request itself: a margin, not a benchmark.
- a view link finds no write control in the page and its API writes get 403;
  a revoked link gets 404 at once;
- a dropped stream says so, reconnects and catches up through Last-Event-ID;
- a 409 shows both versions and keeps what the person chooses;
- saved views: saved from the panel, opened from their link;
- XSS payloads in every text field stay text.

Marks are created through the page's own API client
(``window.isohypse.annotations``: the same session the panel uses) because
placing vertices is the drawing layer's test; edits, replies and deletes go
through the panel's buttons.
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

from .conftest import OUTPUT

pytestmark = pytest.mark.browser

XSS = ['<img src=x onerror=alert(1)>', '"><script>alert(1)</script>', "javascript:alert(1)"]
VIEWPORT = {"width": 1000, "height": 700}
#: Grid origin: far from 0 like real projected data.
X0, Y0 = 500000.0, 4000000.0
CELL = 10.0
N = 24


def _grid(path: Path) -> Path:
    """A 24 x 24 ESRI ASCII grid with a bump (a few hundred triangles)."""
    yy, xx = np.mgrid[0:N, 0:N]
    z = 20.0 * np.exp(-(((xx - N / 2) ** 2 + (yy - N / 2) ** 2) / 40.0)) - 5.0
    return write_asc(path, z, X0, Y0, CELL)


class Service:
    def __init__(self, srv: ServerProcess, dataset_id: str, owner_key: str) -> None:
        self.srv = srv
        self.base = srv.base
        self.id = dataset_id
        self.owner = owner_key

    def share(self, role: str, label: str) -> dict[str, Any]:
        r = httpx.post(f"{self.base}/api/datasets/{self.id}/shares", json={"role": role, "label": label},
                       headers={"Authorization": f"Bearer {self.owner}"})
        assert r.status_code == 201, r.text
        return r.json()

    def revoke(self, share_id: str) -> None:
        r = httpx.delete(f"{self.base}/api/datasets/{self.id}/shares/{share_id}",
                         headers={"Authorization": f"Bearer {self.owner}"})
        assert r.status_code == 204, r.text

    def api(self, method: str, path: str, key: str, **kw: Any) -> httpx.Response:
        return httpx.request(method, f"{self.base}/api/datasets/{self.id}{path}",
                             headers={"Authorization": f"Bearer {key}"}, **kw)


def _start(root: Path, web_dist: Path, extra: list[str]) -> Service:
    """A private-mode server with the tiny grid uploaded and built."""
    srv = ServerProcess(root / "data", free_port(), extra=["--no-demo", *extra], private=True,
                        env={"ISOHYPSE_WEB_DIR": str(web_dist)})
    try:
        grid = _grid(root / "bump.asc")
        with open(grid, "rb") as fh:
            # the dataset's name is a payload too: the page's title shows it
            r = httpx.post(f"{srv.base}/api/datasets", files={"file": (grid.name, fh)},
                           data={"name": XSS[0]}, timeout=60)
        assert r.status_code == 202, r.text
        body = r.json()
        svc = Service(srv, body["id"], body["owner_key"])
        deadline = time.monotonic() + 120
        while True:
            d = svc.api("GET", "", svc.owner).json()
            if d["status"] == "ready":
                break
            assert d["status"] != "failed" and time.monotonic() < deadline, d
            time.sleep(0.3)
        assert svc.api("GET", "/annotations", svc.owner).status_code == 200
        return svc
    except BaseException:
        srv.stop()
        raise


@pytest.fixture(scope="module")
def service(tmp_path_factory, web_dist) -> Iterator[Service]:
    svc = _start(tmp_path_factory.mktemp("collab"), web_dist, [])
    yield svc
    svc.srv.stop()


class Page:
    """A browser context on one link, with its dialogs and console problems recorded."""

    def __init__(self, browser: Any, base: str, **context: Any) -> None:
        self.ctx = browser.new_context(**{"viewport": VIEWPORT, "device_scale_factor": 1, **context})
        self.page = self.ctx.new_page()
        self.base = base
        self.dialogs: list[str] = []
        self.problems: list[str] = []
        self.allowed: list[str] = []
        self.page.on("dialog", self._dialog)
        self.page.on("console", self._console)
        self.page.on("request", self._request)
        self.page.on("pageerror", lambda e: self.problems.append(f"pageerror: {e}"))

    def _dialog(self, d: Any) -> None:
        self.dialogs.append(f"{d.type}: {d.message}")
        d.dismiss()

    def allow(self, fragment: str) -> None:
        """Expect console errors containing ``fragment`` (a refused request on purpose)."""
        self.allowed.append(fragment)

    def _console(self, msg: Any) -> None:
        if any(a in msg.text for a in self.allowed):
            return
        # refusals on purpose (403 of a view key, 404 of a revoked one) come from the API or tiles
        # only; a failed load anywhere else (an injected <img src=x>) is a problem
        where = (msg.location or {}).get("url", "")
        refused = ("403" in msg.text or "404" in msg.text) and ("/api/" in where or "/tiles/" in where)
        if (msg.type == "error" and not refused) or "alert" in msg.text:
            self.problems.append(f"{msg.type}: {msg.text} ({where})")

    def _request(self, req: Any) -> None:
        # an injected <img src=x> or <script> would fetch a relative "x" or run an alert
        if req.url.rstrip("/").endswith("/x"):
            self.problems.append(f"injected request: {req.url}")

    def open(self, link: str, *, live: bool = True) -> Page:
        self.page.goto(self.base + link)
        self.page.wait_for_function("() => window.isohypse !== undefined", timeout=30_000)
        if live:
            self.js("() => window.isohypse.annotations.ready")
        return self

    def js(self, expr: str, arg: Any = None) -> Any:
        return self.page.evaluate(expr, arg)

    def marks(self) -> list[dict[str, Any]]:
        return self.js("() => window.isohypse.annotations.list()")

    def entry(self, mark_id: str) -> Any:
        return self.page.locator(f'#collab li.mark[data-id="{mark_id}"]')

    def close(self) -> None:
        self.ctx.close()


@pytest.fixture
def pages(browser, service) -> Iterator[list[Page]]:
    opened: list[Page] = []

    def make(**context: Any) -> Page:
        p = Page(browser, service.base, **context)
        opened.append(p)
        return p

    yield make  # type: ignore[misc]
    try:
        for p in opened:
            assert not p.dialogs, f"a dialog opened: {p.dialogs}"
            assert not p.problems, "console problems:\n" + "\n".join(p.problems)
    finally:
        for p in opened:
            p.close()


def _link(share: dict[str, Any]) -> str:
    return share["link"]


def _delivered(watcher: Page, kind: str, object_id: str, t0: float, timeout: float = 5.0) -> float:
    """Seconds from t0 (the page clock, ms) until ``watcher`` applied the change ``kind`` of ``object_id``."""
    got = watcher.page.wait_for_function(
        """([kind, id]) => window.isohypse.annotations.received().find((r) => r.kind === kind && r.id === id)""",
        arg=[kind, object_id], timeout=timeout * 1000,
    ).json_value()
    return (got["receivedAt"] - t0) / 1000.0


def _now(p: Page) -> float:
    return p.js("() => Date.now()")


def _geometry(kind: str) -> list[list[float]]:
    c = (X0 + CELL * N / 2, Y0 + CELL * N / 2)
    pts = {"point": [(0, 0)], "polyline": [(-50, -50), (0, 20), (60, 40)], "polygon": [(-40, -40), (40, -40), (0, 50)]}
    return [[c[0] + dx, c[1] + dy, 1.0] for dx, dy in pts[kind]]


# --------------------------------------------------------------------------- tests


def test_two_viewers_see_every_change_within_a_second(service, pages) -> None:
    editor = pages().open(_link(service.share("edit", "field team")))
    watcher = pages().open(_link(service.share("view", "reviewer")))
    # the key left the address bar at once
    assert "key=" not in editor.page.url and "key=" not in watcher.page.url
    d = service.api("GET", "", service.owner).json()
    assert (d["role"], d["user"], d["user_source"]) == ("owner", "anonymous", "page")
    editor.js("() => window.isohypse.annotations.setUser('Ana')")
    assert editor.js("() => window.isohypse.annotations.canWrite") is True
    # Measured in steady state: both pages done loading tiles (SwiftShader keeps
    # the main thread busy while it draws them), and one unmeasured write first,
    # since the first of a fresh server process pays one-off costs (imports,
    # statement compilation) that have nothing to do with delivery.
    for p in (editor, watcher):
        p.js("() => window.isohypse.ready")
    warm = editor.js("(m) => window.isohypse.annotations.create(m)",
                     {"kind": "point", "coordinates": _geometry("point"), "title": "warm-up"})
    _delivered(watcher, "mark.created", warm["id"], _now(editor))
    editor.js("(m) => window.isohypse.annotations.remove(m.id, m.version)", warm)
    _delivered(watcher, "mark.deleted", warm["id"], _now(editor))
    latencies: list[tuple[str, float]] = []

    for kind in ("point", "polyline", "polygon"):
        # add (through the page's client: placing vertices is the drawing layer's test)
        t0 = _now(editor)
        mark = editor.js("(m) => window.isohypse.annotations.create(m)",
                         {"kind": kind, "coordinates": _geometry(kind), "title": f"{kind} one", "category": "error"})
        latencies.append((f"{kind} created", _delivered(watcher, "mark.created", mark["id"], t0)))
        watcher.entry(mark["id"]).wait_for()
        assert watcher.entry(mark["id"]).locator(".title").inner_text() == f"{kind} one"
        assert mark["author"] == "Ana"

        # edit through the panel
        e = editor.entry(mark["id"])
        e.locator("button[name=mark-edit]").click()
        form = editor.page.locator("#collab form.mark-editor")
        form.locator("input[name=mark-title]").fill(f"{kind} renamed")
        form.locator("textarea[name=mark-note]").fill("deeper than the grid says")
        form.locator("select[name=mark-category]").select_option("refine")
        t0 = _now(editor)
        form.locator("button[name=mark-save]").click()
        latencies.append((f"{kind} updated", _delivered(watcher, "mark.updated", mark["id"], t0)))
        w = watcher.entry(mark["id"])
        w.locator(".title", has_text=f"{kind} renamed").wait_for()
        assert "deeper than the grid says" in w.locator(".note").inner_text()
        form.wait_for(state="detached")  # the editor closes once its save is answered

        # reply through the panel; the watcher's open thread shows it
        w.locator("button[name=mark-replies]").click()
        w.locator(".thread li.empty").wait_for()
        e.locator("button[name=mark-replies]").click()
        e.locator("textarea[name=reply-text]").fill(f"is the {kind} right?")
        t0 = _now(editor)
        e.locator("button[name=reply-send]").click()
        reply_id = editor.page.wait_for_function(
            "(id) => { const r = document.querySelector(`#collab li.mark[data-id='${id}'] .thread li.reply`); return r && r.dataset.id; }",
            arg=mark["id"]).json_value()
        latencies.append((f"{kind} reply", _delivered(watcher, "reply.created", reply_id, t0)))
        w.locator(".thread li.reply .text", has_text=f"is the {kind} right?").wait_for()
        assert "Replies (1)" in w.locator("button[name=mark-replies]").inner_text()

        # delete through the panel (asks once more, in place)
        e.locator("button[name=mark-delete]").click()
        t0 = _now(editor)
        e.locator("button[name=mark-delete-confirm]").click()
        latencies.append((f"{kind} deleted", _delivered(watcher, "mark.deleted", mark["id"], t0)))
        watcher.entry(mark["id"]).wait_for(state="detached")

    worst = max(s for _, s in latencies)
    print("\ndelivery (editor request start -> other page applied), s:")
    for what, s in latencies:
        print(f"  {what:20s} {s:.3f}")
    # The contract's bound (a behaviour, not a benchmark: bench/ measures p99 over 100 viewers).
    assert worst < 1.0, latencies
    editor.page.wait_for_function("() => window.isohypse.annotations.list().length === 0")
    assert watcher.marks() == []
    assert watcher.js("() => window.isohypse.annotations.seq") == editor.js("() => window.isohypse.annotations.seq")


def test_view_link_has_no_write_control_and_its_writes_get_403(service, pages) -> None:
    edit = service.share("edit", "writer")
    view = service.share("view", "looker")
    made = service.api("POST", "/annotations", edit["key"],
                       json={"kind": "point", "coordinates": _geometry("point"), "title": "seen by the viewer"})
    assert made.status_code == 201, made.text
    mid = made.json()["id"]
    service.api("POST", f"/annotations/{mid}/replies", edit["key"], json={"text": "a reply"})
    service.api("POST", "/views", edit["key"], json={"name": "a view", "state": "v1;p:m"})

    p = pages().open(_link(view))
    p.entry(mid).wait_for()
    p.entry(mid).locator("button[name=mark-replies]").click()
    p.entry(mid).locator(".thread li.reply").wait_for()
    p.page.locator("#collab li.view").first.wait_for()
    assert p.js("() => window.isohypse.annotations.role") == "view"
    assert "view only" in p.page.locator("#collab .who").inner_text().lower()
    writes = p.page.locator(
        "#collab button[name=mark-edit], #collab button[name=mark-delete], #collab button[name=reply-delete],"
        "#collab button[name=view-delete], #collab form.reply-form, #collab form.view-form, #collab form.mark-editor,"
        "#collab .tools button, #collab textarea, #collab button[name=user-change], .marks-tools:not([hidden])")
    assert writes.count() == 0, writes.evaluate_all("(els) => els.map((e) => e.outerHTML)")
    p.page.screenshot(path=str(OUTPUT / "collab_view_only.png"))

    # the page's own client is refused by the service too
    err = p.js("""() => window.isohypse.annotations.create({kind: 'point', coordinates: [[0, 0, 0]], title: 'x'})
                    .then(() => 'written', (e) => `${e.status} ${e.message}`)""")
    assert err.startswith("403"), err
    for method, path, body in [("POST", "/annotations", {"kind": "point", "coordinates": [[0, 0, 0]], "title": "x"}),
                               ("PATCH", f"/annotations/{mid}", {"title": "x", "version": 1}),
                               ("DELETE", f"/annotations/{mid}?version=1", None),
                               ("POST", f"/annotations/{mid}/replies", {"text": "x"}),
                               ("POST", "/views", {"name": "x", "state": "v1;p:m"})]:
        r = service.api(method, path, view["key"], json=body)
        assert r.status_code == 403, (method, path, r.status_code, r.text)


def test_revoked_link_gets_404_at_once(service, pages) -> None:
    share = service.share("view", "to revoke")
    p = pages().open(_link(share))
    p.js("() => window.isohypse.ready")  # its tiles are in (a tile asked for after the revocation is refused)
    assert service.api("GET", "/annotations", share["key"]).status_code == 200
    service.revoke(share["id"])
    assert service.api("GET", "/annotations", share["key"]).status_code == 404
    assert service.api("GET", "", share["key"]).status_code == 404
    # the page already open loses its live stream within seconds, and says so
    badge = p.page.locator(".collab-live-badge[data-state=closed]")
    badge.wait_for(timeout=10_000)
    assert "revoked" in badge.inner_text()
    assert p.js("() => window.isohypse.annotations.live") == "closed"
    # the same browser (it kept the key) opens the dataset again: one clear line
    p.page.goto(f"{service.base}/view/{service.id}")
    err = p.page.locator("#error")
    err.wait_for()
    assert err.inner_text() == "This link no longer opens the dataset: it was revoked or has expired, or the dataset was deleted."
    # without any key: says it is private, and how to open it
    q = pages()
    q.page.goto(f"{service.base}/view/{service.id}")
    q.page.locator("#error").wait_for()
    assert q.page.locator("#error").inner_text() == "This dataset is private (or does not exist): open it with its share link."


def test_dropped_stream_reconnects_and_catches_up(service, pages) -> None:
    edit = service.share("edit", "writer")
    watcher = pages().open(_link(service.share("view", "on a train")))
    seq0 = watcher.js("() => window.isohypse.annotations.seq")
    watcher.js("() => window.isohypse.ready")
    # expected while offline: the back-off's tries, and any tile the page asks for meanwhile
    for expected in ("ERR_INTERNET_DISCONNECTED", "Failed to load tile", "Failed to fetch"):
        watcher.allow(expected)
    watcher.ctx.set_offline(True)
    badge = watcher.page.locator(".collab-live-badge")
    badge.wait_for(state="visible", timeout=5000)
    assert "reconnecting" in badge.inner_text()
    assert watcher.js("() => window.isohypse.annotations.live") == "reconnecting"
    watcher.page.screenshot(path=str(OUTPUT / "collab_reconnecting.png"))
    ids = []
    for i in range(3):
        r = service.api("POST", "/annotations", edit["key"],
                        json={"kind": "point", "coordinates": _geometry("point"), "title": f"while away {i}"})
        ids.append(r.json()["id"])
    service.api("DELETE", f"/annotations/{ids[0]}?version=1", edit["key"])
    time.sleep(1.0)  # a few back-off rounds fail while offline
    assert not any(m["id"] in ids for m in watcher.marks())
    watcher.ctx.set_offline(False)
    watcher.page.wait_for_function(
        "(ids) => { const have = window.isohypse.annotations.list().map((m) => m.id);"
        " return ids.slice(1).every((i) => have.includes(i)) && !have.includes(ids[0]); }", arg=ids, timeout=10_000)
    assert watcher.js("() => window.isohypse.annotations.live") == "live"
    badge.wait_for(state="hidden")
    got = [r["kind"] for r in watcher.js("() => window.isohypse.annotations.received()") if r["id"] in ids]
    assert got == ["mark.created"] * 3 + ["mark.deleted"], got  # each change once, in order
    assert watcher.js("() => window.isohypse.annotations.seq") >= seq0 + 4
    for i in ids[1:]:
        service.api("DELETE", f"/annotations/{i}?version=1", edit["key"])


def test_conflict_shows_both_versions_and_keeps_the_choice(service, pages) -> None:
    edit = service.share("edit", "two offices")
    p = pages().open(_link(edit))
    p.allow("409 (Conflict)")
    p.js("() => window.isohypse.annotations.setUser('Bożena Łoś')")  # beyond latin-1: sent as UTF-8 bytes
    m = p.js("(m) => window.isohypse.annotations.create(m)",
             {"kind": "polygon", "coordinates": _geometry("polygon"), "title": "marsh", "note": "base"})
    p.entry(m["id"]).locator("button[name=mark-edit]").click()
    form = p.page.locator("#collab form.mark-editor")
    form.locator("input[name=mark-title]").fill("marsh (mine)")
    # someone else saves first
    other = service.api("PATCH", f"/annotations/{m['id']}", edit["key"], json={"title": "marsh (theirs)", "version": 1})
    assert other.status_code == 200, other.text
    form.locator("button[name=mark-save]").click()
    conflict = form.locator(".conflict")
    conflict.wait_for()
    assert conflict.locator(".mine .v-title").inner_text() == "marsh (mine)"
    assert conflict.locator(".theirs .v-title").inner_text() == "marsh (theirs)"
    p.page.locator("#collab").screenshot(path=str(OUTPUT / "collab_conflict.png"))
    # nothing was overwritten yet
    assert service.api("GET", f"/annotations/{m['id']}", edit["key"]).json()["title"] == "marsh (theirs)"
    conflict.locator("button[name=conflict-keep-mine]").click()
    form.wait_for(state="detached")
    stored = service.api("GET", f"/annotations/{m['id']}", edit["key"]).json()
    assert (stored["title"], stored["version"], stored["author"]) == ("marsh (mine)", 3, "Bożena Łoś")
    p.entry(m["id"]).locator(".title", has_text="marsh (mine)").wait_for()
    service.api("DELETE", f"/annotations/{m['id']}?version=3", edit["key"])


def test_saved_view_link_opens_the_view(service, pages) -> None:
    edit = service.share("edit", "modeller")
    p = pages().open(_link(edit))
    p.js("() => window.isohypse.annotations.setUser('Modeller')")
    a = p.js("(m) => window.isohypse.annotations.create(m)", {"kind": "point", "coordinates": _geometry("point"), "title": "kept", "category": "error"})
    b = p.js("(m) => window.isohypse.annotations.create(m)", {"kind": "point", "coordinates": _geometry("point"), "title": "left out"})
    p.js("() => window.isohypse.ready")
    p.js("(v) => window.isohypse.setView(v)", {"projection": "3d", "tilt": 40, "heading": 30, "distance": 300})
    p.js("() => window.isohypse.setParams({seaLevel: 2.5})")
    p.page.locator("#collab select[name=filter-category]").select_option("error")
    p.page.locator("#collab input[name=view-name]").fill("scour hole, from the south-west")
    p.page.locator("#collab button[name=view-save]").click()
    item = p.page.locator("#collab li.view", has_text="scour hole, from the south-west")
    item.wait_for()
    vid = item.get_attribute("data-id")
    saved = service.api("GET", f"/views/{vid}", edit["key"]).json()
    assert saved["marks"] == [a["id"]] and saved["author"] == "Modeller"
    assert item.locator("a[name=view-link]").get_attribute("href") == f"{service.base}/view/{service.id}#sv={vid}"

    # another person (their own view key in the browser already) opens the link
    view = service.share("view", "report reader")
    q = pages().open(_link(view))
    q.page.goto("about:blank")  # a fresh load of the link, not a hash change
    q.page.goto(f"{service.base}/view/{service.id}#sv={vid}")
    q.page.wait_for_function("() => window.isohypse && window.isohypse.annotations")
    q.js("() => window.isohypse.annotations.ready")
    q.page.wait_for_function("() => window.isohypse.getView().projection === '3d'")
    v = q.js("() => window.isohypse.getView()")
    assert (round(v["tilt"]), round(v["heading"]), round(v["distance"])) == (40, 30, 300)
    assert q.js("() => window.isohypse.getParams().seaLevel") == 2.5
    assert [m["id"] for m in q.js("() => window.isohypse.annotations.visible()")] == [a["id"]]
    q.entry(a["id"]).wait_for()
    assert q.entry(b["id"]).count() == 0
    assert q.page.locator("#collab li.view.current").get_attribute("data-id") == vid
    for mid in (a["id"], b["id"]):
        service.api("DELETE", f"/annotations/{mid}?version=1", edit["key"])


def test_text_from_people_stays_text(service, pages) -> None:
    edit = service.share("edit", XSS[1])
    p = pages().open(_link(edit))
    w = pages().open(_link(service.share("view", "reader")))
    p.js("(n) => window.isohypse.annotations.setUser(n)", XSS[0])
    made = []
    for i, payload in enumerate(XSS):
        m = p.js("(m) => window.isohypse.annotations.create(m)",
                 {"kind": ["point", "polyline", "polygon"][i], "coordinates": _geometry(["point", "polyline", "polygon"][i]),
                  "title": payload, "note": f"note {payload}"})
        made.append(m)
        p.js("([id, t]) => window.isohypse.annotations.reply(id, t)", [m["id"], f"reply {payload}"])
    # a category is one of schema/annotations.json's (its label is not a person's text): others are refused
    p.allow("422 (Unprocessable Entity)")
    refused = p.js("""(m) => window.isohypse.annotations.create(m).then(() => 'written', (e) => e.status)""",
                   {"kind": "point", "coordinates": _geometry("point"), "title": "x", "category": XSS[0]})
    assert refused == 422
    p.page.locator("#collab input[name=view-name]").fill(XSS[1])
    p.page.locator("#collab button[name=view-save]").click()
    for page in (p, w):
        for m, payload in zip(made, XSS, strict=True):
            e = page.entry(m["id"])
            e.wait_for()
            assert e.locator(".title").inner_text() == payload
            assert e.locator(".note").inner_text() == f"note {payload}"
            assert e.locator(".meta .author").inner_text() == XSS[0]
            e.locator("button[name=mark-replies]").click()
            assert e.locator(".thread li.reply .text").inner_text() == f"reply {payload}"
            assert e.locator(".thread li.reply .author").inner_text() == XSS[0]
        page.page.locator("#collab li.view .name", has_text=XSS[1]).wait_for()
        assert page.page.locator("#title").inner_text() == XSS[0]  # the dataset's name
        injected = page.js("""() => document.querySelectorAll(
            '#side img, #side script, [onerror], a[href^="javascript:"], #collab iframe').length""")
        assert injected == 0
    assert p.page.locator("#collab .who .user").inner_text() == XSS[0]
    # open an editor on one (the values go into inputs as values, not markup)
    p.entry(made[0]["id"]).locator("button[name=mark-edit]").click()
    assert p.page.locator("#collab input[name=mark-title]").input_value() == XSS[0]
    p.page.screenshot(path=str(OUTPUT / "collab_xss.png"))
    time.sleep(0.3)  # an onerror would have fired by now
    for m in made:
        service.api("DELETE", f"/annotations/{m['id']}?version=1", edit["key"])


def test_marks_drawn_on_the_map_reach_the_other_viewer(service, pages) -> None:
    """Through the UI end to end: the marks layer's tool bar places vertices, the panel's editor names the mark."""
    editor = pages().open(_link(service.share("edit", "drawer")))
    watcher = pages().open(_link(service.share("view", "watcher")))
    assert editor.page.locator(".marks-tools").count() == 1, "the editor has the marks tool bar"
    assert watcher.page.locator(".marks-tools:not([hidden])").count() == 0
    editor.js("() => window.isohypse.ready")
    box = editor.page.locator("canvas#map").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    for kind, clicks, title in [("point", [(0, 0)], "scour hole"),
                                ("polyline", [(-80, -40), (0, 30), (90, 10)], "channel centreline")]:
        editor.page.locator(f".marks-tools button[data-kind={kind}]").click()
        for dx, dy in clicks:
            editor.page.mouse.click(cx + dx, cy + dy)
            editor.page.wait_for_timeout(600)  # not a double-click
        if kind != "point":
            editor.page.keyboard.press("Enter")
        form = editor.page.locator("#collab form.mark-editor")
        if form.count() == 0 or not form.is_visible():
            # the first write asks for a name once
            editor.page.locator("#collab input[name=user-name]").fill("Field team")
            editor.page.locator("#collab button[name=user-save]").click()
        form.wait_for()
        form.locator("input[name=mark-title]").fill(title)
        t0 = _now(editor)
        form.locator("button[name=mark-save]").click()
        form.wait_for(state="detached")
        mark = next(m for m in editor.marks() if m["title"] == title)
        assert mark["kind"] == kind and len(mark["coordinates"]) == len(clicks)
        assert mark["author"] == "Field team"
        took = _delivered(watcher, "mark.created", mark["id"], t0)
        print(f"\n{kind} drawn -> other page: {took:.3f} s")
        assert took < 1.0
        watcher.entry(mark["id"]).locator(".title", has_text=title).wait_for()
    editor.page.screenshot(path=str(OUTPUT / "collab_drawn.png"))
    for m in editor.marks():
        service.api("DELETE", f"/annotations/{m['id']}?version={m['version']}", service.owner)


def test_names_from_a_sign_on_header(tmp_path, web_dist, browser) -> None:
    """Behind a single sign-on proxy the page asks for no name and says whose name it writes."""
    svc = _start(tmp_path, web_dist, ["--trusted-user-header", "X-Remote-User"])
    try:
        share = svc.share("edit", "behind the proxy")
        d = httpx.get(f"{svc.base}/api/datasets/{svc.id}", headers={
            "Authorization": f"Bearer {share['key']}", "X-Remote-User": "dr.ana@example.org",
            "X-Isohypse-User": "typed"}).json()
        assert (d["role"], d["user"], d["user_source"]) == ("edit", "dr.ana@example.org", "header")
        p = Page(browser, svc.base)
        # the proxy adds the header to every request of the page
        p.ctx.set_extra_http_headers({"X-Remote-User": "dr.ana@example.org"})
        try:
            p.open(share["link"])
            who = p.page.locator("#collab .who")
            assert who.inner_text().startswith("You are dr.ana@example.org (from the sign-on)")
            assert p.page.locator("#collab button[name=user-change]").count() == 0
            p.js("() => window.isohypse.annotations.setUser('someone else')")  # ignored by the service
            m = p.js("(m) => window.isohypse.annotations.create(m)",
                     {"kind": "point", "coordinates": _geometry("point"), "title": "by the proxy's name"})
            assert m["author"] == "dr.ana@example.org"
            p.entry(m["id"]).locator("button[name=mark-edit]").click()
            assert p.page.locator("#collab form.name-form").count() == 0  # no name asked
            p.page.locator("#collab form.mark-editor").wait_for()
            assert not p.dialogs and not p.problems, (p.dialogs, p.problems)
        finally:
            p.close()
    finally:
        svc.srv.stop()


def test_on_a_phone_the_list_is_in_the_drawer_and_fly_to_shows_the_map(service, pages) -> None:
    edit = service.share("edit", "on site")
    m = service.api("POST", "/annotations", edit["key"],
                    json={"kind": "polyline", "coordinates": _geometry("polyline"), "title": "seen from the phone"}).json()
    p = pages(viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True)
    p.open(_link(edit))
    p.js("() => window.isohypse.ready")
    before = p.js("() => window.isohypse.getView()")
    p.page.locator("#drawer-toggle").tap()
    p.page.wait_for_function("() => document.body.classList.contains('drawer-open')")
    p.entry(m["id"]).locator("button[name=mark-fly]").tap()
    p.page.wait_for_function("() => !document.body.classList.contains('drawer-open')")
    after = p.js("() => window.isohypse.getView()")
    assert after != before
    # the mark is framed: every vertex on the canvas, and it spans a fair part of it
    canvas = p.page.locator("canvas#map").bounding_box()
    px = [p.js("(v) => window.isohypse.project(v[0], v[1], v[2])", v) for v in m["coordinates"]]
    assert all(0 <= x <= canvas["width"] and 0 <= y <= canvas["height"] for x, y in px), (px, canvas)
    span = max(x for x, _ in px) - min(x for x, _ in px)
    assert span > canvas["width"] / 4, (span, canvas)
    p.page.wait_for_timeout(400)  # the drawer slides out
    p.page.screenshot(path=str(OUTPUT / "collab_phone_flown.png"))
    service.api("DELETE", f"/annotations/{m['id']}?version=1", edit["key"])


def test_a_profile_is_saved_with_a_view_and_the_server_measures_the_same(service, pages) -> None:
    """The profile shown when a view is saved comes back with the view; ``/measure`` agrees with the page."""
    edit = service.share("edit", "surveyor")
    p = pages().open(_link(edit))
    p.js("() => window.isohypse.annotations.setUser('Surveyor')")
    p.js("() => window.isohypse.ready")
    path = [[x, y] for x, y, _ in _geometry("polyline")]
    shown = p.js("(q) => window.isohypse.readoff.profile(q)", path)
    assert shown is not None and len(shown["runs"]) == 1
    p.page.locator("#collab input[name=view-name]").fill("profile over the bump")
    p.page.locator("#collab button[name=view-save]").click()
    item = p.page.locator("#collab li.view", has_text="profile over the bump")
    item.wait_for()
    vid = item.get_attribute("data-id")
    saved = service.api("GET", f"/views/{vid}", edit["key"]).json()
    marks = {m["id"]: m for m in service.api("GET", "/annotations", edit["key"]).json()["annotations"]}
    kept = [marks[i] for i in saved["marks"] if marks[i]["properties"].get("isohypse:profile") is True]
    assert len(kept) == 1 and kept[0]["kind"] == "polyline"
    assert np.allclose([c[:2] for c in kept[0]["coordinates"]], path)

    # the server, at full resolution, measures the same line as the page on its tiles
    import json as _json

    r = service.api("GET", "/measure", edit["key"],
                    params={"geometry": _json.dumps({"type": "LineString", "coordinates": path}), "frame": "projected"},
                    timeout=120)  # the first measurement may compile the kernels (numba, cached on disk after)
    assert r.status_code == 200, r.text
    server = r.json()
    assert abs(server["horizontal"] - shown["horizontal"]) < 1e-9 * shown["horizontal"]
    assert abs(server["surface"] - shown["surface"]) <= 1e-6 * shown["surface"] + shown["error"]["bound"]
    assert server["error"]["bound"] > 0 and server["error"]["level"] >= shown["finest"]

    # another person opens the view's link: the profile is there again
    view = service.share("view", "reader")
    q = pages().open(_link(view))
    q.page.goto("about:blank")
    q.page.goto(f"{service.base}/view/{service.id}#sv={vid}")
    q.page.wait_for_function("() => window.isohypse && window.isohypse.readoff && window.isohypse.readoff.path()")
    assert np.allclose(q.js("() => window.isohypse.readoff.path()"), path)
    assert not q.js("() => document.querySelector('#profile').hidden")
    assert q.js("() => window.isohypse.readoff.csv()") == p.js("() => window.isohypse.readoff.csv()")
    service.api("DELETE", f"/views/{vid}?version=1", edit["key"])
    service.api("DELETE", f"/annotations/{kept[0]['id']}?version=1", edit["key"])
