"""Explicit contour lines of a triangle mesh at full resolution: the one contour kernel.

:func:`contour` turns a mesh and a list of levels into polylines (linear
interpolation per triangle, segments joined into lines and closed rings);
:func:`choose_levels` makes that list from an interval and offset or checks
a given one. The marching and tracing are in :mod:`.kernel` (numba),
GeoJSON output in :mod:`.geojson`. The CLI (``isohypse contours``), the
HTTP route (``/api/datasets/{id}/contours.geojson``) and the exporter
(``isohypse export --format geojson-contours``) all call :func:`contour`.
"""

from .levels import MAX_LEVELS, choose_levels, parse_levels
from .lines import Contours, ContourTooLarge, contour, warm_up

__all__ = ["MAX_LEVELS", "ContourTooLarge", "Contours", "choose_levels", "contour",
           "parse_levels", "warm_up"]
