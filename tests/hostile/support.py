"""Running corpus cases and recording what each did, for the tests and RELIABILITY.md.

:func:`run_forked` runs ``isohypse`` in a child forked from the test
process (its libraries already imported, so a case costs its own work
only) under an address-space limit, and measures the child's peak resident
memory with ``wait4``. :func:`record` appends one JSON line per case to the
file named by ``ISOHYPSE_RELIABILITY_OUT`` (``scripts/reliability.py`` sets
it) so the figures in RELIABILITY.md are the ones the tests measured.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: Address space a forked case may add to the test process: a case that
#: would take the machine fails with MemoryError here instead.
FORK_AS_HEADROOM = 2 << 30


@dataclass
class Outcome:
    """What one case did: exit code or HTTP status, the message, time and memory."""

    case: str
    path: str  # "cli" or "api" or "serve"
    code: int
    message: str
    seconds: float
    peak_mib: float | None = None
    left_behind: list[str] | None = None


def vm_kib(field: str, pid: int | str = "self") -> int:
    """A ``/proc/PID/status`` figure in KiB (VmRSS, VmHWM, VmSize), 0 when gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def run_forked(argv: list[str], timeout: float = 30.0,
               merge_stdout: bool = False) -> tuple[int, str, float, float]:
    """``isohypse ARGV`` in a forked child: (exit code, stderr, seconds, peak MiB added).

    ``merge_stdout`` sends standard output to the same pipe (else to /dev/null).

    The peak is the child's maximum resident size less the resident size it
    was forked with (what the test process already held).
    """
    err_r, err_w = os.pipe()
    base_kib = vm_kib("VmRSS")
    limit = vm_kib("VmSize") * 1024 + FORK_AS_HEADROOM
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 70
        try:
            os.close(err_r)
            os.dup2(err_w, 2)
            os.dup2(err_w if merge_stdout else os.open(os.devnull, os.O_WRONLY), 1)
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            sys.stderr = os.fdopen(2, "w", buffering=1)
            sys.stdout = os.fdopen(1, "w", buffering=1)
            from isohypse.cli import main

            try:
                main(argv)
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
        except BaseException as exc:  # noqa: BLE001 - reported as the child's stderr
            os.write(2, f"uncaught {type(exc).__name__}: {exc}\n".encode())
            code = 70
        finally:
            os._exit(code)
    os.close(err_w)
    os.set_blocking(err_r, False)
    chunks: list[bytes] = []
    deadline = t0 + timeout
    status, usage = 0, None
    while True:
        try:
            while block := os.read(err_r, 65536):
                chunks.append(block)
        except BlockingIOError:
            pass
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            _, status, usage = os.wait4(pid, 0)
            chunks.append(b"killed: past the test's time limit\n")
            break
        time.sleep(0.01)
    seconds = time.monotonic() - t0
    try:
        while block := os.read(err_r, 65536):
            chunks.append(block)
    except BlockingIOError:
        pass
    os.close(err_r)
    code = os.waitstatus_to_exitcode(status)
    peak = max(0.0, (usage.ru_maxrss - base_kib) / 1024) if usage else 0.0
    return code, b"".join(chunks).decode(errors="replace"), seconds, peak


def scratch_left(folder: Path) -> list[str]:
    """Names under ``folder`` that a failed run must not leave (temporaries, partial output)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if ".tmp-" in p.name or p.name.startswith(".partial") or "tmp-" in p.name)


def record(outcome: Outcome, **extra: Any) -> None:
    """Append the outcome to ``$ISOHYPSE_RELIABILITY_OUT`` (JSON lines), when it is set."""
    out = os.environ.get("ISOHYPSE_RELIABILITY_OUT")
    if out:
        test = os.environ.get("PYTEST_CURRENT_TEST", "").split("::")[-1].rsplit(" (", 1)[0]
        with open(out, "a", encoding="utf-8") as fh:
            fh.write(json.dumps({**asdict(outcome), **extra, "test": test}) + "\n")


def one_line(text: str) -> str:
    """The text's only line; fails the test on more (a traceback, a second message)."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line, got {len(lines)}:\n{text[-2000:]}"
    assert "Traceback" not in text
    return lines[0]
