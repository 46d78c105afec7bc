"""Rights: private datasets, keys, share links, signed URLs, the operator, the route walk.

A real ``isohypse serve`` in private mode (the default) on a free port. The
route walk takes every route of the application's own table, so a route
added later without an access rule, or with the wrong one, fails here.
"""

from __future__ import annotations

import re
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.routing import APIRoute, iter_route_contexts

from conftest import free_port
from isohypse.api import create_app
from isohypse.api.access import ACCESS_KEY, LEVELS, RANK
from service_support import ServerProcess, make_web_dir, test_settings, write_asc

ADMIN = "operator-token-for-tests-0123456789"
#: Routes FastAPI adds itself (the API description), public by design.
FRAMEWORK_ROUTES = {"/openapi.json", "/docs", "/docs/oauth2-redirect", "/redoc"}
WRITES = {"POST", "PUT", "PATCH", "DELETE"}


def write_grid(path: Path, n: int = 24) -> Path:
    """A small ESRI ASCII grid: a hill, heights -5..20 m."""
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    z = 25 * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) * 6) - 5
    return write_asc(path, z, 1000, 2000, 10)


@pytest.fixture(scope="module")
def private_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    root = tmp_path_factory.mktemp("access")
    web = make_web_dir(root)
    s = ServerProcess(root / "data", free_port(), private=True,
                      extra=["--no-demo", "--admin-token", ADMIN],
                      env={"ISOHYPSE_WEB_DIR": str(web)})
    try:
        yield s
    finally:
        s.stop()


def bearer(key: str | None) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"} if key else {}


def upload(base: str, grid: Path, name: str = "hill") -> dict[str, Any]:
    with open(grid, "rb") as fh:
        r = httpx.post(f"{base}/api/datasets", files={"file": (grid.name, fh)},
                       data={"name": name}, timeout=60)
    assert r.status_code == 202, r.text
    body: dict[str, Any] = r.json()
    return body


def wait_ready(base: str, dataset_id: str, key: str, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = httpx.get(f"{base}/api/datasets/{dataset_id}", headers=bearer(key)).json()
        if body["status"] in ("ready", "failed"):
            assert body["status"] == "ready", body
            return
        time.sleep(0.3)
    raise AssertionError("dataset not ready in time")


def share(base: str, dataset_id: str, owner: str, role: str, **kw: Any) -> dict[str, Any]:
    r = httpx.post(f"{base}/api/datasets/{dataset_id}/shares", headers=bearer(owner),
                   json={"role": role, "label": f"{role} link", **kw})
    assert r.status_code == 201, r.text
    body: dict[str, Any] = r.json()
    return body


def api_routes(app: Any, framework: bool = False) -> list[Any]:
    """Every route of the app's table, included routers flattened (as the router matches)."""
    out = [ctx.original_route for ctx in iter_route_contexts(app.routes)]
    return out if framework else [r for r in out if isinstance(r, APIRoute)]


def test_every_route_declares_an_access_level(tmp_path: Path) -> None:
    app = create_app(test_settings(tmp_path, public=False))
    seen = 0
    for route in api_routes(app, framework=True):
        if not isinstance(route, APIRoute):
            assert getattr(route, "path", None) in FRAMEWORK_ROUTES, f"unknown route {route}"
            continue
        level = (route.openapi_extra or {}).get(ACCESS_KEY)
        assert level in LEVELS, f"{sorted(route.methods)} {route.path} declares no access level"
        if "{dataset_id}" in route.path and level not in ("public",):
            assert level in ("view", "edit", "owner"), f"{route.path}: dataset route at {level}"
        if route.methods & WRITES and "{dataset_id}" in route.path:
            assert RANK.get(level, 0) >= RANK["edit"] or route.path.endswith("/signed-url"), (
                f"{route.path}: a write a view link could make")
        seen += 1
    assert seen >= 10


def test_private_by_default_and_keys(private_server: ServerProcess, tmp_path: Path) -> None:
    base = private_server.base
    up = upload(base, write_grid(tmp_path / "hill.asc"))
    ds, owner = up["id"], up["owner_key"]
    assert re.fullmatch(r"ihk_[A-Za-z0-9_-]{43}", owner)
    assert up["links"]["share"] == f"/view/{ds}#key={owner}" and up["role"] == "owner"
    wait_ready(base, ds, owner)

    # nobody else sees it, nor learns that it exists
    absent = httpx.get(f"{base}/api/datasets/{uuid.uuid4().hex}")
    hidden = httpx.get(f"{base}/api/datasets/{ds}")
    assert hidden.status_code == absent.status_code == 404
    assert hidden.json()["error"] == "NotFound"
    assert httpx.get(f"{base}/api/datasets").json()["datasets"] == []
    assert httpx.get(f"{base}/tiles/{ds}/tileset.json").status_code == 404
    assert httpx.get(f"{base}/api/datasets/{ds}/thumbnail.png").status_code == 404

    # the owner's key lists and opens it; the owner key is never shown again
    mine = httpx.get(f"{base}/api/datasets", headers={"X-Isohypse-Key": f"{owner},junk"}).json()
    assert [(d["id"], d["role"]) for d in mine["datasets"]] == [(ds, "owner")]
    assert "owner_key" not in httpx.get(f"{base}/api/datasets/{ds}", headers=bearer(owner)).json()
    tiles = httpx.get(f"{base}/tiles/{ds}/tileset.json", headers=bearer(owner))
    assert tiles.status_code == 200
    # a shared cache must not keep what only a key opens
    assert tiles.headers["cache-control"].startswith("private")

    view = share(base, ds, owner, "view")
    assert view["link"] == f"/view/{ds}#key={view['key']}"
    listed = httpx.get(f"{base}/api/datasets/{ds}/shares", headers=bearer(owner)).json()["shares"]
    assert {s["role"] for s in listed} == {"owner", "view"}
    assert all("key" not in s for s in listed), "keys are never listed"

    # a view link looks but cannot change anything
    vk = view["key"]
    assert httpx.get(f"{base}/api/datasets/{ds}", headers=bearer(vk)).json()["role"] == "view"
    assert httpx.get(f"{base}/tiles/{ds}/tileset.json", headers=bearer(vk)).status_code == 200
    r = httpx.delete(f"{base}/api/datasets/{ds}", headers=bearer(vk))
    assert r.status_code == 403 and r.json()["error"] == "Forbidden"
    r = httpx.post(f"{base}/api/datasets/{ds}/shares", headers=bearer(vk),
                   json={"role": "edit", "label": "x"})
    assert r.status_code == 403

    # revoked: 404 at once, for the key and for URLs signed from it
    signed = httpx.post(f"{base}/api/datasets/{ds}/signed-url", headers=bearer(vk),
                        json={"path": "thumbnail.png?w=64&h=48", "expires_in_s": 600}).json()
    assert vk not in signed["url"] and "sig=" in signed["url"]
    assert httpx.get(base + signed["url"], timeout=120).status_code == 200
    assert httpx.get(base + signed["url"].replace("w=64", "w=65"), timeout=120).status_code == 200
    forged = re.sub(r"sig=[0-9a-f]+", "sig=" + "0" * 32, signed["url"])
    assert httpx.get(base + forged).status_code == 404
    r = httpx.delete(f"{base}/api/datasets/{ds}/shares/{view['id']}", headers=bearer(owner))
    assert r.status_code == 204
    assert httpx.get(f"{base}/api/datasets/{ds}", headers=bearer(vk)).status_code == 404
    assert httpx.get(base + signed["url"]).status_code == 404
    # the owner key itself cannot be revoked through a link's route
    owner_share = next(s for s in listed if s["role"] == "owner")
    r = httpx.delete(f"{base}/api/datasets/{ds}/shares/{owner_share['id']}", headers=bearer(owner))
    assert r.status_code == 422

    # the operator sees everything; keys never reach the log
    everything = httpx.get(f"{base}/api/datasets", headers=bearer(ADMIN)).json()["datasets"]
    assert ds in {d["id"] for d in everything}
    log = private_server.output()
    for secret in (owner, vk, ADMIN):
        assert secret not in log


def test_share_links_expire_and_validate(private_server: ServerProcess, tmp_path: Path) -> None:
    base = private_server.base
    up = upload(base, write_grid(tmp_path / "hill.asc", 8), name="small")
    ds, owner = up["id"], up["owner_key"]
    for bad in ({"role": "owner", "label": "x"}, {"role": "edit", "label": ""},
                {"role": "view", "label": "x", "expires_in_s": 5}):
        r = httpx.post(f"{base}/api/datasets/{ds}/shares", headers=bearer(owner), json=bad)
        assert r.status_code == 422 and r.json()["detail"], bad
    edit = share(base, ds, owner, "edit", expires_in_s=60)
    assert edit["expires_at"] is not None and edit["active"]
    assert httpx.get(f"{base}/api/datasets/{ds}", headers=bearer(edit["key"])).json()["role"] == "edit"
    # the owner may delete; the dataset and its keys are gone
    assert httpx.delete(f"{base}/api/datasets/{ds}", headers=bearer(edit["key"])).status_code == 403
    assert httpx.delete(f"{base}/api/datasets/{ds}", headers=bearer(owner)).status_code == 204
    assert httpx.get(f"{base}/api/datasets/{ds}", headers=bearer(owner)).status_code == 404


def _fill(path: str, dataset_id: str) -> str:
    def value(m: re.Match[str]) -> str:
        name = m.group(1).split(":")[0]
        if name == "dataset_id":
            return dataset_id
        if name == "path":
            return "tileset.json"
        return uuid.uuid4().hex

    return re.sub(r"\{([^}]+)\}", value, path)


def _call(client: httpx.Client, method: str, url: str, key: str | None) -> tuple[int, Any]:
    kw: dict[str, Any] = {"headers": bearer(key)}
    if method in ("POST", "PUT", "PATCH"):
        kw["json"] = {}
    with client.stream(method, url, **kw) as r:
        status = r.status_code
        body = None
        if method != "HEAD" and r.headers.get("content-type", "").startswith("application/json"):
            r.read()
            body = r.json()
    return status, body


def test_route_walk_missing_wrong_revoked_and_view_only(private_server: ServerProcess,
                                                        tmp_path: Path) -> None:
    """Every dataset route, every method: what each kind of key gets."""
    base = private_server.base
    up = upload(base, write_grid(tmp_path / "walk.asc", 10), name="walk")
    ds, owner = up["id"], up["owner_key"]
    wait_ready(base, ds, owner)
    view = share(base, ds, owner, "view")["key"]
    edit = share(base, ds, owner, "edit")["key"]
    revoked = share(base, ds, owner, "edit")
    httpx.delete(f"{base}/api/datasets/{ds}/shares/{revoked['id']}", headers=bearer(owner))
    wrong = "ihk_" + "x" * 43
    hidden_detail = f"no dataset {ds!r}"

    app = create_app(test_settings(tmp_path, public=False))
    routes = [(m, r) for r in api_routes(app) for m in sorted(r.methods - {"HEAD"}) or ["HEAD"]]
    destructive_last = sorted(routes, key=lambda mr: mr[1].path == "/api/datasets/{dataset_id}"
                              and mr[0] == "DELETE")
    checked = 0
    with httpx.Client(base_url=base, timeout=httpx.Timeout(120, connect=5)) as client:
        for method, route in destructive_last:
            level = (route.openapi_extra or {})[ACCESS_KEY]
            if "{dataset_id}" not in route.path or level == "public":
                continue
            url = _fill(route.path, ds)
            for who, key in (("missing", None), ("wrong", wrong), ("revoked", revoked["key"])):
                status, body = _call(client, method, url, key)
                expected = None if method == "HEAD" else {"detail": hidden_detail, "error": "NotFound"}
                assert status == 404 and body == expected, (
                    f"{method} {route.path} with a {who} key: {status} {body}")
            for role, key in (("view", view), ("edit", edit), ("owner", owner)):
                status, body = _call(client, method, url, key)
                hidden = status == 404 and body is not None and body.get("detail") == hidden_detail
                if RANK[role] >= RANK[level]:
                    assert status != 403 and not hidden, (
                        f"{method} {route.path}: a {role} key must pass, got {status} {body}")
                else:
                    assert status == 403, f"{method} {route.path}: a {role} key got {status}"
            checked += 1
    assert checked >= 8


def test_trusted_user_header_and_display_names(tmp_path: Path) -> None:
    from fastapi import Request

    from isohypse.api.access import display_name

    def name_of(headers: dict[str, str], **kw: Any) -> str:
        scope = {"type": "http", "headers": [(k.lower().encode(), v.encode("latin-1"))
                                             for k, v in headers.items()]}
        return display_name(Request(scope), test_settings(tmp_path, **kw))

    assert name_of({}) == "anonymous"
    assert name_of({"X-Isohypse-User": "Ana\x00 Lu"}) == "Ana Lu"
    assert name_of({"X-Isohypse-User": "é".encode().decode("latin-1")}) == "é"
    assert name_of({"X-Isohypse-User": "x" * 500}) == "x" * 80
    sso = {"trusted_user_header": "X-Remote-User"}
    assert name_of({"X-Remote-User": "maria", "X-Isohypse-User": "mallory"}, **sso) == "maria"
    assert name_of({"X-Isohypse-User": "mallory"}, **sso) == "anonymous"


def test_cli_share_prints_a_working_link(private_server: ServerProcess, tmp_path: Path) -> None:
    import subprocess
    import sys

    base = private_server.base
    up = upload(base, write_grid(tmp_path / "cli.asc", 8), name="cli")
    cmd = [sys.executable, "-m", "isohypse", "share", up["id"], "--edit", "--label", "field team",
           "--expires-in", "7d", "--data-dir", str(private_server.data_dir), "--base-url", base]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    link = done.stdout.strip()
    assert link.startswith(f"{base}/view/{up['id']}#key=ihk_")
    key = link.split("#key=", 1)[1]
    got = httpx.get(f"{base}/api/datasets/{up['id']}", headers=bearer(key)).json()
    assert got["role"] == "edit"
    assert "field team" in done.stderr and key not in done.stderr
    for bad in (["nothex", "--label", "x"], [uuid.uuid4().hex, "--label", "x"],
                [up["id"], "--label", "x", "--expires-in", "soon"]):
        done = subprocess.run([sys.executable, "-m", "isohypse", "share", *bad, "--data-dir",
                               str(private_server.data_dir)], capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert "Traceback" not in done.stderr
