"""Knobs of the tiling pipeline, passed explicitly (no global settings)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class TilingOptions:
    """Sizes and tolerances of a build.

    Parameters
    ----------
    tile_triangles : int
        Target number of triangles per tile. Leaves are made small enough that
        the root, simplified by a quarter per level, has at most about this
        many; the default (64k) matches the issue's root bound.
    vertical_tolerance : float
        Largest allowed difference (m) between a leaf vertex's decoded
        elevation and the source. The vertical grid step is just under twice
        this (rounding to the nearest step errs by at most half a step).
    horizontal_tolerance : float
        Largest allowed horizontal distance (m) of a decoded leaf vertex from
        the source (x and y errors combined).
    vertex_shading : bool
        Store every level's smooth normals and steepest incident slopes in
        its tiles (``NORMAL``, ``_SLOPE``: seam-consistent hill shading and
        line density); False writes the tiles of before, smaller, whose
        readers rebuild both from each tile alone.
    normal_bits : int
        Bits per octahedral component of ``NORMAL`` (2..16; above 8 the
        elements take 8 bytes). The stored normal lives in the space of the
        quantised positions, squeezed by the ratio of horizontal to vertical
        grid step (35 by default), which multiplies its angular error
        on steep ground: 16 bits keep the true normal within about 0.05
        degrees (BENCHMARKS.md).
    georeference : bool
        Place a surface that has a CRS on the earth (:mod:`.georef`: tile
        positions in an earth-centred frame, elevation in ``_H``); False
        writes the projected-frame tiles of before. A surface without a CRS
        stays local either way.
    """

    tile_triangles: int = 65536
    vertical_tolerance: float = 0.001
    horizontal_tolerance: float = 0.05
    vertex_shading: bool = True
    normal_bits: int = 16
    georeference: bool = True

    def __post_init__(self) -> None:
        if self.tile_triangles < 16:
            raise ValueError("tile_triangles must be at least 16")
        if not (self.vertical_tolerance > 0 and self.horizontal_tolerance > 0):
            raise ValueError("tolerances must be positive")
        if not 2 <= self.normal_bits <= 16:
            raise ValueError("normal_bits must be 2..16")

    @property
    def vertical_step(self) -> float:
        """Vertical grid step (m); 2.5 % margin below 2 x tolerance for float rounding."""
        return 2.0 * self.vertical_tolerance * 0.975

    @property
    def horizontal_step(self) -> float:
        """Horizontal grid step (m): x and y errors together (a diagonal) within tolerance."""
        return 2.0 * self.horizontal_tolerance / math.sqrt(2.0) * 0.975
