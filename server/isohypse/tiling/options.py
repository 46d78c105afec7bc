"""Knobs of the tiling pipeline, passed explicitly (no global settings)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    """

    tile_triangles: int = 65536
    vertical_tolerance: float = 0.001
    horizontal_tolerance: float = 0.05

    def __post_init__(self) -> None:
        if self.tile_triangles < 16:
            raise ValueError("tile_triangles must be at least 16")
        if not (self.vertical_tolerance > 0 and self.horizontal_tolerance > 0):
            raise ValueError("tolerances must be positive")

    @property
    def vertical_step(self) -> float:
        """Vertical grid step (m); 2.5 % margin below 2 x tolerance for float rounding."""
        return 2.0 * self.vertical_tolerance * 0.975

    @property
    def horizontal_step(self) -> float:
        """Horizontal grid step (m): x and y errors together (a diagonal) within tolerance."""
        return 2.0 * self.horizontal_tolerance / np.sqrt(2.0) * 0.975
