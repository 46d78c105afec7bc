"""The server's meshopt decoding is bit-exact with the npm decoder the browser uses.

Every compressed bufferView is decoded twice, by ``isohypse.render.meshopt``
(the pinned Python package, called only on its byte-exact paths) and by the
npm ``meshoptimizer`` package under Node, and the bytes must be identical.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from isohypse.errors import InputError
from isohypse.render.meshopt import decode_gltf_buffer
from test_render_fixtures import build_tileset, hill


@pytest.fixture(scope="module")
def render_tileset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two levels, five tiles, with a scalar field."""
    return build_tileset(hill(257), tmp_path_factory.mktemp("hill") / "tileset")

NODE_DECODE = r"""
import { MeshoptDecoder } from "meshoptimizer/decoder";
import { readFileSync, writeFileSync } from "node:fs";
await MeshoptDecoder.ready;
const jobs = JSON.parse(readFileSync(process.argv[1], "utf8"));
for (const j of jobs) {
  const src = new Uint8Array(readFileSync(j.file)).subarray(j.offset, j.offset + j.length);
  const out = new Uint8Array(j.count * j.stride);
  MeshoptDecoder.decodeGltfBuffer(out, j.count, j.stride, src, j.mode, j.filter);
  writeFileSync(j.out, out);
}
"""


def node_decode(jobs: list[dict[str, object]], tmp: Path) -> list[bytes]:
    node = shutil.which("node")
    if node is None or not (REPO / "node_modules" / "meshoptimizer").is_dir():
        pytest.fail("node and the npm meshoptimizer package are needed (scripts/setup.sh)")
    for i, j in enumerate(jobs):
        j["out"] = str(tmp / f"node-{i}.bin")
    spec = tmp / "jobs.json"
    spec.write_text(json.dumps(jobs))
    # --eval resolves imports from the working directory: the repository's node_modules.
    subprocess.run(
        [node, "--input-type=module", "-e", NODE_DECODE, str(spec)], check=True, cwd=REPO, timeout=60
    )
    return [Path(str(j["out"])).read_bytes() for j in jobs]


def glb_jobs(path: Path) -> list[dict[str, object]]:
    """One decode job per EXT_meshopt_compression bufferView of a GLB."""
    import struct

    data = path.read_bytes()
    (jlen,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20 : 20 + jlen])
    bin_start = 20 + jlen + 8
    jobs = []
    for bv in doc["bufferViews"]:
        ext = bv.get("extensions", {}).get("EXT_meshopt_compression")
        if ext is None:
            continue
        assert ext["buffer"] == 0
        jobs.append({
            "file": str(path), "offset": bin_start + ext.get("byteOffset", 0),
            "length": ext["byteLength"], "count": ext["count"], "stride": ext["byteStride"],
            "mode": ext.get("mode", "ATTRIBUTES"), "filter": ext.get("filter", "NONE"),
        })
    return jobs


def python_decode(j: dict[str, object]) -> bytes:
    raw = Path(str(j["file"])).read_bytes()
    o, n = int(j["offset"]), int(j["length"])  # type: ignore[call-overload]
    return decode_gltf_buffer(
        raw[o : o + n], int(j["count"]), int(j["stride"]), str(j["mode"]), str(j["filter"])  # type: ignore[call-overload]
    ).tobytes()


def test_synthetic_buffers_bit_exact(tmp_path: Path) -> None:
    import meshoptimizer as mo

    rng = np.random.default_rng(5)
    n = 3001
    # a smooth-ish quantised grid, as tiles hold, and pure noise
    q = np.cumsum(rng.integers(-40, 41, size=(n, 4)), axis=0).astype(np.uint16)
    noise = rng.integers(0, 2**32, size=(n, 3), dtype=np.uint32)
    tri = rng.integers(0, n, size=(2000, 3)).astype(np.uint32).reshape(-1)
    blobs = {
        "v8": (mo.encode_vertex_buffer(q, n, 8), n, 8, "ATTRIBUTES", q.tobytes()),
        "v12": (mo.encode_vertex_buffer(noise, n, 12), n, 12, "ATTRIBUTES", noise.tobytes()),
        "i4": (mo.encode_index_buffer(tri, tri.size, n), tri.size, 4, "TRIANGLES", tri.tobytes()),
    }
    jobs = []
    for name, (enc, count, stride, mode, _) in blobs.items():
        f = tmp_path / f"{name}.bin"
        f.write_bytes(enc)
        jobs.append({"file": str(f), "offset": 0, "length": len(enc), "count": count,
                     "stride": stride, "mode": mode, "filter": "NONE"})
    from_node = node_decode(jobs, tmp_path)
    for (name, (*_, original)), j, nd in zip(blobs.items(), jobs, from_node, strict=True):
        py = python_decode(j)
        assert py == nd, name
        if name != "i4":  # index codec keeps triangles, may rotate them
            assert py == original, name


def test_tiles_of_a_build_bit_exact(tmp_path: Path, render_tileset: Path) -> None:
    jobs = []
    for glb in sorted((render_tileset / "tiles").rglob("*.glb")):
        jobs.extend(glb_jobs(glb))
    assert len(jobs) >= 2, "the build wrote no meshopt-compressed views"
    from_node = node_decode(jobs, tmp_path)
    modes = set()
    for j, nd in zip(jobs, from_node, strict=True):
        assert python_decode(j) == nd, j
        modes.add(j["mode"])
    assert "ATTRIBUTES" in modes and modes & {"TRIANGLES", "INDICES"}


def test_the_wrapper_trap_is_avoided_in_a_subprocess() -> None:
    """Our path survives where ``decode_vertex_buffer(dtype=...)`` corrupts the heap."""
    code = (
        "import numpy as np, meshoptimizer as mo\n"
        "from isohypse.render.meshopt import decode_gltf_buffer\n"
        "q = np.arange(4000 * 4, dtype=np.uint16).reshape(4000, 4)\n"
        "enc = mo.encode_vertex_buffer(q, 4000, 8)\n"
        "out = decode_gltf_buffer(enc, 4000, 8, 'ATTRIBUTES')\n"
        "assert out.tobytes() == q.tobytes()\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


@pytest.mark.parametrize(
    ("data", "count", "stride", "mode"),
    [
        (b"\xa0" + b"\x00" * 10, 100, 8, "ATTRIBUTES"),  # truncated
        (b"garbage!" * 4, 10, 8, "ATTRIBUTES"),  # bad header
        (b"\xe1" + b"\x00" * 40, 30, 4, "TRIANGLES"),
        (b"", 1, 6, "ATTRIBUTES"),  # stride not a multiple of 4
        (b"", 10, 4, "SOMETHING"),
        (b"", 1 << 30, 256, "ATTRIBUTES"),  # would allocate 256 GiB
    ],
)
def test_corrupt_input_is_an_input_error(data: bytes, count: int, stride: int, mode: str) -> None:
    with pytest.raises(InputError):
        decode_gltf_buffer(data, count, stride, mode)
