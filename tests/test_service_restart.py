"""A server killed during a build leaves no stuck dataset and no orphan worker.

The server is SIGKILLed (no shutdown code runs) while a synthetic 500k
triangle terrain builds; its worker must die with it. A new server on the
same data directory finds the dataset ``building``, queues it again, and it
ends ``ready`` with a complete tileset (or ``failed`` with a reason).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from conftest import TERRAIN_PY, free_port
from service_support import ServerProcess, server


@pytest.fixture(scope="module")
def terrain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("terrain") / "t500k.ply"
    subprocess.run([sys.executable, str(TERRAIN_PY), "--triangles", "500000",
                    "--origin", "780000,3260000", "--out", str(out)],
                   check=True, capture_output=True, timeout=120)
    return out


def descendants(pid: int) -> set[int]:
    found: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in found:
                    found.add(k)
                    todo.append(k)
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_kill_during_build_then_restart(tmp_path: Path, terrain: Path) -> None:
    data = tmp_path / "data"
    port = free_port()
    first = ServerProcess(data, port, extra=["--no-demo"])
    try:
        with open(terrain, "rb") as fh:
            r = httpx.post(f"{first.base}/api/datasets", files={"file": (terrain.name, fh)},
                           timeout=60)
        assert r.status_code == 202, r.text
        dataset_id = r.json()["id"]
        deadline = time.monotonic() + 60
        while True:  # wait until the build is under way, past reading the file
            body = httpx.get(f"{first.base}/api/datasets/{dataset_id}").json()
            if body["status"] == "building" and body["progress"] > 0.05:
                break
            assert body["status"] in ("queued", "building"), body
            assert time.monotonic() < deadline, body
            time.sleep(0.05)
        workers = descendants(first.proc.pid)
        assert workers, "the build should run in a child process"
    finally:
        first.kill()
    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in workers), "a worker outlived the killed server"

    with server(data, free_port(), extra=["--no-demo"]) as second:
        deadline = time.monotonic() + 120
        seen = set()
        while True:
            body = httpx.get(f"{second.base}/api/datasets/{dataset_id}").json()
            seen.add(body["status"])
            if body["status"] in ("ready", "failed"):
                break
            assert time.monotonic() < deadline, f"stuck: {body}"
            time.sleep(0.2)
        if body["status"] == "failed":
            assert body["error"], body
        else:
            assert body["summary"]["triangles"] == 500000
            r = httpx.get(f"{second.base}/tiles/{dataset_id}/tileset.json")
            assert r.status_code == 200
            for uri in _content_uris(r.json()["root"]):
                assert httpx.head(f"{second.base}/tiles/{dataset_id}/{uri}").status_code == 200
        # Only the published tileset remains: no scratch from the killed build.
        assert [p.name for p in (data / "tilesets" / dataset_id).iterdir()] == ["tileset"]
        assert os.listdir(data / "uploads" / dataset_id) == [terrain.name]


def _content_uris(tile: dict) -> list[str]:
    uris = [tile["content"]["uri"]] if "content" in tile else []
    for child in tile.get("children", []):
        uris += _content_uris(child)
    return uris
