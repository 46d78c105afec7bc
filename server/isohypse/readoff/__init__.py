"""Quantitative read-off on the full-resolution mesh: profiles, distances, areas, volumes, and their error bound."""

from .error import ReadoffError, horizontal_error, readoff_bound, readoff_error
from .measure import MeshSet, measure_line, measure_polygon

__all__ = ["MeshSet", "ReadoffError", "horizontal_error", "measure_line", "measure_polygon", "readoff_bound",
           "readoff_error"]
