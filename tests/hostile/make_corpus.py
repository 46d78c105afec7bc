"""The hostile corpus of issue 10: small bad files, written by code, never committed.

Every file case is a name, the file name it travels under, a function that
writes its bytes, and what the issue asks of it: the words its one-line
message must contain, the CLI exit code, and whether it was one of the 26
cases the issue found mishandled (``issue=True``) or one of the 58 that
already held. ``python tests/hostile/make_corpus.py DIR`` writes them all
into DIR (for a longer look by hand); the tests write them into a temporary
folder. Scenario cases (requests, disk, database, pages) are listed in
:data:`SCENARIOS` and run by the test modules beside this one.
"""

from __future__ import annotations

import base64
import io
import json
import struct
import sys
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HUGE = 10**12
#: The fuzzer's find: zipfile raises NotImplementedError ("zip file version 18.2").
ZIP_UNKNOWN_VERSION = base64.b64decode(
    "UEsDBBQAUiIgKH0KUEsBAhS8tgAAADYAAAAGABUAAAAAAAAAAACAAQAAFQAAAAAAAAAAAIABAAAAAG0udXNk"
    "YVBLBQYAAAAAAQABADQAAABaAAAAADE=")


@dataclass(frozen=True)
class FileCase:
    """One bad (or merely awkward) input file and what must become of it.

    ``match`` is a lower-case word or phrase the one-line message contains;
    ``ok`` marks a file that must build (exit 0, status ready).
    """

    name: str
    filename: str
    make: Callable[[], bytes]
    match: str
    issue: bool = False
    ok: bool = False
    owner: str = "readers"
    #: Either outcome is right (it builds, or it is refused with ``match``).
    either: bool = False
    #: Only through the API: the estimate is the service's job budget, which
    #: the CLI (a user's own machine and choice) does not have.
    api_only: bool = False


@dataclass(frozen=True)
class Scenario:
    """A case that is not one file: a request, a fault, a start-up check."""

    name: str
    section: str
    issue: bool
    owner: str
    what: str


# -- writers -----------------------------------------------------------------


def ply_header(nv: int, nf: int, fmt: str = "binary_little_endian") -> bytes:
    return (
        f"ply\nformat {fmt} 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
        f"property float z\nelement face {nf}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()


def ply(v: list[list[float]], f: list[list[int]]) -> bytes:
    body = np.asarray(v, dtype="<f4").tobytes()
    for tri in f:
        body += struct.pack("<B", len(tri)) + np.asarray(tri, dtype="<i4").tobytes()
    return ply_header(len(v), len(f)) + body


GOOD_V = [[0, 0, 0], [1, 0, 0], [1, 1, 1], [0, 1, 1]]
GOOD_F = [[0, 1, 2], [0, 2, 3]]
TRI = np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 1]]], dtype=np.float32)
NODES = ["1 0 0 1", "2 10 0 1", "3 10 10 1"]


def stl(tris: np.ndarray, claimed: int | None = None) -> bytes:
    rec = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tris
    n = len(tris) if claimed is None else claimed
    return b"\0" * 80 + struct.pack("<I", n) + rec.tobytes()


def fort14(nodes: list[str], elems: list[str], ne: int | None = None,
           nn: int | None = None) -> bytes:
    ne = len(elems) if ne is None else ne
    nn = len(nodes) if nn is None else nn
    return (f"hostile\n{ne} {nn}\n" + "\n".join(nodes + elems) + "\n").encode()


def tiff(width: int, height: int, *, deflate: bool = True, strips: bytes | None = None) -> bytes:
    """A little-endian float32 TIFF whose strips (one row each) all share one block.

    Every StripOffsets entry points at the same compressed row, so a
    4999 x 4999 grid of zeros is a file of a few tens of KB, like the 110 KB
    GeoTIFF of the issue, without ever holding the grid here.
    """
    row = strips if strips is not None else (
        zlib.compress(b"\0" * (4 * width), 9) if deflate else b"\0" * (4 * width))
    n_tags = 11
    ifd_at = 8
    ifd_len = 2 + 12 * n_tags + 4
    offsets_at = ifd_at + ifd_len
    counts_at = offsets_at + 4 * height
    data_at = counts_at + 4 * height
    entries = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 32),
               (259, 3, 1, 8 if deflate else 1), (262, 3, 1, 1), (273, 4, height, offsets_at),
               (277, 3, 1, 1), (278, 4, 1, 1), (279, 4, height, counts_at),
               (284, 3, 1, 1), (339, 3, 1, 3)]  # fmt: skip
    out = b"II*\x00" + struct.pack("<I", ifd_at) + struct.pack("<H", n_tags)
    for tag, typ, count, value in entries:
        out += (struct.pack("<HHII", tag, typ, count, value) if typ == 4
                else struct.pack("<HHIHH", tag, typ, count, value, 0))
    out += struct.pack("<I", 0)
    out += struct.pack(f"<{height}I", *([data_at] * height))
    out += struct.pack(f"<{height}I", *([len(row)] * height))
    return out + row


def tiff_huge() -> bytes:
    """A TIFF header claiming 10^6 x 10^6 float32 pixels in one 8-byte strip."""
    entries = [(256, 4, 1, 10**6), (257, 4, 1, 10**6), (258, 3, 1, 32), (259, 3, 1, 1),
               (262, 3, 1, 1), (273, 4, 1, 8), (277, 3, 1, 1), (278, 4, 1, 10**6),
               (279, 4, 1, 8), (339, 3, 1, 3)]  # fmt: skip
    out = b"II*\x00" + struct.pack("<I", 16) + b"\0" * 8 + struct.pack("<H", len(entries))
    for tag, typ, count, value in entries:
        out += (struct.pack("<HHII", tag, typ, count, value) if typ == 4
                else struct.pack("<HHIHH", tag, typ, count, value, 0))
    return out + struct.pack("<I", 0)


def tiff_real(compression: str | None = None) -> bytes:
    import tifffile

    buf = io.BytesIO()
    z = np.random.default_rng(0).normal(size=(64, 64)).astype(np.float32)
    tifffile.imwrite(buf, z, compression=compression, rowsperstrip=8)
    return buf.getvalue()


def npy_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def npy_huge() -> bytes:
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000, 1000000), }"
    header += " " * (-(len(header) + 11) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + b"\0" * 64


def npz(members: dict[str, bytes], *, deflate: bool = True) -> bytes:
    buf = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", method) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def npz_unused_member(mib: int = 256) -> bytes:
    """z (a small grid) beside an unused member of ``mib`` MiB of zeros (deflated ~1000:1)."""
    z = np.add.outer(np.arange(32.0), np.arange(32.0)).astype(np.float32)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("z.npy", npy_bytes(z))
        header = _npy_header(mib * (1 << 20) // 4)
        with zf.open("unused.npy", "w", force_zip64=True) as fh:
            fh.write(header)
            chunk = b"\0" * (1 << 20)
            for _ in range(mib):
                fh.write(chunk)
    return buf.getvalue()


def _npy_header(n: int) -> bytes:
    header = f"{{'descr': '<f4', 'fortran_order': False, 'shape': ({n},), }}"
    header += " " * (-(len(header) + 11) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode()


def zip_bomb_npz() -> bytes:
    """An npz whose member's header claims 10^12 float64 but whose data is 64 zeros."""
    return npz({"z.npy": npy_huge()})


def zip_bomb_declared() -> bytes:
    """An npz whose central directory declares a 4 GB member (the bytes are tiny)."""
    data = bytearray(npz({"z.npy": npy_bytes(np.ones((4, 4), np.float32))}))
    cd = data.rfind(b"PK\x01\x02")
    struct.pack_into("<I", data, cd + 24, 0xFFFFFFF0)  # uncompressed size
    lh = data.find(b"PK\x03\x04")
    struct.pack_into("<I", data, lh + 22, 0xFFFFFFF0)
    return bytes(data)


def usda(points: str, indices: str, counts: str = "[3]") -> bytes:
    return (
        '#usda 1.0\n(\n    upAxis = "Z"\n    metersPerUnit = 1\n)\n\n'
        f'def Mesh "M"\n{{\n    int[] faceVertexCounts = {counts}\n'
        f"    int[] faceVertexIndices = {indices}\n    point3f[] points = {points}\n}}\n"
    ).encode()


def usdz_external() -> bytes:
    """A usdz whose layer references a file outside the archive."""
    layer = b'#usda 1.0\ndef "R" (references = @/etc/passwd@</X>) {}\n'
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("m.usda", layer)
    return buf.getvalue()


def usdc_truncated() -> bytes:
    import tempfile

    from pxr import Usd, UsdGeom

    with tempfile.TemporaryDirectory() as tmp:
        full = Path(tmp) / "full.usdc"
        st = Usd.Stage.CreateNew(str(full))
        m = UsdGeom.Mesh.Define(st, "/M")
        m.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 1)] * 100)
        m.GetFaceVertexCountsAttr().Set([3])
        m.GetFaceVertexIndicesAttr().Set([0, 1, 2])
        st.GetRootLayer().Save()
        data = full.read_bytes()
    return data[: len(data) // 2]


def glb(doc: dict, binary: bytes, total: int | None = None) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    length = 28 + len(js) + len(binary) if total is None else total
    return (struct.pack("<III", 0x46546C67, 2, length) + struct.pack("<II", len(js), 0x4E4F534A)
            + js + struct.pack("<II", len(binary), 0x004E4942) + binary)  # fmt: skip


def gltf_doc(count: int, uri: str | None = None) -> dict:
    buf: dict = {"byteLength": 36}
    if uri:
        buf["uri"] = uri
    return {
        "asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0, "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "buffers": [buf],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": count, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 1]}],
    }  # fmt: skip


def nc_all_fill() -> bytes:
    return _nc(lambda ds: _nc_fill(ds))


def _nc_fill(ds: object) -> None:
    d = ds  # netCDF4.Dataset
    d.createDimension("x", 3)  # type: ignore[attr-defined]
    d.createDimension("y", 3)  # type: ignore[attr-defined]
    d.createVariable("x", "f8", ("x",))[:] = [0, 1, 2]  # type: ignore[attr-defined]
    d.createVariable("y", "f8", ("y",))[:] = [0, 1, 2]  # type: ignore[attr-defined]
    v = d.createVariable("z", "f4", ("y", "x"), fill_value=np.float32(-1))  # type: ignore[attr-defined]
    v[:] = np.ma.masked_all((3, 3))


def nc_truncated() -> bytes:
    def fill(ds: object) -> None:
        ds.createDimension("x", 50)  # type: ignore[attr-defined]
        ds.createDimension("y", 50)  # type: ignore[attr-defined]
        ds.createVariable("z", "f4", ("y", "x"))[:] = np.ones((50, 50))  # type: ignore[attr-defined]

    data = _nc(fill, fmt="NETCDF4")
    return data[: len(data) // 2]


def nc_huge_dims() -> bytes:
    """A classic NetCDF whose grid dimensions claim 4999 x 4999 (the data is never written)."""
    def fill(ds: object) -> None:
        ds.createDimension("x", 4999)  # type: ignore[attr-defined]
        ds.createDimension("y", 4999)  # type: ignore[attr-defined]
        ds.createVariable("x", "f8", ("x",))[:] = np.arange(4999.0)  # type: ignore[attr-defined]
        ds.createVariable("y", "f8", ("y",))[:] = np.arange(4999.0)  # type: ignore[attr-defined]
        ds.createVariable("z", "f4", ("y", "x"), fill_value=False)  # type: ignore[attr-defined]

    return _nc(fill, fmt="NETCDF4")


def _nc(fill: Callable[[object], None], fmt: str = "NETCDF3_CLASSIC") -> bytes:
    import tempfile

    import netCDF4

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "m.nc"
        with netCDF4.Dataset(p, "w", format=fmt) as ds:
            fill(ds)
        return p.read_bytes()


def asc(n: int, body: str = "") -> bytes:
    return (f"ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize 1\n{body}").encode()


def asc_good() -> bytes:
    z = np.add.outer(np.arange(16.0), np.arange(16.0))
    rows = "\n".join(" ".join(f"{v:.1f}" for v in r) for r in z)
    return asc(16, rows + "\n")


def obj_latin1() -> bytes:
    return ("# M\xe9lange de sommets\nv 0 0 0\nv 1 0 0\nv 1 1 1\nv 0 1 1\n"
            "f 1 2 3\nf 1 3 4\n").encode("latin-1")


# -- the file cases ----------------------------------------------------------

FILE_CASES: list[FileCase] = [
    # The readers' guards (held before the issue).
    FileCase("ply-truncated", "m.ply", lambda: ply(GOOD_V, GOOD_F)[:-7], "truncated"),
    FileCase("ply-huge-binary", "m.ply", lambda: ply_header(HUGE, 1) + b"\0" * 100, "claims"),
    FileCase("ply-huge-ascii", "m.ply", lambda: ply_header(HUGE, 1, "ascii") + b"0 0 0\n" * 5,
             "claims"),
    FileCase("ply-huge-faces", "m.ply", lambda: ply_header(3, HUGE) + np.zeros(9, "<f4").tobytes(),
             "claims"),
    FileCase("ply-no-end-header", "m.ply", lambda: ply_header(4, 2)[:-11], "end_header"),
    FileCase("ply-nan", "m.ply", lambda: ply([[0, 0, float("nan")], *GOOD_V[1:]], GOOD_F), "nan"),
    FileCase("ply-inf", "m.ply", lambda: ply([[float("inf"), 0, 0], *GOOD_V[1:]], GOOD_F),
             "infinite"),
    FileCase("ply-index-high", "m.ply", lambda: ply(GOOD_V, [[0, 1, 99]]), "out of range"),
    FileCase("ply-index-negative", "m.ply", lambda: ply(GOOD_V, [[0, -1, 2]]), "out of range"),
    FileCase("ply-zero-faces", "m.ply", lambda: ply(GOOD_V, []), "no faces"),
    FileCase("stl-truncated", "m.stl", lambda: stl(np.repeat(TRI, 4, axis=0))[:-30], "truncated"),
    FileCase("stl-huge", "m.stl", lambda: stl(TRI, claimed=2**32 - 1), "truncated"),
    FileCase("stl-zero", "m.stl", lambda: stl(TRI[:0]), "no facets"),
    FileCase("stl-nan", "m.stl",
             lambda: stl(np.array([[[0, 0, np.nan], [1, 0, 0], [1, 1, 1]]], np.float32)), "nan"),
    FileCase("stl-ascii-empty", "m.stl", lambda: b"solid x\nendsolid x\n", "no complete facets"),
    FileCase("obj-index", "m.obj", lambda: b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n",
             "out of bounds"),
    FileCase("obj-no-faces", "m.obj", lambda: b"v 0 0 0\nv 1 0 0\nv 1 1 0\n", "zero faces"),
    FileCase("obj-nan", "m.obj", lambda: b"v 0 0 nan\nv 1 0 0\nv 1 1 0\nf 1 2 3\n", "nan"),
    FileCase("obj-mtllib-outside", "m.obj",
             lambda: b"mtllib ../../../etc/passwd\nv 0 0 0\nv 1 0 0\nv 1 1 0\n", "zero faces"),
    FileCase("off-huge", "m.off", lambda: b"OFF\n1000000000000 1 0\n0 0 0\n", "claims"),
    FileCase("off-zero", "m.off", lambda: b"OFF\n3 0 0\n0 0 0\n1 0 0\n1 1 0\n", "no faces"),
    FileCase("off-truncated", "m.off",
             lambda: b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n", "off"),
    FileCase("glb-truncated", "m.glb", lambda: glb(gltf_doc(3), b"\0" * 36)[:40], "truncated"),
    FileCase("glb-accessor-overrun", "m.glb", lambda: glb(gltf_doc(HUGE), b"\0" * 36), "glb"),
    FileCase("glb-external-abs", "m.glb", lambda: glb(gltf_doc(3, uri="/etc/passwd"), b""),
             "external file"),
    FileCase("gltf-external-rel", "m.gltf",
             lambda: json.dumps(gltf_doc(3, uri="../../secret.bin")).encode(), "external file"),
    FileCase("adcirc-huge-nodes", "fort.14", lambda: fort14(NODES, ["1 3 1 2 3"], nn=HUGE),
             "claims"),
    FileCase("adcirc-huge-elements", "fort.14", lambda: fort14(NODES, ["1 3 1 2 3"], ne=HUGE),
             "claims"),
    FileCase("adcirc-truncated", "fort.14", lambda: fort14(NODES[:2], [], ne=1, nn=3),
             "truncated"),
    FileCase("adcirc-nan", "fort.14", lambda: fort14(["1 0 0 nan", *NODES[1:]], ["1 3 1 2 3"]),
             "nan"),
    FileCase("adcirc-index", "fort.14", lambda: fort14(NODES, ["1 3 1 2 4"]), "out of range"),
    FileCase("adcirc-garbage", "fort.14",
             lambda: fort14(["1 0 0 x", *NODES[1:]], ["1 3 1 2 3"]), "not a number"),
    FileCase("2dm-zero", "m.2dm", lambda: b"MESH2D\nND 1 0 0 0\nND 2 1 0 0\nND 3 1 1 0\n",
             "no elements"),
    FileCase("usd-index", "m.usda", lambda: usda("[(0,0,0),(1,0,0),(1,1,1)]", "[0,1,7]"),
             "out of range"),
    FileCase("usd-counts", "m.usda",
             lambda: usda("[(0,0,0),(1,0,0),(1,1,1)]", "[0,1,2]", "[5]"), "facevertexcounts"),
    FileCase("usd-syntax", "m.usda",
             lambda: b'#usda 1.0\ndef Mesh "M" {\n  int[] faceVertexCounts = [3\n', "usd"),
    FileCase("usd-truncated-crate", "m.usdc", usdc_truncated, "usd"),
    FileCase("usd-sublayer-outside", "m.usda",
             lambda: b"#usda 1.0\n(\n subLayers = [@../../../etc/passwd@]\n)\n", "another file"),
    FileCase("usd-reference-abs", "m.usda",
             lambda: b'#usda 1.0\ndef "R" (references = @/etc/passwd@</X>) {}\n', "another file"),
    FileCase("usdz-reference-abs", "m.usdz", usdz_external, "another file"),
    FileCase("tiff-huge-header", "m.tif", tiff_huge, "limit"),
    FileCase("tiff-truncated", "m.tif", lambda: tiff_real()[:300], "tiff"),
    FileCase("tiff-lzw-truncated", "m.tif", lambda: tiff_real("lzw")[:2000], "tiff"),
    FileCase("nc-all-fill", "m.nc", nc_all_fill, "valid nodes"),
    FileCase("nc-truncated", "m.nc", nc_truncated, "netcdf"),
    FileCase("asc-huge", "m.asc", lambda: asc(10**6, "1 2 3\n"), "limit"),
    FileCase("asc-truncated", "m.asc", lambda: asc(3, "1 2 3 4 5 6\n"), "claims 9"),
    FileCase("npy-huge", "m.npy", npy_huge, "header claims shape"),
    FileCase("npz-corrupt", "m.npz", lambda: b"PK\x03\x04" + b"\0" * 40, "corrupt"),
    FileCase("npz-zip-bomb-header", "m.npz", zip_bomb_npz, "header claims shape"),
    FileCase("npz-zip-bomb-declared", "m.npz", zip_bomb_declared, "npz", either=True),
    # Found by tests/fuzz: a zip whose "version needed" is unknown to zipfile.
    FileCase("zip-unknown-version", "m.usdz", lambda: ZIP_UNKNOWN_VERSION, "zip"),
    FileCase("xyz-nan", "m.xyz", lambda: b"0 0 1\n10 0 nan\n0 10 3\n", "nan"),
    FileCase("xyz-few", "m.xyz", lambda: b"0 0 1\n10 0 2\n", "cannot be triangulated"),
    FileCase("empty", "m.ply", lambda: b"", "empty"),
    FileCase("good-asc", "m.asc", asc_good, "", ok=True),
    # Mishandled before issue 10.
    FileCase("tiff-deflate-4999", "big.tif", lambda: tiff(4999, 4999), "4999 x 4999",
             issue=True, owner="jobres", api_only=True),
    FileCase("tiff-deflate-2500", "mid.tif", lambda: tiff(2500, 2500), "2500 x 2500",
             issue=True, owner="jobres", api_only=True),
    FileCase("nc-dims-4999", "big.nc", nc_huge_dims, "4999 x 4999", issue=True, owner="jobres",
             api_only=True),
    FileCase("npz-unused-member", "m.npz", lambda: npz_unused_member(256), "", ok=True,
             issue=True, owner="jobres"),
    FileCase("obj-latin1", "m.obj", obj_latin1, "", ok=True, issue=True, owner="hostile"),
]

#: Peak resident memory a file case's process may reach, beyond the same
#: process's size before it read anything (MiB). Every file here is < 1 MB;
#: the estimate must refuse the grids that would need gigabytes.
PEAK_MIB = 400

SCENARIOS: list[Scenario] = [
    # Held before the issue.
    Scenario("upload-filename-traversal", "paths", False, "api",
             "an upload named ../../x.ply is stored inside the data directory"),
    Scenario("dataset-id-traversal", "paths", False, "api",
             "a dataset id of ..%2f..%2fetc is a 404, never a read outside"),
    Scenario("tile-path-traversal", "paths", False, "api",
             "a tile path of ../../ is refused, never a read outside the tileset"),
    Scenario("delete-during-build", "service", False, "api",
             "DELETE while building: 204, the files go, the dataset never comes back"),
    Scenario("kill-9-during-build", "service", False, "api",
             "kill -9 of the server during a build: the restart fails or re-runs it, nothing half-written is served"),
    Scenario("sse-under-load", "service", False, "api",
             "50 event streams open: health still answers within a second"),
    # Mishandled before issue 10.
    Scenario("queue-per-client", "resources", True, "jobres",
             "one client's queued uploads are bounded (429 with the reason)"),
    Scenario("cli-sigterm", "resources", True, "jobres",
             "SIGTERM of isohypse build: no .OUT.tmp-*, no orphaned pool workers"),
    Scenario("multipart-many-fields", "requests", True, "requests",
             "20,000 text fields: 413, server memory barely moves"),
    Scenario("multipart-big-field", "requests", True, "requests",
             "a 2 MiB text field: 413"),
    Scenario("header-huge", "requests", True, "requests", "a 1 MiB header: 431"),
    Scenario("header-many", "requests", True, "requests", "20,000 headers: 431"),
    Scenario("body-stalled", "requests", True, "requests",
             "Content-Length 2 GB, 59 KB sent then silence: 408 in bounded time, no .partial, descriptors back"),
    Scenario("listing-paginated", "requests", True, "requests",
             "GET /api/datasets?limit=1 gives one item and a next_cursor"),
    Scenario("listing-etag", "requests", True, "requests",
             "GET /api/datasets with If-None-Match of its ETag: 304"),
    Scenario("disk-free-margin", "disk", True, "requests",
             "free space below the margin: upload 507 with the reason"),
    Scenario("delete-when-refusing", "disk", True, "disk",
             "with uploads refused for space, DELETE still frees a dataset (204)"),
    Scenario("partial-swept-at-start", "disk", True, "disk",
             ".partial uploads left by kill -9 are removed at start"),
    Scenario("scratch-swept-at-start", "disk", True, "disk",
             ".tileset.tmp-* left by a killed build is removed at start"),
    Scenario("thumbnail-cache-bound", "disk", True, "disk",
             "the thumbnail cache has a size setting (ISOHYPSE_THUMBNAIL_CACHE_MB)"),
    Scenario("db-corrupt", "database", True, "database",
             "a corrupt SQLite file: one line naming it, exit 2"),
    Scenario("db-foreign", "database", True, "database",
             "a foreign SQLite file: one line, exit 2"),
    Scenario("db-zero-bytes", "database", True, "database",
             "a 0-byte database beside stored data: refused with one line, exit 2"),
    Scenario("db-damaged-page", "database", True, "database",
             "a damaged page (quick_check): one line, exit 2"),
    Scenario("db-url-password", "database", True, "database",
             "a bad --database-url: one line without the password, exit 2"),
    Scenario("origin-evil", "pages", True, "hostile",
             "POST with Origin: http://evil.example: 403"),
    Scenario("host-rebinding", "pages", True, "hostile",
             "Host: evil.example (DNS rebinding): refused"),
    Scenario("security-headers", "pages", True, "hostile",
             "CSP with frame-ancestors and X-Content-Type-Options: nosniff"),
    Scenario("validation-error-contract", "errors", True, "hostile",
             "?h=abc: one-line JSON {detail, error}, not FastAPI's list"),
    Scenario("unknown-route-contract", "errors", True, "hostile",
             "an unknown API route: one-line JSON, no server path"),
    Scenario("view-extreme", "errors", True, "hostile",
             "view=v1;t:-1e308,1e308,0: a 4xx with the reason, not a 500"),
    Scenario("aborted-upload-log", "errors", True, "hostile",
             "an upload aborted by the client: at most one log line, no traceback"),
]


def write_corpus(root: Path) -> dict[str, Path]:
    """Write every file case into ``root/<case>/<filename>``; returns case name -> path."""
    out = {}
    for case in FILE_CASES:
        folder = root / case.name
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / case.filename
        path.write_bytes(case.make())
        out[case.name] = path
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tests/hostile/make_corpus.py DIR")
    paths = write_corpus(Path(sys.argv[1]))
    total = sum(p.stat().st_size for p in paths.values())
    print(f"{len(paths)} files, {total / 1024:.0f} KiB, in {sys.argv[1]}")
