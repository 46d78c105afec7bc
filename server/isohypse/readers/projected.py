"""The length unit of a projected CRS, and the same CRS once its coordinates are metres.

GeoTIFF and NetCDF grids may be projected in feet (US state planes) or km;
readers scale x, y to metres and must then describe the scaled coordinates
with a CRS in metres, or read-off would invert them wrongly.
"""

from __future__ import annotations

import re
import warnings
from typing import Any

from .units import EPSG_UNITS, Length


def _pyproj_crs(crs: dict[str, Any]) -> Any:
    from pyproj import CRS

    if crs.get("epsg"):
        return CRS.from_epsg(int(crs["epsg"]))
    if crs.get("wkt"):
        return CRS.from_wkt(str(crs["wkt"]))
    return None


def axis_unit(crs: dict[str, Any]) -> Length | None:
    """The unit of the first axis of a projected CRS (``epsg`` or ``wkt``), or None."""
    try:
        parsed = _pyproj_crs(crs)
        info = parsed.axis_info if parsed is not None else None
    except Exception:  # unknown code or unparseable WKT: unit unknown
        return None
    if not info:
        return None
    factor = float(info[0].unit_conversion_factor)
    known = [u for u in EPSG_UNITS.values() if abs(u.metres - factor) < 1e-12 * u.metres]
    return known[0] if known else Length(info[0].unit_name, factor)


def metric_crs(crs: dict[str, Any]) -> dict[str, Any]:
    """The CRS of coordinates scaled from the CRS's own unit to metres.

    A CRS whose own unit is the metre (a mis-tagged one) is kept; one defined
    in another unit is rewritten as a PROJ string in metres (``proj``), the
    original kept as ``source_epsg`` or ``source_wkt``.
    """
    try:
        parsed = _pyproj_crs(crs)
        if parsed is None:
            return crs
        unit = parsed.axis_info[0].unit_conversion_factor if parsed.axis_info else 1.0
        if abs(unit - 1.0) < 1e-12:
            return crs
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            proj4 = parsed.to_proj4()
    except Exception:  # unknown code: keep what the file says
        return crs
    proj4 = re.sub(r"\+(units|to_meter|vunits)=\S+", "", proj4)
    out = {k: v for k, v in crs.items() if k not in ("epsg", "wkt")}
    out["proj"] = " ".join(proj4.split()) + " +units=m"
    if crs.get("epsg"):
        out["source_epsg"] = int(crs["epsg"])
    elif crs.get("wkt"):
        out["source_wkt"] = str(crs["wkt"])
    return out
