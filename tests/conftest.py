"""Fixtures shared by every test module."""

from __future__ import annotations

import shutil
import socket
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_DATA = REPO.parent / "shared" / "data" / "real"
TERRAIN_PY = REPO.parent / "shared" / "bench" / "terrain.py"
OUTPUT = REPO / "tests" / "output"  # actual/diff images of failed comparisons


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def real_data() -> Path:
    """Folder of the real sample datasets (read in place, never copied)."""
    if not REAL_DATA.is_dir():
        pytest.fail(f"real sample data missing: {REAL_DATA}")
    return REAL_DATA


@pytest.fixture(scope="session")
def chromium() -> str:
    path = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        pytest.fail("Debian's chromium is not installed: run scripts/setup.sh")
    return path


CHROMIUM_ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Run tests/browser/ last.

    Its session-scoped Playwright (sync API) keeps an event loop running in
    the main thread until the session ends; ASGI tests that call asyncio.run
    and modules that start their own sync Playwright must run before it.
    """
    browser_dir = Path(__file__).parent / "browser"
    items.sort(key=lambda item: Path(str(item.path)).is_relative_to(browser_dir))
