"""The hostile corpus through a real ``isohypse serve`` (one server for the module).

Every file case is uploaded: a bad one is refused at upload (4xx) or fails
its job, either way with one line carrying the case's words; a good one
becomes ready. Each records the time to the answer and the worker's peak
resident memory (the highest VmHWM among the server's child processes while
the case ran). Then the request-level cases of issue 10 (paths, headers,
bodies, origins, the error contract) against the same server.

Budgets are set through ``ISOHYPSE_*`` variables (a server without them
ignores them). The server cannot run under ``prlimit --as`` (its libraries
reserve more address space than it uses and it crashes at start), so a
grid case that only the job budget bounds is not sent to a server without
that budget: it fails at once instead of taking gigabytes of the machine.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import pytest

from conftest import free_port
from isohypse.settings import Settings
from service_support import REPO, make_web_dir

from .make_corpus import FILE_CASES, FileCase, asc_good, write_corpus
from .support import Outcome, record, vm_kib

ENV = {
    "ISOHYPSE_JOB_MEMORY_MB": "512",
    "ISOHYPSE_JOB_TIMEOUT_S": "20",
    "ISOHYPSE_MAX_QUEUED_PER_CLIENT": "4",
    "ISOHYPSE_REQUEST_TIMEOUT_S": "3",
}
WORKER_PEAK_MIB = 1500
ANSWER_S = 30.0


class Server:
    """``isohypse serve`` under ``prlimit --as``; ``base`` is its URL."""

    def __init__(self, root: Path, env: dict[str, str] | None = None) -> None:
        self.root = root
        self.data = root / "data"
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.log = root / "server.log"
        web = make_web_dir(root)
        cmd = [sys.executable, "-m", "isohypse", "serve",
               "--host", "127.0.0.1", "--port", str(self.port), "--data-dir", str(self.data),
               "--public", "--no-demo", "--workers", "1"]
        self._fh = open(self.log, "wb")  # noqa: SIM115 - closed in stop
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdout=self._fh, stderr=subprocess.STDOUT,
                                     env={**os.environ, **ENV, "ISOHYPSE_WEB_DIR": str(web),
                                          **(env or {})},
                                     start_new_session=True)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.log.read_text()[-3000:]
            try:
                if httpx.get(self.base + "/api/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise AssertionError("server did not start:\n" + self.log.read_text()[-3000:])

    def children(self) -> list[int]:
        """Every process below the server (its job and render workers)."""
        out, todo = [], [self.proc.pid]
        while todo:
            pid = todo.pop()
            for task in Path(f"/proc/{pid}/task").glob("*"):
                try:
                    kids = [int(k) for k in (task / "children").read_text().split()]
                except (OSError, ValueError):
                    continue
                out += kids
                todo += kids
        return out

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        self._fh.close()


class PeakSampler:
    """The highest VmHWM of the server's children while a ``with`` block runs (MiB).

    ``server_growth``: instead, how far the server process's own resident
    size rose above what it was at the start of the block (thumbnails are
    drawn in the server process, by its render threads).
    """

    def __init__(self, server: Server, server_growth: bool = False) -> None:
        self.server = server
        self.server_growth = server_growth
        self.base_kib = vm_kib("VmRSS", server.proc.pid) if server_growth else 0
        self.peak_kib = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.server_growth:
                rss = vm_kib("VmRSS", self.server.proc.pid)
                self.peak_kib = max(self.peak_kib, rss - self.base_kib)
            else:
                for pid in self.server.children():
                    self.peak_kib = max(self.peak_kib, vm_kib("VmHWM", pid))
            self._stop.wait(0.02)

    def __enter__(self) -> PeakSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    @property
    def mib(self) -> float | None:
        return round(self.peak_kib / 1024, 1) if self.peak_kib else None


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = Server(tmp_path_factory.mktemp("api"))
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return write_corpus(tmp_path_factory.mktemp("corpus"))


def upload(base: str, name: str, data: bytes, **kw: Any) -> httpx.Response:
    return httpx.post(base + "/api/datasets", files={"file": (name, data)}, timeout=30, **kw)


def wait_done(base: str, dataset_id: str, key: str, timeout: float = ANSWER_S) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        r = httpx.get(f"{base}/api/datasets/{dataset_id}", headers={"X-Isohypse-Key": key},
                      params={"key": key}, timeout=10)
        body: dict[str, Any] = r.json()
        if body.get("status") in ("ready", "failed"):
            return body
        if time.monotonic() > deadline:
            raise AssertionError(f"still {body.get('status')} after {timeout} s: {body}")
        time.sleep(0.1)


def assert_error_json(r: httpx.Response) -> str:
    """The one error contract: JSON ``{"detail", "error"}``, one line, no server path."""
    assert r.headers.get("content-type", "").startswith("application/json"), r.text[:300]
    body = r.json()
    assert isinstance(body, dict) and {"detail", "error"} <= set(body), body
    detail = body["detail"]
    assert isinstance(detail, str) and "\n" not in detail, body
    assert "/tmp/" not in r.text and str(REPO) not in r.text, "a server path in the answer"
    return detail


def data_scratch(srv: Server) -> list[str]:
    return sorted(str(p.relative_to(srv.data)) for p in srv.data.rglob("*")
                  if p.name.startswith(".partial") or ".tmp-" in p.name)


# -- every file through the API ----------------------------------------------


@pytest.mark.timeout(90)
@pytest.mark.parametrize("case", FILE_CASES, ids=[c.name for c in FILE_CASES])
def test_api_upload(case: FileCase, corpus: dict[str, Path], srv: Server) -> None:
    if case.api_only and "job_memory_mb" not in Settings.model_fields:
        pytest.fail(f"{case.name}: the server has no job memory budget yet (owner {case.owner})")
    data = corpus[case.name].read_bytes()
    t0 = time.monotonic()
    with PeakSampler(srv) as peak:
        r = upload(srv.base, case.filename, data)
        if r.status_code == 202:
            up = r.json()
            body = wait_done(srv.base, up["id"], up["owner_key"])
            status, message = body["status"], body.get("error") or ""
        else:
            status, message = str(r.status_code), assert_error_json(r)
    seconds = time.monotonic() - t0
    left = data_scratch(srv)
    record(Outcome(case.name, "api", r.status_code, f"{status}: {message}", round(seconds, 3),
                   peak.mib, left), issue=case.issue, owner=case.owner)
    assert seconds < ANSWER_S
    assert (peak.mib or 0) < WORKER_PEAK_MIB, f"worker peak {peak.mib} MiB"
    assert not left, left
    if case.ok or (case.either and status == "ready"):
        assert status == "ready", f"{case.name}: {status}: {message}"
        return
    assert status in ("failed", "413", "415", "422"), f"{case.name}: {status} {message}"
    assert "\n" not in message and "Traceback" not in message, message
    # Refused from its header by the job budget's estimate is as good as the reader's own words.
    assert case.match in message.lower() or "needs about" in message, f"{case.name}: {message}"
    assert len(message) < 300, message
    assert str(REPO) not in message and "/tmp/" not in message, "a server path in the message"
    if case.api_only:  # refused from the header, before any worker reads it
        assert status == "413", f"{case.name}: {status}: {message}"
        assert "needs about" in message, message


# -- paths ---------------------------------------------------------------------


def _case(name: str, code: int, message: str, t0: float, issue: bool = False,
          **kw: Any) -> None:
    record(Outcome(name, "api", code, message[:200], round(time.monotonic() - t0, 3), **kw),
           issue=issue)


def test_upload_filename_traversal(srv: Server) -> None:
    t0 = time.monotonic()
    r = upload(srv.base, "../../../escape.asc", asc_good())
    _case("upload-filename-traversal", r.status_code, r.text, t0)
    assert not (srv.root / "escape.asc").exists() and not (srv.data.parent / "escape.asc").exists()
    assert not list(srv.root.parent.glob("escape*"))
    if r.status_code == 202:
        up = r.json()
        body = wait_done(srv.base, up["id"], up["owner_key"])
        assert "/" not in body["filename"] and ".." not in body["filename"], body["filename"]
    else:
        assert r.status_code in (400, 422), r.text
        assert_error_json(r)


def test_dataset_id_traversal(srv: Server) -> None:
    t0 = time.monotonic()
    codes = []
    for path in ("/api/datasets/..%2f..%2fetc%2fpasswd", "/api/datasets/%2e%2e",
                 "/api/datasets/..%5c..%5cwin.ini"):
        r = httpx.get(srv.base + path, timeout=10)
        codes.append(r.status_code)
        assert r.status_code in (400, 404, 422), (path, r.status_code)
        assert "root:" not in r.text
    _case("dataset-id-traversal", max(codes), "refused", t0)


def test_tile_path_traversal(srv: Server) -> None:
    r = upload(srv.base, "t.asc", asc_good())
    up = r.json()
    wait_done(srv.base, up["id"], up["owner_key"])
    t0 = time.monotonic()
    codes = []
    for rest in ("../../../../etc/passwd", "..%2f..%2f..%2fetc%2fpasswd",
                 "%2e%2e/%2e%2e/server.log", "/etc/passwd"):
        r = httpx.get(f"{srv.base}/tiles/{up['id']}/{rest}", params={"key": up["owner_key"]},
                      timeout=10)
        codes.append(r.status_code)
        assert r.status_code in (400, 403, 404), (rest, r.status_code)
        assert "root:" not in r.text and str(srv.root) not in r.text
    _case("tile-path-traversal", max(codes), "refused", t0)


# -- the service ---------------------------------------------------------------


def test_delete_during_build(srv: Server) -> None:
    z = "\n".join(" ".join(str((i * j) % 17) for j in range(300)) for i in range(300))
    data = f"ncols 300\nnrows 300\nxllcorner 0\nyllcorner 0\ncellsize 1\n{z}\n".encode()
    up = upload(srv.base, "slow.asc", data).json()
    key = {"X-Isohypse-Key": up["owner_key"]}
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        st = httpx.get(f"{srv.base}/api/datasets/{up['id']}", headers=key, timeout=10).json()
        if st["status"] != "queued":
            break
        time.sleep(0.05)
    t0 = time.monotonic()
    r = httpx.delete(f"{srv.base}/api/datasets/{up['id']}", headers=key, timeout=20)
    _case("delete-during-build", r.status_code, st["status"], t0)
    assert r.status_code == 204, r.text
    time.sleep(2)
    assert httpx.get(f"{srv.base}/api/datasets/{up['id']}", headers=key,
                     timeout=10).status_code == 404
    assert not any(up["id"] in str(p) for p in srv.data.rglob("*")), "files of a deleted dataset"


def test_sse_under_load(srv: Server) -> None:
    up = upload(srv.base, "e.asc", asc_good()).json()
    wait_done(srv.base, up["id"], up["owner_key"])
    socks = []
    try:
        for _ in range(50):
            s = socket.create_connection(("127.0.0.1", srv.port), timeout=5)
            s.sendall(f"GET /api/datasets/{up['id']}/events?key={up['owner_key']} HTTP/1.1\r\n"
                      f"Host: 127.0.0.1:{srv.port}\r\nAccept: text/event-stream\r\n\r\n".encode())
            socks.append(s)
        t0 = time.monotonic()
        r = httpx.get(srv.base + "/api/health", timeout=10)
        took = time.monotonic() - t0
        _case("sse-under-load", r.status_code, f"health in {took:.3f} s with 50 streams", t0)
        assert r.status_code == 200 and took < 2.0, took
    finally:
        for s in socks:
            s.close()


def test_queue_per_client(srv: Server) -> None:
    z = "\n".join(" ".join(str((i * j) % 13) for j in range(200)) for i in range(200))
    grid = f"ncols 200\nnrows 200\nxllcorner 0\nyllcorner 0\ncellsize 1\n{z}\n".encode()
    t0 = time.monotonic()
    with ThreadPoolExecutor(7) as pool:  # more at once than one client may have queued
        answers = list(pool.map(lambda _: upload(srv.base, "q.asc", grid), range(7)))
    codes = [r.status_code for r in answers]
    refused = next((r for r in answers if r.status_code == 429), None)
    _case("queue-per-client", 429 if refused else max(codes),
          refused.text if refused else str(codes), t0, issue=True)
    for r in answers:  # give the worker back to the other cases
        if r.status_code == 202:
            httpx.delete(f"{srv.base}/api/datasets/{r.json()['id']}",
                         headers={"X-Isohypse-Key": r.json()["owner_key"]}, timeout=30)
    assert refused is not None, codes
    assert "\n" not in assert_error_json(refused)


# -- requests ------------------------------------------------------------------


def raw(srv: Server, data: bytes, timeout: float = 15.0) -> tuple[int, bytes, float]:
    """Send raw bytes; (status or 0 when closed without one, answer, seconds)."""
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", srv.port), timeout=timeout) as s:
        with contextlib.suppress(OSError):
            s.sendall(data)
        got = b""
        try:
            while chunk := s.recv(65536):
                got += chunk
                if b"\r\n\r\n" in got and len(got) > 4096:
                    break
        except OSError:
            pass
    seconds = time.monotonic() - t0
    status = int(got.split()[1]) if got.startswith(b"HTTP/1.1") else 0
    return status, got, seconds


def multipart(fields: list[tuple[str, bytes]], boundary: str = "b0undary") -> bytes:
    parts = [f"--{boundary}\r\nContent-Disposition: form-data; name=\"{n}\"\r\n\r\n".encode()
             + v + b"\r\n" for n, v in fields]
    return b"".join(parts) + f"--{boundary}--\r\n".encode()


def test_multipart_many_fields(srv: Server) -> None:
    body = multipart([(f"f{i}", b"x") for i in range(20000)])
    rss0 = vm_kib("VmRSS", srv.proc.pid)
    t0 = time.monotonic()
    r = httpx.post(srv.base + "/api/datasets", content=body, timeout=60,
                   headers={"Content-Type": "multipart/form-data; boundary=b0undary"})
    grew = (vm_kib("VmRSS", srv.proc.pid) - rss0) / 1024
    _case("multipart-many-fields", r.status_code, r.text, t0, issue=True, peak_mib=round(grew, 1))
    assert r.status_code == 413, r.text[:300]
    assert_error_json(r)
    assert grew < 100, f"server grew {grew:.0f} MiB"


def test_multipart_big_field(srv: Server) -> None:
    body = multipart([("name", b"n" * (2 << 20)), ("file", b"x")])
    t0 = time.monotonic()
    r = httpx.post(srv.base + "/api/datasets", content=body, timeout=60,
                   headers={"Content-Type": "multipart/form-data; boundary=b0undary"})
    _case("multipart-big-field", r.status_code, r.text, t0, issue=True)
    assert r.status_code in (413, 422), r.text[:300]
    assert "name" in r.json()["detail"], r.text[:300]
    assert_error_json(r)


def test_header_huge(srv: Server) -> None:
    req = (f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\nX-Big: "
           + "a" * (1 << 20) + "\r\n\r\n").encode()
    status, got, seconds = raw(srv, req)
    _case("header-huge", status, got[:120].decode(errors="replace"), time.monotonic() - seconds,
          issue=True)
    assert status == 431, got[:300]


def test_header_many(srv: Server) -> None:
    req = (f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\n"
           + "".join(f"X-H{i}: v\r\n" for i in range(20000)) + "\r\n").encode()
    status, got, seconds = raw(srv, req)
    _case("header-many", status, got[:120].decode(errors="replace"), time.monotonic() - seconds,
          issue=True)
    assert status == 431, got[:300]


def test_body_stalled(srv: Server) -> None:
    fds0 = len(os.listdir(f"/proc/{srv.proc.pid}/fd"))
    head = (f"POST /api/datasets HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\n"
            "Content-Type: multipart/form-data; boundary=b0undary\r\n"
            "Content-Length: 2147483648\r\n\r\n").encode()
    start = (b"--b0undary\r\nContent-Disposition: form-data; name=\"file\"; filename=\"s.asc\""
             b"\r\n\r\n" + b"1 " * 30000)
    status, got, seconds = raw(srv, head + start, timeout=10)
    time.sleep(0.5)
    left = data_scratch(srv)
    fds = len(os.listdir(f"/proc/{srv.proc.pid}/fd"))
    record(Outcome("body-stalled", "api", status, got[:120].decode(errors="replace"),
                   round(seconds, 3), None, left), issue=True)
    assert status == 408, got[:300]
    assert seconds < 15, seconds
    assert not left, left
    assert fds <= fds0 + 2, (fds0, fds)


def test_listing_paginated_and_etag(srv: Server) -> None:
    t0 = time.monotonic()
    r = httpx.get(srv.base + "/api/datasets", params={"limit": 1}, timeout=10)
    _case("listing-paginated", r.status_code, r.text[:100], t0, issue=True)
    assert r.status_code == 200
    body = r.json()
    assert len(body["datasets"] if "datasets" in body else body["items"]) <= 1, body
    assert body.get("next_cursor"), body
    etag = r.headers.get("etag")
    t0 = time.monotonic()
    again = httpx.get(srv.base + "/api/datasets", params={"limit": 1}, timeout=10,
                      headers={"If-None-Match": etag or "none"})
    _case("listing-etag", again.status_code, "", t0, issue=True)
    assert etag and again.status_code == 304


# -- hostile pages and hosts, the error contract -------------------------------


def test_origin_evil(srv: Server) -> None:
    t0 = time.monotonic()
    r = upload(srv.base, "o.asc", asc_good(), headers={"Origin": "http://evil.example"})
    _case("origin-evil", r.status_code, r.text, t0, issue=True)
    assert r.status_code == 403, r.text[:300]
    assert_error_json(r)


def test_host_rebinding(srv: Server) -> None:
    t0 = time.monotonic()
    r = httpx.get(srv.base + "/api/datasets", headers={"Host": "evil.example"}, timeout=10)
    _case("host-rebinding", r.status_code, r.text, t0, issue=True)
    assert r.status_code in (400, 403, 421), r.text[:300]


def test_security_headers(srv: Server) -> None:
    t0 = time.monotonic()
    r = httpx.get(srv.base + "/", timeout=10)
    csp = r.headers.get("content-security-policy", "")
    _case("security-headers", r.status_code, csp[:150], t0, issue=True)
    assert "frame-ancestors" in csp, dict(r.headers)
    assert r.headers.get("x-content-type-options") == "nosniff"


def test_validation_error_contract(srv: Server) -> None:
    up = upload(srv.base, "v.asc", asc_good()).json()
    wait_done(srv.base, up["id"], up["owner_key"])
    t0 = time.monotonic()
    r = httpx.get(f"{srv.base}/api/datasets/{up['id']}/thumbnail.png",
                  params={"h": "abc", "key": up["owner_key"]}, timeout=10)
    _case("validation-error-contract", r.status_code, r.text, t0, issue=True)
    assert r.status_code == 422
    assert_error_json(r)
    t0 = time.monotonic()
    r = httpx.get(f"{srv.base}/api/datasets/{up['id']}/thumbnail.png",
                  params={"view": "v1;t:-1e308,1e308,0", "key": up["owner_key"]}, timeout=30)
    _case("view-extreme", r.status_code, r.text, t0, issue=True)
    assert r.status_code == 422, r.text[:300]
    assert_error_json(r)


def test_unknown_route_contract(srv: Server) -> None:
    t0 = time.monotonic()
    r = httpx.get(srv.base + "/api/no-such-route", timeout=10)
    _case("unknown-route-contract", r.status_code, r.text, t0, issue=True)
    assert r.status_code == 404
    assert_error_json(r)


def test_aborted_upload_log(srv: Server) -> None:
    before = srv.log.read_text(errors="replace")
    head = (f"POST /api/datasets HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\n"
            "Content-Type: multipart/form-data; boundary=b0undary\r\n"
            "Content-Length: 100000\r\n\r\n").encode()
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", srv.port), timeout=5) as s:
        s.sendall(head + b"--b0undary\r\nContent-Disposition: form-data; name=\"file\"; "
                  b"filename=\"a.asc\"\r\n\r\n" + b"1 " * 1000)
        time.sleep(0.3)
    time.sleep(1.0)
    added = srv.log.read_text(errors="replace")[len(before):]
    lines = [ln for ln in added.splitlines() if ln.strip()]
    _case("aborted-upload-log", len(lines), json.dumps(lines[:3])[:200], t0, issue=True)
    assert "Traceback" not in added, added[-2000:]
    assert len(lines) <= 2, added[-2000:]
    assert not data_scratch(srv)
