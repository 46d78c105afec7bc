"""The start page against a real private-mode server: keys, lists and share links.

A browser that uploads holds the owner key (localStorage) and lists its
dataset; another browser does not see it. A share link made in the Share
dialog opens the dataset for a third, fresh browser, and stops at once when
revoked in the dialog. Labels and names are people's text: an XSS payload
stays text.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from conftest import free_port
from service_support import server

from .conftest import OUTPUT
from .start_support import XSS, Page, make_link, small_grid, upload

pytestmark = pytest.mark.browser

@pytest.fixture(scope="module")
def private_server(tmp_path_factory, web_dist) -> Iterator[Any]:
    root = tmp_path_factory.mktemp("private")
    with server(root / "data", free_port(), extra=["--no-demo"], private=True,
                env={"ISOHYPSE_WEB_DIR": str(web_dist)}) as srv:
        yield srv


def test_uploads_are_listed_only_where_the_key_is(browser, private_server, tmp_path):
    base = private_server.base
    a = Page(browser, base)
    b = Page(browser, base)
    try:
        grid = small_grid(tmp_path / "estuary.asc")
        dataset_id = upload(a, grid, "Estuary grid")
        ring = a.page.evaluate("() => JSON.parse(localStorage.getItem('isohypse.keys'))")
        key = ring[dataset_id]
        assert key.startswith("ihk_")
        row = a.page.locator(f'li.dataset[data-id="{dataset_id}"]')
        assert row.locator("a.title").get_attribute("href") == f"/view/{dataset_id}"
        assert row.locator(".access").inner_text() == "yours"
        assert row.locator("button.share").is_visible() and row.locator("button.delete").is_visible()
        # the thumbnail came with the key: a blob URL, the picture loaded
        row.locator(".thumb:not(.loading) img").wait_for(timeout=60_000)
        img = row.locator(".thumb img")
        assert img.get_attribute("src").startswith("blob:")
        assert img.evaluate("(i) => i.naturalWidth") == 240
        # reloaded, the list comes from the key ring
        a.page.reload()
        a.page.locator(f'li.dataset[data-id="{dataset_id}"]').wait_for(timeout=20_000)

        # another browser holds no key: it sees nothing, and the server tells nothing either
        b.page.goto(base + "/")
        b.page.locator("#empty").wait_for(state="visible", timeout=20_000)
        assert b.page.locator("li.dataset").count() == 0
        assert httpx.get(f"{base}/api/datasets").json()["datasets"] == []
        assert httpx.get(f"{base}/api/datasets/{dataset_id}").status_code == 404
        assert httpx.get(f"{base}/api/datasets/{dataset_id}",
                         headers={"Authorization": f"Bearer {key}"}).json()["role"] == "owner"
    finally:
        a.close()
        b.close()


def test_share_dialog_makes_lists_and_revokes_links(browser, private_server, tmp_path):
    base = private_server.base
    a = Page(browser, base)
    try:
        dataset_id = upload(a, small_grid(tmp_path / "marsh.asc"), "Marsh")
        page = a.page
        # the display name, typed once and kept
        page.fill("#user-name", "Modeller " + XSS)
        page.click("#who button[type=submit]")
        assert page.locator("#who-name").inner_text() == "Modeller " + XSS
        assert page.evaluate("() => localStorage.getItem('isohypse.user')") == "Modeller " + XSS
        assert not page.locator("#who").is_visible()

        row = page.locator(f'li.dataset[data-id="{dataset_id}"]')
        link = make_link(page, dataset_id, "field team " + XSS, "edit", "in 7 days")
        assert link.startswith(f"{base}/view/{dataset_id}#key=ihk_")
        dialog = page.locator("#share-dialog")
        item = dialog.locator("#share-list li.share")
        assert item.locator(".label").inner_text() == "field team " + XSS
        meta = item.locator(".meta").inner_text()
        assert "view and mark" in meta and "expires" in meta and meta.endswith("active")
        # the payload stayed text: no element made of it, nothing ran
        assert page.locator("#share-dialog img, .who img").count() == 0
        OUTPUT.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(OUTPUT / "start_share_dialog.png"))

        key = link.split("#key=")[1]
        assert httpx.get(f"{base}/api/datasets/{dataset_id}",
                         headers={"Authorization": f"Bearer {key}"}).json()["role"] == "edit"
        # a second link, view only, never expiring
        make_link(page, dataset_id, "reviewers", "view", "never")
        assert dialog.locator("#share-list li.share").count() == 2
        assert "never expires" in dialog.locator("#share-list li.share", has_text="reviewers").inner_text()

        # revoked in the dialog (after the confirmation): the key stops at once
        dialog.locator("#share-list li.share", has_text="field team").locator("button.revoke").click()
        dialog.locator("#share-list li.share[data-state=revoked]").wait_for(timeout=10_000)
        assert "revoked" in dialog.locator("#share-list li.share", has_text="field team").inner_text()
        assert dialog.locator("#share-list li.share[data-state=active]").count() == 1
        assert httpx.get(f"{base}/api/datasets/{dataset_id}",
                         headers={"Authorization": f"Bearer {key}"}).status_code == 404
        page.keyboard.press("Escape")
        dialog.wait_for(state="hidden")

        # delete: the row goes and the key leaves the ring
        row.locator("button.delete").click()
        row.wait_for(state="detached", timeout=10_000)
        assert dataset_id not in page.evaluate("() => JSON.parse(localStorage.getItem('isohypse.keys'))")
        assert page.evaluate("() => window.__xss") is None
    finally:
        a.close()


def test_a_share_link_from_the_dialog_opens_the_dataset_in_a_fresh_browser(
        browser, private_server, tmp_path):
    base = private_server.base
    a = Page(browser, base)
    c = Page(browser, base)
    try:
        dataset_id = upload(a, small_grid(tmp_path / "channel.asc"), "Channel")
        link = make_link(a.page, dataset_id, "colleague", "view", "in 1 day")
        c.page.goto(link)
        c.page.wait_for_function("() => window.isohypse !== undefined", timeout=30_000)
        c.page.evaluate("() => window.isohypse.ready")
        assert c.page.evaluate("() => window.isohypse.meta !== null")
        assert "key=" not in c.page.url
        # its start page now lists the dataset as shared, without Share or Delete
        c.page.goto(base + "/")
        shared = c.page.locator(f'li.dataset[data-id="{dataset_id}"]')
        shared.wait_for(timeout=20_000)
        assert shared.locator(".access").inner_text() == "shared with you: view only"
        assert shared.locator("button").count() == 0
        shared.locator(".thumb:not(.loading) img").wait_for(timeout=60_000)
    finally:
        a.close()
        c.close()
