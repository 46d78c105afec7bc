"""The repository of marks, replies, saved views and changes, on SQLite and a real PostgreSQL.

The PostgreSQL cluster is made for this module by ``postgres_cluster`` (as in
test_store_postgres.py). Concurrency is real: threads writing through their
own connections of one pool.
"""

from __future__ import annotations

import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import free_port
from isohypse.annotations.models import MarkIn, ViewIn, parse_body
from isohypse.errors import Conflict, InvalidParameter, NotFound
from isohypse.store.annotations import AnnotationRepository
from isohypse.store.datasets import DatasetRepository
from isohypse.store.db import make_engine, migrate
from service_support import postgres_cluster


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    with postgres_cluster(free_port()) as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def repos(request: pytest.FixtureRequest,
          tmp_path: Path) -> Iterator[tuple[DatasetRepository, AnnotationRepository]]:
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'test.db'}"
    else:
        url = request.getfixturevalue("postgres_url")
    engine = make_engine(url)
    migrate(engine)
    datasets = DatasetRepository(engine)
    for ds in datasets.list_all():
        datasets.delete(ds.id)
    yield datasets, AnnotationRepository(engine)
    engine.dispose()


def _dataset(datasets: DatasetRepository) -> str:
    ds = uuid.uuid4().hex
    datasets.create(ds, name="hill", filename="hill.asc", size_bytes=1)
    return ds


def point(title: str = "scour hole", **kw: object) -> MarkIn:
    return MarkIn.model_validate({"kind": "point", "coordinates": [[780100.5, 3260200.25, -4.125]],
                                  "title": title, **kw})


LINE = {"kind": "polyline", "title": "channel centreline",
        "coordinates": [[0, 0, 1], [10, 0, 2], [20, 5, 3]]}
POLYGON = {"kind": "polygon", "title": "marsh", "category": "error",
           "coordinates": [[0, 0, 1], [10, 0, 1], [10, 10, 1], [0, 10, 1]]}


def test_marks_of_each_kind(repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    datasets, repo = repos
    ds = _dataset(datasets)
    p = repo.create_mark(ds, point(note="deeper than the grid says", properties={"depth": 12.5}),
                         author="ana")
    line = repo.create_mark(ds, MarkIn.model_validate(LINE), author="ben")
    poly = repo.create_mark(ds, MarkIn.model_validate(POLYGON), author="cy")
    assert len(p.id) == 32 and p.version == 1 and p.replies == 0
    assert p.to_dict()["coordinates"] == [[780100.5, 3260200.25, -4.125]]
    assert p.category == "note" and p.colour == "#1f6feb" and p.properties == {"depth": 12.5}
    assert poly.colour == "#d1242f"  # the category's colour from schema/annotations.json
    listed = repo.list_marks(ds)
    assert [m.id for m in listed] == [p.id, line.id, poly.id]
    assert listed[1].to_dict() == line.to_dict()
    assert set(p.to_dict()) == {"id", "kind", "coordinates", "title", "note", "category", "colour",
                                "properties", "author", "created_at", "updated_at", "version",
                                "replies"}

    moved = repo.update_mark(ds, line.id, 1, {"coordinates": [[0, 0, 1], [5, 5, 5]],
                                              "title": "moved"}, author="ana")
    assert moved.version == 2 and moved.title == "moved" and moved.author == "ben"
    assert moved.coordinates == [[0, 0, 1], [5, 5, 5]]
    assert moved.updated_at >= line.updated_at and moved.created_at == line.created_at
    with pytest.raises(InvalidParameter, match="at least 3"):
        repo.update_mark(ds, poly.id, 1, {"coordinates": [[0, 0, 0], [1, 1, 1]]}, author="x")
    with pytest.raises(InvalidParameter, match="exactly 1"):
        repo.update_mark(ds, line.id, 2, {"kind": "point"}, author="x")
    assert repo.require_mark(ds, poly.id).version == 1, "a refused edit changes nothing"

    repo.delete_mark(ds, p.id, 1, author="ana")
    assert repo.get_mark(ds, p.id) is None
    with pytest.raises(NotFound):
        repo.delete_mark(ds, p.id, 1, author="ana")
    other = _dataset(datasets)
    assert repo.get_mark(other, line.id) is None, "a mark belongs to its dataset only"
    with pytest.raises(NotFound):
        repo.update_mark(other, line.id, 2, {"title": "x"}, author="x")
    with pytest.raises(NotFound):
        repo.create_mark(uuid.uuid4().hex, point(), author="x")


def test_stale_versions_conflict_with_the_current_record(
        repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    datasets, repo = repos
    ds = _dataset(datasets)
    m = repo.create_mark(ds, point(), author="ana")
    repo.update_mark(ds, m.id, 1, {"note": "first"}, author="ben")
    with pytest.raises(Conflict) as err:
        repo.update_mark(ds, m.id, 1, {"note": "second"}, author="cy")
    assert err.value.current is not None
    assert err.value.current["version"] == 2 and err.value.current["note"] == "first"
    with pytest.raises(Conflict) as err:
        repo.delete_mark(ds, m.id, 1, author="cy")
    assert err.value.current is not None and err.value.current["version"] == 2
    assert repo.require_mark(ds, m.id).note == "first"

    view = repo.create_view(ds, name="report", state="v1;p:m", marks=None, author="ana")
    repo.update_view(ds, view.id, 1, {"name": "report, fig. 2"}, author="ben")
    with pytest.raises(Conflict) as err:
        repo.update_view(ds, view.id, 1, {"name": "lost"}, author="cy")
    assert err.value.current is not None and err.value.current["name"] == "report, fig. 2"


def test_replies_and_saved_views(repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    datasets, repo = repos
    ds = _dataset(datasets)
    m = repo.create_mark(ds, point(), author="ana")
    r1 = repo.add_reply(ds, m.id, "Is this real?", author="ben")
    r2 = repo.add_reply(ds, m.id, "Yes: the 2019 survey shows it.", author="ana", share_id=None)
    assert [r.to_dict() for r in repo.list_replies(ds, m.id)] == [r1.to_dict(), r2.to_dict()]
    assert r1.to_dict() == {"id": r1.id, "annotation_id": m.id, "author": "ben",
                            "text": "Is this real?", "created_at": r1.created_at}
    assert repo.require_mark(ds, m.id).replies == 2
    assert repo.list_marks(ds)[0].replies == 2
    repo.delete_reply(ds, m.id, r1.id, author="ben")
    assert [r.id for r in repo.list_replies(ds, m.id)] == [r2.id]
    with pytest.raises(NotFound):
        repo.delete_reply(ds, m.id, r1.id, author="ben")
    with pytest.raises(NotFound):
        repo.add_reply(ds, uuid.uuid4().hex, "to nothing", author="x")

    v = repo.create_view(ds, name="overview", state="v1;p:m", marks=[m.id], author="ana")
    assert repo.get_view(ds, v.id) == v and v.marks == [m.id] and v.version == 1
    assert set(v.to_dict()) == {"id", "name", "state", "marks", "author", "created_at",
                                "updated_at", "version"}
    v2 = repo.update_view(ds, v.id, 1, {"marks": None, "state": "v1;p:3"}, author="ben")
    assert v2.marks is None and v2.state == "v1;p:3" and v2.version == 2
    assert [x.id for x in repo.list_views(ds)] == [v.id]
    with pytest.raises(Conflict):
        repo.delete_view(ds, v.id, 1, author="ana")
    repo.delete_view(ds, v.id, author="ana")
    assert repo.get_view(ds, v.id) is None

    # deleting the mark deletes its thread
    repo.delete_mark(ds, m.id, 1, author="ana")
    with pytest.raises(NotFound):
        repo.list_replies(ds, m.id)


def test_everything_goes_with_the_dataset(
        repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    datasets, repo = repos
    ds, keep = _dataset(datasets), _dataset(datasets)
    m = repo.create_mark(ds, point(), author="ana")
    repo.add_reply(ds, m.id, "a reply", author="ben")
    repo.create_view(ds, name="v", state="v1", marks=None, author="ana")
    kept = repo.create_mark(keep, point(), author="ana")
    assert datasets.delete(ds)
    assert repo.list_marks(ds) == [] and repo.list_views(ds) == []
    assert repo.changes_since(ds, 0) == [] and repo.last_seq(ds) == 0
    with repo.engine.connect() as conn:
        from sqlalchemy import text

        assert conn.execute(text("SELECT count(*) FROM replies")).scalar() == 0
    assert [x.id for x in repo.list_marks(keep)] == [kept.id]
    poll = repo.poll({ds: 0, keep: 0})
    assert poll.complete and poll.present == {keep}


def test_change_log_in_order(repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    datasets, repo = repos
    ds, other = _dataset(datasets), _dataset(datasets)
    heard: list[str] = []
    repo.add_listener(heard.append)
    m = repo.create_mark(ds, point(), author="ana")
    repo.create_mark(other, point(), author="zed")
    m2 = repo.update_mark(ds, m.id, 1, {"title": "renamed"}, author="ben")
    r = repo.add_reply(ds, m.id, "ok", author="cy")
    repo.delete_reply(ds, m.id, r.id, author="cy")
    v = repo.create_view(ds, name="v", state="v1", marks=None, author="ana")
    repo.update_view(ds, v.id, 1, {"name": "w"}, author="ana")
    repo.delete_view(ds, v.id, author="ana")
    repo.delete_mark(ds, m.id, 2, author="ben")
    with pytest.raises(NotFound):
        repo.delete_mark(ds, m.id, 2, author="ben")
    changes = repo.changes_since(ds, 0)
    assert [c.kind for c in changes] == [
        "mark.created", "mark.updated", "reply.created", "reply.deleted", "view.created",
        "view.updated", "view.deleted", "mark.deleted"]
    assert [c.author for c in changes] == ["ana", "ben", "cy", "cy", "ana", "ana", "ana", "ben"]
    seqs = [c.seq for c in changes]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert changes[1].data == m2.to_dict() and changes[2].data["annotation_id"] == m.id
    assert changes[3].data == {"id": r.id, "annotation_id": m.id}
    assert changes[-1].data == {"id": m.id} and changes[-1].id == m.id
    assert set(changes[0].to_dict()) == {"seq", "kind", "id", "data", "author", "at"}
    assert repo.last_seq(ds) == seqs[-1]
    assert [c.seq for c in repo.changes_since(ds, seqs[2], upto=seqs[5])] == seqs[3:6]
    assert [c.seq for c in repo.changes_since(ds, 0, limit=2)] == seqs[:2]
    poll = repo.poll({ds: seqs[5], other: 0})
    assert [c.seq for c in poll.changes if c.dataset_id == ds] == seqs[6:]
    assert [c.kind for c in poll.changes if c.dataset_id == other] == ["mark.created"]
    assert poll.present == {ds, other} and poll.complete
    assert not repo.poll({ds: 0}, limit=3).complete
    # listeners heard each committed write, not the refused one
    assert heard.count(ds) == 8 and heard.count(other) == 1
    repo.remove_listener(heard.append)


def test_twenty_concurrent_writers(repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    """20 threads adding 50 marks each: exactly 1,000 stored, none twice, change seqs unique."""
    datasets, repo = repos
    ds = _dataset(datasets)
    errors: list[BaseException] = []
    start = threading.Barrier(20)

    def writer(w: int) -> None:
        try:
            start.wait(30)
            for i in range(50):
                repo.create_mark(ds, point(f"w{w}-m{i}"), author=f"writer {w}")
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    # A reader polling "seq > last seen" meanwhile, as the live hub does, must
    # miss none: seqs of one dataset commit in the order they were drawn.
    seen: list[int] = []
    done = threading.Event()

    def reader() -> None:
        last = 0
        while True:
            finished = done.is_set()
            for c in repo.poll({ds: last}).changes:
                seen.append(c.seq)
                last = c.seq
            if finished:
                return

    threads = [threading.Thread(target=writer, args=(w,)) for w in range(20)]
    tail = threading.Thread(target=reader)
    tail.start()
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    done.set()
    tail.join(60)
    assert not errors, errors[:3]
    marks = repo.list_marks(ds)
    assert len(marks) == 1000
    assert len({m.id for m in marks}) == 1000
    assert sorted(m.title for m in marks) == sorted(f"w{w}-m{i}" for w in range(20) for i in range(50))
    changes = repo.changes_since(ds, 0, limit=5000)
    assert len(changes) == 1000 and len({c.seq for c in changes}) == 1000
    assert seen == [c.seq for c in changes], "the polling reader missed or repeated changes"
    assert {c.id for c in changes} == {m.id for m in marks}
    # each writer's own marks appear in the log in the order it made them
    for w in range(20):
        mine = [c.data["title"] for c in changes if c.author == f"writer {w}"]
        assert mine == [f"w{w}-m{i}" for i in range(50)]


def test_two_editors_of_one_mark(repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    """Both edit version 1 at once: exactly one wins, the other gets the winner's record."""
    datasets, repo = repos
    ds = _dataset(datasets)
    for _round in range(5):
        m = repo.create_mark(ds, point(), author="ana")
        outcome: dict[str, object] = {}
        start = threading.Barrier(2)

        def edit(who: str, mark_id: str = m.id, out: dict[str, object] = outcome,
                 gate: threading.Barrier = start) -> None:
            gate.wait(30)
            try:
                out[who] = repo.update_mark(ds, mark_id, 1, {"note": f"by {who}"}, author=who)
            except Conflict as exc:
                out[who] = exc

        threads = [threading.Thread(target=edit, args=(w,)) for w in ("ana", "ben")]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        conflicts = [v for v in outcome.values() if isinstance(v, Conflict)]
        wins = [v for v in outcome.values() if not isinstance(v, Conflict)]
        assert len(conflicts) == 1 and len(wins) == 1, outcome
        stored = repo.require_mark(ds, m.id)
        assert stored.version == 2 and stored.to_dict() == wins[0].to_dict()  # type: ignore[attr-defined]
        assert conflicts[0].current == stored.to_dict(), "the loser sees what won"
        assert [c.kind for c in repo.changes_since(ds, 0) if c.id == m.id] == [
            "mark.created", "mark.updated"]


def test_text_is_stored_verbatim(repos: tuple[DatasetRepository, AnnotationRepository]) -> None:
    datasets, repo = repos
    ds = _dataset(datasets)
    nasty = ['<img src=x onerror=alert(1)>', "</script><script>alert('x')</script>",
             "\"; DROP TABLE annotations; --", "ünïcødé ✓ 測量 \u2028 line\nbreak \t tab", "{{7*7}}"]
    for t in nasty:
        m = repo.create_mark(ds, point(t[:200], note=t), author=t[:80])
        got = repo.require_mark(ds, m.id)
        assert (got.title, got.note, got.author) == (t[:200], t, t[:80])
        assert repo.add_reply(ds, m.id, t, author="x").text == t
        assert repo.create_view(ds, name=t[:200], state="v1", marks=None, author="x").name == t[:200]


def test_limits_of_the_schema() -> None:
    ok = {"kind": "point", "coordinates": [[1, 2, 3]], "title": "t"}

    def refused(change: dict[str, object], reason: str) -> None:
        import json

        with pytest.raises(InvalidParameter, match=reason):
            parse_body(MarkIn, json.dumps({**ok, **change}).encode())

    refused({"title": "x" * 201}, "title: String should have at most 200")
    refused({"note": "x" * 4001}, "note: String should have at most 4000")
    refused({"kind": "circle"}, "kind must be one of point, polyline, polygon")
    refused({"kind": "polyline"}, "at least 2 vertices")
    refused({"kind": "polygon", "coordinates": [[0, 0, 0], [1, 1, 1]]}, "at least 3 vertices")
    refused({"coordinates": [[1, 2]]}, r"\[x, y, z\]")
    refused({"coordinates": [[1, 2, "3"]]}, "finite numbers")
    refused({"kind": "polyline", "coordinates": [[i, i, 0] for i in range(5001)]}, "at most 5000")
    refused({"category": "gossip"}, "category: must be one of note")
    refused({"colour": "#000000"}, "colour: Extra inputs")
    refused({"title": "nul\u0000"}, "NUL")
    refused({"properties": {"deep": [[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]}}, "nested deeper")
    refused({"properties": {"big": "x" * 70000}}, "properties larger than")
    assert parse_body(MarkIn, b'{"kind": "polyline", "title": "", "coordinates": '
                      + str([[i, i, 0] for i in range(5000)]).encode() + b"}").kind == "polyline"
    with pytest.raises(InvalidParameter, match="state: view state must start with 'v1'"):
        parse_body(ViewIn, b'{"name": "n", "state": "camera please"}')
    with pytest.raises(InvalidParameter, match="not valid JSON"):
        parse_body(ViewIn, b'{"name": ')


def test_api_on_postgres(tmp_path: Path, postgres_url: str) -> None:
    """Marks through the app over PostgreSQL, text it cannot hold refused in one line."""
    import httpx

    from service_support import run_with_client, test_settings

    settings = test_settings(tmp_path, database_url=postgres_url)

    async def check(c: httpx.AsyncClient, app: object) -> None:
        stores = app.state.services.stores  # type: ignore[attr-defined]
        ds = _dataset(stores.datasets)
        base = f"/api/datasets/{ds}/annotations"
        body = {"kind": "polygon", "title": "marsh ✓", "coordinates": POLYGON["coordinates"],
                "properties": {"nul inside json": "a\u0000b", "n": [1, 2.5]}}
        r = await c.post(base, json=body)
        assert r.status_code == 201, r.text
        m = r.json()
        assert m["properties"] == body["properties"] and m["title"] == "marsh ✓"
        r = await c.post(base, json={**body, "title": "a\u0000b"})
        assert r.status_code == 422 and r.json()["detail"] == "title: must not contain NUL characters"
        assert (await c.patch(f"{base}/{m['id']}", json={"version": 1, "note": "x"})).status_code == 200
        r = await c.patch(f"{base}/{m['id']}", json={"version": 1, "note": "y"})
        assert r.status_code == 409 and r.json()["current"]["note"] == "x"
        listed = (await c.get(base)).json()
        assert [a["id"] for a in listed["annotations"]] == [m["id"]] and listed["seq"] > 0
        assert (await c.delete(f"/api/datasets/{ds}")).status_code == 204
        assert stores.annotations.list_marks(ds) == []

    run_with_client(settings, check)
