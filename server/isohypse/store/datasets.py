"""The dataset repository: every read and write of dataset rows goes through here.

Status moves ``queued -> building -> ready | failed``. A build is identified
by ``(id, attempt)``: claiming a job increments ``attempt``, and progress or
results are written only where the attempt still matches, so a worker that
lost its job (dataset deleted, job re-run after a restart) cannot write.
"""

from __future__ import annotations

import errno
from collections.abc import Collection
from dataclasses import asdict, dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import Engine, and_, delete, func, or_, select, update
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from ..errors import InsufficientStorage, NotFound
from .models import DatasetRow, ServiceStateRow
from .rows import iso_or_none, rowcount, utc_now

#: SQLite's SQLITE_FULL and PostgreSQL's disk_full (SQLSTATE 53100).
_SQLITE_FULL = 13
_PG_DISK_FULL = "53100"

QUEUED, BUILDING, READY, FAILED = "queued", "building", "ready", "failed"
STATUSES = (QUEUED, BUILDING, READY, FAILED)
TERMINAL = (READY, FAILED)


@dataclass(frozen=True)
class Dataset:
    """A dataset row as plain values (detached from the session)."""

    id: str
    name: str
    filename: str
    size_bytes: int
    status: str
    progress: float
    stage: str | None
    error: str | None
    summary: dict[str, Any] | None
    options: dict[str, Any]
    origin: str
    visibility: str
    attempt: int
    created_at: str | None
    updated_at: str | None
    started_at: str | None
    finished_at: str | None

    @classmethod
    def from_row(cls, row: DatasetRow) -> Dataset:
        return cls(
            id=row.id,
            name=row.name,
            filename=row.filename,
            size_bytes=int(row.size_bytes),
            status=row.status,
            progress=float(row.progress),
            stage=row.stage,
            error=row.error,
            summary=row.summary,
            options=dict(row.options or {}),
            origin=row.origin,
            visibility=row.visibility or "private",
            attempt=int(row.attempt),
            created_at=iso_or_none(row.created_at),
            updated_at=iso_or_none(row.updated_at),
            started_at=iso_or_none(row.started_at),
            finished_at=iso_or_none(row.finished_at),
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def is_disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` says the disk is full: a write's ``OSError`` (or the
    quota's), or the database's own error (SQLite or PostgreSQL)."""
    if isinstance(exc, OSError):
        return exc.errno in (errno.ENOSPC, errno.EDQUOT)
    if isinstance(exc, OperationalError):
        orig = exc.orig
        return (getattr(orig, "sqlite_errorcode", None) == _SQLITE_FULL
                or getattr(orig, "sqlstate", None) == _PG_DISK_FULL)
    return False


class DatasetRepository:
    """Dataset rows over a SQLAlchemy engine (SQLite or PostgreSQL)."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._sessions = sessionmaker(engine, expire_on_commit=False)

    def _session(self) -> Session:
        return self._sessions()

    # -- reading -------------------------------------------------------------

    def get(self, dataset_id: str) -> Dataset | None:
        with self._session() as s:
            row = s.get(DatasetRow, dataset_id)
            return Dataset.from_row(row) if row is not None else None

    def require(self, dataset_id: str) -> Dataset:
        found = self.get(dataset_id)
        if found is None:
            raise NotFound(f"no dataset {dataset_id!r}")
        return found

    def list_all(self) -> list[Dataset]:
        with self._session() as s:
            rows = s.scalars(select(DatasetRow).order_by(DatasetRow.created_at.desc()))
            return [Dataset.from_row(r) for r in rows]

    @staticmethod
    def _page_query(q: Any, after: tuple[datetime, str] | None,
                    ids: Collection[str] | None) -> Any:
        q = q.order_by(DatasetRow.created_at.desc(), DatasetRow.id.desc())
        if ids is not None:
            q = q.where(or_(DatasetRow.id.in_(list(ids)), DatasetRow.visibility == "public"))
        if after is not None:
            at, last = after
            q = q.where(or_(DatasetRow.created_at < at,
                            and_(DatasetRow.created_at == at, DatasetRow.id < last)))
        return q

    def list_page(self, limit: int, *, after: tuple[datetime, str] | None = None,
                  ids: Collection[str] | None = None) -> tuple[list[Dataset], bool]:
        """One page of datasets, newest first (ties by id), and whether more follow.

        Parameters
        ----------
        limit : int
            Most datasets on the page.
        after : (created_at, id), optional
            The last dataset of the previous page: this page starts after it
            (keyset pagination: stable while datasets are added or deleted).
        ids : collection of str, optional
            Only these datasets and the public ones; None means all.
        """
        q = self._page_query(select(DatasetRow), after, ids).limit(limit + 1)
        with self._session() as s:
            rows = [Dataset.from_row(r) for r in s.scalars(q)]
        return rows[:limit], len(rows) > limit

    def change_token(self) -> str:
        """A short string that changes whenever any dataset row is written or deleted.

        ``count(*)`` and ``max(updated_at)`` in one aggregate, one narrow
        query instead of a page's rows. Every write of a row stamps
        ``updated_at`` with now, so after the token was read every write
        raises the maximum, and the maximum comes back only when every row
        written since is deleted again: the rows stamped up to it are then
        the old rows unchanged, and an equal count says they are all there.
        An equal token is therefore an equal table (the listing may answer
        304), as long as stamps increase; a write stamped no later than the
        newest row (in the same microsecond, or by a clock stepped back)
        goes unseen until the next write.
        """
        with self.engine.connect() as conn:
            count, latest = conn.execute(
                select(func.count(), func.max(DatasetRow.updated_at))).one()
        return f"{count}|{latest}"

    def count_waiting(self, client: str) -> int:
        """Datasets of ``client`` (``options["client"]``) queued or building."""
        with self._session() as s:
            rows = s.scalars(select(DatasetRow.options).where(DatasetRow.status.in_((QUEUED, BUILDING))))
            return sum(1 for options in rows if (options or {}).get("client") == client)

    # -- writing -------------------------------------------------------------

    def create(
        self,
        dataset_id: str,
        *,
        name: str,
        filename: str,
        size_bytes: int,
        options: dict[str, Any] | None = None,
        origin: str = "upload",
        visibility: str = "private",
    ) -> Dataset:
        now = utc_now()
        row = DatasetRow(
            id=dataset_id,
            name=name,
            filename=filename,
            size_bytes=size_bytes,
            status=QUEUED,
            progress=0.0,
            stage=None,
            error=None,
            summary=None,
            options=options or {},
            origin=origin,
            visibility=visibility,
            attempt=0,
            created_at=now,
            updated_at=now,
        )
        with self._session() as s, s.begin():
            s.add(row)
        return Dataset.from_row(row)

    def claim_next(self) -> Dataset | None:
        """Move the oldest queued dataset to ``building`` and return it.

        The conditional update makes the claim safe when several servers share
        one database: only one of them sees its update hit the row.
        """
        with self._session() as s:
            for _ in range(5):
                with s.begin():
                    candidate = s.scalars(
                        select(DatasetRow.id)
                        .where(DatasetRow.status == QUEUED)
                        .order_by(DatasetRow.created_at)
                        .limit(1)
                    ).first()
                    if candidate is None:
                        return None
                    now = utc_now()
                    hit = rowcount(s.execute(
                        update(DatasetRow)
                        .where(DatasetRow.id == candidate, DatasetRow.status == QUEUED)
                        .values(
                            status=BUILDING,
                            attempt=DatasetRow.attempt + 1,
                            progress=0.0,
                            stage="starting",
                            error=None,
                            started_at=now,
                            updated_at=now,
                        )
                    ))
                if hit:
                    row = s.get(DatasetRow, candidate, populate_existing=True)
                    return Dataset.from_row(row) if row is not None else None
        return None

    def _update_current(self, dataset_id: str, attempt: int, values: dict[str, Any]) -> bool:
        values["updated_at"] = utc_now()
        with self._session() as s, s.begin():
            hit = rowcount(s.execute(
                update(DatasetRow)
                .where(
                    DatasetRow.id == dataset_id,
                    DatasetRow.attempt == attempt,
                    DatasetRow.status == BUILDING,
                )
                .values(**values)
            ))
        return bool(hit)

    def report_progress(self, dataset_id: str, attempt: int, fraction: float, stage: str) -> bool:
        """Store progress; False when this attempt is no longer current (stop building)."""
        fraction = min(1.0, max(0.0, float(fraction)))
        return self._update_current(dataset_id, attempt, {"progress": fraction, "stage": stage[:80]})

    def mark_ready(self, dataset_id: str, attempt: int, summary: dict[str, Any]) -> bool:
        return self._update_current(dataset_id, attempt, {
            "status": READY, "progress": 1.0, "stage": "done", "summary": summary,
            "error": None, "finished_at": utc_now(),
        })

    def mark_failed(self, dataset_id: str, attempt: int, error: str) -> bool:
        return self._update_current(dataset_id, attempt, {
            "status": FAILED, "stage": "failed", "error": error[:2000], "finished_at": utc_now(),
        })

    def requeue(self, dataset_id: str, attempt: int, *, count_attempt: bool) -> bool:
        """Put a building dataset back in the queue (server shutting down)."""
        values: dict[str, Any] = {"status": QUEUED, "progress": 0.0, "stage": "queued again"}
        if not count_attempt:
            values["attempt"] = attempt - 1
        return self._update_current(dataset_id, attempt, values)

    def recover_interrupted(self, max_attempts: int) -> tuple[list[str], list[str]]:
        """Handle datasets left ``building`` by a server that died.

        Each is queued again while it has had fewer than ``max_attempts``
        tries, else marked failed with the reason. Call once at start, before
        any job of this server runs. Returns the (requeued, failed) ids.
        """
        requeued: list[str] = []
        failed: list[str] = []
        with self._session() as s, s.begin():
            rows = s.scalars(select(DatasetRow).where(DatasetRow.status == BUILDING)).all()
            now = utc_now()
            for row in rows:
                if row.attempt < max_attempts:
                    row.status, row.progress, row.stage = QUEUED, 0.0, "queued again after restart"
                    requeued.append(row.id)
                else:
                    row.status, row.stage, row.finished_at = FAILED, "failed", now
                    row.error = (
                        f"the build was interrupted {row.attempt} times (server stopped "
                        "during the build); giving up"
                    )
                    failed.append(row.id)
                row.updated_at = now
        return requeued, failed

    def delete(self, dataset_id: str) -> bool:
        """Delete the row (its marks, keys and views cascade); False when there was none.

        Raises
        ------
        InsufficientStorage
            The database has no room to record the delete (SQLite's journal or
            PostgreSQL's WAL on a full disk).
        """
        try:
            with self._session() as s, s.begin():
                return bool(rowcount(s.execute(delete(DatasetRow).where(DatasetRow.id == dataset_id))))
        except OperationalError as exc:
            if not is_disk_full(exc):
                raise
            raise InsufficientStorage(
                "the disk is full: the dataset's files were removed, but the database has no room "
                "to record the delete; free some space and delete it again") from None

    # -- service facts -------------------------------------------------------

    def get_state(self, key: str) -> str | None:
        with self._session() as s:
            row = s.get(ServiceStateRow, key)
            return row.value if row is not None else None

    def set_state(self, key: str, value: str) -> None:
        with self._session() as s, s.begin():
            row = s.get(ServiceStateRow, key)
            if row is None:
                s.add(ServiceStateRow(key=key, value=value))
            else:
                row.value = value
