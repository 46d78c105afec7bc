"""Marks, replies and saved views through the HTTP API (ASGI client), public and with keys."""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import httpx

from service_support import run_with_client, test_settings

XSS = ['<img src=x onerror=alert(1)>', "<script>alert('t')</script>", '"><svg onload=alert(1)>',
       "javascript:alert(1)", "&lt;b&gt; & <b>bold</b>"]


def _dataset(app: Any) -> str:
    """A dataset row (no build: marks need only coordinates)."""
    ds = uuid.uuid4().hex
    app.state.services.stores.datasets.create(ds, name="estuary", filename="e.grd", size_bytes=1)
    return ds


def _mark(kind: str = "point", **kw: Any) -> dict[str, Any]:
    coords = {"point": [[780100.5, 3260200.25, -4.125]],
              "polyline": [[0, 0, 1], [10, 0, 2], [20, 5, 3]],
              "polygon": [[0, 0, 1], [10, 0, 1], [10, 10, 1], [0, 10, 1]]}[kind]
    return {"kind": kind, "coordinates": coords, "title": f"a {kind}", **kw}


def test_marks_replies_and_views_over_http(tmp_path: Path) -> None:
    async def check(c: httpx.AsyncClient, app: Any) -> None:
        ds = _dataset(app)
        base = f"/api/datasets/{ds}/annotations"
        user = {"X-Isohypse-User": "Ana Lu"}
        made = {}
        for kind in ("point", "polyline", "polygon"):
            r = await c.post(base, json=_mark(kind, note="n", category="feature",
                                                properties={"survey": 2019}), headers=user)
            assert r.status_code == 201, r.text
            m = r.json()
            assert r.headers["location"] == f"{base}/{m['id']}"
            assert (m["kind"], m["version"], m["author"], m["replies"]) == (kind, 1, "Ana Lu", 0)
            assert m["colour"] == "#1a7f37" and m["properties"] == {"survey": 2019}
            made[kind] = m
        listed = (await c.get(base)).json()
        assert [m["id"] for m in listed["annotations"]] == [made[k]["id"] for k in made]
        assert listed["seq"] >= 3
        assert (await c.get(f"{base}/{made['point']['id']}")).json() == made["point"]

        # edit: version + 1, the creator stays the author
        pid = made["point"]["id"]
        r = await c.patch(f"{base}/{pid}", json={"version": 1, "title": "scour hole"},
                          headers={"X-Isohypse-User": "Ben"})
        assert r.status_code == 200 and r.json()["version"] == 2
        assert r.json()["author"] == "Ana Lu" and r.json()["title"] == "scour hole"
        # a stale edit: 409 with the stored mark beside the reason
        r = await c.patch(f"{base}/{pid}", json={"version": 1, "title": "lost"})
        assert r.status_code == 409
        body = r.json()
        assert body["error"] == "Conflict" and "version 2" in body["detail"]
        assert body["current"]["title"] == "scour hole" and body["current"]["version"] == 2
        r = await c.delete(f"{base}/{pid}", params={"version": 1})
        assert r.status_code == 409 and r.json()["current"]["version"] == 2
        r = await c.patch(f"{base}/{pid}", json={"title": "no version"})
        assert r.status_code == 422 and r.json()["detail"] == "version: Field required"

        # replies, oldest first; the count shows on the mark
        rurl = f"{base}/{pid}/replies"
        r1 = (await c.post(rurl, json={"text": "Real?"}, headers={"X-Isohypse-User": "Ben"})).json()
        r2 = (await c.post(rurl, json={"text": "Yes."}, headers=user)).json()
        assert (r1["author"], r1["annotation_id"], r1["text"]) == ("Ben", pid, "Real?")
        assert [r["id"] for r in (await c.get(rurl)).json()["replies"]] == [r1["id"], r2["id"]]
        assert (await c.get(f"{base}/{pid}")).json()["replies"] == 2
        assert (await c.delete(f"{rurl}/{r1['id']}")).status_code == 204
        assert (await c.delete(f"{rurl}/{r1['id']}")).status_code == 404
        assert (await c.post(f"{base}/{uuid.uuid4().hex}/replies", json={"text": "x"})).status_code == 404
        assert (await c.post(rurl, json={"text": ""})).status_code == 422

        # saved views
        vurl = f"/api/datasets/{ds}/views"
        r = await c.post(vurl, json={"name": "Figure 3", "state": "v1;p:m",
                                     "marks": [pid, made["polygon"]["id"]]}, headers=user)
        assert r.status_code == 201, r.text
        v = r.json()
        assert (v["name"], v["marks"], v["version"], v["author"]) == (
            "Figure 3", [pid, made["polygon"]["id"]], 1, "Ana Lu")
        assert (await c.get(f"{vurl}/{v['id']}")).json() == v
        r = await c.patch(f"{vurl}/{v['id']}", json={"version": 1, "marks": None})
        assert r.status_code == 200 and r.json()["marks"] is None and r.json()["version"] == 2
        assert (await c.patch(f"{vurl}/{v['id']}", json={"version": 1, "name": "x"})).status_code == 409
        assert (await c.post(vurl, json={"name": "bad", "state": "v9;p:m"})).status_code == 422
        assert [x["id"] for x in (await c.get(vurl)).json()["views"]] == [v["id"]]
        assert (await c.delete(f"{vurl}/{v['id']}", params={"version": 1})).status_code == 409
        assert (await c.delete(f"{vurl}/{v['id']}")).status_code == 204
        assert (await c.get(f"{vurl}/{v['id']}")).status_code == 404

        # deletion with the version seen; the thread goes with the mark
        assert (await c.delete(f"{base}/{pid}")).status_code == 422
        assert (await c.delete(f"{base}/{pid}", params={"version": 2})).status_code == 204
        assert (await c.get(f"{base}/{pid}")).status_code == 404
        assert (await c.get(rurl)).status_code == 404
        assert (await c.get(f"{base}/not-an-id")).status_code == 404

        # everything goes with the dataset
        assert (await c.delete(f"/api/datasets/{ds}")).status_code == 204
        assert (await c.get(base)).status_code == 404
        assert app.state.services.stores.annotations.list_marks(ds) == []

    run_with_client(test_settings(tmp_path), check)


def test_bodies_are_checked_and_text_kept_verbatim(tmp_path: Path) -> None:
    async def check(c: httpx.AsyncClient, app: Any) -> None:
        ds = _dataset(app)
        base = f"/api/datasets/{ds}/annotations"
        for change, reason in [
            ({"title": "x" * 201}, "title: String should have at most 200 characters"),
            ({"note": "x" * 4001}, "note: String should have at most 4000 characters"),
            ({"kind": "polyline"}, "a polyline needs at least 2 vertices, got 1"),
            ({"coordinates": [[1, 2, float("nan")]]}, None),
            ({"category": "gossip"}, "category: must be one of note, question, error, feature, refine"),
            ({"author": "someone else"}, "author: Extra inputs are not permitted"),
        ]:
            r = await c.post(base, content=json.dumps({**_mark(), **change}),
                             headers={"Content-Type": "application/json"})
            assert r.status_code == 422, (change, r.text)
            assert r.json()["error"] == "InvalidParameter"
            if reason:
                assert r.json()["detail"] == reason
        as_json = {"Content-Type": "application/json"}
        r = await c.post(base, content=b'{"kind": "point", ', headers=as_json)
        assert r.status_code == 422 and r.json()["detail"].startswith("body is not valid JSON")
        r = await c.post(base, content=b"[" * 2_000_000, headers=as_json)
        assert r.status_code == 413 and r.json()["error"] == "LimitExceeded"
        # what a cross-site form can send without asking is refused
        for kind in ("text/plain", "application/x-www-form-urlencoded", None):
            r = await c.post(base, content=json.dumps(_mark()).encode(),
                             headers={"Content-Type": kind} if kind else {})
            assert r.status_code == 415 and r.json()["error"] == "UnsupportedFormat", kind
        many = {"kind": "polyline", "title": "long", "coordinates": [[i, i, 0] for i in range(5001)]}
        r = await c.post(base, json=many)
        assert r.status_code == 422 and "at most 5000 vertices" in r.json()["detail"]

        # text from people comes back exactly as sent, as JSON, never as HTML
        for payload in XSS:
            r = await c.post(base, json=_mark(title=payload, note=payload, properties={"p": payload}),
                             headers={"X-Isohypse-User": payload})
            assert r.status_code == 201, r.text
            assert r.headers["content-type"] == "application/json"
            m = r.json()
            assert (m["title"], m["note"], m["author"], m["properties"]["p"]) == (
                payload, payload, payload, payload)
            reply = (await c.post(f"{base}/{m['id']}/replies", json={"text": payload})).json()
            assert reply["text"] == payload
            view = (await c.post(f"/api/datasets/{ds}/views",
                                 json={"name": payload, "state": "v1"})).json()
            assert view["name"] == payload
        listing = await c.get(base)
        assert listing.headers["content-type"] == "application/json"
        assert all(p in listing.text for p in XSS[:2]), "stored and sent verbatim inside JSON"

        # a dataset not built yet may be marked; an unknown one may not
        assert app.state.services.stores.datasets.require(ds).status != "ready"
        r = await c.post(f"/api/datasets/{uuid.uuid4().hex}/annotations", json=_mark())
        assert r.status_code == 404

    run_with_client(test_settings(tmp_path), check)


def test_keys_decide_who_writes(tmp_path: Path) -> None:
    """Private mode: a view key reads marks but every write is 403; no key is 404."""

    async def check(c: httpx.AsyncClient, app: Any) -> None:
        stores = app.state.services.stores
        ds = _dataset(app)
        _, owner = stores.shares.create(ds, role="owner", label="owner")
        _, view = stores.shares.create(ds, role="view", label="look")
        _, edit = stores.shares.create(ds, role="edit", label="mark")
        base = f"/api/datasets/{ds}/annotations"

        def key(k: str) -> dict[str, str]:
            return {"Authorization": f"Bearer {k}", "X-Isohypse-User": "field team"}

        r = await c.post(base, json=_mark(), headers=key(edit))
        assert r.status_code == 201 and r.json()["author"] == "field team"
        m = r.json()
        assert (await c.get(base, headers=key(view))).json()["annotations"][0]["id"] == m["id"]
        writes = [
            ("POST", base, _mark()),
            ("PATCH", f"{base}/{m['id']}", {"version": 1, "title": "x"}),
            ("DELETE", f"{base}/{m['id']}?version=1", None),
            ("POST", f"{base}/{m['id']}/replies", {"text": "x"}),
            ("POST", f"/api/datasets/{ds}/views", {"name": "v", "state": "v1"}),
            ("POST", f"{base}.geojson", {"type": "FeatureCollection", "features": []}),
        ]
        for method, url, body in writes:
            r = await c.request(method, url, json=body, headers=key(view))
            assert r.status_code == 403 and r.json()["error"] == "Forbidden", (method, url, r.text)
            r = await c.request(method, url, json=body)
            assert r.status_code == 404, (method, url)
        assert (await c.get(base)).status_code == 404
        assert (await c.get(f"{base}.geojson", headers=key(view))).status_code == 200
        r = await c.patch(f"{base}/{m['id']}", json={"version": 1, "title": "owner's"},
                          headers=key(owner))
        assert r.status_code == 200 and r.json()["title"] == "owner's"
        assert stores.annotations.require_mark(ds, m["id"]).version == 2

    run_with_client(test_settings(tmp_path, public=False), check)
