"""Geographic coordinates to metres and back.

Elevation meshes in longitude/latitude degrees (spherical ADCIRC grids,
global rasters) must be projected so that horizontal and vertical units
agree. The projection is a UTM zone when the extent fits in one zone,
otherwise a transverse Mercator centred on the data. Its PROJ string is kept
in ``Surface.crs["proj"]`` so that read-off can turn metres back into
longitude and latitude (:func:`to_lonlat`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from .errors import InputError

GEOGRAPHIC = "EPSG:4326"


def looks_geographic(x: np.ndarray, y: np.ndarray) -> bool:
    """Whether x, y can only be longitude and latitude in degrees.

    Parameters
    ----------
    x, y : (n,) float64
        Horizontal coordinates as read.

    Returns
    -------
    bool
        True when every x lies in [-180, 360] and every y in [-90, 90], the
        extent is not a single point, and not every coordinate is a whole
        number (small synthetic or local grids in metres count 0, 1, 2...;
        real degrees have fractions). Callers decide whether the format
        makes degrees plausible at all (a PLY from a CAD tool is metric even
        when it is small).
    """
    if x.size == 0:
        return False
    xmin, xmax = float(np.nanmin(x)), float(np.nanmax(x))
    ymin, ymax = float(np.nanmin(y)), float(np.nanmax(y))
    if not (np.isfinite([xmin, xmax, ymin, ymax]).all()):
        return False
    inside = xmin >= -180.0 and xmax <= 360.0 and ymin >= -90.0 and ymax <= 90.0
    if not inside or not (xmax > xmin or ymax > ymin):
        return False
    whole = bool(np.all(x == np.round(x)) and np.all(y == np.round(y)))
    return not whole


def utm_zone(lon: float) -> int:
    """UTM zone number (1..60) of a longitude in degrees."""
    lon = ((lon + 180.0) % 360.0) - 180.0
    return int(np.floor((lon + 180.0) / 6.0)) % 60 + 1


def choose_projection(lon: np.ndarray, lat: np.ndarray) -> tuple[str, int | None]:
    """PROJ string (and EPSG code, when it has one) for a lon/lat extent.

    Parameters
    ----------
    lon, lat : (n,) float64
        Degrees; longitudes may run past 180 (0..360 grids).

    Returns
    -------
    proj : str
        ``+proj=utm`` when the whole extent lies in one UTM zone (and
        between 80 S and 84 N), else ``+proj=tmerc`` centred on the extent.
    epsg : int or None
        326zz / 327zz for a WGS 84 UTM zone, None for the local projection.
    """
    lo = ((np.asarray(lon, dtype=np.float64) + 180.0) % 360.0) - 180.0
    lon_min, lon_max = float(lo.min()), float(lo.max())
    if lon_max - lon_min > 180.0:
        # Crosses the antimeridian: measure in 0..360 instead.
        lo = np.where(lo < 0, lo + 360.0, lo)
        lon_min, lon_max = float(lo.min()), float(lo.max())
    lat_min, lat_max = float(np.min(lat)), float(np.max(lat))
    zone_a, zone_b = utm_zone(lon_min), utm_zone(lon_max)
    same_hemisphere = lat_min >= 0.0 or lat_max <= 0.0
    if (
        zone_a == zone_b
        and lon_max - lon_min < 6.0
        and same_hemisphere
        and lat_min > -80
        and lat_max < 84
    ):
        south = lat_max <= 0.0 and lat_min < 0.0
        proj = (
            f"+proj=utm +zone={zone_a}{' +south' if south else ''} +datum=WGS84 +units=m +no_defs"
        )
        return proj, (32700 if south else 32600) + zone_a
    lon_0 = 0.5 * (lon_min + lon_max)
    lon_0 = ((lon_0 + 180.0) % 360.0) - 180.0
    lat_0 = 0.5 * (lat_min + lat_max)
    proj = (
        f"+proj=tmerc +lat_0={lat_0:.6f} +lon_0={lon_0:.6f} +k=1 +x_0=0 +y_0=0 "
        "+datum=WGS84 +units=m +no_defs"
    )
    return proj, None


@lru_cache(maxsize=32)
def _transformer(src: str, dst: str) -> Any:
    from pyproj import Transformer

    return Transformer.from_crs(src, dst, always_xy=True)


def project(lon: np.ndarray, lat: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Project lon/lat degrees (WGS 84 assumed) to metres.

    Parameters
    ----------
    lon, lat : (n,) float64
        Degrees.

    Returns
    -------
    x, y : (n,) float64
        Metres in the chosen projection.
    crs : dict
        ``{"kind": "geographic-projected", "proj": ..., "source": "EPSG:4326"}``
        plus ``"epsg"`` when the projection is a UTM zone; the value for
        ``Surface.crs``.
    """
    lon = np.asarray(lon, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
        raise InputError("longitude/latitude contain NaN or infinite values")
    if np.abs(lat).max() > 90.0 or np.abs(lon).max() > 360.0:
        raise InputError(
            f"longitude/latitude out of range: lon {lon.min():.6g}..{lon.max():.6g}, "
            f"lat {lat.min():.6g}..{lat.max():.6g}"
        )
    proj, epsg = choose_projection(lon, lat)
    try:
        x, y = _transformer(GEOGRAPHIC, proj).transform(lon, lat)
    except Exception as exc:  # pyproj's CRSError/ProjError: the extent cannot be projected
        raise InputError(f"longitude/latitude cannot be projected: {str(exc)[:100]}") from None
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InputError("longitude/latitude could not be projected (coordinates out of range)")
    crs: dict[str, Any] = {"kind": "geographic-projected", "proj": proj, "source": GEOGRAPHIC}
    if epsg is not None:
        crs["epsg"] = epsg
    return x, y, crs


def _crs_source(crs: dict[str, Any]) -> str:
    kind = crs.get("kind")
    if kind == "geographic-projected" and crs.get("proj"):
        return str(crs["proj"])
    if kind == "projected":
        if crs.get("epsg"):
            return f"EPSG:{int(crs['epsg'])}"
        if crs.get("wkt"):
            return str(crs["wkt"])
        if crs.get("proj"):
            return str(crs["proj"])
    raise InputError(
        f"coordinates in a {kind or 'unknown'} frame cannot be turned into longitude/latitude"
    )


def can_geolocate(crs: dict[str, Any]) -> bool:
    """Whether :func:`to_lonlat` works for this ``Surface.crs``."""
    try:
        _crs_source(crs)
    except InputError:
        return False
    return True


def to_lonlat(x: np.ndarray, y: np.ndarray, crs: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Metres of a surface's frame back to longitude/latitude degrees.

    Parameters
    ----------
    x, y : (n,) float64 or float
        Coordinates in the frame described by ``crs``.
    crs : dict
        A ``Surface.crs`` of kind ``"geographic-projected"`` or
        ``"projected"`` with ``"epsg"``/``"wkt"``.

    Returns
    -------
    lon, lat : (n,) float64
        Degrees (WGS 84).
    """
    lon, lat = _transformer(_crs_source(crs), GEOGRAPHIC).transform(
        np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    )
    return np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)


def from_lonlat(
    lon: np.ndarray, lat: np.ndarray, crs: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray]:
    """Longitude/latitude degrees into the frame of ``crs`` (inverse of :func:`to_lonlat`).

    Parameters
    ----------
    lon, lat : (n,) float64 or float
        Degrees (WGS 84).
    crs : dict
        A ``Surface.crs`` as for :func:`to_lonlat`.

    Returns
    -------
    x, y : (n,) float64
        Metres in that frame.
    """
    x, y = _transformer(GEOGRAPHIC, _crs_source(crs)).transform(
        np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)
    )
    return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
