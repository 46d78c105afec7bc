"""Fixtures shared by every test module."""

from __future__ import annotations

import importlib.util
import os
import shutil
import socket
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The real samples, read in place: ISOHYPSE_REAL_DATA, else ../shared/data/real
#: beside the clone. Tests that need them skip, with the reason, when absent.
REAL_DATA = Path(os.environ.get("ISOHYPSE_REAL_DATA") or REPO.parent / "shared" / "data" / "real")
TERRAIN_PY = REPO / "bench" / "terrain.py"
OUTPUT = REPO / "tests" / "output"  # actual/diff images of failed comparisons

# Job workers would compile numba's kernels afresh (9 s) in every test's new
# data directory; one cache for the whole run, as a long-lived service has.
os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO / ".venv" / "numba-cache"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def real_sample(rel: str) -> Path:
    """One real sample file, or a skip saying where it was looked for."""
    path = REAL_DATA / rel
    if not path.is_file():
        pytest.skip(f"real sample {rel} not found under {REAL_DATA} (set ISOHYPSE_REAL_DATA)")
    return path


def terrain_module() -> ModuleType:
    """``bench/terrain.py``, the repository's synthetic terrain generator."""
    spec = importlib.util.spec_from_file_location("_isohypse_terrain", TERRAIN_PY)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def real_data() -> Path:
    """Folder of the real sample datasets (read in place, never copied)."""
    if not REAL_DATA.is_dir():
        pytest.skip(f"real sample data not found at {REAL_DATA} (set ISOHYPSE_REAL_DATA)")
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


@pytest.fixture(scope="session", autouse=True)
def every_built_tileset_is_valid(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """At the end of the session, every tileset a test built (``tileset.json`` with a build
    summary, under the session's temporary folder) passes the official 3D Tiles 1.1
    schemas and the tree rules (tests/tileset_rules.py); hand-made or deliberately
    broken tilesets of hostile tests carry no summary and are left alone."""
    yield
    import json

    from tileset_rules import check_tileset

    bad: list[str] = []
    for path in Path(tmp_path_factory.getbasetemp()).rglob("tileset.json"):
        try:
            doc = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue
        if not isinstance(doc, dict) or "summary" not in ((doc.get("asset") or {}).get("extras") or {}).get("isohypse", {}):
            continue
        bad += [f"{path.parent.name}: {e}" for e in check_tileset(path.parent, geometry=False)[:3]]
    assert not bad, "built tilesets fail the 3D Tiles 1.1 checks:\n" + "\n".join(bad[:20])
