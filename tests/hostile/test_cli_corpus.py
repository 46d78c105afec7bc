"""Every file of the hostile corpus through ``isohypse build``.

A bad file: exit code 2, one line ``isohypse: error: NAME: reason`` with
the case's words, within seconds, the process's peak memory far below what
the file claims, and no output or temporary folder left. A good file: exit
0 and a tileset.
"""

from __future__ import annotations

from pathlib import Path

# Imported before any case forks, so each child pays only for its own work.
import netCDF4  # noqa: F401
import pytest
import scipy.spatial  # noqa: F401
import tifffile  # noqa: F401
import trimesh  # noqa: F401
from pxr import Usd  # noqa: F401

import isohypse.build  # noqa: F401
import isohypse.cli  # noqa: F401

from .make_corpus import FILE_CASES, PEAK_MIB, FileCase, write_corpus
from .support import Outcome, one_line, record, run_forked, scratch_left

TIME_LIMIT_S = 10.0
#: A file that builds pays a fresh process's kernel compilation too.
BUILD_LIMIT_S = 40.0
CLI_CASES = [c for c in FILE_CASES if not c.api_only]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return write_corpus(tmp_path_factory.mktemp("corpus"))


@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", CLI_CASES, ids=[c.name for c in CLI_CASES])
def test_cli_build(case: FileCase, corpus: dict[str, Path]) -> None:
    src = corpus[case.name]
    folder = src.parent
    out = folder / "out"
    before = sorted(p.name for p in folder.iterdir())
    limit = BUILD_LIMIT_S if case.ok or case.either else TIME_LIMIT_S
    code, err, seconds, peak = run_forked(
        ["build", str(src), "-o", str(out), "--workers", "1"], timeout=limit)
    left = scratch_left(folder)
    record(Outcome(case.name, "cli", code, err.strip().splitlines()[-1] if err.strip() else "",
                   round(seconds, 3), round(peak, 1), left), issue=case.issue, owner=case.owner)
    assert seconds < limit, f"{case.name}: {seconds:.1f} s"
    assert peak < PEAK_MIB, f"{case.name}: peak {peak:.0f} MiB beyond the process's own"
    assert not left, f"{case.name}: left {left}"
    if case.ok or (case.either and code == 0):
        assert code == 0, f"{case.name}: exit {code}: {err[-1500:]}"
        assert (out / "tileset.json").is_file()
        return
    line = one_line(err)
    assert code == 2, f"{case.name}: exit {code}: {err[-1500:]}"
    assert line.startswith(f"isohypse: error: {src.name}:"), line
    assert case.match in line.lower(), line
    assert len(line) < 300, line
    assert str(folder) not in line.split(":", 2)[-1], "a server path in the message"
    assert sorted(p.name for p in folder.iterdir()) == before, "output written for a bad file"
