"""Schemathesis against a running server: no 5xx, every answer matches the OpenAPI schema.

A short run is in the test command (a few examples per operation, fixed
seed); the longer one, by hand against ``bash scripts/run.sh``::

    .venv/bin/st run http://127.0.0.1:8000/openapi.json -c not_a_server_error,\
response_schema_conformance,status_code_conformance -n 500 --phases examples,fuzzing

The server holds one ready dataset so that operations on an id have
something to find besides 404.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import httpx
import pytest

from conftest import free_port
from service_support import REPO, make_web_dir, server, write_asc

#: Examples per API operation in the test command.
EXAMPLES = 2
CHECKS = "not_a_server_error,response_schema_conformance"


@pytest.mark.timeout(240)
def test_api_schema_fuzz(tmp_path: Path) -> None:
    make_web_dir(tmp_path)
    port = free_port()
    with server(tmp_path / "data", port, extra=["--no-demo", "--workers", "1"],
                env={"ISOHYPSE_WEB_DIR": str(tmp_path / "web")}) as s:
        grid = write_asc(tmp_path / "g.asc", [[float(i + j) for j in range(8)] for i in range(8)],
                         0, 0, 1)
        up = httpx.post(s.base + "/api/datasets", files={"file": ("g.asc", grid.read_bytes())},
                        timeout=30).json()
        deadline = time.monotonic() + 60
        while httpx.get(f"{s.base}/api/datasets/{up['id']}", timeout=10).json()["status"] not in (
                "ready", "failed") and time.monotonic() < deadline:
            time.sleep(0.2)
        proc = subprocess.run(
            [str(REPO / ".venv/bin/st"), "run", f"{s.base}/openapi.json", "-c", CHECKS,
             "-n", str(EXAMPLES), "--seed", "10", "--request-timeout", "20",
             "--phases", "examples,fuzzing", "--no-color",
             "-H", f"X-Isohypse-Key: {up['owner_key']}"],
            capture_output=True, text=True, timeout=200, cwd=tmp_path)
        out = proc.stdout + proc.stderr
        assert proc.returncode == 0, out[-6000:]
        assert "Traceback" not in s.output(), s.output()
