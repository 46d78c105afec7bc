"""Hostile pages and hosts, and the one error contract (issue 10).

A real ``isohypse serve`` (private, on 127.0.0.1) for what travels over
HTTP: another origin's upload, DELETE, marks and share writes are 403; a
rebound host name is 400; every answer carries the security headers; an
aborted upload is one log line. The in-process app for the error contract:
validation errors, unknown routes, wrong methods, a bug's 500, a missing web
app, extreme view values, a full render queue and a machine without EGL all
answer the one-line JSON of ``api/errors.py``.
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from conftest import free_port
from service_support import ServerProcess, make_web_dir, run_with_client, test_settings
from test_access import upload, write_grid

EVIL = "http://evil.example"


def one_line(r: httpx.Response, status: int, error: str) -> str:
    """The answer's ``detail`` after checking it is the contract's one-line JSON."""
    assert r.status_code == status, (r.status_code, r.text)
    assert r.headers["content-type"].startswith("application/json"), r.headers
    body = r.json()
    assert set(body) >= {"detail", "error"} and body["error"] == error, body
    detail = body["detail"]
    assert isinstance(detail, str) and "\n" not in detail and 0 < len(detail) <= 300, detail
    assert "/tmp" not in detail and "/work" not in detail and "site-packages" not in detail, detail
    return detail


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    root = tmp_path_factory.mktemp("guard")
    s = ServerProcess(root / "data", free_port(), private=True,
                      extra=["--no-demo", "--allowed-origins", "https://maps.example.org"],
                      env={"ISOHYPSE_WEB_DIR": str(make_web_dir(root))})
    try:
        yield s
    finally:
        s.stop()


def uploads_left(data_dir: Path) -> list[Path]:
    return [p for p in (data_dir / "uploads").rglob("*") if p.is_file()]


def test_another_origin_cannot_upload(srv: ServerProcess, tmp_path: Path) -> None:
    grid = write_grid(tmp_path / "hill.asc")
    before = uploads_left(srv.data_dir)
    t0 = time.monotonic()
    with open(grid, "rb") as fh:
        r = httpx.post(f"{srv.base}/api/datasets", files={"file": (grid.name, fh)},
                       headers={"Origin": EVIL}, timeout=30)
    assert time.monotonic() - t0 < 10
    assert "evil.example" in one_line(r, 403, "Forbidden")
    # nothing was stored: the body was never read
    assert uploads_left(srv.data_dir) == before
    # sandboxed frames send "null"; a browser's cross-site request without Origin says so itself
    for headers in ({"Origin": "null"}, {"Sec-Fetch-Site": "cross-site"}):
        with open(grid, "rb") as fh:
            r = httpx.post(f"{srv.base}/api/datasets", files={"file": (grid.name, fh)},
                           headers=headers, timeout=30)
        one_line(r, 403, "Forbidden")
    assert uploads_left(srv.data_dir) == before
    # the server's own page, a configured origin, and curl (no Origin) may
    for headers in ({"Origin": srv.base}, {"Origin": "https://maps.example.org"}, {}):
        with open(grid, "rb") as fh:
            r = httpx.post(f"{srv.base}/api/datasets", files={"file": (grid.name, fh)},
                           headers=headers, timeout=30)
        assert r.status_code == 202, (headers, r.text)


def test_another_origin_cannot_change_a_dataset(srv: ServerProcess, tmp_path: Path) -> None:
    ds = upload(srv.base, write_grid(tmp_path / "hill.asc"))
    key = {"Authorization": f"Bearer {ds['owner_key']}"}
    evil = {**key, "Origin": EVIL}
    base = f"{srv.base}/api/datasets/{ds['id']}"
    mark = {"kind": "point", "coordinates": [[1100, 2100, 0]], "title": "x"}
    writes = [
        ("DELETE", base, None),
        ("POST", f"{base}/annotations", mark),
        ("POST", f"{base}/shares", {"role": "edit", "label": "evil"}),
        ("POST", f"{base}/views", {"name": "v", "state": "v1;p:m"}),
        ("POST", f"{base}/signed-url", {"path": "thumbnail.png", "expires_in_s": 60}),
    ]
    for method, url, body in writes:
        r = httpx.request(method, url, headers=evil, json=body, timeout=30)
        one_line(r, 403, "Forbidden")
    # nothing changed: the dataset is there, with its one owner link and no marks or views
    assert httpx.get(base, headers=key).status_code == 200
    assert len(httpx.get(f"{base}/shares", headers=key).json()["shares"]) == 1
    assert httpx.get(f"{base}/annotations", headers=key).json()["annotations"] == []
    assert httpx.get(f"{base}/views", headers=key).json()["views"] == []
    # reading from another origin is the same-origin policy's business, not refused here
    assert httpx.get(base, headers=evil).status_code == 200
    # the same writes from the page itself go through
    r = httpx.post(f"{base}/annotations", headers={**key, "Origin": srv.base}, json=mark)
    assert r.status_code == 201, r.text
    assert httpx.delete(base, headers={**key, "Origin": srv.base}).status_code == 204


def test_a_rebound_host_name_is_not_served(srv: ServerProcess) -> None:
    port = srv.port
    for path in ("/", "/api/datasets", "/api/health", f"/view/{'a' * 32}"):
        t0 = time.monotonic()
        r = httpx.get(f"{srv.base}{path}", headers={"Host": f"evil.example:{port}"})
        assert time.monotonic() - t0 < 10
        assert "evil.example" in one_line(r, 400, "UnknownHost")
    # the names the server listens on are served
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LOCALHOST.:{port}"):
        assert httpx.get(f"{srv.base}/api/health", headers={"Host": host}).status_code == 200


def test_allowed_hosts_setting(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, allowed_hosts="maps.example.org")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        one_line(await client.get("/api/health"), 400, "UnknownHost")  # testserver
        r = await client.get("/api/health", headers={"Host": "maps.example.org"})
        assert r.status_code == 200

    run_with_client(settings, check)
    anywhere = test_settings(tmp_path / "any", allowed_hosts="*")

    async def check_any(client: httpx.AsyncClient, _app: object) -> None:
        assert (await client.get("/api/health", headers={"Host": "x.example"})).status_code == 200

    run_with_client(anywhere, check_any)
    # the default: the listen host and the loopback names; a wildcard listen address adds none
    assert test_settings(tmp_path / "d", allowed_hosts=None, host="10.1.2.3").host_names == [
        "10.1.2.3", "localhost", "127.0.0.1", "::1"]
    assert test_settings(tmp_path / "e", allowed_hosts=None, host="0.0.0.0").host_names == [
        "localhost", "127.0.0.1", "::1"]


def test_security_headers_on_every_answer(srv: ServerProcess) -> None:
    for path in ("/", f"/view/{'a' * 32}", "/assets/index-abc123.js", "/api/health",
                 "/api/datasets", f"/api/datasets/{'a' * 32}", "/api/nope"):
        r = httpx.get(f"{srv.base}{path}")
        h = r.headers
        assert h["x-content-type-options"] == "nosniff", path
        assert h["x-frame-options"] == "DENY", path
        csp = h["content-security-policy"]
        assert "frame-ancestors 'none'" in csp and "default-src 'self'" in csp, path
        assert "'unsafe-inline'" not in csp and "'unsafe-eval'" not in csp, csp
    # the API browser loads Swagger UI from its CDN with an inline script, and only it
    docs = httpx.get(f"{srv.base}/docs").headers["content-security-policy"]
    assert "https://cdn.jsdelivr.net" in docs and "frame-ancestors 'none'" in docs
    assert "cdn.jsdelivr.net" not in httpx.get(f"{srv.base}/").headers["content-security-policy"]
    # also on the refusals of the guard itself
    r = httpx.get(f"{srv.base}/api/health", headers={"Host": "evil.example"})
    assert r.headers["x-frame-options"] == "DENY"


def test_an_aborted_upload_is_one_log_line(srv: ServerProcess) -> None:
    before = uploads_left(srv.data_dir)
    body = (b'--b\r\nContent-Disposition: form-data; name="file"; filename="a.asc"\r\n\r\n'
            + b"1 " * 5000)
    with socket.create_connection(("127.0.0.1", srv.port)) as s:
        s.sendall(b"POST /api/datasets HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                  b"Content-Type: multipart/form-data; boundary=b\r\n"
                  b"Content-Length: 100000\r\n\r\n" + body)
        time.sleep(0.5)
    deadline = time.monotonic() + 10
    while "client went away" not in srv.output() and time.monotonic() < deadline:
        time.sleep(0.2)
    log = srv.output()
    assert "client went away during POST '/api/datasets'" in log, log
    assert "Traceback" not in log and "ClientDisconnect" not in log, log
    assert uploads_left(srv.data_dir) == before  # no .partial left behind
    assert httpx.get(f"{srv.base}/api/health").status_code == 200


# ----------------------------------------------------------------------------- in process


def test_request_validation_is_one_line(tmp_path: Path) -> None:
    from test_render_service import ready_dataset

    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        url = f"/api/datasets/{ds}/thumbnail.png"
        detail = one_line(await client.get(url, params={"h": "abc"}), 422, "InvalidParameter")
        assert detail.startswith("h: Input should be a valid integer"), detail
        detail = one_line(await client.get(url, params={"h": "abc", "w": "x"}), 422, "InvalidParameter")
        assert "(and 1 more)" in detail
        assert one_line(await client.get("/api/nope"), 404, "NotFound") == "no such route: /api/nope"
        r = await client.put("/api/health")
        assert "PUT is not allowed" in one_line(r, 405, "MethodNotAllowed")
        assert "GET" in r.headers["allow"]
        # extreme but finite view values: the reason, not an OverflowError
        for view, words in [("v1;t:-1e308,1e308,0", "t: -1e308 is out of range"),
                            ("v1;d:1e300", "d: 1e300 is out of range"),
                            ("v1;s:-1e308", "s: -1e308 is out of range"),
                            ("v1;x:2000", "x: 2000 is out of range")]:
            t0 = time.monotonic()
            detail = one_line(await client.get(url, params={"view": view}), 422, "ViewStateError")
            assert time.monotonic() - t0 < 10
            assert detail.startswith(words), detail

    run_with_client(settings, check)


def test_a_bug_answers_one_line_500(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    settings = test_settings(tmp_path)

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        def broken(*_args: Any, **_kwargs: Any) -> None:
            raise RuntimeError(f"secret path {tmp_path}")

        # the listing reads the change token first (its ETag), then the page
        app.state.services.stores.datasets.change_token = broken
        app.state.services.stores.datasets.list_page = broken
        r = await client.get("/api/datasets")
        detail = one_line(r, 500, "InternalError")
        assert "secret" not in detail and str(tmp_path) not in r.text
        assert r.headers["x-content-type-options"] == "nosniff"
        assert (await client.get("/api/health")).status_code == 200  # the service goes on

    with caplog.at_level("ERROR", logger="isohypse.api"):
        run_with_client(settings, check)
    assert any("unexpected error answering GET '/api/datasets'" in r.getMessage() for r in caplog.records)


def test_a_missing_web_app_does_not_name_its_path(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, web_dir=tmp_path / "nowhere" / "dist")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        for path in ("/", f"/view/{'a' * 32}"):
            r = await client.get(path)
            detail = one_line(r, 404, "NotFound")
            assert "npm run build" in detail and "nowhere" not in r.text, detail
        assert "nowhere" not in (await client.get("/assets/x.js")).text

    run_with_client(settings, check)


def test_a_full_render_queue_is_503_with_retry_after(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from isohypse.render import service as render_service
    from test_render_service import ready_dataset

    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)
    gate, started = threading.Event(), threading.Event()
    real_run = render_service._Worker.run

    def slow_run(self: Any, job: Any) -> bytes:
        started.set()
        gate.wait(30)
        return real_run(self, job)

    monkeypatch.setattr(render_service._Worker, "run", slow_run)

    async def until(cond: Any) -> None:
        deadline = time.monotonic() + 20
        while not cond():
            assert time.monotonic() < deadline
            await asyncio.sleep(0.02)

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        svc = render_service.RenderService(workers=1, max_queue=1)
        app.state.services.extensions["render"] = svc
        app.state.services.closers.append(svc.close)
        url = f"/api/datasets/{ds}/thumbnail.png"
        # one render on the worker, one waiting: the queue is full
        rendering = asyncio.ensure_future(client.get(url, params={"w": 40, "h": 30}))
        await until(started.is_set)
        waiting = asyncio.ensure_future(client.get(url, params={"w": 41, "h": 30}))
        await until(lambda: svc.pool._queue.qsize() == 1)
        t0 = time.monotonic()
        refused = await asyncio.gather(*[client.get(url, params={"w": 42 + i, "h": 30}) for i in range(2)])
        assert time.monotonic() - t0 < 10  # at once, not after the renders ahead
        for r in refused:
            assert "too many renders queued" in one_line(r, 503, "Unavailable")
            assert int(r.headers["retry-after"]) >= 1
        gate.set()
        assert [r.status_code for r in await asyncio.gather(rendering, waiting)] == [200, 200]

    run_with_client(settings, check)


def test_no_egl_is_a_clear_503(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               caplog: pytest.LogCaptureFixture) -> None:
    import moderngl

    from test_render_service import ready_dataset

    settings = test_settings(tmp_path)
    ds = ready_dataset(settings)

    def no_egl(**_kw: Any) -> None:
        raise Exception("eglGetDisplay failed")  # what glcontext raises without libEGL

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        for _ in range(2):
            r = await client.get(f"/api/datasets/{ds}/thumbnail.png")
            detail = one_line(r, 503, "RendererUnavailable")
            assert "no EGL OpenGL context" in detail and "install" in detail, detail
            assert "retry-after" not in r.headers  # waiting will not help
        assert (await client.get("/api/health")).status_code == 200

    with caplog.at_level("ERROR"):
        run_with_client(settings, check)
    assert not [r for r in caplog.records if r.exc_info], "a missing EGL is one line, not a traceback"
    assert any("no EGL OpenGL context" in r.getMessage() for r in caplog.records)


def test_cli_render_without_egl_is_one_line_exit_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    import moderngl

    from isohypse.cli import main
    from test_render_fixtures import build_tileset, hill

    folder = build_tileset(hill(17), tmp_path / "tileset")

    def no_egl(**_kw: Any) -> None:
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    with pytest.raises(SystemExit) as exc:
        main(["render", str(folder), "-o", str(tmp_path / "x.png"), "--size", "32x32"])
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert "no EGL OpenGL context" in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()
