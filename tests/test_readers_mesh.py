"""PLY, STL, OBJ, OFF and glTF readers on small generated meshes."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from isohypse.errors import InputError, UnsupportedFormat
from isohypse.readers import detect, read

QUAD_V = np.array([[0, 0, 1.0], [10, 0, 2.0], [10, 10, 3.0], [0, 10, 4.0]])


def write_binary_ply(
    path: Path,
    v: np.ndarray,
    f: np.ndarray,
    *,
    endian: str = "<",
    salinity: np.ndarray | None = None,
) -> None:
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    props = "property double x\nproperty double y\nproperty double z\n"
    cols = [("x", f"{endian}f8"), ("y", f"{endian}f8"), ("z", f"{endian}f8")]
    if salinity is not None:
        props += "property float salinity\nproperty float nx\n"
        cols += [("salinity", f"{endian}f4"), ("nx", f"{endian}f4")]
    header = (
        f"ply\nformat {fmt} 1.0\ncomment made by a test\nelement vertex {len(v)}\n{props}"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    rec_v = np.zeros(len(v), dtype=cols)
    rec_v["x"], rec_v["y"], rec_v["z"] = v[:, 0], v[:, 1], v[:, 2]
    if salinity is not None:
        rec_v["salinity"] = salinity
    rec_f = np.zeros(len(f), dtype=[("n", "u1"), ("i", f"{endian}i4", f.shape[1])])
    rec_f["n"] = f.shape[1]
    rec_f["i"] = f
    path.write_bytes(header + rec_v.tobytes() + rec_f.tobytes())


def test_binary_ply_with_field(tmp_path: Path) -> None:
    p = tmp_path / "m.ply"
    f = np.array([[0, 1, 2], [0, 2, 3]])
    write_binary_ply(p, QUAD_V + [780000, 3260000, 0], f, salinity=np.array([30, 31, 32, 33.5]))
    s = read(p)
    assert s.meta["format"] == "ply"
    np.testing.assert_array_equal(s.vertices, QUAD_V + [780000, 3260000, 0])
    np.testing.assert_array_equal(s.faces, f)
    assert list(s.fields) == ["salinity"]  # normals are not fields
    np.testing.assert_allclose(s.fields["salinity"], [30, 31, 32, 33.5])
    assert s.name == "m"


def test_big_endian_ply_quads_are_triangulated(tmp_path: Path) -> None:
    p = tmp_path / "q.ply"
    write_binary_ply(p, QUAD_V, np.array([[0, 1, 2, 3]]), endian=">")
    s = read(p)
    assert s.n_faces == 2
    np.testing.assert_array_equal(s.faces, [[0, 1, 2], [0, 2, 3]])


def test_ascii_ply_mixed_polygons(tmp_path: Path) -> None:
    p = tmp_path / "a.ply"
    p.write_text(
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
        "property float z\nproperty float roughness\nelement face 2\n"
        "property list uchar int vertex_indices\nend_header\n"
        "0 0 0 0.1\n1 0 0 0.2\n1 1 0 0.3\n0 1 1 0.4\n2 0 5 0.5\n"
        "4 0 1 2 3\n3 1 4 2\n"
    )
    s = read(p)
    assert s.n_vertices == 5 and s.n_faces == 3
    np.testing.assert_allclose(s.fields["roughness"], [0.1, 0.2, 0.3, 0.4, 0.5])
    assert {tuple(sorted(t)) for t in s.faces.tolist()} == {(0, 1, 2), (0, 2, 3), (1, 2, 4)}


def test_faces_made_counter_clockwise(tmp_path: Path) -> None:
    p = tmp_path / "cw.ply"
    write_binary_ply(p, QUAD_V, np.array([[0, 2, 1], [0, 3, 2]]))
    s = read(p)
    assert s.meta["faces_flipped"] == 2
    a, b, c = (s.vertices[s.faces[:, i], :2] for i in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (cross > 0).all()


def test_unused_vertices_dropped(tmp_path: Path) -> None:
    p = tmp_path / "u.ply"
    v = np.vstack([QUAD_V, [[1e6, 1e6, 1e6]]])
    write_binary_ply(p, v, np.array([[0, 1, 2], [0, 2, 3]]))
    s = read(p)
    assert s.n_vertices == 4 and s.bounds()[1, 2] == 4.0


def stl_bytes(tris: np.ndarray) -> bytes:
    rec = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tris
    return b"\0" * 80 + struct.pack("<I", len(tris)) + rec.tobytes()


def test_binary_stl_welds_corners(tmp_path: Path) -> None:
    tris = QUAD_V[[[0, 1, 2], [0, 2, 3]]]
    p = tmp_path / "t.stl"
    p.write_bytes(stl_bytes(tris))
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (4, 2)
    np.testing.assert_allclose(s.vertices[s.faces], tris)


def test_weld_by_hash_matches_exact_row_sort() -> None:
    from isohypse.readers.stl import _merge_vertices, _weld_exact

    rng = np.random.default_rng(2)
    pts = rng.normal(size=(500, 3)).astype(np.float32) + 780000
    pts[0] = [0.0, -0.0, 0.0]
    corners = pts[rng.integers(0, 500, 3000)]
    corners[1] = [-0.0, 0.0, -0.0]  # signed zeros are one point
    for weld in (_merge_vertices, _weld_exact):
        v, f = weld(corners)
        np.testing.assert_array_equal(v[f].reshape(-1, 3), corners.astype(np.float64))
        assert len(np.unique(v, axis=0)) == len(v)  # nothing left unwelded
    a, b = _merge_vertices(corners), _weld_exact(corners)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_binary_stl_whose_header_says_solid(tmp_path: Path) -> None:
    data = bytearray(stl_bytes(QUAD_V[[[0, 1, 2]]]))
    data[:12] = b"solid header"
    p = tmp_path / "s.stl"
    p.write_bytes(bytes(data))
    assert read(p).meta["encoding"] == "binary"


def test_ascii_stl(tmp_path: Path) -> None:
    p = tmp_path / "a.stl"
    facets = "".join(
        "facet normal 0 0 1\nouter loop\n"
        + "".join(f"vertex {x} {y} {z}\n" for x, y, z in QUAD_V[t])
        + "endloop\nendfacet\n"
        for t in ([0, 1, 2], [0, 2, 3])
    )
    p.write_text(f"solid t\n{facets}endsolid t\n")
    s = read(p)
    assert s.meta["encoding"] == "ascii" and (s.n_vertices, s.n_faces) == (4, 2)


def test_obj_quads_and_mtllib_ignored(tmp_path: Path) -> None:
    secret = tmp_path / "outside.mtl"
    secret.write_text("newmtl leak\n")
    p = tmp_path / "m.obj"
    p.write_text(
        "mtllib outside.mtl\nv 0 0 1\nv 10 0 2\nv 10 10 3\nv 0 10 4\nusemtl leak\nf 1 2 3 4\n"
    )
    s = read(p)
    assert s.n_faces == 2 and s.n_vertices == 4
    assert "mtllib" in s.meta["ignored"]
    np.testing.assert_allclose(np.sort(s.vertices[:, 2]), [1, 2, 3, 4])


def test_off(tmp_path: Path) -> None:
    p = tmp_path / "m.off"
    p.write_text("OFF\n4 1 0\n0 0 1\n10 0 2\n10 10 3\n0 10 4\n4 0 1 2 3\n")
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (4, 2)


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (
        struct.pack("<III", 0x46546C67, 2, total)
        + struct.pack("<II", len(js), 0x4E4F534A) + js
        + struct.pack("<II", len(binary), 0x004E4942) + binary
    )  # fmt: skip


def gltf_doc(n_pos: int, uri: str | None = None) -> dict:
    buf: dict = {"byteLength": n_pos * 12 + 12}
    if uri is not None:
        buf["uri"] = uri
    return {
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0]}], "scene": 0, "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [buf],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": n_pos * 12},
            {"buffer": 0, "byteOffset": n_pos * 12, "byteLength": 12},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n_pos, "type": "VEC3",
             "min": [0, 0, -10], "max": [10, 4, 0]},
            {"bufferView": 1, "componentType": 5125, "count": 3, "type": "SCALAR"},
        ],
    }  # fmt: skip


def test_glb_y_up_becomes_z_up(tmp_path: Path) -> None:
    # glTF (x, y, z) = (east, up, -north): a triangle with heights 1, 2, 4.
    pos = np.array([[0, 1, 0], [10, 2, 0], [10, 4, -10]], dtype="<f4")
    idx = np.array([0, 1, 2], dtype="<u4")
    p = tmp_path / "m.glb"
    p.write_bytes(glb_bytes(gltf_doc(3), pos.tobytes() + idx.tobytes()))
    s = read(p)
    assert s.meta["format"] == "glb"
    np.testing.assert_allclose(np.sort(s.vertices[:, 2]), [1, 2, 4])
    np.testing.assert_allclose(s.vertices[:, 1].max(), 10)


def test_gltf_external_buffer_refused(tmp_path: Path) -> None:
    (tmp_path / "data.bin").write_bytes(b"\0" * 48)
    p = tmp_path / "m.gltf"
    p.write_text(json.dumps(gltf_doc(3, uri="data.bin")))
    with pytest.raises(InputError, match="external file"):
        read(p)
    g = tmp_path / "m.glb"
    g.write_bytes(glb_bytes(gltf_doc(3, uri="../../etc/passwd"), b"\0" * 48))
    with pytest.raises(InputError, match="external file"):
        read(g)


def test_detection_by_content_beats_name(tmp_path: Path) -> None:
    p = tmp_path / "mesh.dat"  # .dat would be a point cloud by name
    write_binary_ply(p, QUAD_V, np.array([[0, 1, 2]]))
    assert detect(p) == "ply"
    q = tmp_path / "fake.ply"
    q.write_text("hello\n")
    with pytest.raises(InputError, match="does not start like one"):
        read(q)
    g = tmp_path / "surfer.grd"
    g.write_bytes(b"DSAA\n3 3\n0 1\n0 1\n0 1\n")
    with pytest.raises(UnsupportedFormat, match="Surfer"):
        read(g)
    r = tmp_path / "blob.bin"
    r.write_bytes(b"\x01\x02\x03\x04" * 10)
    with pytest.raises(UnsupportedFormat):
        read(r)
