"""Helpers shared by the service tests (test_api_*, test_service_*, test_store_*)."""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator
from contextlib import asynccontextmanager, contextmanager
from pathlib import Path
from typing import Any

import httpx

from isohypse.api import create_app
from isohypse.settings import Settings, load_settings

REPO = Path(__file__).resolve().parents[1]


def make_web_dir(root: Path) -> Path:
    """A stand-in for web/dist with the two pages and one hashed asset."""
    web = root / "web"
    (web / "assets").mkdir(parents=True)
    (web / "index.html").write_text("<!doctype html><title>start</title>" + " " * 600)
    (web / "view.html").write_text("<!doctype html><title>viewer</title>")
    (web / "assets" / "index-abc123.js").write_text("console.log('start');\n" * 50)
    return web


def write_asc(path: Path, z: Any, x0: float, y0: float, cell: float) -> Path:
    """Heights ``z`` (rows, cols) as an ESRI ASCII grid at lower-left corner (x0, y0)."""
    rows = "\n".join(" ".join(f"{v:.3f}" for v in row) for row in z)
    n_rows, n_cols = len(z), len(z[0])
    path.write_text(f"ncols {n_cols}\nnrows {n_rows}\nxllcorner {x0}\nyllcorner {y0}\n"
                    f"cellsize {cell}\nNODATA_value -9999\n{rows}\n")
    return path


def test_settings(tmp: Path, **kw: Any) -> Settings:
    """Settings of a test app; ``public`` unless the test is about keys (``public=False``)."""
    kw.setdefault("demo", False)
    kw.setdefault("public", True)
    kw.setdefault("workers", 1)
    kw.setdefault("allowed_hosts", "testserver,localhost,127.0.0.1")  # httpx's ASGI base URL
    kw.setdefault("web_dir", make_web_dir(tmp) if not (tmp / "web").exists() else tmp / "web")
    return load_settings(data_dir=tmp / "data", **kw)


test_settings.__test__ = False  # type: ignore[attr-defined]


@asynccontextmanager
async def client_for(settings: Settings) -> AsyncIterator[tuple[httpx.AsyncClient, Any]]:
    """An httpx client talking ASGI to a started app (lifespan run), and the app."""
    app = create_app(settings)
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://testserver") as client:
            yield client, app


def run_with_client(
    settings: Settings, fn: Callable[[httpx.AsyncClient, Any], Awaitable[None]]
) -> None:
    async def main() -> None:
        async with client_for(settings) as (client, app):
            await fn(client, app)

    asyncio.run(main())


async def wait_status(
    client: httpx.AsyncClient, dataset_id: str, statuses: tuple[str, ...], timeout: float = 60.0
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        r = await client.get(f"/api/datasets/{dataset_id}")
        r.raise_for_status()
        body: dict[str, Any] = r.json()
        if body["status"] in statuses:
            return body
        if time.monotonic() > deadline:
            raise AssertionError(f"dataset still {body['status']} after {timeout} s: {body}")
        await asyncio.sleep(0.2)


def parse_sse(text: str) -> list[tuple[str, dict[str, Any]]]:
    """(event name, data) of each event in a text/event-stream body."""
    events = []
    for block in text.split("\n\n"):
        name, data = "message", []
        for line in block.splitlines():
            if line.startswith("event:"):
                name = line[6:].strip()
            elif line.startswith("data:"):
                data.append(line[5:].strip())
        if data:
            events.append((name, json.loads("\n".join(data))))
    return events


# -- a real server in a subprocess -------------------------------------------


class ServerProcess:
    """``isohypse serve`` on a free port; ``base`` is its URL.

    ``--public`` unless ``private``: tests about keys start it private.
    """

    def __init__(self, data_dir: Path, port: int, extra: list[str] | None = None,
                 env: dict[str, str] | None = None, private: bool = False) -> None:
        self.data_dir = data_dir
        self.port = port
        self.base = f"http://127.0.0.1:{port}"
        self.log = data_dir.parent / f"server-{port}-{int(time.time() * 1000)}.log"
        cmd = [sys.executable, "-m", "isohypse", "serve", "--host", "127.0.0.1",
               "--port", str(port), "--data-dir", str(data_dir), *(extra or []),
               *([] if private else ["--public"])]
        self._log_fh = open(self.log, "wb")  # noqa: SIM115
        self.proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=self._log_fh, stderr=subprocess.STDOUT,
            env={**os.environ, **(env or {})}, start_new_session=True,
        )
        self.wait_up()

    def wait_up(self, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError(f"server exited {self.proc.returncode}:\n{self.output()}")
            try:
                if httpx.get(f"{self.base}/api/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise AssertionError(f"server did not start in {timeout} s:\n{self.output()}")

    def output(self) -> str:
        self._log_fh.flush()
        return self.log.read_text(errors="replace")[-4000:]

    def kill(self) -> None:
        """SIGKILL, as a crash would: no shutdown code runs."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)
        self._log_fh.close()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if not self._log_fh.closed:
            self._log_fh.close()


@contextmanager
def server(data_dir: Path, port: int, **kw: Any) -> Iterator[ServerProcess]:
    s = ServerProcess(data_dir, port, **kw)
    try:
        yield s
    finally:
        s.stop()


# -- a throwaway PostgreSQL cluster ------------------------------------------


@contextmanager
def postgres_cluster(port: int) -> Iterator[str]:
    """Start a temporary PostgreSQL cluster; yields its SQLAlchemy URL.

    initdb and pg_ctl refuse to run as root, so they run as the ``postgres``
    OS user through runuser; the socket lives in the cluster's own folder.
    """
    bins = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
    if not bins:
        raise RuntimeError("PostgreSQL is not installed (scripts/setup.sh installs it)")
    bindir = bins[-1].parent
    root = Path(tempfile.mkdtemp(prefix="isohypse-pg-"))
    shutil.chown(root, "postgres", "postgres")
    data = root / "data"
    as_pg = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []

    def run(*args: str) -> None:
        subprocess.run([*as_pg, *args], check=True, capture_output=True, timeout=120)

    try:
        run(str(bindir / "initdb"), "-D", str(data), "-U", "postgres", "-A", "trust",
            "--no-sync", "-E", "UTF8")
        run(str(bindir / "pg_ctl"), "-D", str(data), "-l", str(root / "log"), "-w", "-t", "60",
            "-o", f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=off", "start")
        try:
            run(str(bindir / "createdb"), "-h", str(root), "-p", str(port), "-U", "postgres",
                "isohypse")
            yield f"postgresql+psycopg://postgres@127.0.0.1:{port}/isohypse"
        finally:
            run(str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop")
    finally:
        shutil.rmtree(root, ignore_errors=True)
