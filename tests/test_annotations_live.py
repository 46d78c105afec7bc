"""Live changes over a real ``isohypse serve``: order, catch-up, deletion, many writers; the hub alone.

Streams are read by threads through httpx (the ASGI test client buffers whole
responses, so event streams need a real server). Waits are generous
time-outs, never timing assertions.
"""

from __future__ import annotations

import asyncio
import json
import queue
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from conftest import free_port
from isohypse.annotations.live import ChangeHub
from isohypse.annotations.models import MarkIn
from isohypse.store.annotations import AnnotationRepository
from isohypse.store.datasets import DatasetRepository
from isohypse.store.db import make_engine, migrate
from service_support import ServerProcess, make_web_dir


class Stream:
    """One ``text/event-stream`` read by a thread: ``next()`` gives ``(event, id, data)``."""

    def __init__(self, url: str, headers: dict[str, str] | None = None) -> None:
        self.events: queue.Queue[tuple[str, str | None, Any]] = queue.Queue()
        self.ended = threading.Event()
        self.status: int | None = None
        self.comments = 0
        self._client = httpx.Client(timeout=httpx.Timeout(10, read=120))
        self._thread = threading.Thread(target=self._run, args=(url, headers or {}), daemon=True)
        self._thread.start()

    def _run(self, url: str, headers: dict[str, str]) -> None:
        try:
            with self._client.stream("GET", url, headers=headers) as r:
                self.status = r.status_code
                name, data, eid = "message", [], None
                for line in r.iter_lines():
                    if line == "":
                        if data:
                            self.events.put((name, eid, json.loads("\n".join(data))))
                        name, data, eid = "message", [], None
                    elif line.startswith(":"):
                        self.comments += 1
                    elif line.startswith("event:"):
                        name = line[6:].strip()
                    elif line.startswith("data:"):
                        data.append(line[5:].strip())
                    elif line.startswith("id:"):
                        eid = line[3:].strip()
        except httpx.HTTPError:
            pass  # closed by the test
        finally:
            self.ended.set()

    def next(self, timeout: float = 20.0) -> tuple[str, str | None, Any]:
        return self.events.get(timeout=timeout)

    def changes(self, n: int, timeout: float = 30.0) -> list[dict[str, Any]]:
        out = []
        for _ in range(n):
            name, eid, data = self.next(timeout)
            assert name == "change" and eid == str(data["seq"]), (name, eid, data)
            out.append(data)
        return out

    def close(self) -> None:
        self._client.close()
        self._thread.join(10)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    root = tmp_path_factory.mktemp("live")
    web = make_web_dir(root)
    s = ServerProcess(root / "data", free_port(), extra=["--no-demo"],
                      env={"ISOHYPSE_WEB_DIR": str(web)})
    try:
        yield s
    finally:
        s.stop()


def upload(base: str, tmp: Path, n: int = 8) -> str:
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    rows = "\n".join(" ".join(f"{v:.3f}" for v in row) for row in 10 * x * y)
    grid = tmp / f"g{uuid.uuid4().hex[:6]}.asc"
    grid.write_text(f"ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize 10\n{rows}\n")
    with open(grid, "rb") as fh:
        r = httpx.post(f"{base}/api/datasets", files={"file": (grid.name, fh)}, timeout=60)
    assert r.status_code == 202, r.text
    return str(r.json()["id"])


POINT = {"kind": "point", "coordinates": [[10.0, 20.0, 3.5]], "title": "a point"}


def test_stream_order_catch_up_and_deletion(live: ServerProcess, tmp_path: Path) -> None:
    base = live.base
    ds = upload(base, tmp_path)
    api = f"{base}/api/datasets/{ds}"
    first = Stream(f"{api}/changes")
    try:
        name, _, hello = first.next()
        assert name == "hello" and hello == {"seq": 0} and first.status == 200
        c = httpx.Client(base_url=api, headers={"X-Isohypse-User": "Ana"}, timeout=30)
        m = c.post("/annotations", json=POINT).json()
        m2 = c.patch(f"/annotations/{m['id']}", json={"version": 1, "note": "deeper"}).json()
        reply = c.post(f"/annotations/{m['id']}/replies", json={"text": "agreed"}).json()
        view = c.post("/views", json={"name": "fig", "state": "v1;p:m"}).json()
        assert c.delete(f"/annotations/{m['id']}", params={"version": 2}).status_code == 204
        got = first.changes(5)
        assert [g["kind"] for g in got] == ["mark.created", "mark.updated", "reply.created",
                                            "view.created", "mark.deleted"]
        assert [g["data"] for g in got] == [m, m2, reply, view, {"id": m["id"]}]
        assert all(g["author"] == "Ana" for g in got)
        seqs = [g["seq"] for g in got]
        assert seqs == sorted(seqs) and len(set(seqs)) == 5
        listed = c.get("/annotations").json()
        assert listed == {"annotations": [], "seq": seqs[-1]}

        # a reconnect names the last event it saw and gets exactly the rest
        again = Stream(f"{api}/changes?since=0", {"Last-Event-ID": str(seqs[1])})
        assert again.next() == ("hello", None, {"seq": seqs[-1]})
        assert [g["seq"] for g in again.changes(3)] == seqs[2:]
        since = Stream(f"{api}/changes?since=0")
        since.next()
        assert [g["seq"] for g in since.changes(5)] == seqs
        ahead = Stream(f"{api}/changes?since=999999999")
        assert ahead.next() == ("hello", None, {"seq": seqs[-1]})
        bad = httpx.get(f"{api}/changes", params={"since": "soon"})
        assert bad.status_code == 422 and bad.json()["error"] == "InvalidParameter"

        # live again after the catch-up, on every stream alike
        late = c.post("/annotations", json=POINT).json()
        for s in (first, again, since, ahead):
            (event,) = s.changes(1)
            assert event["kind"] == "mark.created" and event["data"] == late

        # the dataset goes: every stream says so, then ends
        assert httpx.delete(api).status_code == 204
        for s in (first, again, since, ahead):
            event = s.next()
            assert event[0] == "change" and event[2]["kind"] == "dataset.deleted"
            assert event[2]["data"] == {"id": ds}
            assert s.ended.wait(10)
        assert httpx.get(f"{api}/changes").status_code == 404
        for s in (again, since, ahead):
            s.close()
    finally:
        first.close()


def test_twenty_writers_over_http(live: ServerProcess, tmp_path: Path) -> None:
    """20 clients adding 50 marks each at once: 1,000 stored, none twice; a viewer sees each once."""
    base = live.base
    ds = upload(base, tmp_path)
    api = f"{base}/api/datasets/{ds}"
    viewer = Stream(f"{api}/changes")
    try:
        assert viewer.next()[0] == "hello"
        failures: list[str] = []
        start = threading.Barrier(20)

        def writer(w: int) -> None:
            with httpx.Client(base_url=api, timeout=60,
                              headers={"X-Isohypse-User": f"writer {w}"}) as c:
                start.wait(30)
                for i in range(50):
                    r = c.post("/annotations", json={**POINT, "title": f"w{w}-{i}"})
                    if r.status_code != 201:
                        failures.append(r.text)

        threads = [threading.Thread(target=writer, args=(w,)) for w in range(20)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(300)
        assert not failures, failures[:3]
        marks = httpx.get(f"{api}/annotations", timeout=60).json()["annotations"]
        assert len(marks) == 1000 and len({m["id"] for m in marks}) == 1000
        assert sorted(m["title"] for m in marks) == sorted(
            f"w{w}-{i}" for w in range(20) for i in range(50))
        events = viewer.changes(1000, timeout=60)
        seqs = [e["seq"] for e in events]
        assert seqs == sorted(seqs) and len(set(seqs)) == 1000
        assert {e["id"] for e in events} == {m["id"] for m in marks}

        # two editors of one mark, five times: one 200 and one 409 each time, nothing lost
        for _ in range(5):
            m = httpx.post(f"{api}/annotations", json=POINT).json()
            answers: dict[str, httpx.Response] = {}
            gate = threading.Barrier(2)

            def edit(who: str, mark_id: str = m["id"], out: dict[str, httpx.Response] = answers,
                     g: threading.Barrier = gate) -> None:
                g.wait(30)
                out[who] = httpx.patch(f"{api}/annotations/{mark_id}", timeout=30,
                                       json={"version": 1, "note": f"by {who}"})

            pair = [threading.Thread(target=edit, args=(w,)) for w in ("ana", "ben")]
            for t in pair:
                t.start()
            for t in pair:
                t.join(60)
            codes = sorted(r.status_code for r in answers.values())
            assert codes == [200, 409], codes
            won = next(r.json() for r in answers.values() if r.status_code == 200)
            lost = next(r.json() for r in answers.values() if r.status_code == 409)
            assert lost["current"] == won
            assert httpx.get(f"{api}/annotations/{m['id']}").json() == won
    finally:
        viewer.close()


def test_hub_drops_a_slow_viewer_and_keeps_the_others(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'hub.db'}")
    migrate(engine)
    datasets, repo = DatasetRepository(engine), AnnotationRepository(engine)
    ds = uuid.uuid4().hex
    datasets.create(ds, name="d", filename="d.asc", size_bytes=1)
    mark = MarkIn.model_validate(POINT)

    async def main() -> None:
        hub = ChangeHub(repo, poll_s=0.05, queue_size=4, keepalive_s=0.2)
        slow, quick = hub.stream(ds), hub.stream(ds)
        assert (await anext(slow)).startswith("retry:")
        assert (await anext(quick)).startswith("retry:")
        assert '"seq":0' in await anext(slow) and '"seq":0' in await anext(quick)
        got: list[str] = []

        async def read_quick() -> None:
            async for text in quick:
                if text.startswith("id:"):
                    got.append(text)
                    if len(got) == 10:
                        return

        reader = asyncio.create_task(read_quick())
        for _ in range(10):
            await asyncio.to_thread(repo.create_mark, ds, mark, author="w")
            await asyncio.sleep(0.02)
        await asyncio.wait_for(reader, 30)
        assert len(got) == 10 and len(set(got)) == 10
        # the slow one gets what its queue held, then its stream ends (it reconnects)
        rest = [t async for t in slow]
        assert 1 <= len(rest) <= 4 and hub.dropped == 1
        assert hub.stats()["polls"] >= 1
        # an idle stream sends keepalive comments
        idle = hub.stream(ds)
        await anext(idle)
        await anext(idle)
        assert await asyncio.wait_for(anext(idle), 5) == ": keepalive\n\n"
        await idle.aclose()
        await hub.close()

    asyncio.run(main())
    engine.dispose()


def test_hub_ends_streams_of_revoked_keys(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'hub.db'}")
    migrate(engine)
    datasets, repo = DatasetRepository(engine), AnnotationRepository(engine)
    ds = uuid.uuid4().hex
    datasets.create(ds, name="d", filename="d.asc", size_bytes=1)
    active = {"s-view", "s-edit"}
    asked: list[list[str]] = []

    def active_shares(hashes: list[str]) -> set[str]:
        asked.append(hashes)
        return set(active)

    async def main() -> None:
        hub = ChangeHub(repo, poll_s=0.05, recheck_s=0.1, active_shares=active_shares)
        view = hub.stream(ds, share_id="s-view", key_hashes=("h-view",))
        edit = hub.stream(ds, share_id="s-edit", key_hashes=("h-edit", "h-other"))
        operator = hub.stream(ds)  # no key: the operator or a public dataset, never rechecked
        for s in (view, edit, operator):
            await anext(s)
            await anext(s)
        active.discard("s-view")
        assert [t async for t in view] == [], "the revoked key's stream ends"
        assert sorted(asked[-1]) == ["h-edit", "h-other", "h-view"], "one query for every stream"
        await asyncio.to_thread(repo.create_mark, ds, MarkIn.model_validate(POINT), author="w")
        assert (await asyncio.wait_for(anext(edit), 10)).startswith("id:")
        assert (await asyncio.wait_for(anext(operator), 10)).startswith("id:")
        await hub.close()
        assert [t async for t in edit] == [] and [t async for t in operator] == []

    asyncio.run(main())
    engine.dispose()


def test_revoked_link_stops_streaming(tmp_path: Path) -> None:
    """Private server: a view link streams; revoked, its stream ends and a reconnect is 404."""
    web = tmp_path / "web"
    (web / "assets").mkdir(parents=True)
    (web / "view.html").write_text("<!doctype html><title>viewer</title>")
    (web / "index.html").write_text("<!doctype html><title>start</title>")
    srv = ServerProcess(tmp_path / "data", free_port(), extra=["--no-demo"], private=True,
                        env={"ISOHYPSE_WEB_DIR": str(web)})
    try:
        base = srv.base
        n = 6
        grid = tmp_path / "g.asc"
        grid.write_text(f"ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize 10\n"
                        + "\n".join(" ".join("1.0" for _ in range(n)) for _ in range(n)) + "\n")
        with open(grid, "rb") as fh:
            up = httpx.post(f"{base}/api/datasets", files={"file": (grid.name, fh)}).json()
        ds, owner = up["id"], up["owner_key"]
        api = f"{base}/api/datasets/{ds}"
        auth = {"Authorization": f"Bearer {owner}"}
        view = httpx.post(f"{api}/shares", headers=auth, json={"role": "view", "label": "look"}).json()
        assert httpx.get(f"{api}/changes").status_code == 404, "no key: as if it did not exist"
        s = Stream(f"{api}/changes", {"Authorization": f"Bearer {view['key']}"})
        try:
            assert s.next()[0] == "hello" and s.status == 200
            assert httpx.post(f"{api}/annotations", headers=auth, json=POINT).status_code == 201
            assert s.changes(1)[0]["kind"] == "mark.created"
            assert httpx.delete(f"{api}/shares/{view['id']}", headers=auth).status_code == 204
            assert s.ended.wait(20), "the stream of a revoked link must end"
            again = httpx.get(f"{api}/changes", headers={"Authorization": f"Bearer {view['key']}"})
            assert again.status_code == 404
        finally:
            s.close()
    finally:
        srv.stop()


def test_fifty_viewers_cost_one_query_per_poll(tmp_path: Path) -> None:
    """However many streams watch, each poll is one statement; writes here wake the poller."""
    from sqlalchemy import event

    engine = make_engine(f"sqlite:///{tmp_path / 'hub.db'}")
    migrate(engine)
    datasets, repo = DatasetRepository(engine), AnnotationRepository(engine)
    ds = uuid.uuid4().hex
    datasets.create(ds, name="d", filename="d.asc", size_bytes=1)
    statements: list[str] = []
    event.listen(engine, "before_cursor_execute",
                 lambda _c, _cur, sql, *_a: statements.append(sql))

    async def main() -> None:
        # a tick far away: every poll here is one that a write woke
        hub = ChangeHub(repo, poll_s=30.0)
        streams = [hub.stream(ds) for _ in range(50)]
        for s in streams:
            await anext(s)
            await anext(s)
        await asyncio.sleep(0.2)
        polls_before, statements_before = hub.polls, len(statements)
        for i in range(5):
            await asyncio.to_thread(repo.create_mark, ds, MarkIn.model_validate(
                {**POINT, "title": f"m{i}"}), author="w")
            for s in streams:
                text = await asyncio.wait_for(anext(s), 10)
                assert text.startswith("id:") and f'"title":"m{i}"' in text
        polls = hub.polls - polls_before
        assert 5 <= polls <= 6, polls  # one per write (a write may land while a poll runs)
        reads = [q for q in statements[statements_before:] if "FROM datasets LEFT OUTER JOIN changes" in q]
        assert len(reads) == polls, "one statement per poll, not one per viewer"
        for s in streams:
            await s.aclose()
        await hub.close()

    asyncio.run(main())
    engine.dispose()
