"""The one type every reader returns and every later step takes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError


@dataclass
class Surface:
    """A triangulated height surface in a metric frame.

    Parameters
    ----------
    vertices : (n, 3) float64
        x, y in metres of a projected frame (never float32: projected
        coordinates reach 10^6..10^7), z elevation in metres, positive up
        (the reader has already applied the source's sign convention).
    faces : (m, 3) int64
        Vertex indices of counter-clockwise triangles (seen from above).
    fields : dict of str to (n,) float64
        Named per-vertex scalar properties (salinity, roughness, ...).
    name : str
        Human name of the source (file stem or title line).
    crs : dict
        How x, y relate to the earth. Keys: ``"kind"`` one of
        ``"projected"`` (source already metric; ``"wkt"`` or ``"epsg"`` when
        known), ``"local"`` (unknown frame) or ``"geographic-projected"``
        (source was lon/lat, projected by :mod:`isohypse.crs`; ``"proj"`` holds
        the PROJ string so read-off can invert it).
    units : str
        Units of x, y and z after reading: ``"m"`` (readers convert every
        length unit a file states; ``meta["units"]`` says what was found).
    meta : dict
        Facts a reader found (title line, format, boundary counts, nodata).
        ``meta["units"]`` has ``"xy"`` and ``"z"`` notes: ``unit`` found (or
        None), ``source`` (where the file says it), ``to_metres`` (factor
        applied) and ``text``, the line ``isohypse info`` prints.
    """

    vertices: np.ndarray
    faces: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    name: str = "surface"
    crs: dict[str, Any] = field(default_factory=lambda: {"kind": "local"})
    units: str = "m"
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def bounds(self) -> np.ndarray:
        """(2, 3) float64: min and max corner."""
        return np.vstack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def validate(self) -> Surface:
        """Check shapes, finiteness and index range; raise InputError with one line.

        Returns self, so readers can ``return Surface(...).validate()``.
        """
        v, f = self.vertices, self.faces
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError(f"vertices must be (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise InputError(f"faces must be (m, 3), got {f.shape}")
        if v.shape[0] < 3:
            raise InputError(f"surface has {v.shape[0]} vertices, needs at least 3")
        if f.shape[0] == 0:
            raise InputError("surface has no faces")
        if not np.isfinite(v).all():
            bad = int((~np.isfinite(v)).any(axis=1).sum())
            raise InputError(f"{bad} vertices have NaN or infinite coordinates")
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise InputError(
                f"face indices out of range: {int(f.min())}..{int(f.max())} "
                f"for {v.shape[0]} vertices"
            )
        for name, values in self.fields.items():
            if values.shape != (v.shape[0],):
                raise InputError(f"field {name!r} has shape {values.shape}, expected ({v.shape[0]},)")
        self.vertices = np.ascontiguousarray(v, dtype=np.float64)
        self.faces = np.ascontiguousarray(f, dtype=np.int64)
        return self
