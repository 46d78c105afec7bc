"""A small pool of render workers, one OpenGL context per worker thread.

An OpenGL context is current in one thread at a time, so each worker thread
creates its own (through ``factory``, called *in* that thread) and is the only
thread that ever touches it. Requests are queued; each carries its own
:class:`concurrent.futures.Future`, so a result can only reach the request
that asked for it. A failed render fails its own future only; a worker whose
context breaks builds a new one before the next job.

Threads rather than processes: decoded tiles are shared by all workers (one
copy in memory, warm for every worker), llvmpipe spreads each draw over its
own threads anyway, and moderngl, numpy, zlib and llvmpipe release the GIL in
the long calls.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, Generic, Protocol, TypeVar

from ..errors import IsohypseError, Unavailable

log = logging.getLogger(__name__)

J = TypeVar("J", contravariant=True)
R = TypeVar("R", covariant=True)
JJ = TypeVar("JJ")
RR = TypeVar("RR")


class Worker(Protocol[J, R]):
    def run(self, job: J) -> R: ...

    def close(self) -> None: ...


_STOP = object()
#: Seconds a refused render is told to wait: about one small render per worker.
RETRY_AFTER_S = 2


class RenderPool(Generic[JJ, RR]):
    """Queue of jobs served by ``workers`` threads, each with its own worker object.

    Parameters
    ----------
    factory : callable
        Makes one worker (e.g. a GL context and its programs); called in the
        worker's thread, again after a worker failed with a non-request error.
    workers : int
        Number of threads (and GL contexts).
    max_queue : int
        Jobs waiting beyond this are refused with :class:`~isohypse.errors.Unavailable`
        (503 with ``Retry-After``: the request is fine, the server is busy).
    """

    def __init__(
        self, factory: Callable[[], Worker[JJ, RR]], workers: int = 2, max_queue: int = 64
    ) -> None:
        if workers < 1:
            raise ValueError("a pool needs at least one worker")
        self._factory = factory
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=max_queue)
        self._closed = False
        self._lock = threading.Lock()
        self._threads = [
            threading.Thread(target=self._loop, name=f"isohypse-render-{i}", daemon=True)
            for i in range(workers)
        ]
        self._ready = threading.Barrier(workers + 1)
        for t in self._threads:
            t.start()
        self._ready.wait()

    @property
    def size(self) -> int:
        return len(self._threads)

    def submit(self, job: JJ) -> Future[RR]:
        """Queue ``job``; the future resolves to the worker's result or its exception."""
        fut: Future[RR] = Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("render pool is closed")
            try:
                self._queue.put_nowait((job, fut))
            except queue.Full:
                raise Unavailable("too many renders queued; try again shortly",
                                  retry_after=RETRY_AFTER_S) from None
        return fut

    def run(self, job: JJ, timeout: float | None = None) -> RR:
        """Submit and wait."""
        return self.submit(job).result(timeout)

    def close(self) -> None:
        """Finish queued jobs, then stop the threads and release their contexts."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        for _ in self._threads:
            self._queue.put(_STOP)
        for t in self._threads:
            t.join()

    def __enter__(self) -> RenderPool[JJ, RR]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _loop(self) -> None:
        worker: Worker[JJ, RR] | None = None
        startup_error: BaseException | None = None
        try:
            worker = self._factory()
        except IsohypseError as exc:  # a known cause (no EGL): one line says it all
            startup_error = exc
            log.error("render worker failed to start: %s", exc)
        except BaseException as exc:  # reported to each job rather than lost
            startup_error = exc
            log.exception("render worker failed to start")
        self._ready.wait()
        while True:
            item = self._queue.get()
            if item is _STOP:
                break
            job, fut = item
            if not fut.set_running_or_notify_cancel():
                continue
            if worker is None:
                try:
                    worker = self._factory()
                except BaseException as exc:
                    fut.set_exception(startup_error or exc)
                    continue
            try:
                result = worker.run(job)
            except IsohypseError as exc:  # the request's fault: the worker is fine
                fut.set_exception(exc)
            except BaseException as exc:
                fut.set_exception(exc)
                log.exception("render failed; rebuilding the worker")
                try:
                    worker.close()
                except Exception:
                    log.exception("closing a failed render worker")
                worker = None
            else:
                fut.set_result(result)
        if worker is not None:
            worker.close()
