"""Polygons of any corner count to triangles, for the mesh formats that store polygons."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def fan(polys: np.ndarray) -> np.ndarray:
    """(m, k) polygons to (m*(k-2), 3) triangles by fanning from the first corner."""
    k = polys.shape[1]
    if k < 3:
        raise InputError(f"faces with {k} corners cannot be triangulated")
    if k == 3:
        return polys
    parts = [polys[:, [0, j, j + 1]] for j in range(1, k - 1)]
    return np.stack(parts, axis=1).reshape(-1, 3)


def polygons_to_triangles(lists: list[np.ndarray]) -> np.ndarray:
    """Variable-length polygons (mixed tri/quad/...) to triangles."""
    lengths = np.fromiter((len(p) for p in lists), dtype=np.int64, count=len(lists))
    out = []
    for k in np.unique(lengths):
        if k < 3:
            continue
        sel = np.flatnonzero(lengths == k)
        out.append(fan(np.array([lists[i] for i in sel], dtype=np.int64)))
    if not out:
        return np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(out)
