"""Writers of small hostile (and awkward) input files, as bytes, for every reader.

One module serves the hostile corpus (:mod:`hostile.make_corpus`) and the
readers' own hostile tests (``tests/test_readers_hostile.py``), so a format's
bad file is written one way. Nothing here holds a large array: a file that
claims gigabytes claims them in its header.
"""

from __future__ import annotations

import base64
import io
import json
import struct
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

HUGE = 10**12
#: The fuzzer's find: zipfile raises NotImplementedError ("zip file version 18.2").
ZIP_UNKNOWN_VERSION = base64.b64decode(
    "UEsDBBQAUiIgKH0KUEsBAhS8tgAAADYAAAAGABUAAAAAAAAAAACAAQAAFQAAAAAAAAAAAIABAAAAAG0udXNk"
    "YVBLBQYAAAAAAQABADQAAABaAAAAADE=")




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


#: Found by tests/fuzz (minimised): a classic NetCDF header claiming 67,108,864
#: dimensions in 21 bytes. netCDF-C 4.10.1 took 4.9 GB and 33 s to refuse the
#: fuzzer's 60-byte original, and under an address-space limit crashed the
#: process (SIGSEGV in NC_hashmapadd).
NC_CLASSIC_DIMS_BOMB = b"CDF\x01" + bytes(4) + b"\0\0\0\x0a" + b"\x04\0\0\0" + b"\0\0\0\xff\x87"


def tiff_strip_bomb() -> bytes:
    """A TIFF whose one strip claims 4,278,976,512 bytes (tifffile allocated them to read it)."""
    return tiff_samples(1, bytecount=4_278_976_512)


def tiff_samples(samples: int = 7721, bytecount: int | None = None) -> bytes:
    """A deflate TIFF of 64 x 16384 pixels of ``samples`` float32 bands each (60 GB decoded)."""
    row = zlib.compress(b"\0" * 64, 9)
    entries = [(256, 4, 1, 64), (257, 4, 1, 16384), (258, 3, 1, 32), (259, 3, 1, 8),
               (262, 3, 1, 1), (273, 4, 1, 0), (277, 3, 1, samples), (278, 4, 1, 16384),
               (279, 4, 1, bytecount or len(row)), (284, 3, 1, 1), (339, 3, 1, 3)]  # fmt: skip
    data_at = 8 + 2 + 12 * len(entries) + 4
    out = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", len(entries))
    for tag, typ, count, value in entries:
        value = data_at if tag == 273 else value
        out += (struct.pack("<HHII", tag, typ, count, value) if typ == 4
                else struct.pack("<HHIHH", tag, typ, count, value, 0))
    return out + struct.pack("<I", 0) + row


def ply_element_twice() -> bytes:
    """Two ``vertex`` elements: the second's columns would have replaced the first's."""
    head = ply_header(4, 2).replace(b"element face", b"element vertex 4\nproperty float x\n"
                                    b"element face")
    return head + np.zeros(12 + 4, "<f4").tobytes()


def ply_name_of_controls() -> bytes:
    """An element named by 4000 control bytes (quoted into every message about it)."""
    return ply_header(4, 2).replace(b"element face", b"element " + b"\x19" * 4000 + b" 1\n"
                                    b"property float q\nelement face")


def npz_encrypted() -> bytes:
    """An npz whose member is flagged encrypted (zipfile raises RuntimeError for it)."""
    data = bytearray(npz({"z.npy": npy_bytes(np.ones((4, 4), np.float32))}))
    struct.pack_into("<H", data, data.find(b"PK\x03\x04") + 6, 1)
    struct.pack_into("<H", data, data.rfind(b"PK\x01\x02") + 8, 1)
    return bytes(data)


def tiff_no_samples() -> bytes:
    """A TIFF whose SamplesPerPixel tag has no value: tifffile raised TypeError reading its header."""
    data = tiff(64, 64)
    entry = struct.pack("<HHI", 277, 3, 1)
    return data.replace(entry, struct.pack("<HHI", 277, 3, 0), 1)
