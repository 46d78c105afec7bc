"""Marks, replies, saved views and the change log of each dataset.

Every write appends its row to ``changes`` in the same transaction, so a
live viewer never sees a change without its data nor misses one. Writes of
one dataset are serialised on its row (``SELECT ... FOR UPDATE`` on
PostgreSQL; SQLite has a single writer anyway): change seqs are then
committed in the order they were drawn, which lets a reader that has seen
seq ``n`` of a dataset ask for ``seq > n`` and miss nothing.

Updates and deletions name the version they were made from and run as
``UPDATE ... WHERE id = ? AND version = ?``; a miss raises
:class:`~isohypse.errors.Conflict` carrying the current record.
"""

from __future__ import annotations

import contextlib
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from sqlalchemy import Engine, and_, delete, func, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from ..annotations.facts import load_facts
from ..annotations.models import MarkIn, check_geometry
from ..errors import Conflict, NotFound
from .models import AnnotationRow, ChangeRow, DatasetRow, ReplyRow, SavedViewRow
from .rows import iso, parse_time, rowcount, utc_now

#: Kinds of change rows (docs/collaboration.md, "Live changes").
MARK_CREATED, MARK_UPDATED, MARK_DELETED = "mark.created", "mark.updated", "mark.deleted"
REPLY_CREATED, REPLY_DELETED = "reply.created", "reply.deleted"
VIEW_CREATED, VIEW_UPDATED, VIEW_DELETED = "view.created", "view.updated", "view.deleted"
DATASET_DELETED = "dataset.deleted"

_AUTHOR_MAX = 120  # the column; display names are limited to 80 before they get here


def _new_id() -> str:
    return uuid.uuid4().hex


def _author(name: str) -> str:
    return (name or "anonymous")[:_AUTHOR_MAX]


@dataclass(frozen=True)
class Mark:
    """A mark as plain values; :meth:`to_dict` is the contract's ``Mark``."""

    id: str
    dataset_id: str
    kind: str
    coordinates: list[list[float]]
    title: str
    note: str
    category: str
    colour: str
    properties: dict[str, Any]
    author: str
    created_at: str
    updated_at: str
    version: int
    replies: int = 0

    @classmethod
    def from_row(cls, row: AnnotationRow, replies: int = 0) -> Mark:
        colours = load_facts().colours
        return cls(
            id=row.id, dataset_id=row.dataset_id, kind=row.kind,
            coordinates=[[float(c) for c in p] for p in row.coordinates],
            title=row.title, note=row.note or "", category=row.category,
            colour=colours.get(row.category, colours[load_facts().default_category]),
            properties=dict(row.properties or {}), author=row.author,
            created_at=iso(row.created_at), updated_at=iso(row.updated_at),
            version=int(row.version), replies=int(replies),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id, "kind": self.kind, "coordinates": self.coordinates,
            "title": self.title, "note": self.note, "category": self.category,
            "colour": self.colour, "properties": self.properties, "author": self.author,
            "created_at": self.created_at, "updated_at": self.updated_at,
            "version": self.version, "replies": self.replies,
        }


@dataclass(frozen=True)
class Reply:
    id: str
    annotation_id: str
    author: str
    text: str
    created_at: str

    @classmethod
    def from_row(cls, row: ReplyRow) -> Reply:
        return cls(id=row.id, annotation_id=row.annotation_id, author=row.author,
                   text=row.text, created_at=iso(row.created_at))

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "annotation_id": self.annotation_id, "author": self.author,
                "text": self.text, "created_at": self.created_at}


@dataclass(frozen=True)
class SavedView:
    """A saved view; ``marks`` is None for "all marks", else the ids it shows."""

    id: str
    dataset_id: str
    name: str
    state: str
    marks: list[str] | None
    author: str
    created_at: str
    updated_at: str
    version: int

    @classmethod
    def from_row(cls, row: SavedViewRow) -> SavedView:
        return cls(id=row.id, dataset_id=row.dataset_id, name=row.name, state=row.state,
                   marks=list(row.marks) if row.marks is not None else None,
                   author=row.author, created_at=iso(row.created_at),
                   updated_at=iso(row.updated_at), version=int(row.version))

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "name": self.name, "state": self.state, "marks": self.marks,
                "author": self.author, "created_at": self.created_at,
                "updated_at": self.updated_at, "version": self.version}


@dataclass(frozen=True)
class Change:
    """One row of the change log; :meth:`to_dict` is the data of a ``change`` event."""

    seq: int
    dataset_id: str
    kind: str
    id: str
    data: dict[str, Any]
    author: str
    at: str

    @classmethod
    def from_row(cls, row: ChangeRow) -> Change:
        return cls(seq=int(row.seq), dataset_id=row.dataset_id, kind=row.kind, id=row.entity_id,
                   data=dict(row.data), author=row.author, at=iso(row.created_at))

    def to_dict(self) -> dict[str, Any]:
        return {"seq": self.seq, "kind": self.kind, "id": self.id, "data": self.data,
                "author": self.author, "at": self.at}


@dataclass
class Poll:
    """What :meth:`AnnotationRepository.poll` found.

    Attributes
    ----------
    present : set of str
        Datasets asked about that still exist (only meaningful when ``complete``).
    changes : list of Change
        New changes of those datasets, by increasing seq.
    complete : bool
        False when ``limit`` cut the answer short (poll again at once; say
        nothing about deletions).
    """

    present: set[str] = field(default_factory=set)
    changes: list[Change] = field(default_factory=list)
    complete: bool = True


class AnnotationRepository:
    """Marks, replies, saved views and changes over a SQLAlchemy engine (SQLite or PostgreSQL).

    ``add_listener(fn)`` registers ``fn(dataset_id)``, called (in the
    writing thread) after each committed write: the live-change hub uses it
    to poll at once rather than at its next tick.
    """

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._sessions = sessionmaker(engine, expire_on_commit=False)
        self._listeners: list[Callable[[str], None]] = []
        self._lock = threading.Lock()

    # -- listeners -------------------------------------------------------------

    def add_listener(self, fn: Callable[[str], None]) -> None:
        with self._lock:
            self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[str], None]) -> None:
        with self._lock, contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    def _notify(self, dataset_id: str) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for fn in listeners:
            fn(dataset_id)

    # -- transactions ------------------------------------------------------------

    @contextlib.contextmanager
    def _write(self, dataset_id: str) -> Iterator[Session]:
        """A transaction holding the dataset's write lock; listeners hear of it once committed."""
        with self._sessions() as s:
            try:
                with s.begin():
                    found = s.execute(
                        select(DatasetRow.id).where(DatasetRow.id == dataset_id).with_for_update()
                    ).first()
                    if found is None:
                        raise NotFound(f"no dataset {dataset_id!r}")
                    yield s
            except IntegrityError:
                # SQLite takes no row lock: the dataset (or the mark of a reply)
                # went away between the check and the insert.
                raise NotFound(f"no dataset {dataset_id!r} or no such mark") from None
        self._notify(dataset_id)

    @staticmethod
    def _log(s: Session, dataset_id: str, kind: str, entity_id: str, data: dict[str, Any],
             author: str, at: datetime) -> None:
        s.add(ChangeRow(dataset_id=dataset_id, kind=kind, entity_id=entity_id, data=data,
                        author=_author(author), created_at=at))

    # -- marks ---------------------------------------------------------------------

    @staticmethod
    def _reply_counts(s: Session, dataset_id: str, ids: Sequence[str] | None = None) -> dict[str, int]:
        q = select(ReplyRow.annotation_id, func.count()).where(ReplyRow.dataset_id == dataset_id)
        if ids is not None:
            q = q.where(ReplyRow.annotation_id.in_(list(ids)))
        return {a: int(n) for a, n in s.execute(q.group_by(ReplyRow.annotation_id))}

    def list_marks(self, dataset_id: str) -> list[Mark]:
        """Every mark of the dataset, oldest first (``[]`` for an unknown dataset)."""
        with self._sessions() as s:
            rows = s.scalars(select(AnnotationRow).where(AnnotationRow.dataset_id == dataset_id)
                             .order_by(AnnotationRow.created_at, AnnotationRow.id)).all()
            counts = self._reply_counts(s, dataset_id)
            return [Mark.from_row(r, counts.get(r.id, 0)) for r in rows]

    def snapshot(self, dataset_id: str) -> tuple[int, list[Mark]]:
        """``(seq, marks)``: the seq is read first, so a stream from it misses nothing.

        A change landing between the two reads is then both in the marks and
        in the stream; clients apply changes by version, so that is harmless.
        """
        seq = self.last_seq(dataset_id)
        return seq, self.list_marks(dataset_id)

    def get_mark(self, dataset_id: str, mark_id: str) -> Mark | None:
        with self._sessions() as s:
            row = self._mark_row(s, dataset_id, mark_id)
            if row is None:
                return None
            return Mark.from_row(row, self._reply_counts(s, dataset_id, [mark_id]).get(mark_id, 0))

    def require_mark(self, dataset_id: str, mark_id: str) -> Mark:
        found = self.get_mark(dataset_id, mark_id)
        if found is None:
            raise NotFound(f"no mark {mark_id!r}")
        return found

    @staticmethod
    def _mark_row(s: Session, dataset_id: str, mark_id: str) -> AnnotationRow | None:
        row = s.get(AnnotationRow, mark_id, populate_existing=True)
        return row if row is not None and row.dataset_id == dataset_id else None

    def create_mark(self, dataset_id: str, mark: MarkIn, *, author: str,
                    share_id: str | None = None) -> Mark:
        """Store a new mark (version 1) and log ``mark.created``."""
        return self.create_marks(dataset_id, [mark], author=author, share_id=share_id)[0]

    def create_marks(self, dataset_id: str, marks: Sequence[MarkIn], *, author: str,
                     share_id: str | None = None,
                     provenance: Sequence[dict[str, Any]] | None = None) -> list[Mark]:
        """Store several marks in one transaction (a GeoJSON import): all or none.

        ``provenance[i]`` may give mark ``i`` the ``author``, ``created_at`` and
        ``updated_at`` (ISO 8601) an imported file recorded; the change log
        still names ``author``, who imported it.
        """
        out: list[Mark] = []
        with self._write(dataset_id) as s:
            now = utc_now()
            for i, m in enumerate(marks):
                given = provenance[i] if provenance is not None else {}
                created = parse_time(given.get("created_at")) or now
                row = AnnotationRow(
                    id=_new_id(), dataset_id=dataset_id, kind=m.kind, coordinates=m.coordinates,
                    title=m.title, note=m.note, category=m.category, properties=m.properties,
                    author=_author(given.get("author") or author), share_id=share_id,
                    created_at=created,
                    updated_at=parse_time(given.get("updated_at")) or created, version=1,
                )
                s.add(row)
                mark = Mark.from_row(row)
                self._log(s, dataset_id, MARK_CREATED, row.id, mark.to_dict(), author, now)
                out.append(mark)
        return out

    def _current_or_missing(self, s: Session, dataset_id: str, mark_id: str, version: int,
                            what: str) -> Conflict | NotFound:
        row = self._mark_row(s, dataset_id, mark_id)
        if row is None:
            return NotFound(f"no mark {mark_id!r}")
        current = Mark.from_row(row, self._reply_counts(s, dataset_id, [mark_id]).get(mark_id, 0))
        return Conflict(
            f"mark {mark_id} is at version {current.version}, not {version} (changed meanwhile); "
            f"{what} not saved",
            current=current.to_dict(),
        )

    def update_mark(self, dataset_id: str, mark_id: str, version: int, changes: dict[str, Any],
                    *, author: str) -> Mark:
        """Apply ``changes`` (fields of :class:`~isohypse.annotations.models.MarkPatch`) to
        ``version`` of the mark; the result has ``version + 1``.

        Raises
        ------
        Conflict
            The mark is no longer at ``version``; ``.current`` is the mark as stored.
        NotFound
            No such mark in this dataset.
        InvalidParameter
            The kind and coordinates after the change do not fit together.
        """
        allowed = {"kind", "coordinates", "title", "note", "category", "properties"}
        values = {k: v for k, v in changes.items() if k in allowed}
        with self._write(dataset_id) as s:
            row = self._mark_row(s, dataset_id, mark_id)
            if row is None or row.version != version:
                raise self._current_or_missing(s, dataset_id, mark_id, version, "the edit was")
            check_geometry(values.get("kind", row.kind), values.get("coordinates", row.coordinates))
            now = utc_now()
            hit = rowcount(s.execute(
                update(AnnotationRow)
                .where(AnnotationRow.id == mark_id, AnnotationRow.version == version)
                .values(**values, version=version + 1, updated_at=now)
                .execution_options(synchronize_session=False)
            ))
            if not hit:
                raise self._current_or_missing(s, dataset_id, mark_id, version, "the edit was")
            fresh = self._mark_row(s, dataset_id, mark_id)
            assert fresh is not None
            mark = Mark.from_row(fresh, self._reply_counts(s, dataset_id, [mark_id]).get(mark_id, 0))
            self._log(s, dataset_id, MARK_UPDATED, mark_id, mark.to_dict(), author, now)
        return mark

    def delete_mark(self, dataset_id: str, mark_id: str, version: int, *, author: str) -> None:
        """Delete ``version`` of the mark and its replies; Conflict/NotFound as :meth:`update_mark`."""
        with self._write(dataset_id) as s:
            hit = rowcount(s.execute(
                delete(AnnotationRow)
                .where(AnnotationRow.id == mark_id, AnnotationRow.dataset_id == dataset_id,
                       AnnotationRow.version == version)
                .execution_options(synchronize_session=False)
            ))
            if not hit:
                raise self._current_or_missing(s, dataset_id, mark_id, version, "the deletion was")
            self._log(s, dataset_id, MARK_DELETED, mark_id, {"id": mark_id}, author, utc_now())

    # -- replies -------------------------------------------------------------------

    def list_replies(self, dataset_id: str, mark_id: str) -> list[Reply]:
        """The thread of a mark, oldest first; NotFound if there is no such mark."""
        with self._sessions() as s:
            if self._mark_row(s, dataset_id, mark_id) is None:
                raise NotFound(f"no mark {mark_id!r}")
            rows = s.scalars(select(ReplyRow).where(ReplyRow.annotation_id == mark_id)
                             .order_by(ReplyRow.created_at, ReplyRow.id)).all()
            return [Reply.from_row(r) for r in rows]

    def add_reply(self, dataset_id: str, mark_id: str, text: str, *, author: str,
                  share_id: str | None = None) -> Reply:
        with self._write(dataset_id) as s:
            if self._mark_row(s, dataset_id, mark_id) is None:
                raise NotFound(f"no mark {mark_id!r}")
            now = utc_now()
            row = ReplyRow(id=_new_id(), annotation_id=mark_id, dataset_id=dataset_id,
                           author=_author(author), share_id=share_id, text=text, created_at=now)
            s.add(row)
            reply = Reply.from_row(row)
            self._log(s, dataset_id, REPLY_CREATED, row.id, reply.to_dict(), author, now)
        return reply

    def delete_reply(self, dataset_id: str, mark_id: str, reply_id: str, *, author: str) -> None:
        with self._write(dataset_id) as s:
            hit = rowcount(s.execute(
                delete(ReplyRow)
                .where(ReplyRow.id == reply_id, ReplyRow.annotation_id == mark_id,
                       ReplyRow.dataset_id == dataset_id)
                .execution_options(synchronize_session=False)
            ))
            if not hit:
                raise NotFound(f"no reply {reply_id!r} on mark {mark_id!r}")
            self._log(s, dataset_id, REPLY_DELETED, reply_id,
                      {"id": reply_id, "annotation_id": mark_id}, author, utc_now())

    # -- saved views ---------------------------------------------------------------

    def list_views(self, dataset_id: str) -> list[SavedView]:
        with self._sessions() as s:
            rows = s.scalars(select(SavedViewRow).where(SavedViewRow.dataset_id == dataset_id)
                             .order_by(SavedViewRow.created_at, SavedViewRow.id)).all()
            return [SavedView.from_row(r) for r in rows]

    def get_view(self, dataset_id: str, view_id: str) -> SavedView | None:
        with self._sessions() as s:
            row = self._view_row(s, dataset_id, view_id)
            return SavedView.from_row(row) if row is not None else None

    def require_view(self, dataset_id: str, view_id: str) -> SavedView:
        found = self.get_view(dataset_id, view_id)
        if found is None:
            raise NotFound(f"no saved view {view_id!r}")
        return found

    @staticmethod
    def _view_row(s: Session, dataset_id: str, view_id: str) -> SavedViewRow | None:
        row = s.get(SavedViewRow, view_id, populate_existing=True)
        return row if row is not None and row.dataset_id == dataset_id else None

    def create_view(self, dataset_id: str, *, name: str, state: str, marks: list[str] | None,
                    author: str) -> SavedView:
        with self._write(dataset_id) as s:
            now = utc_now()
            row = SavedViewRow(id=_new_id(), dataset_id=dataset_id, name=name, state=state,
                               marks=marks, author=_author(author), created_at=now,
                               updated_at=now, version=1)
            s.add(row)
            view = SavedView.from_row(row)
            self._log(s, dataset_id, VIEW_CREATED, row.id, view.to_dict(), author, now)
        return view

    def _view_conflict(self, s: Session, dataset_id: str, view_id: str,
                       version: int) -> Conflict | NotFound:
        row = self._view_row(s, dataset_id, view_id)
        if row is None:
            return NotFound(f"no saved view {view_id!r}")
        current = SavedView.from_row(row)
        return Conflict(f"saved view {view_id} is at version {current.version}, not {version}",
                        current=current.to_dict())

    def update_view(self, dataset_id: str, view_id: str, version: int, changes: dict[str, Any],
                    *, author: str) -> SavedView:
        """Apply ``changes`` (``name``, ``state``, ``marks``) to ``version``; Conflict if stale."""
        values = {k: v for k, v in changes.items() if k in ("name", "state", "marks")}
        with self._write(dataset_id) as s:
            now = utc_now()
            hit = rowcount(s.execute(
                update(SavedViewRow)
                .where(SavedViewRow.id == view_id, SavedViewRow.dataset_id == dataset_id,
                       SavedViewRow.version == version)
                .values(**values, version=version + 1, updated_at=now)
                .execution_options(synchronize_session=False)
            ))
            if not hit:
                raise self._view_conflict(s, dataset_id, view_id, version)
            row = self._view_row(s, dataset_id, view_id)
            assert row is not None
            view = SavedView.from_row(row)
            self._log(s, dataset_id, VIEW_UPDATED, view_id, view.to_dict(), author, now)
        return view

    def delete_view(self, dataset_id: str, view_id: str, version: int | None = None, *,
                    author: str) -> None:
        """Delete a saved view (only if still at ``version`` when one is given)."""
        with self._write(dataset_id) as s:
            cond = [SavedViewRow.id == view_id, SavedViewRow.dataset_id == dataset_id]
            if version is not None:
                cond.append(SavedViewRow.version == version)
            hit = rowcount(s.execute(
                delete(SavedViewRow).where(*cond).execution_options(synchronize_session=False)))
            if not hit:
                raise self._view_conflict(s, dataset_id, view_id, version or 0)
            self._log(s, dataset_id, VIEW_DELETED, view_id, {"id": view_id}, author, utc_now())

    # -- the change log ------------------------------------------------------------

    def last_seq(self, dataset_id: str) -> int:
        """The seq of the dataset's latest change, 0 when it has none."""
        with self._sessions() as s:
            value = s.scalar(select(func.max(ChangeRow.seq)).where(ChangeRow.dataset_id == dataset_id))
            return int(value or 0)

    def changes_since(self, dataset_id: str, since: int, *, upto: int | None = None,
                      limit: int = 500) -> list[Change]:
        """Changes with ``since < seq <= upto`` of one dataset, oldest first, at most ``limit``."""
        with self._sessions() as s:
            q = select(ChangeRow).where(ChangeRow.dataset_id == dataset_id, ChangeRow.seq > since)
            if upto is not None:
                q = q.where(ChangeRow.seq <= upto)
            rows = s.scalars(q.order_by(ChangeRow.seq).limit(limit)).all()
            return [Change.from_row(r) for r in rows]

    def poll(self, cursors: dict[str, int], *, limit: int = 1000) -> Poll:
        """New changes of several datasets and which of them still exist, in one query.

        Parameters
        ----------
        cursors : dict of str to int
            Dataset id to the last seq already seen.
        limit : int
            Most changes to return.
        """
        if not cursors:
            return Poll()
        newer = or_(*[and_(ChangeRow.dataset_id == d, ChangeRow.seq > int(n))
                      for d, n in cursors.items()])
        q = (
            select(DatasetRow.id, ChangeRow)
            .select_from(DatasetRow)
            .outerjoin(ChangeRow, and_(ChangeRow.dataset_id == DatasetRow.id, newer))
            .where(DatasetRow.id.in_(list(cursors)))
            .order_by(ChangeRow.seq)
            .limit(limit)
        )
        out = Poll()
        with self._sessions() as s:
            rows = s.execute(q).all()
        for dataset_id, change in rows:
            out.present.add(dataset_id)
            if change is not None:
                out.changes.append(Change.from_row(change))
        out.complete = len(rows) < limit
        out.changes.sort(key=lambda c: c.seq)
        return out
