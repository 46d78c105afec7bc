"""The dataset repository against SQLite and a real PostgreSQL server.

The PostgreSQL cluster is created for the test session with Debian's
``initdb``/``pg_ctl`` (installed by scripts/setup.sh), run as the
``postgres`` user, on a free port with its socket in a temporary folder.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext

from conftest import free_port
from isohypse.store import open_stores
from isohypse.store.datasets import DatasetRepository
from isohypse.store.db import make_engine, migrate
from isohypse.store.models import Base
from service_support import postgres_cluster, run_with_client, test_settings


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    with postgres_cluster(free_port()) as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def repo(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[DatasetRepository]:
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'test.db'}"
    else:
        url = request.getfixturevalue("postgres_url")
    engine = make_engine(url)
    migrate(engine)
    migrate(engine)  # idempotent
    repository = DatasetRepository(engine)
    for ds in repository.list_all():
        repository.delete(ds.id)
    yield repository
    engine.dispose()


def _id(n: int) -> str:
    return f"{n:032x}"


def test_schema_matches_models(repo: DatasetRepository) -> None:
    with repo.engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == [], f"models and migrations differ: {diff}"


def test_lifecycle_and_stale_attempts(repo: DatasetRepository) -> None:
    a = repo.create(_id(1), name="a", filename="a.ply", size_bytes=10, options={"sea_level": 1.5})
    repo.create(_id(2), name="b", filename="b.ply", size_bytes=20)
    assert a.status == "queued" and a.options == {"sea_level": 1.5}
    claimed = repo.claim_next()
    assert claimed is not None and claimed.id == _id(1)  # oldest first
    assert claimed.status == "building" and claimed.attempt == 1
    assert repo.report_progress(_id(1), 1, 0.25, "tiling")
    assert not repo.report_progress(_id(1), 2, 0.5, "x"), "a stale attempt must not write"
    got = repo.require(_id(1))
    assert (got.progress, got.stage) == (0.25, "tiling")
    assert repo.mark_ready(_id(1), 1, {"triangles": 7, "levels": [1, 2]})
    assert not repo.mark_failed(_id(1), 1, "too late"), "terminal rows are not rewritten"
    done = repo.require(_id(1))
    assert done.status == "ready" and done.summary == {"triangles": 7, "levels": [1, 2]}
    assert done.progress == 1.0 and done.finished_at is not None
    assert [d.id for d in repo.list_all()] == [_id(2), _id(1)]  # newest first
    assert repo.delete(_id(2)) and not repo.delete(_id(2))
    assert repo.get(_id(2)) is None


def test_recover_interrupted_requeues_then_fails(repo: DatasetRepository) -> None:
    repo.create(_id(3), name="c", filename="c.ply", size_bytes=1)
    assert repo.claim_next() is not None
    assert repo.recover_interrupted(2) == ([_id(3)], [])
    again = repo.claim_next()
    assert again is not None and again.attempt == 2
    assert repo.recover_interrupted(2) == ([], [_id(3)])
    failed = repo.require(_id(3))
    assert failed.status == "failed" and "interrupted 2 times" in (failed.error or "")


def test_concurrent_claims_take_each_job_once(repo: DatasetRepository) -> None:
    for n in range(10, 30):
        repo.create(_id(n), name=str(n), filename="x.ply", size_bytes=1)
    got: list[str] = []
    lock = threading.Lock()

    def worker() -> None:
        while (ds := repo.claim_next()) is not None:
            with lock:
                got.append(ds.id)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert sorted(got) == [_id(n) for n in range(10, 30)]


def test_service_state(repo: DatasetRepository) -> None:
    assert repo.get_state("k") is None
    repo.set_state("k", "1")
    repo.set_state("k", "2")
    assert repo.get_state("k") == "2"


def test_app_runs_on_postgres(tmp_path: Path, postgres_url: str) -> None:
    """The whole API over PostgreSQL: upload, list, delete."""
    settings = test_settings(tmp_path, database_url=postgres_url)
    stores = open_stores(settings, run_migrations=True)
    for ds in stores.datasets.list_all():
        stores.datasets.delete(ds.id)
    stores.close()

    async def check(client, _app) -> None:
        r = await client.post("/api/datasets", files={"file": ("x.ply", b"ply\n")})
        assert r.status_code == 202
        dataset_id = r.json()["id"]
        listed = (await client.get("/api/datasets")).json()["datasets"]
        assert [d["id"] for d in listed] == [dataset_id]
        assert (await client.delete(f"/api/datasets/{dataset_id}")).status_code == 204
        assert (await client.get("/api/datasets")).json()["datasets"] == []

    run_with_client(settings, check)
    assert not (settings.data_dir / "isohypse.db").exists(), "SQLite must not be used"


def test_list_page_walks_keyset_cursors_on_both_databases(repo: DatasetRepository) -> None:
    from sqlalchemy import update

    from isohypse.api.listing import decode_cursor, encode_cursor
    from isohypse.store.models import DatasetRow

    ids = [_id(n) for n in range(10, 17)]
    for i in ids:
        repo.create(i, name=i, filename="x.ply", size_bytes=1,
                    visibility="public" if i in (_id(11), _id(15)) else "private")
    with repo.engine.begin() as conn:  # a tie in created_at: the id decides, on both sides
        same = conn.execute(update(DatasetRow).where(DatasetRow.id == _id(13))
                            .values(created_at=DatasetRow.created_at))
        assert same.rowcount == 1
        row = conn.execute(DatasetRow.__table__.select().where(DatasetRow.id == _id(13))).first()
        assert row is not None
        conn.execute(update(DatasetRow).where(DatasetRow.id == _id(14))
                     .values(created_at=row.created_at))

    def walk(ids_filter: list[str] | None) -> list[str]:
        seen: list[str] = []
        after = None
        while True:
            page, more = repo.list_page(2, after=after, ids=ids_filter)
            seen += [d.id for d in page]
            if not more:
                return seen
            after = decode_cursor(encode_cursor(page[-1]))

    everything = walk(None)
    assert sorted(everything) == sorted(ids) and len(set(everything)) == len(ids)
    newest_first = sorted((d for d in repo.list_all() if d.id in ids),
                          key=lambda d: (d.created_at or "", d.id), reverse=True)
    assert everything == [d.id for d in newest_first]
    assert everything.index(_id(14)) < everything.index(_id(13))  # the tie: higher id first
    # a caller's keys open 12 and 16; the public ones (11, 15) come along
    assert walk([_id(12), _id(16)]) == [i for i in everything if i in {_id(11), _id(12), _id(15), _id(16)}]


def test_change_token_changes_with_every_write_and_only_then(repo: DatasetRepository) -> None:
    tokens = [repo.change_token()]

    def changed() -> bool:
        tokens.append(repo.change_token())
        return tokens[-1] != tokens[-2]

    repo.create(_id(20), name="a", filename="a.ply", size_bytes=1)
    assert changed()
    repo.list_page(10)
    assert not changed(), "a read changes nothing"
    claimed = repo.claim_next()
    assert claimed is not None and changed()
    assert repo.report_progress(_id(20), claimed.attempt, 0.5, "tiles") and changed()
    assert not repo.report_progress(_id(20), claimed.attempt + 1, 0.6, "x") and not changed()
    assert repo.mark_ready(_id(20), claimed.attempt, {"triangles": 1}) and changed()
    ready = tokens[-1]
    repo.create(_id(21), name="b", filename="b.ply", size_bytes=1)
    assert changed()
    assert repo.delete(_id(21)) and changed(), "a deletion of the newest row"
    # the rows are again what they were, so is the token (and so may be the ETag)
    assert tokens[-1] == ready
    assert repo.delete(_id(20)) and changed() and tokens[-1] == tokens[0]
