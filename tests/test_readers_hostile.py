"""Malformed and hostile inputs: one-line InputError, fast, bounded memory, nothing written.

Each case writes a small bad file into tmp_path. The reader must refuse it
with a single-line :class:`InputError` (no traceback), within the per-test
timeout, with a peak of traced allocations far below what the header
claims, and without leaving any file behind. External references point at
a FIFO: opening it would block, so the timeout also proves it is never read.
"""

from __future__ import annotations

import json
import os
import tracemalloc
from collections.abc import Callable
from pathlib import Path

# The readers' libraries are imported at collection, outside the traced and
# timed part: importing them is not the reader's memory or time.
import netCDF4  # noqa: F401
import numpy as np
import pytest
import scipy.spatial  # noqa: F401
import tifffile  # noqa: F401
import trimesh  # noqa: F401
from pxr import Usd  # noqa: F401

from hostile.writers import (
    GOOD_F,
    GOOD_V,
    HUGE,
    NODES,
    TRI,
    fort14,
    glb,
    gltf_doc,
    nc_all_fill,
    nc_truncated,
    npy_huge,
    ply,
    ply_header,
    stl,
    tiff_huge,
    tiff_real,
    usda,
    usdc_truncated,
)
from isohypse.cli import main
from isohypse.errors import InputError
from isohypse.readers import read

PEAK_LIMIT = 64 << 20


def fifo(tmp: Path, name: str) -> Path:
    p = tmp / name
    os.mkfifo(p)
    return p


Case = tuple[str, str, Callable[[Path], bytes | None], str]
CASES: list[Case] = [
    # PLY
    ("ply-truncated", "m.ply", lambda t: ply(GOOD_V, GOOD_F)[:-7], "truncated"),
    (
        "ply-huge-binary",
        "m.ply",
        lambda t: ply_header(HUGE, 1) + b"\0" * 100,
        "claims 1000000000000",
    ),
    (
        "ply-huge-ascii",
        "m.ply",
        lambda t: ply_header(HUGE, 1, "ascii") + b"0 0 0\n" * 5,
        "claims 1000000000000",
    ),
    (
        "ply-huge-faces",
        "m.ply",
        lambda t: ply_header(3, HUGE) + np.zeros(9, "<f4").tobytes(),
        "claims 1000000000000",
    ),
    ("ply-no-end-header", "m.ply", lambda t: ply_header(4, 2)[:-11], "end_header"),
    ("ply-nan", "m.ply", lambda t: ply([[0, 0, float("nan")], *GOOD_V[1:]], GOOD_F), "NaN"),
    ("ply-inf", "m.ply", lambda t: ply([[float("inf"), 0, 0], *GOOD_V[1:]], GOOD_F), "infinite"),
    ("ply-index-high", "m.ply", lambda t: ply(GOOD_V, [[0, 1, 99]]), "out of range"),
    ("ply-index-negative", "m.ply", lambda t: ply(GOOD_V, [[0, -1, 2]]), "out of range"),
    ("ply-zero-faces", "m.ply", lambda t: ply(GOOD_V, []), "no faces"),
    (
        "ply-list-garbage",
        "m.ply",
        lambda t: ply_header(4, 2) + np.zeros(12, "<f4").tobytes() + b"\xff" * 9,
        "truncated",
    ),
    # STL
    ("stl-truncated", "m.stl", lambda t: stl(np.repeat(TRI, 4, axis=0))[:-30], "truncated"),
    ("stl-huge", "m.stl", lambda t: stl(TRI, claimed=2**32 - 1), "truncated"),
    ("stl-zero", "m.stl", lambda t: stl(TRI[:0]), "no facets"),
    (
        "stl-nan",
        "m.stl",
        lambda t: stl(np.array([[[0, 0, np.nan], [1, 0, 0], [1, 1, 1]]], np.float32)),
        "NaN",
    ),
    ("stl-ascii-empty", "m.stl", lambda t: b"solid x\nendsolid x\n", "no complete facets"),
    # OBJ / OFF / glTF
    ("obj-index", "m.obj", lambda t: b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n", "out of bounds"),
    ("obj-no-faces", "m.obj", lambda t: b"v 0 0 0\nv 1 0 0\nv 1 1 0\n", "zero faces"),
    ("obj-nan", "m.obj", lambda t: b"v 0 0 nan\nv 1 0 0\nv 1 1 0\nf 1 2 3\n", "NaN"),
    ("off-huge", "m.off", lambda t: b"OFF\n1000000000000 1 0\n0 0 0\n", "claims 1000000000000"),
    ("off-zero", "m.off", lambda t: b"OFF\n3 0 0\n0 0 0\n1 0 0\n1 1 0\n", "no faces"),
    (
        "off-truncated",
        "m.off",
        lambda t: b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n",
        "OFF",
    ),
    ("glb-truncated", "m.glb", lambda t: glb(gltf_doc(3), b"\0" * 36)[:40], "truncated"),
    ("glb-accessor-overrun", "m.glb", lambda t: glb(gltf_doc(HUGE), b"\0" * 36), "GLB"),
    (
        "glb-external",
        "m.glb",
        lambda t: glb(gltf_doc(3, uri=str(fifo(t, "buf.bin"))), b""),
        "external file",
    ),
    (
        "gltf-external",
        "m.gltf",
        lambda t: json.dumps(gltf_doc(3, uri=fifo(t, "b.bin").name)).encode(),
        "external file",
    ),
    (
        "obj-mtllib-fifo",
        "m.obj",
        lambda t: fifo(t, "x.mtl") and b"mtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\n",
        "zero faces",
    ),
    # ADCIRC / 2DM
    (
        "adcirc-huge",
        "fort.14",
        lambda t: fort14(NODES, ["1 3 1 2 3"], nn=HUGE),
        "claims 1000000000000",
    ),
    (
        "adcirc-huge-elements",
        "fort.14",
        lambda t: fort14(NODES, ["1 3 1 2 3"], ne=HUGE),
        "claims 1000000000000",
    ),
    ("adcirc-truncated", "fort.14", lambda t: fort14(NODES[:2], [], ne=1, nn=3), "truncated"),
    ("adcirc-nan", "fort.14", lambda t: fort14(["1 0 0 nan", *NODES[1:]], ["1 3 1 2 3"]), "NaN"),
    (
        "adcirc-inf",
        "fort.14",
        lambda t: fort14(["1 inf 0 1", *NODES[1:]], ["1 3 1 2 3"]),
        "infinite",
    ),
    ("adcirc-index", "fort.14", lambda t: fort14(NODES, ["1 3 1 2 4"]), "out of range"),
    ("adcirc-zero-elements", "fort.14", lambda t: fort14(NODES, []), "no elements"),
    (
        "adcirc-garbage",
        "fort.14",
        lambda t: fort14(["1 0 0 x", *NODES[1:]], ["1 3 1 2 3"]),
        "not a number",
    ),
    ("2dm-zero", "m.2dm", lambda t: b"MESH2D\nND 1 0 0 0\nND 2 1 0 0\nND 3 1 1 0\n", "no elements"),
    (
        "2dm-nan",
        "m.2dm",
        lambda t: b"MESH2D\nE3T 1 1 2 3 1\nND 1 0 0 nan\nND 2 1 0 0\nND 3 1 1 0\n",
        "NaN",
    ),
    # USD
    ("usd-index", "m.usda", lambda t: usda("[(0,0,0),(1,0,0),(1,1,1)]", "[0,1,7]"), "out of range"),
    ("usd-nan", "m.usda", lambda t: usda("[(0,0,nan),(1,0,0),(1,1,1)]", "[0,1,2]"), "NaN"),
    (
        "usd-counts",
        "m.usda",
        lambda t: usda("[(0,0,0),(1,0,0),(1,1,1)]", "[0,1,2]", "[5]"),
        "faceVertexCounts",
    ),
    (
        "usd-syntax",
        "m.usda",
        lambda t: b'#usda 1.0\ndef Mesh "M" {\n  int[] faceVertexCounts = [3\n',
        "USD",
    ),
    ("usd-truncated-crate", "m.usdc", lambda t: usdc_truncated(), "USD"),
    (
        "usd-sublayer-fifo",
        "m.usda",
        lambda t: fifo(t, "s.usda") and b"#usda 1.0\n(\n subLayers = [@./s.usda@]\n)\n",
        "another file",
    ),
    (
        "usd-reference-abs",
        "m.usda",
        lambda t: b'#usda 1.0\ndef "R" (references = @/etc/passwd@</X>) {}\n',
        "another file",
    ),
    (
        "usd-clips-fifo",
        "m.usda",
        lambda t: (
            fifo(t, "clip.usda")
            and b'#usda 1.0\ndef Mesh "M" (\n clips = { dictionary default = {\n'
            b" asset[] assetPaths = [@./clip.usda@]\n double2[] active = [(0, 0)]\n"
            b' string primPath = "/M" } }\n)\n{\n int[] faceVertexCounts = [3]\n'
            b" int[] faceVertexIndices = [0, 1, 2]\n point3f[] points = [(0,0,0),(1,0,0),(1,1,1)]\n}\n"
        ),
        "value clips",
    ),
    # Grids
    ("tiff-huge", "m.tif", lambda t: tiff_huge(), "node limit"),
    ("tiff-truncated", "m.tif", lambda t: tiff_real()[:300], "TIFF"),
    ("tiff-lzw-truncated", "m.tif", lambda t: tiff_real("lzw")[:2000], "truncated"),
    ("nc-all-fill", "m.nc", lambda t: nc_all_fill(), "valid nodes"),
    ("nc-truncated", "m.nc", lambda t: nc_truncated(), "NetCDF"),
    (
        "asc-huge",
        "m.asc",
        lambda t: b"ncols 1000000\nnrows 1000000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n",
        "node limit",
    ),
    (
        "asc-truncated",
        "m.asc",
        lambda t: b"ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4 5 6\n",
        "claims 9",
    ),
    ("npy-huge", "m.npy", lambda t: npy_huge(), "header claims shape"),
    ("npz-corrupt", "m.npz", lambda t: b"PK\x03\x04" + b"\0" * 40, "corrupt"),
    # Point clouds
    ("xyz-nan", "m.xyz", lambda t: b"0 0 1\n10 0 nan\n0 10 3\n", "NaN"),
    ("xyz-few", "m.xyz", lambda t: b"0 0 1\n10 0 2\n", "cannot be triangulated"),
    # Empty
    ("empty", "m.ply", lambda t: b"", "empty"),
]


@pytest.mark.timeout(5)
@pytest.mark.parametrize(("case", "filename", "make", "match"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input(
    tmp_path: Path, case: str, filename: str, make: Callable[[Path], bytes | None], match: str
) -> None:
    data = make(tmp_path)
    path = tmp_path / filename
    if data is not None:
        path.write_bytes(data)
    before = sorted(os.listdir(tmp_path))
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as info:
            read(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(path.name + ":"), message
    assert match.lower() in message.lower(), message
    assert len(message) < 300
    assert peak < PEAK_LIMIT, f"{case}: peak {peak / 2**20:.1f} MiB"
    assert sorted(os.listdir(tmp_path)) == before  # nothing written


@pytest.mark.timeout(10)
def test_cli_exit_code_and_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "fort.14"
    p.write_bytes(fort14(NODES, ["1 3 1 2 3"], nn=HUGE))
    with pytest.raises(SystemExit) as exc:
        main(["info", str(p)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("isohypse: error: fort.14:")
    assert "Traceback" not in err


def test_directory_and_missing(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a regular file"):
        read(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        read(tmp_path / "missing.ply")
