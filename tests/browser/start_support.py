"""Helpers of the start page browser tests: a small surface, a page per browser, upload, links."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from service_support import write_asc

XSS = '<img src=x onerror="window.__xss=1">'


def small_grid(path: Path, n: int = 40) -> Path:
    """An ESRI ASCII grid of n x n cells: a hill and a hollow (a second to build)."""
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = 30 * np.exp(-((x - 0.3) ** 2 + y**2) * 4) - 20 * np.exp(-((x + 0.4) ** 2 + (y - 0.3) ** 2) * 6)
    return write_asc(path, z, 500000, 4000000, 25)


class Page:
    """A page in its own browser context, failing on page errors and on any alert()."""

    def __init__(self, browser: Any, base: str, **ctx: Any):
        self.ctx = browser.new_context(**({"viewport": {"width": 1000, "height": 760}} | ctx))
        self.page = self.ctx.new_page()
        self.base = base
        self.problems: list[str] = []
        self.page.on("pageerror", lambda e: self.problems.append(f"pageerror: {e}"))
        self.page.on("dialog", self._dialog)
        # What the Content-Security-Policy refused (the page must need nothing it forbids).
        self.page.on("console", lambda m: self.problems.append(f"console: {m.text}")
                     if "Content Security Policy" in m.text else None)

    def _dialog(self, d: Any) -> None:
        if d.type == "confirm":
            d.accept()
        else:
            self.problems.append(f"unexpected {d.type}: {d.message}")
            d.dismiss()

    def close(self) -> None:
        self.ctx.close()
        assert not self.problems, self.problems


def upload(p: Page, file: Path, name: str) -> str:
    page = p.page
    page.goto(p.base + "/")
    page.set_input_files("#file", str(file))
    page.fill("#name", name)
    page.click("#upload-button")
    row = page.locator("li.dataset", has_text=name)
    row.wait_for(timeout=30_000)
    dataset_id = row.get_attribute("data-id")
    assert dataset_id
    page.wait_for_function(
        "(id) => document.querySelector(`li.dataset[data-id='${id}']`).dataset.status === 'ready'",
        arg=dataset_id, timeout=120_000)
    return dataset_id


def make_link(page: Any, dataset_id: str, label: str, role: str, expires: str) -> str:
    """Create a link in the Share dialog of a dataset; the absolute link it shows."""
    dialog = page.locator("#share-dialog")
    if not dialog.is_visible():
        page.locator(f'li.dataset[data-id="{dataset_id}"] button.share').click()
        dialog.wait_for(state="visible")
    before = dialog.locator("#share-list li.share").count()
    dialog.locator("input[name=label]").fill(label)
    dialog.locator("select[name=role]").select_option(role)
    dialog.locator("select[name=expires]").select_option(label=expires)
    dialog.locator("button[type=submit]").click()
    page.wait_for_function("(n) => document.querySelectorAll('#share-list li.share').length === n",
                           arg=before + 1, timeout=10_000)
    return dialog.locator("#share-link").input_value()
