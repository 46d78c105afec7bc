"""What the benchmarks set up: a real ``isohypse serve``, and the synthetic terrain built once.

Imported by the ``bench/bench_*.py`` scripts (run as scripts, so this folder
is on ``sys.path``): one start-up, readiness wait and shutdown for every
bench that measures a running server, and one place that generates
``bench/terrain.py`` meshes into ``bench/out/`` and builds their tilesets.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import httpx

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "bench" / "out"


def free_port() -> int:
    """A loopback port nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``isohypse serve --no-demo`` on a free loopback port in its own data directory.

    Parameters
    ----------
    data_dir
        The data directory (created by the server when missing).
    public
        ``--public``: everyone is the operator (no keys needed).
    workers
        ``--workers``; None leaves the server's default.
    args
        More ``serve`` arguments.
    env
        Environment variables added to this process's.
    log
        A file for the server's stdout and stderr; None discards them.
    python
        The interpreter to run (another checkout's ``.venv/bin/python``).
    cwd
        The folder it runs in.
    start_s
        How long to wait for ``/api/health`` to answer 200.
    """

    def __init__(self, data_dir: Path, *, public: bool = False, workers: int | None = 1,
                 args: Sequence[str] = (), env: dict[str, str] | None = None,
                 log: Path | None = None, python: str | Path = sys.executable,
                 cwd: Path = REPO, start_s: float = 60.0) -> None:
        self.data_dir = data_dir
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.log_path = log
        self._log: IO[bytes] | None = open(log, "wb") if log else None  # noqa: SIM115 - closed in stop()
        out: IO[bytes] | int = self._log if self._log is not None else subprocess.DEVNULL
        self.proc = subprocess.Popen(
            [str(python), "-m", "isohypse", "serve", "--host", "127.0.0.1",
             "--port", str(self.port), "--data-dir", str(data_dir), "--no-demo",
             *(["--public"] if public else []),
             *(["--workers", str(workers)] if workers is not None else []), *args],
            cwd=cwd, stdout=out, stderr=subprocess.STDOUT if log else subprocess.DEVNULL,
            env={**os.environ, **(env or {})}, start_new_session=True)
        deadline = time.monotonic() + start_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                break
            try:
                if httpx.get(f"{self.base}/api/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()
        raise SystemExit(f"server did not start:\n{self.text()[-2000:]}")

    def text(self) -> str:
        """What the server logged so far ('' without a log file)."""
        if self._log is None or self.log_path is None:
            return ""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def _status_kb(self, field: str) -> float:
        status = Path(f"/proc/{self.proc.pid}/status").read_text()
        m = re.search(rf"{field}:\s+(\d+) kB", status)
        return int(m.group(1)) if m else float("nan")

    def rss_mb(self) -> float:
        """The server process's resident memory now, MiB."""
        return self._status_kb("VmRSS") / 1024

    def peak_rss_mb(self) -> float:
        """The server process's peak resident memory, MiB."""
        return self._status_kb("VmHWM") / 1024

    def cpu_s(self) -> float:
        """CPU seconds the server process has used (user and system, all its threads)."""
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def fds(self) -> int:
        """Open descriptors of the server process."""
        return len(os.listdir(f"/proc/{self.proc.pid}/fd"))

    def stop(self) -> None:
        """SIGTERM to the server's process group (workers included), SIGKILL after 20 s."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
            except ProcessLookupError:
                pass
        if self._log is not None:
            self._log.close()


def terrain_mesh(triangles: int) -> Path:
    """``bench/out/t{N}k.ply`` (or ``t{N}m.ply``): the synthetic terrain, generated once."""
    name = f"t{triangles // 1_000_000}m" if triangles % 1_000_000 == 0 else f"t{triangles // 1000}k"
    path = OUT / f"{name}.ply"
    if not path.exists():
        OUT.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, str(REPO / "bench" / "terrain.py"),
                        "--triangles", str(triangles), "--origin", "780000,3260000",
                        "--out", str(path)], check=True)
    return path


def terrain_tileset(triangles: int) -> Path:
    """``bench/out/render/{name}/``: the tileset of :func:`terrain_mesh`, built once."""
    mesh = terrain_mesh(triangles)
    folder = OUT / "render" / mesh.stem
    if not (folder / "tileset.json").exists():
        from isohypse.build import build

        t0 = time.perf_counter()
        build(mesh, folder)
        print(f"built {mesh.stem} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return folder


def describe_gl() -> tuple[dict[str, str], float]:
    """The server renderer's GL (a context made and released) and the load average now."""
    from isohypse.render.context import create_context, describe

    ctx = create_context()
    gl = describe(ctx)
    ctx.release()
    return gl, os.getloadavg()[0]
