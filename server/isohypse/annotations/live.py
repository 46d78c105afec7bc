"""Live changes: one poller per app reads the change log and fans it out to every open stream.

However many viewers watch a dataset, the :class:`ChangeHub` reads the
``changes`` table once per tick (about 0.2 s, and at once after a write of
this process) for all watched datasets together, and puts each new change,
already formatted as a server-sent event, on every subscriber's queue.
Queues are bounded: a viewer that stops reading is dropped (its stream
ends) rather than holding up the others, and its browser reconnects with
``Last-Event-ID`` and catches up from the table.

Writes of other processes sharing the database (another server) are seen at
the next tick, since the table, not this process, is the source of truth.

A stream opened with a key is ended when that key is revoked or expires:
every ``recheck_s`` the hub asks, in one query for all streams, which of
their keys are still active (a reconnect then gets 404, as every request of
a revoked key does).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from ..store.annotations import DATASET_DELETED, AnnotationRepository, Change

log = logging.getLogger("isohypse.annotations")

#: Queue items besides ``(seq, event text)``.
_DELETED = "deleted"
_CLOSED = "closed"

#: ``active_shares(key hashes) -> ids of the shares among them still active``.
ActiveShares = Callable[[list[str]], set[str]]


def sse(event: str, data: dict[str, Any], event_id: int | None = None) -> str:
    """One server-sent event (JSON data on one line: json.dumps escapes newlines)."""
    head = f"id: {event_id}\n" if event_id is not None else ""
    body = json.dumps(data, separators=(",", ":"), ensure_ascii=False)
    return f"{head}event: {event}\ndata: {body}\n\n"


def change_event(change: Change) -> str:
    return sse("change", change.to_dict(), change.seq)


@dataclass(eq=False)
class _Subscriber:
    queue: asyncio.Queue[tuple[int, str] | str]
    dropped: bool = False
    share_id: str | None = None  # the key it streams with; None: operator or public dataset
    key_hashes: tuple[str, ...] = ()


@dataclass(eq=False)
class _Channel:
    last: int
    subs: set[_Subscriber] = field(default_factory=set)


class ChangeHub:
    """The change streams of one app.

    Create it inside the app's event loop; :meth:`close` at shutdown.

    Parameters
    ----------
    repo : AnnotationRepository
        Source of changes; the hub listens to its writes to poll at once.
    poll_s : float
        Longest wait between two reads of the table while anyone listens.
    queue_size : int
        Events a subscriber may fall behind before it is dropped.
    keepalive_s : float
        Idle time after which a stream sends a comment (proxies close silent streams).
    batch : int
        Most changes read per query.
    active_shares : callable, optional
        Which keys are still active (see :data:`ActiveShares`); streams of
        keys not among them end. None: streams are never rechecked.
    recheck_s : float
        How often keys of open streams are rechecked.
    """

    def __init__(self, repo: AnnotationRepository, *, poll_s: float = 0.2, queue_size: int = 512,
                 keepalive_s: float = 15.0, batch: int = 1000,
                 active_shares: ActiveShares | None = None, recheck_s: float = 2.0) -> None:
        self.repo = repo
        self.active_shares = active_shares
        self.recheck_s = recheck_s
        self._checked = time.monotonic()
        self.poll_s = poll_s
        self.queue_size = queue_size
        self.keepalive_s = keepalive_s
        self.batch = batch
        self.polls = 0
        self.dropped = 0
        self._started = time.monotonic()
        self._loop = asyncio.get_running_loop()
        self._wake = asyncio.Event()
        self._channels: dict[str, _Channel] = {}
        self._task: asyncio.Task[None] | None = None
        self._closed = False
        repo.add_listener(self._on_write)

    # -- the poller ------------------------------------------------------------

    def _on_write(self, dataset_id: str) -> None:
        # Called in the writing thread; a closed loop (shutdown) just means no wake-up.
        if dataset_id in self._channels:
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._wake.set)

    async def _run(self) -> None:
        while not self._closed:
            if not self._channels:
                await self._wake.wait()
                self._wake.clear()
                continue
            self._wake.clear()
            cursors = {d: ch.last for d, ch in self._channels.items()}
            try:
                poll = await asyncio.to_thread(self.repo.poll, cursors, limit=self.batch)
            except Exception:  # the database is away for a moment: keep the streams open
                log.exception("could not read the change log")
                await asyncio.sleep(1.0)
                continue
            self.polls += 1
            for change in poll.changes:
                ch = self._channels.get(change.dataset_id)
                if ch is not None and change.seq > ch.last:
                    ch.last = change.seq
                    self._fan_out(ch, (change.seq, change_event(change)))
            if not poll.complete:
                continue  # more waiting: read on at once
            for dataset_id in cursors:
                if dataset_id not in poll.present:
                    gone = self._channels.pop(dataset_id, None)
                    if gone is not None:
                        self._fan_out(gone, _DELETED)
            if self.active_shares is not None and time.monotonic() - self._checked >= self.recheck_s:
                await self._recheck_keys(self.active_shares)
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(self.poll_s):
                    await self._wake.wait()

    async def _recheck_keys(self, active_shares: ActiveShares) -> None:
        self._checked = time.monotonic()
        keyed = [(ch, sub) for ch in self._channels.values() for sub in ch.subs
                 if sub.share_id is not None]
        if not keyed:
            return
        hashes = sorted({h for _, sub in keyed for h in sub.key_hashes})
        try:
            active = await asyncio.to_thread(active_shares, hashes)
        except Exception:  # keep streaming; the next recheck tries again
            log.exception("could not recheck the keys of open streams")
            return
        for ch, sub in keyed:
            if sub.share_id not in active:
                ch.subs.discard(sub)
                sub.dropped = True
                with contextlib.suppress(asyncio.QueueFull):
                    sub.queue.put_nowait(_CLOSED)

    def _fan_out(self, ch: _Channel, item: tuple[int, str] | str) -> None:
        for sub in list(ch.subs):
            try:
                sub.queue.put_nowait(item)
            except asyncio.QueueFull:
                # Too slow: end its stream; the reconnect catches up from the table.
                sub.dropped = True
                ch.subs.discard(sub)
                self.dropped += 1

    async def _channel(self, dataset_id: str) -> _Channel:
        ch = self._channels.get(dataset_id)
        if ch is None:
            last = await asyncio.to_thread(self.repo.last_seq, dataset_id)
            ch = self._channels.get(dataset_id)  # another stream may have opened it meanwhile
            if ch is None:
                ch = self._channels[dataset_id] = _Channel(last=last)
        if self._task is None:
            self._task = asyncio.create_task(self._run(), name="isohypse-change-hub")
        self._wake.set()
        return ch

    # -- streams ------------------------------------------------------------------

    async def stream(self, dataset_id: str, since: int | None = None, *,
                     share_id: str | None = None,
                     key_hashes: tuple[str, ...] = ()) -> AsyncIterator[str]:
        """The ``text/event-stream`` of one viewer.

        ``retry``, then ``hello`` with the current seq, then every change
        after ``since`` (the current end when None) in seq order, keepalive
        comments while idle; ends after ``dataset.deleted``, when the viewer
        falls too far behind, when its key ``share_id`` (one of
        ``key_hashes``) is no longer active, or at shutdown.
        """
        if self._closed:
            return
        ch = await self._channel(dataset_id)
        sub = _Subscriber(queue=asyncio.Queue(self.queue_size), share_id=share_id,
                          key_hashes=tuple(key_hashes))
        # Subscribe before reading the backlog: every change past ``current``
        # reaches the queue, every one up to it comes from the table.
        ch.subs.add(sub)
        try:
            current = ch.last
            sent = current if since is None else min(max(since, 0), current)
            yield "retry: 2000\n\n"
            yield sse("hello", {"seq": current})
            while sent < current:
                backlog = await asyncio.to_thread(
                    self.repo.changes_since, dataset_id, sent, upto=current, limit=500)
                if not backlog:
                    break
                for change in backlog:
                    yield change_event(change)
                    sent = change.seq
            while True:
                if sub.dropped and sub.queue.empty():
                    return
                try:
                    async with asyncio.timeout(self.keepalive_s):
                        item = await sub.queue.get()
                except TimeoutError:
                    yield ": keepalive\n\n"
                    continue
                if item == _CLOSED:
                    return  # shutdown, or the key was revoked
                if item == _DELETED:
                    yield sse("change", {
                        "seq": sent, "kind": DATASET_DELETED, "id": dataset_id,
                        "data": {"id": dataset_id}, "author": "",
                        "at": datetime.now(UTC).isoformat()})
                    return
                assert isinstance(item, tuple)
                seq, text = item
                if seq > sent:
                    yield text
                    sent = seq
        finally:
            ch.subs.discard(sub)
            if not ch.subs and self._channels.get(dataset_id) is ch:
                del self._channels[dataset_id]

    def stats(self) -> dict[str, Any]:
        """Polls so far, their rate, open streams and dropped subscribers."""
        elapsed = max(time.monotonic() - self._started, 1e-9)
        return {"polls": self.polls, "polls_per_s": self.polls / elapsed,
                "streams": sum(len(c.subs) for c in self._channels.values()),
                "datasets": len(self._channels), "dropped": self.dropped}

    async def close(self) -> None:
        """Stop polling and end every stream."""
        self._closed = True
        self.repo.remove_listener(self._on_write)
        for ch in self._channels.values():
            self._fan_out(ch, _CLOSED)
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        log.info("change hub: %s", json.dumps(self.stats()))
