"""``tileset.json`` (3D Tiles 1.1) with ``asset.extras.isohypse``.

Frame: metres of the surface's projected frame, z up; the root's
``transform`` translates to the dataset origin so that every bounding box and
tile content holds small numbers (docs/contracts.md, section 3).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

HISTOGRAM_BINS = 128


@dataclass
class TileRecord:
    """One written tile.

    Attributes
    ----------
    level, code : int
        Quadtree level and Morton code of the cell at that level.
    x, y : int
        Cell column (east) and row (north) at that level.
    geometric_error : float
        Measured vertical error (m).
    local_min, local_max : (3,) float64
        Bounds of the decoded content, tileset-local frame.
    uri : str
        Content path relative to the tileset.
    triangles, bytes : int
    """

    level: int
    code: int
    x: int
    y: int
    geometric_error: float
    local_min: np.ndarray
    local_max: np.ndarray
    uri: str
    triangles: int
    bytes: int
    slope: float = 0.0


def base_interval(zmin: float, zmax: float) -> float:
    """Automatic contour interval ``10 ** floor(log10(zmax - zmin))`` (1 for a flat surface)."""
    r = zmax - zmin
    if not (r > 0 and math.isfinite(r)):
        return 1.0
    return float(10.0 ** math.floor(math.log10(r)))


def histogram(values: np.ndarray, bins: int = HISTOGRAM_BINS) -> dict[str, list[float]]:
    """Histogram over the value range.

    Parameters
    ----------
    values : (n,) float64

    Returns
    -------
    dict
        ``edges`` (bins + 1 floats) and ``counts`` (bins ints).
    """
    lo, hi = float(values.min()), float(values.max())
    if hi <= lo:
        hi = lo + 1.0
    counts, edges = np.histogram(values, bins=bins, range=(lo, hi))
    return {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}


def median_slope(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Horizontal-area-weighted median slope (rise over run) of a tile.

    Refinement judges by it which contour tiers a tile's children can show
    (lines ``D`` apart in height lie ``D / slope`` apart on the ground); the
    viewer and the server renderer both read it from ``tileset.json``, so
    they refine alike. A bounding box's height over its side errs far low on
    rough terrain and refined everything to the leaves.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int

    Returns
    -------
    float
        The slope below which half of the tile's horizontal area lies.
    """
    # A statistic: every k-th face, some 8,000 of them, is plenty (and cheap).
    f = faces[:: max(1, len(faces) // 8192)]
    # rows gathered per face: the cost follows the tile, not the whole surface
    a = vertices[f[:, 0]]
    u = vertices[f[:, 1]] - a
    v = vertices[f[:, 2]] - a
    nx = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    ny = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    area2 = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])  # twice the horizontal area
    with np.errstate(divide="ignore", invalid="ignore"):
        tan = np.hypot(nx, ny) / area2
    ok = np.isfinite(tan) & (area2 > 0)
    # log10 of the slope in 0.01-decade bins from 1e-6 to 1e3
    idx = np.clip(((np.log10(np.clip(tan[ok], 1e-6, 1e3)) + 6.0) * 100.0).astype(np.int64), 0, 899)
    acc = np.bincount(idx, weights=area2[ok], minlength=900)
    total = acc.sum()
    if not total > 0:
        return 0.0
    k = int(np.searchsorted(np.cumsum(acc), 0.5 * total))
    return float(10.0 ** ((k + 0.5) / 100.0 - 6.0))


def _box(lo: np.ndarray, hi: np.ndarray) -> list[float]:
    c = (lo + hi) / 2.0
    h = np.maximum((hi - lo) / 2.0, 1e-3)
    return [float(c[0]), float(c[1]), float(c[2]), float(h[0]), 0.0, 0.0, 0.0, float(h[1]), 0.0, 0.0, 0.0, float(h[2])]


def tileset_dict(records: list[TileRecord], origin: np.ndarray, extras: dict[str, Any], top_error: float) -> dict[str, Any]:
    """The tileset document.

    Parameters
    ----------
    records : list of TileRecord
        All tiles; exactly one at level 0.
    origin : (3,) float64
        Projected-frame translation of the root.
    extras : dict
        ``asset.extras.isohypse``.
    top_error : float
        Tileset geometricError (error of drawing nothing).
    """
    by_key = {(r.level, r.code): r for r in records}

    def node(r: TileRecord) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
        keys = [(r.level + 1, 4 * r.code + k) for k in range(4)]
        kids = [node(by_key[k]) for k in keys if k in by_key]
        # A tile's volume holds its content and its children's volumes.
        lo, hi = r.local_min.copy(), r.local_max.copy()
        for _, klo, khi in kids:
            lo = np.minimum(lo, klo)
            hi = np.maximum(hi, khi)
        d: dict[str, Any] = {
            "boundingVolume": {"box": _box(lo, hi)},
            "geometricError": float(r.geometric_error),
            "refine": "REPLACE",
            "content": {"uri": r.uri},
        }
        if r.slope > 0:
            d["extras"] = {"isohypse": {"slope": float(r.slope)}}
        if kids:
            d["children"] = [k[0] for k in kids]
        return d, lo, hi

    root = node(by_key[(0, 0)])[0]
    o = [float(v) for v in origin]
    root["transform"] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, o[0], o[1], o[2], 1.0]
    return {
        "asset": {"version": "1.1", "generator": "isohypse", "extras": {"isohypse": extras}},
        "geometricError": float(top_error),
        "root": root,
    }


def write_tileset(path: Path, doc: dict[str, Any]) -> int:
    """Write ``tileset.json``; returns its size in bytes."""
    data = json.dumps(doc, separators=(",", ":")).encode()
    path.write_bytes(data)
    return len(data)
