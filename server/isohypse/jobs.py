"""Conversion jobs: queued in the database, built in worker processes.

The event loop never converts. :class:`JobRunner` keeps ``settings.workers``
worker processes ready (spawned, so they share no threads or sockets with the
server, and warmed by importing the pipeline and loading its compiled
kernels while idle); a worker runs job after job while they stay small, and
is replaced by a fresh one after a job that grew it (memory a build leaves
with the allocator goes with the process). The database is
the queue: the runner claims the oldest ``queued`` dataset and sends its
``(id, attempt)`` down a pipe to an idle worker. The worker opens its own
database connection, calls :func:`isohypse.build.build`, writes progress into
the dataset row as it goes and the result (``ready`` with the summary, or
``failed`` with the reason) at the end. Progress in the database is what the
API and its event stream read, so they work the same with several servers.

Budgets: each job runs under the worker's soft ``RLIMIT_AS`` (its
``job_memory_mb`` on top of the idle worker) and ``RLIMIT_CPU``
(``job_timeout_s``), set by the worker around the job
(:func:`isohypse.limits.job_limits`); the runner also stops a job after twice
its CPU budget and a minute in wall-clock time. An input whose cost its header tells
(:func:`isohypse.readers.estimate`) is failed before it is read when over
the budget. A job past a limit fails with that limit in its reason.

Crashes and restarts:

* a worker that dies (out of memory, killed) fails its job with the reason
  and is replaced;
* workers die with the server (``PR_SET_PDEATHSIG`` plus a parent check in
  the progress callback), so no orphan keeps writing;
* at start, datasets left ``building`` by a server that died are queued
  again, or failed once they were interrupted :data:`MAX_ATTEMPTS` times;
* ``build()`` publishes atomically and tiles are served only for ``ready``
  datasets, so a half-built tileset is never served.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import logging
import math
import multiprocessing
import os
import signal
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from .errors import IsohypseError
from .limits import human_bytes, job_limits, refuse_over
from .settings import Settings
from .store import Stores, open_stores
from .store.datasets import is_disk_full

log = logging.getLogger("isohypse.jobs")

#: A job interrupted this many times (server killed during its build) fails.
MAX_ATTEMPTS = 2
#: Seconds between database polls of the dispatcher when nothing woke it.
POLL_S = 2.0
#: Progress is written at most this often (seconds) unless the stage changes.
PROGRESS_EVERY_S = 0.2
#: A worker whose peak resident memory grew by more than this during its
#: jobs is replaced after the job; smaller jobs (and quick failures) reuse it.
RECYCLE_GROWTH_BYTES = 256 << 20
#: A worker serves at most this many jobs.
RECYCLE_JOBS = 200


def memory_reason(settings: Settings) -> str:
    """The failure reason of a job that ran out of memory under its budget."""
    return (f"out of memory: the build needs more than the job memory limit of "
            f"{human_bytes(settings.job_memory_bytes)} (ISOHYPSE_JOB_MEMORY_MB)")


def death_reason(settings: Settings, code: int | None) -> str:
    """The failure reason of a job whose worker process died with ``code``."""
    if code == -signal.SIGXCPU:
        return (f"stopped: the build used more than the job time limit of "
                f"{settings.job_timeout_s} s of CPU (ISOHYPSE_JOB_TIMEOUT_S)")
    # Past RLIMIT_AS, C code that cannot allocate aborts or faults.
    return (f"the worker process died while building (exit code {code}), most likely past "
            f"the job memory limit of {human_bytes(settings.job_memory_bytes)} "
            "(ISOHYPSE_JOB_MEMORY_MB)")


#: The failure reason of a build that ran out of disk space.
DISK_FULL_REASON = ("the server's disk is full: the build needs more space than is free; "
                    "delete datasets, then upload again")


class _Cancelled(Exception):
    """The job's attempt is no longer current (dataset deleted or re-run)."""


# --------------------------------------------------------------------------
# Worker process side


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when the server goes away."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into plain JSON values."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run_job(settings: Settings, dataset_id: str, attempt: int, parent_pid: int | None = None) -> str:
    """Build one dataset; returns its final status (or ``"cancelled"``).

    Runs in a worker process (or anywhere but the event loop). Every outcome
    is written to the dataset row, conditional on ``attempt`` being current.
    """
    stores = open_stores(settings, pool=False)
    repo, files = stores.datasets, stores.files
    try:
        ds = repo.get(dataset_id)
        if ds is None or ds.attempt != attempt or ds.status != "building":
            return "cancelled"
        last_t, last_stage = 0.0, ""

        def progress(fraction: float, stage: str) -> None:
            nonlocal last_t, last_stage
            if parent_pid is not None and os.getppid() != parent_pid:
                os._exit(1)  # the server died: stop at once, it will re-run the job
            now = time.monotonic()
            if stage == last_stage and now - last_t < PROGRESS_EVERY_S:
                return
            last_t, last_stage = now, stage
            if not repo.report_progress(dataset_id, attempt, fraction, stage):
                raise _Cancelled()

        try:
            from .build import build
            from .readers import estimate

            source = files.source_path(dataset_id, ds.filename)
            out_dir = files.build_dir(dataset_id)
            # Refused before a value is decoded: a header tells the cost.
            try:
                refuse_over(estimate(source), settings.job_memory_bytes,
                            setting="ISOHYPSE_JOB_MEMORY_MB")
            except IsohypseError as exc:
                raise type(exc)(f"{ds.filename}: {exc}") from None
            progress(0.0, "reading")
            summary = build(
                source,
                out_dir,
                sea_level=ds.options.get("sea_level"),
                elevation_up=bool(ds.options.get("elevation_up", False)),
                workers=1,
                progress=progress,
                name=ds.name,
            )
            files.publish(dataset_id, out_dir)
            if repo.mark_ready(dataset_id, attempt, _jsonable(summary.to_dict())):
                return "ready"
            raise _Cancelled()
        except _Cancelled:
            if repo.get(dataset_id) is None:
                files.delete(dataset_id)
            return "cancelled"
        except IsohypseError as exc:
            repo.mark_failed(dataset_id, attempt, str(exc) or type(exc).__name__)
            return "failed"
        except MemoryError:
            repo.mark_failed(dataset_id, attempt, memory_reason(settings))
            return "failed"
        except Exception as exc:  # a bug: keep the traceback in the log, a line in the row
            if is_disk_full(exc):  # not a bug: build() removed its scratch, which freed room to say so
                log.warning("build of %s failed: the disk is full", dataset_id)
                repo.mark_failed(dataset_id, attempt, DISK_FULL_REASON)
                return "failed"
            log.exception("build of %s failed", dataset_id)
            # the exception's text may hold server paths: the log has it, the row only its type
            repo.mark_failed(dataset_id, attempt, f"internal error ({type(exc).__name__}); the server's log has the details")
            return "failed"
    finally:
        stores.close()


def kernel_cache_dir(settings: Settings) -> Path:
    """Where the job workers keep numba's compiled kernels: under the data
    directory, which this service writes, not beside the installed sources."""
    return settings.data_dir / "numba"


def _worker_main(settings: Settings, conn: Connection, parent_pid: int) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the server, which stops us
    if os.getppid() != parent_pid:
        return
    # Read by numba at import; an operator's NUMBA_CACHE_DIR wins.
    os.environ.setdefault("NUMBA_CACHE_DIR", str(kernel_cache_dir(settings)))
    # Import the pipeline and load its kernels while idle, so a job waits for
    # neither (about 1 s of imports and 1-1.5 s of kernel loading per worker,
    # 9 s the first time they compile).
    with contextlib.suppress(Exception):
        from .build import build as _pipeline  # noqa: F401 (isohypse.build is the public function)
        from .tiling import warm_up

        warm_up()
    # usd-core maps large shared objects: loaded under a job's memory limit it
    # can fail to map at all, so load it while no limit applies.
    with contextlib.suppress(Exception):
        from pxr import Usd  # noqa: F401
    idle_peak = _peak_rss()
    for jobs in range(1, RECYCLE_JOBS + 1):
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        _, dataset_id, attempt = msg
        # The kernel holds the job to its budget: past RLIMIT_AS an allocation
        # fails, past RLIMIT_CPU SIGXCPU ends this process (the runner says why).
        with job_limits(settings.job_memory_bytes, settings.job_timeout_s):
            status = run_job(settings, dataset_id, attempt, parent_pid)
        # A job that grew this process leaves memory with the allocator and
        # state in C extensions: the process goes, a fresh warmed one comes.
        # Small jobs (most failures) keep it, so a queue of them waits for
        # no process start.
        retire = _peak_rss() - idle_peak > RECYCLE_GROWTH_BYTES or jobs == RECYCLE_JOBS
        conn.send(("done", dataset_id, attempt, status, retire))
        if retire:
            return


def _peak_rss() -> int:
    """Peak resident bytes of this process so far."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


# --------------------------------------------------------------------------
# Server side


@dataclass
class _Worker:
    process: BaseProcess
    conn: Connection
    job: tuple[str, int] | None = None
    started: float = 0.0
    job_started: float = 0.0
    #: Why the runner killed it (the job's failure reason), if it did.
    stopped_because: str | None = None


class JobRunner:
    """Owns the worker processes and feeds them queued datasets.

    Parameters
    ----------
    settings : Settings
        ``workers`` sets the number of processes; the rest is passed on.
    stores : Stores
        The server's repository and file store.
    """

    def __init__(self, settings: Settings, stores: Stores) -> None:
        self.settings = settings
        self.stores = stores
        self._ctx = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._background: set[asyncio.Task[Any]] = set()

    # -- life cycle ----------------------------------------------------------

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        requeued, failed = await asyncio.to_thread(
            self.stores.datasets.recover_interrupted, MAX_ATTEMPTS
        )
        if requeued or failed:
            log.warning("interrupted builds: %d queued again, %d failed", len(requeued), len(failed))
        for _ in range(self.settings.workers):
            self._spawn()
        self._task = asyncio.create_task(self._dispatch(), name="isohypse-jobs")

    async def stop(self) -> None:
        """Stop dispatching, put running jobs back in the queue, end the workers."""
        self._stopping = True
        self._wake.set()
        if self._task is not None:
            await self._task
        for w in self._workers:
            if w.job is not None:
                await asyncio.to_thread(
                    self.stores.datasets.requeue, w.job[0], w.job[1], count_attempt=False
                )
                w.job = None
        for w in self._workers:
            self._end(w)
        await asyncio.to_thread(self._join_all)
        self._workers.clear()

    def _join_all(self) -> None:
        for w in self._workers:
            w.process.join(5)

    def wake(self) -> None:
        """Look for queued work now (after an upload)."""
        self._wake.set()

    @property
    def running(self) -> dict[str, int]:
        """Dataset id -> worker pid of the builds in progress in this server."""
        return {w.job[0]: w.process.pid or 0 for w in self._workers if w.job is not None}

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (a reused worker keeps its id)."""
        return [w.process.pid or 0 for w in self._workers if w.process.is_alive()]

    async def cancel(self, dataset_id: str) -> bool:
        """Kill the worker building ``dataset_id`` (its row is already gone)."""
        for w in self._workers:
            if w.job is not None and w.job[0] == dataset_id:
                w.job = None
                self._end(w)
                await asyncio.to_thread(w.process.join, 10)
                return True
        return False

    # -- workers -------------------------------------------------------------

    def _spawn(self) -> None:
        assert self._loop is not None
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(
            target=_worker_main,
            args=(self.settings, child, os.getpid()),
            name="isohypse-worker",
            daemon=True,
        )
        proc.start()
        child.close()
        worker = _Worker(process=proc, conn=parent, started=time.monotonic())
        self._workers.append(worker)
        self._loop.add_reader(parent.fileno(), self._on_readable, worker)

    def _end(self, w: _Worker, *, finished: bool = False) -> None:
        if self._loop is not None:
            with contextlib.suppress(Exception):
                self._loop.remove_reader(w.conn.fileno())
        with contextlib.suppress(Exception):
            w.process.kill()
        with contextlib.suppress(Exception):
            w.conn.close()
        if w in self._workers and not self._stopping:
            self._workers.remove(w)
            # A worker that dies right after its start would otherwise be
            # respawned in a tight loop (broken environment): back off.
            delay = 0.0 if finished or time.monotonic() - w.started > 5.0 else 2.0
            assert self._loop is not None
            self._loop.call_later(delay, self._respawn)

    def _respawn(self) -> None:
        if not self._stopping and len(self._workers) < self.settings.workers:
            self._spawn()
            self._wake.set()

    def _on_readable(self, w: _Worker) -> None:
        try:
            msg = w.conn.recv()
        except (EOFError, OSError):
            self._on_death(w)
            return
        if msg and msg[0] == "done":
            w.job = None
            if len(msg) < 5 or msg[4]:
                self._end(w, finished=True)  # the worker exits: a fresh one replaces it
        self._wake.set()

    def _on_death(self, w: _Worker) -> None:
        job = w.job
        w.job = None
        w.process.join(1)
        code = w.process.exitcode
        self._end(w)
        if job is not None and not self._stopping:
            reason = w.stopped_because or death_reason(self.settings, code)
            self._background_call(self.stores.datasets.mark_failed, job[0], job[1], reason)

    def _stop_overdue(self) -> None:
        """Kill a worker whose job ran past twice its CPU budget (and a minute) of wall-clock time.

        RLIMIT_CPU does not count a job that waits (on a disk, a lock); this
        does. The pipe's end then fails the job with the reason.
        """
        wall = 2 * self.settings.job_timeout_s + 60
        now = time.monotonic()
        for w in self._workers:
            if w.job is not None and w.stopped_because is None and now - w.job_started > wall:
                w.stopped_because = (f"stopped: the build took more than {wall} s of wall-clock "
                                     "time (twice the job time limit and a minute, "
                                     "ISOHYPSE_JOB_TIMEOUT_S)")
                log.warning("job %s past %d s: stopping its worker", w.job[0], wall)
                with contextlib.suppress(Exception):
                    w.process.kill()

    def _background_call(self, fn: Any, *args: Any) -> None:
        task = asyncio.ensure_future(asyncio.to_thread(fn, *args))
        self._background.add(task)
        task.add_done_callback(self._background.discard)

    async def _dispatch(self) -> None:
        while not self._stopping:
            self._wake.clear()
            try:
                for w in list(self._workers):
                    if self._stopping or w.job is not None or not w.process.is_alive():
                        continue
                    ds = await asyncio.to_thread(self.stores.datasets.claim_next)
                    if ds is None:
                        break
                    w.job = (ds.id, ds.attempt)
                    w.job_started = time.monotonic()
                    try:
                        w.conn.send(("run", ds.id, ds.attempt))
                    except OSError:
                        self._on_death(w)
                self._stop_overdue()
            except Exception:  # database away for a moment: keep the loop alive
                log.exception("job dispatch failed; retrying")
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), timeout=POLL_S)
