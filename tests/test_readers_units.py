"""Grids in the units they state, nodata left out, pictures refused (issue 9, items 6 and 7)."""

from __future__ import annotations

from pathlib import Path

import httpx
import numpy as np
import pytest

from grid_files import write_cf, write_geotiff, write_gmt_old
from isohypse.cli import main
from isohypse.errors import InputError
from isohypse.readers import read
from isohypse.readers.units import US_FOOT, parse_length
from service_support import run_with_client, test_settings


def cell_counts(valid: np.ndarray) -> tuple[int, int]:
    """Triangles and used nodes the rule gives: 2 per cell of 4 valid corners, 1 per cell of 3.

    Written out cell by cell, independently of the vectorised reader.
    """
    rows, cols = valid.shape
    faces = 0
    used = np.zeros_like(valid)
    for r in range(rows - 1):
        for c in range(cols - 1):
            corners = [(r, c), (r, c + 1), (r + 1, c + 1), (r + 1, c)]
            ok = [rc for rc in corners if valid[rc]]
            if len(ok) >= 3:
                faces += 2 if len(ok) == 4 else 1
                for rc in ok:
                    used[rc] = True
    return faces, int(used.sum())


def info_lines(path: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    main(["info", str(path)])
    return capsys.readouterr().out.splitlines()


def hawaii_km() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A Hawaii-like grid in km: sea floor at -6 km, a 4.205 km summit."""
    lon = np.linspace(-156.0, -155.0, 26)
    lat = np.linspace(19.0, 20.0, 21)
    r = np.hypot(*np.meshgrid(lon + 155.48, lat - 19.80))  # summit on a node
    z = np.maximum(-6.0, 4.205 - 12.0 * r)
    return lon, lat, z


def test_gmt_netcdf_in_km_is_read_in_metres(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lon, lat, z = hawaii_km()
    p = tmp_path / "hawaii.nc"
    write_cf(p, z, lon, lat, units="km", long_name="Topography")
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (26 * 21, 2 * 25 * 20)
    zs = s.vertices[:, 2]
    assert zs.min() == pytest.approx(-6000.0, abs=1e-3)
    assert zs.max() == pytest.approx(z.max() * 1000, rel=1e-6) and zs.max() > 3000
    assert s.meta["units"]["z"] == {"unit": "km", "source": "NetCDF 'units' of z",
                                    "to_metres": 1000.0,
                                    "text": "km (from NetCDF 'units' of z), converted to metres"}  # fmt: skip
    lines = info_lines(p, capsys)
    assert "z units    km (from NetCDF 'units' of z), converted to metres" in lines
    assert any(line.startswith("elevation  -6,000.000 .. 4,205.000 m") for line in lines)
    assert any(line.startswith("x, y units degrees (stated by the file)") for line in lines)


def test_gmt_long_name_unit_and_old_layout(tmp_path: Path) -> None:
    lon, lat, z = hawaii_km()
    p = tmp_path / "ln.nc"
    write_cf(p, z, lon, lat, long_name="Topography [km]")  # GMT: "name [unit]", no 'units'
    s = read(p)
    assert s.vertices[:, 2].min() == pytest.approx(-6000.0, abs=1e-3)
    assert s.meta["units"]["z"]["source"] == "GMT long_name 'Topography [km]' of z"
    # Old GMT layout, projected in km, heights in feet.
    q = tmp_path / "old.grd"
    zz = np.arange(12, dtype=np.float64).reshape(3, 4) * 100.0
    write_gmt_old(q, zz, (100.0, 103.0), (50.0, 52.0), x_units="km", z_units="feet")
    s = read(q)
    assert s.meta["layout"].startswith("GMT")
    assert s.crs["kind"] == "local"
    lo, hi = s.bounds()
    assert (lo[0], hi[0], lo[1], hi[1]) == (100_000.0, 103_000.0, 50_000.0, 52_000.0)
    assert hi[2] == pytest.approx(1100 * 0.3048) and lo[2] == 0.0
    # Row 0 is the north edge: the value 0 sits at the top left.
    assert s.vertices[np.argmin(s.vertices[:, 2])][1] == 52_000.0
    assert s.meta["units"]["xy"]["text"] == "km (from NetCDF 'units' of x_range), converted to metres"
    assert s.meta["units"]["z"]["unit"] == "ft"


def test_unstated_or_non_length_units_are_said(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lon, lat, z = hawaii_km()
    p = tmp_path / "grav.nc"
    write_cf(p, z * 100, lon, lat, units="mGal")
    s = read(p)
    assert s.vertices[:, 2].max() == pytest.approx(z.max() * 100, rel=1e-6)  # kept as stored
    lines = info_lines(p, capsys)
    assert ("z units    'mGal' (from NetCDF 'units' of z) is not a known length unit; values read as "
            "metres") in lines  # fmt: skip
    q = tmp_path / "plain.nc"
    write_cf(q, z, lon, lat, units="user_z_unit")  # GMT's placeholder: nobody said
    assert "z units    not stated; read as metres" in info_lines(q, capsys)


def test_cf_fill_and_missing_values_make_no_vertices(tmp_path: Path) -> None:
    x = np.arange(7) * 10.0 + 500_000
    y = np.arange(6) * 10.0 + 4_000_000
    z = np.add.outer(y - y[0], x - x[0]).astype(np.float32) / 10 + 1.0
    z[2, 2] = -99999.0  # _FillValue
    z[4, 3] = -9999.0  # missing_value
    z[0, 6] = np.nan  # NaN, as GMT writes float grids
    p = tmp_path / "cf.nc"
    write_cf(p, z, x, y, xname="x", yname="y", xy_units="m", _FillValue=np.float32(-99999.0),
             missing_value=np.float32(-9999.0), units="m")  # fmt: skip
    s = read(p)
    valid = np.isfinite(z) & (z > -9000)
    faces, used = cell_counts(valid)
    assert (s.n_vertices, s.n_faces) == (used, faces) == (39, 2 * 30 - 2 * 9 + 9)  # 9 cells lost a corner
    assert s.vertices[:, 2].min() == pytest.approx(float(z[valid].min()))
    assert s.vertices[:, 2].max() == pytest.approx(float(z[valid].max()))
    assert "faces_flipped" not in s.meta  # one-triangle cells wound like the others (y up)
    assert s.meta["nodata"] == {"_FillValue": -99999.0, "missing_value": -9999.0}
    assert s.meta["nodata_nodes"] == 3
    assert s.meta["units"]["z"]["text"] == "m (from NetCDF 'units' of z)"


def island(n: int = 40) -> np.ndarray:
    """An int16 island, ocean coded 0, with a lone pixel, a one-pixel line and an L of three."""
    yy, xx = np.mgrid[0:n, 0:n]
    cone = 300 - 25 * np.hypot(xx - 22, yy - 22)
    z = np.where(cone > 0, cone + 50, 0).astype(np.int16)  # land 50 m and up
    z[2, 2] = 7  # lone pixel
    z[35, 2:5] = 3  # one pixel wide: no triangle
    z[5, 30], z[5, 31], z[6, 30] = 4, 4, 4  # an L: one triangle
    return z


def test_nodata_zero_ocean_leaves_no_speckle(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    z = island()
    p = tmp_path / "kilauea.tif"
    write_geotiff(p, z, nodata="0", dtype=np.int16, scale=(10.0, 10.0))
    s = read(p)
    valid = z != 0
    faces, used = cell_counts(valid)
    assert (s.n_vertices, s.n_faces) == (used, faces)
    assert s.vertices[:, 2].min() == 4  # no cell of ocean, the L's triangle kept
    assert not np.any(s.vertices[:, 2] == 0)
    # The lone pixel and the three of the line form no triangle and are left out.
    assert s.meta["unused_vertices_dropped"] == 4
    assert not np.any(s.vertices[:, 2] == 7) and not np.any(s.vertices[:, 2] == 3)
    assert s.meta["nodata"] == 0.0 and s.meta["nodata_pixels"] == int((z == 0).sum())
    assert "hint" not in s.meta  # the floor is declared nodata
    assert "faces_flipped" not in s.meta  # one-triangle cells wound like the others (y down)
    # The coast is cut through the cells of three land corners, not in whole-cell steps.
    assert faces > 2 * int((valid[:-1, :-1] & valid[1:, :-1] & valid[:-1, 1:] & valid[1:, 1:]).sum())
    lines = info_lines(p, capsys)
    assert "  nodata: 0.0" in lines and "  unused_vertices_dropped: 4" in lines


def test_same_island_without_nodata_tag_is_all_land(tmp_path: Path) -> None:
    # The same grid without GDAL_NODATA: 0 is a height, and every pixel is a vertex.
    p = tmp_path / "plain.tif"
    write_geotiff(p, island(), dtype=np.int16)
    s = read(p)
    assert s.n_vertices == 40 * 40 and s.vertices[:, 2].min() == 0
    share = 100 * (island() == 0).mean()
    assert s.meta["hint"].startswith(f"{share:.1f} % of the valid nodes are exactly 0, the lowest")


@pytest.mark.parametrize(
    ("code", "name", "factor"),
    [(9002, "ft", 0.3048), (9003, "US survey ft", US_FOOT), (9036, "km", 1000.0), (9001, "m", 1.0)],
)
def test_geotiff_vertical_units_key(tmp_path: Path, code: int, name: str, factor: float) -> None:
    z = np.array([[100.0, 200.0, 300.0], [400.0, 500.0, 600.0]])
    p = tmp_path / "v.tif"
    write_geotiff(p, z, linear_units=9001, vertical_units=code)
    s = read(p)
    assert s.vertices[:, 2].min() == pytest.approx(100.0 * factor)
    assert s.vertices[:, 2].max() == pytest.approx(600.0 * factor)
    assert s.bounds()[0, 0] == 500001.0  # x, y stay metres
    note = s.meta["units"]["z"]
    assert note["unit"] == name and note["source"] == f"GeoTIFF VerticalUnitsGeoKey {code}"
    assert note["text"].endswith(", converted to metres") == (factor != 1.0)


def test_geotiff_in_feet_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    z = np.full((4, 5), 1000.0)
    z[0, 0] = 1500.0
    p = tmp_path / "ft.tif"
    write_geotiff(p, z, vertical_units=9002)
    lines = info_lines(p, capsys)
    assert "z units    ft (from GeoTIFF VerticalUnitsGeoKey 9002), converted to metres" in lines
    assert "elevation  304.800 .. 457.200 m  (mean 312.420)" in lines
    assert "x, y units m (from GeoTIFF ProjLinearUnitsGeoKey 9001)" not in lines  # not stated here
    assert "x, y units m (from the axes of EPSG:32615)" in lines


def test_gdal_unittype_scale_offset(tmp_path: Path) -> None:
    meta = ('<GDALMetadata><Item name="OFFSET" sample="0" role="offset">100</Item>'
            '<Item name="SCALE" sample="0" role="scale">0.5</Item>'
            '<Item name="UNITTYPE" sample="0" role="unittype">ft</Item></GDALMetadata>')  # fmt: skip
    p = tmp_path / "g.tif"
    write_geotiff(p, np.array([[0, 10], [20, 30]]), dtype=np.int16, gdal_metadata=meta)
    s = read(p)
    assert s.vertices[:, 2].min() == pytest.approx(100 * 0.3048)
    assert s.vertices[:, 2].max() == pytest.approx(115 * 0.3048)
    assert s.meta["band_scale_offset"] == [0.5, 100.0]
    assert s.meta["units"]["z"]["source"] == "GDAL band UNITTYPE"


RGB_REASON = "RGB (as YCbCr) image (3 bands of uint8, JPEG-compressed) is a picture, not an elevation raster"


def rgb_jpeg(path: Path) -> Path:
    rng = np.random.default_rng(3)
    write_geotiff(path, rng.integers(0, 255, (32, 32, 3)), dtype=np.uint8, photometric="rgb",
                  compression="jpeg")  # fmt: skip
    return path


def test_rgb_jpeg_geotiff_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = rgb_jpeg(tmp_path / "ortho.tif")
    with pytest.raises(InputError, match=r"RGB \(as YCbCr\) image \(3 bands of uint8, JPEG-compressed\)"):
        read(p)
    with pytest.raises(SystemExit) as exc:
        main(["info", str(p)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"ortho.tif: {RGB_REASON}" in err


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"dtype": np.uint8, "photometric": "rgb"}, "RGB image (4 bands of uint8)"),
        ({"dtype": np.uint8, "photometric": "minisblack", "planar": True,
          "planarconfig": "separate"}, "4-band 8-bit image"),
        ({"dtype": np.uint8, "photometric": "minisblack", "single": True, "compression": "jpeg"},
         "image (JPEG-compressed, lossy)"),
        ({"dtype": bool, "photometric": "minisblack", "single": True}, "1-bit black-and-white image"),
        ({"dtype": np.uint8, "photometric": "palette", "single": True,
          "colormap": np.zeros((3, 256), np.uint16)}, "palette (colour-mapped) image"),
    ],
)
def test_other_pictures_are_refused(tmp_path: Path, kwargs: dict, reason: str) -> None:
    shape = (32, 32) if kwargs.pop("single", False) else (32, 32, 4)
    data = np.random.default_rng(1).integers(0, 255, shape)
    if kwargs.pop("planar", False):
        data = np.moveaxis(data, -1, 0)
    p = tmp_path / "pic.tif"
    write_geotiff(p, data, **kwargs)
    with pytest.raises(InputError) as exc:
        read(p)
    assert reason in str(exc.value) and "not an elevation raster" in str(exc.value)


def test_multiband_float_reads_band_one(tmp_path: Path) -> None:
    z = np.stack([np.full((3, 4), 10.0), np.full((3, 4), 99.0)])  # (bands, rows, cols)
    p = tmp_path / "two.tif"
    write_geotiff(p, z, photometric="minisblack", planarconfig="separate")
    s = read(p)
    assert s.meta["bands"] == 2 and s.vertices[:, 2].max() == 10.0


def test_rgb_upload_is_refused_with_4xx(tmp_path: Path) -> None:
    data = rgb_jpeg(tmp_path / "ortho.tif").read_bytes()
    settings = test_settings(tmp_path / "svc")

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        r = await client.post("/api/datasets", files={"file": ("ortho.tif", data)})
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]
        assert detail.startswith(f"ortho.tif: {RGB_REASON}") and "\n" not in detail
        assert list((settings.data_dir / "uploads").iterdir()) == []

    run_with_client(settings, check)


@pytest.mark.parametrize(
    ("text", "name"),
    [("m", "m"), ("Meters", "m"), ("metre", "m"), ("km", "km"), ("kilometres", "km"),
     ("cm", "cm"), ("millimeter", "mm"), ("ft", "ft"), ("feet", "ft"), ("international_foot", "ft"),
     ("US_survey_foot", "US survey ft"), ("ftUS", "US survey ft"), ("US survey feet", "US survey ft"),
     ("m above mean sea level", "m"), ("meters NAVD88", "m"), ("(m)", "m"),
     ("degrees_east", None), ("K", None), ("mGal", None), ("", None), ("z", None)],
)  # fmt: skip
def test_parse_length(text: str, name: str | None) -> None:
    unit = parse_length(text)
    assert (unit.name if unit else None) == name


def boundary_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Total plan length of the edges that belong to one triangle only."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    e = uniq[count == 1]
    return float(np.hypot(*(vertices[e[:, 0], :2] - vertices[e[:, 1], :2]).T).sum())


def test_diagonal_nodata_edge_is_cut_straight(tmp_path: Path) -> None:
    # Data on and below the diagonal of a 21 x 21 grid of 1 m cells, nodata above it.
    n = 21
    rows, cols = np.mgrid[0:n, 0:n]
    z = np.where(rows >= cols, 5.0, -9999.0)
    p = tmp_path / "tri.tif"
    write_geotiff(p, z, nodata="-9999", scale=(1.0, 1.0))
    s = read(p)
    # Cells below the diagonal give two triangles, the cells it crosses one each.
    assert s.n_faces == 2 * ((n - 1) * (n - 2) // 2) + (n - 1)
    legs = 2 * (n - 1)
    # The two legs plus the hypotenuse, not a staircase of 2 * (n - 1) unit steps.
    assert boundary_length(s.vertices, s.faces) == pytest.approx(legs + np.sqrt(2) * (n - 1))


def test_tiepoint_without_geokeys_still_places_pixels(tmp_path: Path) -> None:
    import tifffile

    p = tmp_path / "nokeys.tif"
    tifffile.imwrite(p, np.ones((3, 4), np.float32), extratags=[
        (33550, 12, 3, (5.0, 5.0, 0.0), False),
        (33922, 12, 6, (0.0, 0.0, 0.0, 1000.0, 2000.0, 0.0), False)])  # fmt: skip
    s = read(p)
    assert s.crs == {"kind": "local"} and "georeferencing" not in s.meta
    assert s.bounds()[0, 0] == 1002.5 and s.bounds()[1, 1] == 1997.5


def test_feet_crs_without_unit_key_is_scaled(tmp_path: Path) -> None:
    # EPSG:2271 is defined in US survey feet: without ProjLinearUnitsGeoKey the
    # CRS's own axis unit applies (x, y and, lacking a vertical key, z).
    p = tmp_path / "ft.tif"
    write_geotiff(p, np.full((3, 4), 1300.0), epsg=2271, origin=(2473424.0, 645180.8),
                  scale=(12.87, 12.72))  # fmt: skip
    s = read(p)
    assert s.meta["units"]["xy"]["text"] == (
        "US survey ft (from the axes of EPSG:2271), converted to metres")
    assert s.bounds()[0, 0] == pytest.approx((2473424.0 + 12.87 / 2) * US_FOOT)
    assert s.vertices[:, 2].min() == pytest.approx(1300 * US_FOOT)
    assert s.crs["source_epsg"] == 2271 and "+units=m" in s.crs["proj"]


def test_gdal_internal_mask_is_nodata(tmp_path: Path) -> None:
    # Sea coded 0 and masked by GDAL's internal mask band (NewSubfileType 4), no GDAL_NODATA.
    import tifffile

    z = island()
    p = tmp_path / "masked.tif"
    write_geotiff(p, z, dtype=np.int16)
    with tifffile.TiffWriter(p, append=True) as tw:
        tw.write(z != 0, subfiletype=4, photometric="mask", compression="zlib")
    s = read(p)
    faces, used = cell_counts(z != 0)
    assert (s.n_vertices, s.n_faces) == (used, faces)
    assert s.vertices[:, 2].min() > 0
    assert s.meta["nodata_mask"] == f"GDAL internal mask, {int((z == 0).sum())} pixels masked"


def test_small_grid_in_stated_metres_is_not_taken_for_degrees(tmp_path: Path) -> None:
    x = np.linspace(0.0, 2.5, 6)  # 0.5 m cells: looks like degrees by the numbers alone
    y = np.linspace(0.0, 1.5, 4)
    z = np.add.outer(y, x)
    p = tmp_path / "lab.nc"
    write_cf(p, z, x, y, xname="x", yname="y", xy_units="m")
    s = read(p)
    assert s.crs == {"kind": "local"} and s.bounds()[1, 0] == 2.5
    q = tmp_path / "nounit.nc"
    write_cf(q, z, x, y, xname="x", yname="y", xy_units=None)
    assert read(q).crs["kind"] == "geographic-projected"  # unstated: the numbers decide, as before


@pytest.mark.parametrize("stated", [None, "US survey foot"])
def test_cf_grid_in_feet_crs_is_metres_and_still_geolocates(tmp_path: Path, stated: str | None) -> None:
    import netCDF4
    from pyproj import CRS

    from isohypse import crs as crs_mod

    p = tmp_path / "spcs.nc"
    with netCDF4.Dataset(p, "w") as ds:
        ds.createDimension("x", 4)
        ds.createDimension("y", 3)
        vx = ds.createVariable("x", "f8", ("x",))
        vy = ds.createVariable("y", "f8", ("y",))
        if stated:
            vx.units = vy.units = stated
        vx[:] = 2473424.0 + 12.87 * np.arange(4)  # EPSG:2271, Pennsylvania North, US survey feet
        vy[:] = 645180.8 - 12.72 * np.arange(3)
        gm = ds.createVariable("crs", "i4")
        gm.crs_wkt = CRS.from_epsg(2271).to_wkt()
        v = ds.createVariable("Band1", "f4", ("y", "x"))
        v.grid_mapping = "crs"
        v.units = "ft"
        v[:] = np.full((3, 4), 1300.0)
    s = read(p)
    assert s.meta["units"]["xy"]["unit"] == "US survey ft"
    assert s.bounds()[0, 0] == pytest.approx(2473424.0 * US_FOOT)
    assert s.vertices[:, 2].max() == pytest.approx(1300 * 0.3048)
    assert "+units=m" in s.crs["proj"]
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    assert lat.mean() == pytest.approx(41.92, abs=0.02) and lon.mean() == pytest.approx(-75.89, abs=0.02)
