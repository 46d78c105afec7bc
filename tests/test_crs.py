"""Lon/lat detection, projection choice and the round trip back to degrees."""

from __future__ import annotations

import numpy as np
import pytest

from isohypse import crs
from isohypse.errors import InputError


def test_looks_geographic() -> None:
    assert crs.looks_geographic(np.array([-95.2, -94.3]), np.array([28.9, 29.78]))
    assert crs.looks_geographic(np.array([350.5, 359.5]), np.array([-10.25, 10.5]))  # 0..360 grids
    assert not crs.looks_geographic(np.array([780000.0, 790000.0]), np.array([3.26e6, 3.27e6]))
    assert not crs.looks_geographic(
        np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0])
    )  # whole numbers
    assert not crs.looks_geographic(
        np.array([10.5, 10.5]), np.array([45.5, 45.5])
    )  # a single point
    assert not crs.looks_geographic(
        np.array([-10.5, 10.5]), np.array([95.5, 96.0])
    )  # latitude past 90


@pytest.mark.parametrize(
    ("lon", "lat", "epsg"),
    [
        ((-95.23, -94.32), (28.9, 29.78), 32615),
        ((-90.84, -90.30), (29.92, 30.09), 32615),
        ((-77.06, -75.47), (34.64, 36.29), 32618),
        ((150.1, 151.2), (-34.2, -33.5), 32756),  # southern hemisphere
    ],
)
def test_utm_when_one_zone_holds_the_extent(lon: tuple, lat: tuple, epsg: int) -> None:
    proj, code = crs.choose_projection(np.array(lon), np.array(lat))
    assert code == epsg and "+proj=utm" in proj


def test_local_tm_when_zones_are_crossed() -> None:
    proj, code = crs.choose_projection(np.array([-128.03, -122.28]), np.array([39.0, 50.07]))
    assert code is None
    assert "+proj=tmerc" in proj and "+lon_0=-125.155000" in proj and "+lat_0=44.535000" in proj
    # Crossing the equator also leaves UTM.
    _, code = crs.choose_projection(np.array([10.1, 10.5]), np.array([-0.5, 0.5]))
    assert code is None


def test_antimeridian() -> None:
    proj, _ = crs.choose_projection(np.array([179.0, -179.0]), np.array([-17.0, -16.0]))
    assert "+lon_0=180.000000" in proj or "+lon_0=-180.000000" in proj


def test_round_trip_and_metric_scale() -> None:
    rng = np.random.default_rng(0)
    lon = rng.uniform(-95.2, -94.3, 1000)
    lat = rng.uniform(28.9, 29.8, 1000)
    x, y, info = crs.project(lon, lat)
    assert info["kind"] == "geographic-projected" and info["epsg"] == 32615
    back_lon, back_lat = crs.to_lonlat(x, y, info)
    np.testing.assert_allclose(back_lon, lon, atol=1e-9)
    np.testing.assert_allclose(back_lat, lat, atol=1e-9)
    fx, fy = crs.from_lonlat(lon, lat, info)
    np.testing.assert_allclose(fx, x, atol=1e-6)
    # One degree of latitude is about 111 km in the projected frame.
    x0, y0, _ = crs.project(np.array([-95.0, -95.0]), np.array([29.0, 30.0]))
    assert np.hypot(x0[1] - x0[0], y0[1] - y0[0]) == pytest.approx(110_860, rel=0.005)


def test_projected_epsg_to_lonlat() -> None:
    lon, lat = crs.to_lonlat(
        np.array([500000.0]), np.array([0.0]), {"kind": "projected", "epsg": 32615}
    )
    assert lon[0] == pytest.approx(-93.0) and lat[0] == pytest.approx(0.0, abs=1e-9)
    assert crs.can_geolocate({"kind": "projected", "epsg": 32615})


def test_local_frame_cannot_be_geolocated() -> None:
    assert not crs.can_geolocate({"kind": "local"})
    with pytest.raises(InputError, match="local"):
        crs.to_lonlat(np.array([0.0]), np.array([0.0]), {"kind": "local"})


def test_utm_zone() -> None:
    assert crs.utm_zone(-180.0) == 1 and crs.utm_zone(179.9) == 60
    assert crs.utm_zone(-93.0) == 15 and crs.utm_zone(7.0) == 32
