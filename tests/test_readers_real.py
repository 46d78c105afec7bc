"""Every real sample reads with the counts, ranges, signs and CRS its SOURCE.md states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isohypse import crs as crs_mod
from isohypse.readers import describe, read

# path, format, vertices, faces, elevation min, max (after the sign convention)
MESHES = [
    ("albemarle-pamlico-adcirc/fort.14", "adcirc", 22425, 41330, -8.182, 0.0),
    ("columbia-river-corie-schism/hgrid.gr3", "schism-gr3", 20641, 38960, -4601.0, 10.0),
    ("galveston-bay-adcirc/fort.14", "adcirc", 12024, 23653, -23.674, 24.820),
    ("mississippi-river-adcirc/ms-riv.grd", "adcirc", 15094, 27191, -42.095, 8.481),
]
LONLAT = {
    "albemarle-pamlico-adcirc/fort.14": (-77.0598, -75.4698, 34.6443, 36.2912),
    "columbia-river-corie-schism/hgrid.gr3": (-128.0277, -122.2762, 39.0105, 50.0719),
    "galveston-bay-adcirc/fort.14": (-95.2324, -94.3199, 28.9000, 29.7800),
    "mississippi-river-adcirc/ms-riv.grd": (-90.8396, -90.2996, 29.9233, 30.0942),
}


@pytest.mark.parametrize(("rel", "fmt", "nv", "nf", "zmin", "zmax"), MESHES)
def test_coastal_grids(
    real_data: Path, rel: str, fmt: str, nv: int, nf: int, zmin: float, zmax: float
) -> None:
    s = read(real_data / rel)
    assert s.meta["format"] == fmt
    assert (s.n_vertices, s.n_faces) == (nv, nf)
    z = s.vertices[:, 2]
    # Depth positive down becomes elevation positive up.
    assert z.min() == pytest.approx(zmin, abs=1e-3)
    assert z.max() == pytest.approx(zmax, abs=1e-3)
    assert s.crs["kind"] == "geographic-projected"
    # Projected to metres: extents of tens to hundreds of km, not degrees.
    ext = s.bounds()[1, :2] - s.bounds()[0, :2]
    assert (ext > 10_000).all() and (ext < 2_000_000).all()
    # The PROJ string inverts back onto the stated lon/lat extent.
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    lo0, lo1, la0, la1 = LONLAT[rel]
    assert lon.min() == pytest.approx(lo0, abs=1e-4) and lon.max() == pytest.approx(lo1, abs=1e-4)
    assert lat.min() == pytest.approx(la0, abs=1e-4) and lat.max() == pytest.approx(la1, abs=1e-4)
    # SOURCE.md: every element counter-clockwise, none flipped.
    assert "faces_flipped" not in s.meta
    assert s.vertices.dtype == np.float64 and s.faces.dtype == np.int64


def test_sign_conventions(real_data: Path) -> None:
    gal = read(real_data / "galveston-bay-adcirc/fort.14")
    assert (gal.vertices[:, 2] > 0).sum() == 4875  # SOURCE: 4,875 negative depths = land
    assert gal.vertices[:, 2].mean() == pytest.approx(-3.98, abs=0.01)
    ms = read(real_data / "mississippi-river-adcirc/ms-riv.grd")
    assert (ms.vertices[:, 2] > 0).sum() == 8487
    up = read(real_data / "mississippi-river-adcirc/ms-riv.grd", elevation_up=True)
    np.testing.assert_array_equal(up.vertices[:, 2], -ms.vertices[:, 2])
    col = read(real_data / "columbia-river-corie-schism/hgrid.gr3")
    assert (col.vertices[:, 2] > 0).sum() == 843


def test_projection_choice(real_data: Path) -> None:
    # Extents inside one UTM zone get it; the Columbia grid spans zones 9-10.
    assert read(real_data / "galveston-bay-adcirc/fort.14").crs["epsg"] == 32615
    assert read(real_data / "albemarle-pamlico-adcirc/fort.14").crs["epsg"] == 32618
    col = read(real_data / "columbia-river-corie-schism/hgrid.gr3")
    assert "epsg" not in col.crs and "+proj=tmerc" in col.crs["proj"]


def test_boundaries_are_not_nodes(real_data: Path) -> None:
    col = read(real_data / "columbia-river-corie-schism/hgrid.gr3")
    assert col.meta["open_boundaries"] == 4
    assert col.meta["land_boundaries"] > 0
    alb = read(real_data / "albemarle-pamlico-adcirc/fort.14")
    assert alb.meta["open_boundaries"] == 0


def test_stl_big_float32(real_data: Path) -> None:
    s = read(real_data / "pennsylvania-terrain-stl/example.stl")
    assert s.meta["format"] == "stl"
    assert (s.n_vertices, s.n_faces) == (1748, 3330)  # corners welded
    lo, hi = s.bounds()
    assert lo[0] == pytest.approx(2_473_424, abs=1) and hi[0] == pytest.approx(2_474_003, abs=1)
    assert lo[1] == pytest.approx(644_710, abs=1) and hi[1] == pytest.approx(645_181, abs=1)
    assert lo[2] == pytest.approx(1273.18, abs=0.01) and hi[2] == pytest.approx(1345.72, abs=0.01)
    assert s.vertices.dtype == np.float64


def test_minnesota_geotiff(real_data: Path) -> None:
    s = read(real_data / "minnesota-lidar-dem-geotiff/dem.tif")
    assert s.crs == {"kind": "projected", "epsg": 26915, "citation": s.crs["citation"]}
    assert (s.n_vertices, s.n_faces) == (160_000, 2 * 399 * 399)
    lo, hi = s.bounds()
    # Upper-left corner 429252.313 E 5150885.425 N; vertices at pixel centres.
    assert lo[0] == pytest.approx(429252.313 + 0.5, abs=1e-3)
    assert hi[1] == pytest.approx(5150885.425 - 0.5, abs=1e-3)
    assert hi[0] - lo[0] == pytest.approx(399.0)
    assert lo[2] == pytest.approx(379.66, abs=0.01) and hi[2] == pytest.approx(410.76, abs=0.01)
    assert s.vertices[:, 2].mean() == pytest.approx(395.03, abs=0.01)
    lon, lat = crs_mod.to_lonlat(s.vertices[:1, 0], s.vertices[:1, 1], s.crs)
    assert lat[0] == pytest.approx(46.506, abs=0.01) and lon[0] == pytest.approx(-93.920, abs=0.01)


def test_shediac_geotiff(real_data: Path) -> None:
    s = read(real_data / "shediac-nb-topobathy-geotiff/TopoBathy.tif")
    assert s.crs["epsg"] == 32620
    assert (s.n_vertices, s.n_faces) == (8900, 2 * 88 * 99)
    z = s.vertices[:, 2]
    assert z.min() == pytest.approx(-4.753, abs=1e-3) and z.max() == pytest.approx(11.603, abs=1e-3)
    assert (z < 0).mean() == pytest.approx(0.497, abs=0.005)
    # Sea on the north side: the northern half is lower than the southern.
    y = s.vertices[:, 1]
    assert z[y > np.median(y)].mean() < z[y < np.median(y)].mean()
    lo, hi = s.bounds()
    assert lo[0] == pytest.approx(383101.25 + 9.9775 / 2, abs=0.01)
    assert hi[1] == pytest.approx(5122489.26 - 9.99 / 2, abs=0.01)


def test_pennsylvania_geotiff_in_feet(real_data: Path) -> None:
    s = read(real_data / "pennsylvania-terrain-stl/example.tif")
    # Tagged EPSG:32128 (metres) but the numbers only fit in US survey feet.
    assert s.meta["units"]["xy"]["unit"] == "US survey ft"
    assert s.meta["units"]["z"]["unit"] == "US survey ft"  # no vertical unit: as x, y
    assert (s.n_vertices, s.n_faces) == (46 * 38, 2 * 45 * 37)
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    assert lat.mean() == pytest.approx(41.92, abs=0.02) and lon.mean() == pytest.approx(
        -75.89, abs=0.02
    )
    z = s.vertices[:, 2]
    assert 380 < z.min() < z.max() < 420  # 1273..1346 ft


def test_france_italy_netcdf(real_data: Path) -> None:
    s = read(real_data / "france-italy-etopo2-netcdf/FR+IT.nc")
    assert s.meta["data_model"] == "NETCDF4" and s.meta["registration"] == "pixel"
    assert (s.n_vertices, s.n_faces) == (397_800, 2 * 779 * 509)
    z = s.vertices[:, 2]
    assert z.min() == -5035 and z.max() == 4086
    assert (z < 0).mean() == pytest.approx(0.385, abs=0.001)
    assert s.crs["kind"] == "geographic-projected"
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    assert lon.min() == pytest.approx(-5.98333, abs=1e-4) and lon.max() == pytest.approx(
        19.98333, abs=1e-4
    )
    assert lat.min() == pytest.approx(35.01667, abs=1e-4) and lat.max() == pytest.approx(
        51.98333, abs=1e-4
    )
    # Latitude ascends in the file: the north (Alps, France) must end up at large y.
    north = s.vertices[lat > 45.5, 2]
    assert north.mean() > 0
    assert "faces_flipped" not in s.meta


def test_describe_every_sample(real_data: Path) -> None:
    files = sorted(p for p in real_data.rglob("*") if p.is_file() and p.name != "SOURCE.md")
    assert len(files) == 9
    for f in files:
        d = describe(f)
        assert d["vertices"] > 1000 and d["faces"] > 1000, f
        assert d["elevation"]["min"] < d["elevation"]["max"], f


def test_grid_samples_say_their_units_and_nodata(real_data: Path) -> None:
    # ETOPO2 via GMT: lon/lat degrees, no 'units' on z (metres by SOURCE.md), _FillValue unused.
    fr = read(real_data / "france-italy-etopo2-netcdf/FR+IT.nc")
    assert fr.meta["units"]["z"]["text"] == "not stated; read as metres"
    assert fr.meta["units"]["xy"]["unit"] == "degrees"
    assert fr.meta["nodata"] == {"_FillValue": -32768.0} and fr.meta["nodata_nodes"] == 0
    assert fr.meta["layout"].startswith("COARDS/CF")
    # Both GeoTIFFs: metres by ProjLinearUnitsGeoKey 9001, no vertical unit key,
    # GDAL_NODATA near the float32 minimum and no pixel carrying it.
    for rel, nodata in (("minnesota-lidar-dem-geotiff/dem.tif", -3.402823e38),
                        ("shediac-nb-topobathy-geotiff/TopoBathy.tif", -3.4e38)):  # fmt: skip
        s = read(real_data / rel)
        assert s.meta["units"]["xy"]["text"] == "m (from GeoTIFF ProjLinearUnitsGeoKey 9001)", rel
        assert s.meta["units"]["z"]["text"] == "not stated; read as metres", rel
        assert s.meta["nodata"] == pytest.approx(nodata, rel=1e-6) and s.meta["nodata_pixels"] == 0
        assert "unused_vertices_dropped" not in s.meta and "hint" not in s.meta
    assert "hint" not in fr.meta
