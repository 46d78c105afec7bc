"""What one job may take: its cost estimated before reading, its budget enforced by the OS.

Two halves:

* :class:`Estimate` and :func:`refuse_over`: a reader's ``estimate_*``
  function looks at a header only (grid dimensions, element counts, npz
  member sizes) and says how many nodes and triangles the build would make;
  :data:`BYTES_PER_NODE` (measured by ``bench/bench_jobres.py``) turns that
  into bytes, and an input over the budget is refused before a value is
  decoded, with the reason.
* :func:`job_limits`: the worker process's soft ``RLIMIT_AS`` (the address
  space it may add during the job) and ``RLIMIT_CPU`` (CPU seconds the job
  may use), set by the worker for each job and lifted after it, so the
  kernel stops a job that goes past them whatever the estimate said.
"""

from __future__ import annotations

import contextlib
import math
import os
import resource
from collections.abc import Iterator
from dataclasses import dataclass

from .errors import LimitExceeded

#: Peak bytes a build takes per node of a grid-like surface (two triangles
#: per node), reader included, over a worker that has built before: measured
#: by ``bench/bench_jobres.py --cases nodes`` (113 for a 1000 x 1000 GeoTIFF,
#: 122 for 2000 x 2000; int32 faces, the leaf shading as per-vertex sums;
#: 148 and 142 when the grid has a CRS and is georeferenced, ``--crs 32615``),
#: with some 15 % to spare.
BYTES_PER_NODE = 170


def human_bytes(n: float) -> str:
    """``9.3 GiB``, ``640 MiB``: binary units, as the MiB settings count."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            value = n / size
            return f"{value:.1f} {unit}" if value < 10 else f"{value:.0f} {unit}"
    return f"{int(n)} B"


@dataclass(frozen=True)
class Estimate:
    """What a build of one input would make, from its header alone.

    Attributes
    ----------
    what : str
        The input in a person's words: ``"4999 x 4999 grid"``,
        ``"mesh of 3,000,000 vertices and 6,000,000 triangles"``.
    vertices, triangles : int
        Nodes and triangles the reader would return (upper bounds).
    extra_bytes : int
        Memory the reader needs besides (arrays it decodes and drops).
    """

    what: str
    vertices: int
    triangles: int
    extra_bytes: int = 0

    @property
    def bytes(self) -> int:
        """Estimated peak bytes of reading and building."""
        # A surface has about two triangles per node; a mesh with more
        # vertices than that costs at least its vertices' share.
        nodes = max(self.vertices, math.ceil(self.triangles / 2))
        return nodes * BYTES_PER_NODE + self.extra_bytes


def grid_estimate(rows: int, cols: int, extra_bytes: int = 0) -> Estimate:
    """Estimate of a ``rows x cols`` grid (two triangles per cell)."""
    return Estimate(f"{cols} x {rows} grid", rows * cols, 2 * max(0, rows - 1) * max(0, cols - 1),
                    extra_bytes)  # fmt: skip


def mesh_estimate(vertices: int, triangles: int, extra_bytes: int = 0) -> Estimate:
    """Estimate of a mesh of ``vertices`` and ``triangles`` (header counts)."""
    return Estimate(f"mesh of {vertices:,} vertices and {triangles:,} triangles", vertices,
                    triangles, extra_bytes)  # fmt: skip


def refuse_over(estimate: Estimate | None, limit_bytes: int | None, *, setting: str = "") -> None:
    """Raise when the estimated cost is over the budget.

    Parameters
    ----------
    estimate : Estimate or None
        None (a format whose cost cannot be told from a header) passes.
    limit_bytes : int or None
        The job memory budget; None is no budget.
    setting : str
        Named in the message so an operator knows what to raise.

    Raises
    ------
    LimitExceeded
        ``"4999 x 4999 grid needs about 3.3 GiB to build, the limit is 2.0 GiB"``.
    """
    if estimate is None or limit_bytes is None or estimate.bytes <= limit_bytes:
        return
    where = f" ({setting})" if setting else ""
    raise LimitExceeded(
        f"{estimate.what} needs about {human_bytes(estimate.bytes)} to build, "
        f"the limit is {human_bytes(limit_bytes)}{where}"
    )


def address_space() -> int:
    """Bytes of virtual address space this process has mapped now (Linux ``VmSize``)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as fh:
            pages = int(fh.read().split()[0])
        return pages * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def cpu_seconds() -> float:
    """CPU seconds (user + system) this process has used so far."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


@contextlib.contextmanager
def job_limits(memory_bytes: int | None, cpu_s: int | None) -> Iterator[None]:
    """Soft ``RLIMIT_AS`` and ``RLIMIT_CPU`` for one job in this process, lifted after it.

    The memory budget is on top of the address space already mapped (the
    interpreter, the pipeline, numba's kernels, thread stacks: a warmed
    worker maps about 1-2 GB it never touches), so the budget is what the
    job itself may allocate. Past it an allocation fails (``MemoryError``
    in Python, or the process dies in C code); past the CPU budget the
    kernel sends ``SIGXCPU``, which ends the process. Only the soft limits
    are set, so the next job of the same worker can have its own.

    Parameters
    ----------
    memory_bytes, cpu_s : int or None
        None leaves that limit as it was.
    """
    old_as = resource.getrlimit(resource.RLIMIT_AS)
    old_cpu = resource.getrlimit(resource.RLIMIT_CPU)
    try:
        if memory_bytes is not None:
            soft = address_space() + memory_bytes
            if old_as[1] != resource.RLIM_INFINITY:
                soft = min(soft, old_as[1])
            resource.setrlimit(resource.RLIMIT_AS, (soft, old_as[1]))
        if cpu_s is not None:
            soft = math.ceil(cpu_seconds()) + cpu_s
            if old_cpu[1] != resource.RLIM_INFINITY:
                soft = min(soft, old_cpu[1])
            resource.setrlimit(resource.RLIMIT_CPU, (soft, old_cpu[1]))
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, old_as)
        resource.setrlimit(resource.RLIMIT_CPU, old_cpu)
