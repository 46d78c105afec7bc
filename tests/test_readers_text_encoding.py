"""Text formats that are not UTF-8: trimesh guesses their encoding with
``charset_normalizer``, a declared dependency (issue 10: a Latin-1 OBJ used to
fail with "No module named 'charset_normalizer'")."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from isohypse.readers import read

# A group name and a comment in Latin-1 (0xE9 = é, 0xE8 = è): invalid UTF-8.
LATIN1_OBJ = (b"o caf\xe9\n# \xe9l\xe9vation en m\xe8tres\n"
              b"v 0 0 0\nv 10 0 1\nv 0 10 2\nv 10 10 3\nf 1 2 3\nf 2 4 3\n")


def test_charset_normalizer_is_installed() -> None:
    import charset_normalizer

    assert charset_normalizer.detect("élévation".encode("latin-1"))["encoding"]


def test_a_latin1_obj_reads(tmp_path: Path) -> None:
    path = tmp_path / "latin1.obj"
    path.write_bytes(LATIN1_OBJ)
    with np.testing.assert_raises(UnicodeDecodeError):
        LATIN1_OBJ.decode("utf-8")
    surface = read(path)
    assert surface.vertices.shape == (4, 3) and surface.faces.shape == (2, 3)
    assert sorted(surface.vertices[:, 2].tolist()) == [0, 1, 2, 3]


def test_cli_builds_a_latin1_obj(tmp_path: Path) -> None:
    path = tmp_path / "latin1.obj"
    path.write_bytes(LATIN1_OBJ)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "isohypse", "build", str(path), "-o", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert time.monotonic() - t0 < 300
    assert (tmp_path / "out" / "tileset.json").is_file()
    assert "charset_normalizer" not in r.stderr
