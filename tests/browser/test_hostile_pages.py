"""The pages under the real server's Content-Security-Policy, and hostile names.

``isohypse serve`` (private) serves the built app with its security headers;
the start page and the viewer of a real upload must load, draw and list
without one CSP violation (``securitypolicyviolation`` events and console
reports both count). A dataset named with a right-to-left override (U+202E)
and a mark titled with one show the override as ``[U+202E]`` instead of
reversing the text.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from conftest import free_port
from hostile.support import Outcome, record
from service_support import server

from .start_support import Page, small_grid

pytestmark = pytest.mark.browser

RLO_NAME = "report\u202egpj.exe"
SHOWN = "report[U+202E]gpj.exe"
#: Collects every CSP violation of the page before any of its scripts run.
WATCH_CSP = """
window.__csp = [];
document.addEventListener('securitypolicyviolation',
  (e) => window.__csp.push(`${e.violatedDirective} ${e.blockedURI}`));
"""


@pytest.fixture(scope="module")
def private_server(tmp_path_factory, web_dist) -> Iterator[Any]:
    root = tmp_path_factory.mktemp("hostile-pages")
    with server(root / "data", free_port(), extra=["--no-demo"], private=True,
                env={"ISOHYPSE_WEB_DIR": str(web_dist)}) as srv:
        yield srv


def _upload(base: str, tmp_path) -> tuple[str, str]:
    grid = small_grid(tmp_path / "hill.asc")
    with open(grid, "rb") as fh:
        r = httpx.post(f"{base}/api/datasets", files={"file": (grid.name, fh)},
                       data={"name": RLO_NAME}, timeout=60)
    assert r.status_code == 202, r.text
    ds = r.json()
    key = ds["owner_key"]
    auth = {"Authorization": f"Bearer {key}"}
    r = httpx.post(f"{base}/api/datasets/{ds['id']}/annotations", headers=auth, json={
        "kind": "point", "coordinates": [[500500.0, 4000500.0, 0.0]], "title": "mark\u202eenil"})
    assert r.status_code == 201, r.text
    return ds["id"], key


def test_pages_load_under_the_csp_and_show_overrides_inert(browser, private_server, tmp_path):
    base = private_server.base
    dataset_id, key = _upload(base, tmp_path)
    csp = httpx.get(base + "/").headers["content-security-policy"]
    assert "frame-ancestors 'none'" in csp
    p = Page(browser, base)
    t0 = time.monotonic()
    shown: list[str] = []
    try:
        page = p.page
        page.add_init_script(WATCH_CSP)
        page.add_init_script(f"localStorage.setItem('isohypse.keys', JSON.stringify({{'{dataset_id}': '{key}'}}))")
        page.goto(base + "/")
        page.wait_for_function(
            "(id) => document.querySelector(`li.dataset[data-id='${id}']`)?.dataset.status === 'ready'",
            arg=dataset_id, timeout=120_000)
        row = page.locator(f'li.dataset[data-id="{dataset_id}"]')
        shown.append(row.locator("a.title").inner_text())
        assert shown[-1] == SHOWN
        row.locator(".thumb:not(.loading) img").wait_for(timeout=60_000)  # a blob: image
        assert page.evaluate("() => window.__csp") == []

        page.goto(f"{base}/view/{dataset_id}")
        page.wait_for_function("() => window.isohypse !== undefined", timeout=30_000)
        page.evaluate("() => window.isohypse.ready")
        shown += [page.locator("#title").inner_text(), page.title()]
        assert shown[1] == SHOWN
        assert shown[2].startswith(SHOWN)
        page.locator("#collab", has_text="mark[U+202E]enil").wait_for(timeout=30_000)
        # the category swatch gets its colour through the CSSOM (a style attribute is refused)
        swatch = page.locator("#collab i.swatch").first
        assert swatch.evaluate("(e) => getComputedStyle(e).backgroundColor") not in ("", "rgba(0, 0, 0, 0)")
        assert page.evaluate("() => window.isohypse.measureFrames(2)")["triangles"] > 0
        csp_violations = page.evaluate("() => window.__csp")
        # the corpus case (RELIABILITY.md): what the pages showed, how long they took, and
        # what they left (CSP violations, page errors)
        record(Outcome("bidi-names-browser", "api", 200, " | ".join(shown)[:200],
                       round(time.monotonic() - t0, 3), None, csp_violations + p.problems),
               issue=True)
        assert csp_violations == []
    finally:
        p.close()  # fails on page errors and on console reports of the CSP


def test_a_frame_of_another_origin_is_refused(browser, private_server):
    """``frame-ancestors 'none'``: no page can put the Delete buttons under a decoy."""
    p = Page(browser, private_server.base)
    try:
        page = p.page
        page.set_content(f'<iframe id="f" src="{private_server.base}/"></iframe>')
        page.wait_for_timeout(1500)
        frame = page.frame_locator("#f")
        assert frame.locator("#upload").count() == 0
    finally:
        p.problems = [x for x in p.problems if "frame-ancestors" not in x]  # the refusal itself
        p.close()
