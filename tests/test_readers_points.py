"""XYZ/CSV point clouds, triangulated by Delaunay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isohypse import crs as crs_mod
from isohypse.errors import InputError
from isohypse.readers import read


def cloud(n: int = 200, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, 1000, n), rng.uniform(0, 1000, n)
    return np.column_stack([x + 780000, y + 3260000, np.sin(x / 200) * 10, rng.uniform(30, 35, n)])


def test_csv_with_header_and_extra_field(tmp_path: Path) -> None:
    pts = cloud()
    p = tmp_path / "p.csv"
    p.write_text(
        "x,y,z,salinity\n" + "\n".join(",".join(f"{v:.6f}" for v in row) for row in pts) + "\n"
    )
    s = read(p)
    assert s.meta["format"] == "xyz" and s.n_vertices == 200
    assert s.n_faces > 300  # about 2n triangles for n points
    np.testing.assert_allclose(np.sort(s.fields["salinity"]), np.sort(pts[:, 3]), atol=1e-6)
    assert s.crs["kind"] == "local"
    # Every triangle counter-clockwise, none degenerate.
    a, b, c = (s.vertices[s.faces[:, i], :2] for i in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (cross > 0).all()


def test_xyz_whitespace_lonlat_depth(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    lon, lat, d = (
        rng.uniform(-70.2, -70.0, 100),
        rng.uniform(42.0, 42.2, 100),
        rng.uniform(1, 30, 100),
    )
    p = tmp_path / "soundings.xyz"
    p.write_text(
        "# soundings\nlon lat depth\n"
        + "\n".join(f"{a:.6f}\t{b:.6f}  {c:.2f}" for a, b, c in zip(lon, lat, d, strict=True))
    )
    s = read(p)
    assert s.crs["kind"] == "geographic-projected" and s.crs["epsg"] == 32619
    assert s.vertices[:, 2].max() < 0  # depth column negated
    back_lon, back_lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    assert np.sort(back_lon) == pytest.approx(np.sort(np.round(lon, 6)), abs=1e-7)


def test_duplicates_and_collinear(tmp_path: Path) -> None:
    p = tmp_path / "dup.xyz"
    p.write_text("0 0 1\n10 0 2\n0 10 3\n0 0 1\n10 10 4\n")
    s = read(p)
    assert s.n_vertices == 4 and s.n_faces == 2
    q = tmp_path / "line.xyz"
    q.write_text("0 0 1\n1 1 2\n2 2 3\n3 3 4\n")
    with pytest.raises(InputError, match="cannot be triangulated"):
        read(q)


def test_ragged_rows(tmp_path: Path) -> None:
    p = tmp_path / "r.xyz"
    p.write_text("0 0 1\n10 0 2\n0 10\n")
    with pytest.raises(InputError, match="columns"):
        read(p)
