"""ADCIRC/SCHISM grids and SMS 2DM meshes, generated in tmp_path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isohypse.errors import InputError
from isohypse.readers import detect, read


def fort14(nodes: list[str], elements: list[str], tail: str = "", title: str = "test grid") -> str:
    return (
        f"{title}\n{len(elements)} {len(nodes)}\n"
        + "\n".join(nodes)
        + "\n"
        + "\n".join(elements)
        + "\n"
        + tail
    )


NODES = ["1 500000.0 4000000.0 5.0", "2 500100.0 4000000.0 -2.5", "3 500100.0 4000100.0 1.0E+01",
         "4 500000.0 4000100.0 0.0"]  # fmt: skip
ELEMS = ["1 3 1 2 3", "2 3 1 3 4"]
# One open boundary of 2 nodes, one land boundary of 3 nodes: these lines
# look like node lines and must not be read as nodes.
BOUNDARIES = (
    "1 = Number of open boundaries\n2 = Total number of open boundary nodes\n2\n1\n2\n"
    "1 = Number of land boundaries\n3 = Total number of land boundary nodes\n3 0\n2\n3\n4\n"
)


def test_metric_fort14_depth_to_elevation(tmp_path: Path) -> None:
    p = tmp_path / "fort.14"
    p.write_text(fort14(NODES, ELEMS, BOUNDARIES))
    assert detect(p) == "adcirc"
    s = read(p)
    np.testing.assert_allclose(s.vertices[:, 2], [-5.0, 2.5, -10.0, 0.0])
    assert s.crs == {"kind": "local"}  # metres already, not projected
    assert s.name == "test grid"
    assert s.meta["open_boundaries"] == 1 and s.meta["open_boundary_nodes"] == 2
    assert s.meta["land_boundaries"] == 1 and s.meta["land_boundary_nodes"] == 3
    up = read(p, elevation_up=True)
    np.testing.assert_allclose(up.vertices[:, 2], [5.0, -2.5, 10.0, 0.0])


def test_fortran_notation_and_spherical(tmp_path: Path) -> None:
    nodes = ["1 -0.127299530850E+03 0.431766772800E+02 3025.122",
             "2 -0.127084674450D+03 0.432504720800D+02 3653.238",
             "3 -0.127238308530E+03 0.433660346200E+02 2803.785"]  # fmt: skip
    p = tmp_path / "hgrid.gr3"
    p.write_text(fort14(nodes, ["1 3 1 2 3"]))
    s = read(p)
    assert s.meta["format"] == "schism-gr3"
    assert s.crs["kind"] == "geographic-projected"
    assert s.meta["lonlat_bounds"][0] == pytest.approx([-127.29953085, 43.176677280])
    assert s.vertices[:, 2].max() == pytest.approx(-2803.785)


def test_sparse_ids_and_quads(tmp_path: Path) -> None:
    nodes = ["10 0 0 1", "20 100 0 1", "30 100 100 1", "40 0 100 1", "50 200 0 1"]
    elems = ["1 4 10 20 30 40", "2 3 20 50 30"]
    p = tmp_path / "q.grd"
    p.write_text(fort14(nodes, elems))
    s = read(p)
    assert s.n_faces == 3
    tri = {tuple(sorted(f)) for f in s.faces.tolist()}
    assert tri == {(0, 1, 2), (0, 2, 3), (1, 2, 4)}


def test_element_refers_to_missing_node(tmp_path: Path) -> None:
    p = tmp_path / "bad.14"
    p.write_text(fort14(NODES, ["1 3 1 2 9", "2 3 1 3 4"]))
    with pytest.raises(InputError, match="out of range"):
        read(p)


def test_large_grid_with_fortran_exponents(tmp_path: Path) -> None:
    # Correctness of the vectorised block parse on a larger grid; timings are measured, not asserted.
    n = 200
    xs, ys = np.meshgrid(np.arange(n) * 10.0, np.arange(n) * 10.0)
    depth = (xs + ys).ravel() / 100
    k = np.arange(n * n).reshape(n, n)[:-1, :-1].ravel() + 1
    tris = np.concatenate(
        [np.column_stack([k, k + 1, k + n + 1]), np.column_stack([k, k + n + 1, k + n])]
    )
    p = tmp_path / "big.14"
    with open(p, "w") as fh:
        fh.write(f"big\n{len(tris)} {n * n}\n")
        table = np.column_stack([np.arange(1, n * n + 1), xs.ravel(), ys.ravel(), depth])
        np.savetxt(fh, table, fmt=["%d", "%.3f", "%.3f", "%.10E"])
        np.savetxt(
            fh,
            np.column_stack([np.arange(1, len(tris) + 1), np.full(len(tris), 3), tris]),
            fmt="%d",
        )
        fh.write("0\n0\n0\n0\n")
    s = read(p)
    assert s.n_vertices == n * n and s.n_faces == 2 * (n - 1) ** 2
    np.testing.assert_allclose(s.vertices[:, 2], -depth)


def test_sms_2dm(tmp_path: Path) -> None:
    p = tmp_path / "m.2dm"
    p.write_text(
        'MESH2D\nMESHNAME "test"\nE3T 1 1 2 3 1\nE4Q 2 2 5 6 3 1\n'
        "ND 1 0.0 0.0 5.0\nND 2 10.0 0.0 4.0\nND 3 10.0 10.0 3.0\nND 5 20.0 0.0 2.0\nND 6 20.0 10.0 1.0\n"
        'NS 1 2 -3\nBEGPARAMDEF\nGM "Mesh"\nENDPARAMDEF\n'
    )
    assert detect(p) == "2dm"
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (5, 3)
    assert s.meta["quads"] == 1 and s.meta["triangles"] == 1
    np.testing.assert_allclose(np.sort(s.vertices[:, 2]), [-5, -4, -3, -2, -1])
    assert read(p, elevation_up=True).vertices[:, 2].min() == 1.0


def test_2dm_missing_node(tmp_path: Path) -> None:
    p = tmp_path / "bad.2dm"
    p.write_text("MESH2D\nE3T 1 1 2 7 1\nND 1 0 0 0\nND 2 1 0 0\nND 3 1 1 0\n")
    with pytest.raises(InputError, match="no ND card"):
        read(p)
