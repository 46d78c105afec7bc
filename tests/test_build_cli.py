"""``isohypse build``: exit codes, summary, no output left behind on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import terrain_module
from isohypse.build import build
from isohypse.errors import InputError
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions

REPO = Path(__file__).resolve().parents[1]


def write_terrain_ply(path: Path, triangles: int) -> None:
    mod = terrain_module()
    pts, faces = mod.build(triangles, 2000.0, -5.0, 3.0, (780000.0, 3260000.0), 0.35, 3.2, 5)
    mod.write_ply(str(path), pts, faces)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "isohypse", "build", *args],
        capture_output=True, text=True, timeout=120, check=False, cwd=REPO,
    )


def test_cli_builds_and_prints_summary(tmp_path: Path) -> None:
    src = tmp_path / "t.ply"
    write_terrain_ply(src, 3000)
    out = tmp_path / "out"
    res = run_cli(str(src), "-o", str(out), "--sea-level", "0.5", "--workers", "2")
    assert res.returncode == 0, res.stderr
    for word in ("vertices", "triangles", "levels", "tiles", "bytes on disk",
                 "bytes/leaf triangle", "max leaf error", "seconds"):
        assert word in res.stdout
    assert "\r" not in res.stderr, "no progress bar when stderr is not a terminal"
    doc = json.loads((out / "tileset.json").read_text())
    assert doc["asset"]["extras"]["isohypse"]["seaLevel"] == 0.5
    assert (out / "tiles" / "0" / "0_0.glb").is_file()


def test_cli_bad_input_exits_2_with_one_line(tmp_path: Path) -> None:
    src = tmp_path / "bad.ply"
    src.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n")
    out = tmp_path / "out"
    res = run_cli(str(src), "-o", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("isohypse: error:"), res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [src]


def test_failed_build_keeps_previous_output(tmp_path: Path) -> None:
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]])
    good = Surface(v, np.array([[0, 1, 2], [1, 3, 2]]))
    out = tmp_path / "ts"
    build(good, out)
    before = (out / "tileset.json").read_bytes()
    bad = Surface(v.copy(), np.array([[0, 1, 2], [1, 3, 2]]))
    bad.vertices[3, 2] = np.nan
    with pytest.raises(InputError):
        build(bad, out)
    assert (out / "tileset.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ts"]


def test_rebuild_replaces_output_and_workers_agree(tmp_path: Path) -> None:
    src = tmp_path / "t.ply"
    write_terrain_ply(src, 6000)
    a, b = tmp_path / "a", tmp_path / "b"
    opts = TilingOptions(tile_triangles=500)
    build(src, a, options=opts, workers=1)
    (a / "stale.txt").write_text("old")
    build(src, a, options=opts, workers=1)
    assert not (a / "stale.txt").exists()
    build(src, b, options=opts, workers=2)
    fa = sorted(p.relative_to(a) for p in a.rglob("*.glb"))
    assert fa == sorted(p.relative_to(b) for p in b.rglob("*.glb")) and len(fa) > 5
    differ = [str(p) for p in fa if (a / p).read_bytes() != (b / p).read_bytes()]
    assert not differ, f"workers=1 and workers=2 wrote different tiles: {differ}"


def test_degenerate_only_surface_is_input_error(tmp_path: Path) -> None:
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    with pytest.raises(InputError):
        build(Surface(v, np.array([[0, 0, 1], [2, 2, 2]])), tmp_path / "x")
    assert list(tmp_path.iterdir()) == []
