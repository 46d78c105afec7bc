"""Regular grids: GeoTIFF, NetCDF (classic and NetCDF-4), ESRI ASCII, npy/npz."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grid_files import write_geotiff
from isohypse import crs as crs_mod
from isohypse.errors import InputError
from isohypse.readers import read

Z = np.array(
    [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0], [10.0, 11.0, 12.0]]
)  # 4 rows, 3 cols


def test_geotiff_pixel_centres_and_epsg(tmp_path: Path) -> None:
    p = tmp_path / "dem.tif"
    write_geotiff(p, Z, compression="zlib")
    s = read(p)
    assert s.crs == {"kind": "projected", "epsg": 32615}
    assert (s.n_vertices, s.n_faces) == (12, 2 * 2 * 3)
    lo, hi = s.bounds()
    assert lo[0] == 500001.0 and hi[0] == 500005.0  # centres: origin + (i + 0.5) * 2
    assert hi[1] == 4000000.0 - 1.5 and lo[1] == 4000000.0 - 1.5 - 9.0
    # Row 0 is the top (north): the value 1 sits at the largest y.
    top = s.vertices[np.argmax(s.vertices[:, 1] + 1e-3 * -s.vertices[:, 0])]
    assert top[2] == 1.0
    assert "faces_flipped" not in s.meta  # grids are wound counter-clockwise already


def test_geotiff_pixel_is_point(tmp_path: Path) -> None:
    p = tmp_path / "pt.tif"
    write_geotiff(p, Z, point=True)
    assert read(p).bounds()[0, 0] == 500000.0


def test_geotiff_nodata_cells_left_out(tmp_path: Path) -> None:
    z = np.full((5, 5), 10.0)
    z[2, 2] = -9999.0
    p = tmp_path / "nd.tif"
    write_geotiff(p, z, nodata="-9999")
    s = read(p)
    assert s.n_vertices == 24
    # The four cells around the hole keep the triangle of their three valid corners.
    assert s.n_faces == 2 * (16 - 4) + 4
    assert s.vertices[:, 2].min() == 10.0  # no spike down to -9999
    assert s.meta["nodata_pixels"] == 1


def test_geotiff_float32_min_is_nodata(tmp_path: Path) -> None:
    z = np.full((4, 4), 5.0, dtype=np.float32)
    z[0, 0] = -3.4028235e38
    p = tmp_path / "f.tif"
    write_geotiff(p, z, nodata="-3.4e+038")
    s = read(p)
    assert s.vertices[:, 2].min() == 5.0 and s.n_vertices == 15


def test_geotiff_geographic_is_projected(tmp_path: Path) -> None:
    p = tmp_path / "geo.tif"
    write_geotiff(p, Z, epsg=4326, geographic=True, origin=(-64.6, 46.3), scale=(0.01, 0.01))
    s = read(p)
    assert s.crs["kind"] == "geographic-projected" and s.crs["epsg"] == 32620
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    assert lon.min() == pytest.approx(-64.595) and lat.max() == pytest.approx(46.295)


def test_geotiff_in_us_feet_is_scaled_and_still_geolocates(tmp_path: Path) -> None:
    p = tmp_path / "ft.tif"
    # EPSG:2271 (NAD83 / Pennsylvania North, US survey feet), as the Pennsylvania
    # sample should have been tagged.
    write_geotiff(p, Z + 1300, epsg=2271, origin=(2473424.0, 645180.8), scale=(12.87, 12.72),
                  linear_units=9003)  # fmt: skip
    s = read(p)
    ft = 1200 / 3937
    assert s.bounds()[0, 0] == pytest.approx((2473424.0 + 12.87 / 2) * ft)
    assert s.vertices[:, 2].min() == pytest.approx(1301 * ft)
    assert s.crs["source_epsg"] == 2271 and "+units=m" in s.crs["proj"]
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    assert lat.mean() == pytest.approx(41.92, abs=0.02) and lon.mean() == pytest.approx(
        -75.89, abs=0.02
    )


def write_nc(
    path: Path, *, fmt: str, lat_desc: bool, packed: bool, depth: bool = False
) -> np.ndarray:
    import netCDF4

    lon = np.linspace(10.0, 10.4, 5)
    lat = np.linspace(45.0, 45.3, 4)
    if lat_desc:
        lat = lat[::-1]
    z = np.add.outer(lat * 100, lon)  # rises to the north
    with netCDF4.Dataset(path, "w", format=fmt) as ds:
        ds.createDimension("lat", lat.size)
        ds.createDimension("lon", lon.size)
        vlat = ds.createVariable("lat", "f8", ("lat",))
        vlat.units = "degrees_north"
        vlon = ds.createVariable("lon", "f8", ("lon",))
        vlon.units = "degrees_east"
        vlat[:], vlon[:] = lat, lon
        name = "depth" if depth else "elevation"
        if packed:
            v = ds.createVariable(name, "i2", ("lat", "lon"), fill_value=np.int16(-32768))
            v.scale_factor = 0.5
            v.add_offset = 4000.0
        else:
            v = ds.createVariable(name, "f4", ("lat", "lon"), fill_value=np.float32(-9999))
        data = np.ma.masked_array(z, mask=np.zeros_like(z, dtype=bool))
        data.mask[0, 0] = True
        v[:] = data
    return z


@pytest.mark.parametrize("fmt", ["NETCDF3_CLASSIC", "NETCDF4"])
def test_netcdf_lonlat_packed_fill(tmp_path: Path, fmt: str) -> None:
    p = tmp_path / "g.nc"
    z = write_nc(p, fmt=fmt, lat_desc=True, packed=True)
    s = read(p)
    assert s.meta["data_model"] == fmt
    assert s.n_vertices == 19  # one filled node left out
    assert s.n_faces == 2 * 12 - 1  # its cell keeps the triangle of the other three
    assert s.crs["kind"] == "geographic-projected"
    lon, lat = crs_mod.to_lonlat(s.vertices[:, 0], s.vertices[:, 1], s.crs)
    # scale_factor/add_offset applied (0.5 m steps) at the right place; no fill value.
    assert np.abs(s.vertices[:, 2] - (lat * 100 + lon)).max() <= 0.25 + 1e-6
    assert z.min() - 1 < s.vertices[:, 2].min()
    # Elevation rises northwards whatever the storage order.
    assert np.corrcoef(lat, s.vertices[:, 2])[0, 1] > 0.99
    assert "faces_flipped" not in s.meta


def test_netcdf_depth_variable_is_negated(tmp_path: Path) -> None:
    p = tmp_path / "d.nc"
    write_nc(p, fmt="NETCDF3_CLASSIC", lat_desc=False, packed=False, depth=True)
    s = read(p)
    assert s.vertices[:, 2].max() < 0
    assert read(p, elevation_up=True).vertices[:, 2].min() > 0


def test_netcdf_gmt_xy_metric(tmp_path: Path) -> None:
    import netCDF4

    p = tmp_path / "xy.grd"  # GMT names NetCDF grids .grd: content decides, not the name
    with netCDF4.Dataset(p, "w", format="NETCDF3_CLASSIC") as ds:
        ds.createDimension("x", 3)
        ds.createDimension("y", 2)
        ds.createVariable("x", "f8", ("x",))[:] = [500000, 500010, 500020]
        ds.createVariable("y", "f8", ("y",))[:] = [4e6, 4e6 + 10]
        ds.createVariable("z", "f4", ("y", "x"))[:] = [[1, 2, 3], [4, 5, 6]]
    s = read(p)
    assert s.crs["kind"] == "local" and s.n_faces == 4
    assert s.bounds()[0, 0] == 500000


def test_netcdf_cf_grid_mapping(tmp_path: Path) -> None:
    import netCDF4
    from pyproj import CRS

    p = tmp_path / "utm.nc"
    with netCDF4.Dataset(p, "w", format="NETCDF4") as ds:
        ds.createDimension("x", 3)
        ds.createDimension("y", 2)
        ds.createVariable("x", "f8", ("x",))[:] = [500000, 500010, 500020]
        ds.createVariable("y", "f8", ("y",))[:] = [4e6, 4e6 + 10]
        gm = ds.createVariable("crs", "i4")
        gm.crs_wkt = CRS.from_epsg(32633).to_wkt()
        v = ds.createVariable("Band1", "f4", ("y", "x"))
        v.grid_mapping = "crs"
        v[:] = [[1, 2, 3], [4, 5, 6]]
    s = read(p)
    assert s.crs["kind"] == "projected" and s.crs["epsg"] == 32633
    lon, _ = crs_mod.to_lonlat(s.vertices[:1, 0], s.vertices[:1, 1], s.crs)
    assert lon[0] == pytest.approx(15.0)


def test_asc_corner_and_nodata(tmp_path: Path) -> None:
    p = tmp_path / "g.asc"
    p.write_text(
        "ncols 3\nnrows 3\nxllcorner 1000\nyllcorner 2000\ncellsize 10\nNODATA_value -9999\n"
        "1 2 3\n4 5 6\n7 8 -9999\n"
    )
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (8, 7)
    lo, hi = s.bounds()
    assert lo[0] == 1005 and hi[1] == 2025  # centres, first row north
    assert s.vertices[np.argmax(s.vertices[:, 1] - s.vertices[:, 0])][2] == 1.0
    # A chequerboard of nodata: every cell has two valid corners, no triangle.
    p.write_text(
        "ncols 3\nnrows 3\nxllcorner 1000\nyllcorner 2000\ncellsize 10\nNODATA_value -9999\n"
        "1 -9999 3\n-9999 5 -9999\n7 -9999 9\n"
    )
    with pytest.raises(InputError, match="no cell"):
        read(p)


def test_asc_hole_removes_its_cells(tmp_path: Path) -> None:
    rows = "\n".join(
        " ".join("-9999" if (r, c) == (2, 2) else "5" for c in range(5)) for r in range(5)
    )
    p = tmp_path / "h.asc"
    p.write_text(
        f"ncols 5\nnrows 5\nxllcenter 0\nyllcenter 0\ncellsize 1\nnodata_value -9999\n{rows}\n"
    )
    s = read(p)
    assert s.n_faces == 2 * 12 + 4 and s.vertices[:, 2].min() == 5


def test_npy_grid_and_points(tmp_path: Path) -> None:
    p = tmp_path / "z.npy"
    np.save(p, Z.T)  # (3, 4): a grid; (n, 3) arrays are points
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (12, 12)
    rng = np.random.default_rng(1)
    pts = np.column_stack(
        [rng.uniform(0, 100, 50), rng.uniform(0, 100, 50), rng.uniform(-5, 5, 50)]
    )
    q = tmp_path / "pts.npy"
    np.save(q, pts)
    s = read(q)
    assert s.n_vertices == 50 and s.n_faces > 50 and s.crs["kind"] == "local"


def test_npz_mesh_with_fields_and_grid_with_axes(tmp_path: Path) -> None:
    p = tmp_path / "m.npz"
    np.savez_compressed(p, vertices=np.array([[0, 0, 0], [1, 0, 1], [1, 1, 2.0]]),
                        faces=np.array([[0, 1, 2]]), salinity=np.array([1.0, 2, 3]))  # fmt: skip
    s = read(p)
    assert s.n_faces == 1 and list(s.fields) == ["salinity"]
    g = tmp_path / "g.npz"
    np.savez(g, z=Z, x=np.array([0.0, 5, 10]), y=np.array([30.0, 20, 10, 0]))
    s = read(g)
    assert s.bounds().tolist() == [[0, 0, 1], [10, 30, 12]]


def test_npy_object_array_refused(tmp_path: Path) -> None:
    p = tmp_path / "o.npy"
    np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(InputError, match="object arrays"):
        read(p)
