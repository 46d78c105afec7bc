"""A short atheris run over every reader (the longer one is in fuzz_readers.py's docstring)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
#: Inputs tried in the test command (a few seconds): a count, not a time, so that
#: with the fixed seed every run tries the same inputs, on any machine.
FUZZ_RUNS = 3000
#: Seconds at most, should a slow machine not get through them.
FUZZ_S = 100


@pytest.mark.timeout(180)
def test_readers_survive_fuzzing(tmp_path: Path) -> None:
    seeds = tmp_path / "seeds"
    proc = subprocess.run(
        # A fixed seed and count: the test command's short run is the same every
        # time; the long documented run explores (see fuzz_readers.py).
        [sys.executable, str(HERE / "fuzz_readers.py"), f"-runs={FUZZ_RUNS}",
         f"-max_total_time={FUZZ_S}", "-seed=1",
         "-timeout=10", "-rss_limit_mb=2048", f"-artifact_prefix={tmp_path}/", str(seeds)],
        capture_output=True, text=True, timeout=150,
        env={**os.environ, "ISOHYPSE_FUZZ_SEEDS": str(seeds)})
    crashes = sorted(p.name for p in tmp_path.glob("crash-*")) + sorted(
        p.name for p in tmp_path.glob("timeout-*")) + sorted(p.name for p in tmp_path.glob("oom-*"))
    assert proc.returncode == 0 and not crashes, (
        f"exit {proc.returncode}, {crashes}:\n{proc.stderr[-4000:]}")
    assert "Done" in proc.stderr, proc.stderr[-2000:]
