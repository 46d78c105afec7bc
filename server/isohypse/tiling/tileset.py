"""``tileset.json`` (3D Tiles 1.1) with ``asset.extras.isohypse``.

Frame (docs/contracts.md, section 3): for a surface with a CRS, the
earth-centred frame F of :mod:`.georef` (the root's ``transform`` is F ->
ECEF, bounding boxes are in F); for a local one, metres of the surface's
frame, z up, the root translated to the dataset origin. Either way each tile
also carries what Isohypse's readers draw in, the projected frame:
``extras.isohypse.box`` (tileset-local, relative to the origin) and the
vertical deviation ``verticalError``; the root's ``extras.isohypse.transform``
is the translation to the origin.

``geometricError`` has the specification's meaning: a tile's is the largest
vertical deviation from full resolution of it and of every tile under it
(skipping it to draw its children can only make the picture better, never
worse: it never grows from parent to child), and the tileset's is the
surface's horizontal diagonal (drawing nothing at all misses the whole surface).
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
        Bounds of the decoded content, tileset-local projected frame.
    frame_min, frame_max : (3,) float64 or None
        Bounds of the decoded content in frame F (georeferenced tilesets).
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
    frame_min: np.ndarray | None = None
    frame_max: np.ndarray | None = None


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


SCHEMA_ID = "isohypse"


def metadata(georef: dict[str, Any] | None, crs: dict[str, Any], origin: np.ndarray) -> tuple[dict[str, Any], dict[str, Any]]:
    """The 3D Tiles 1.1 ``schema`` and tileset ``metadata`` declaring the frame.

    Parameters
    ----------
    georef : dict or None
        ``asset.extras.isohypse.georef`` (None for a local surface).
    crs : dict
        ``Surface.crs``.
    origin : (3,) float64
        Projected-frame origin of the tileset.

    Returns
    -------
    schema, metadata : dict
    """
    props: dict[str, Any] = {
        "frame": {"type": "STRING", "description": "earth-centred (EPSG:4978), or local: placed nowhere on earth"},
        "sourceCrs": {"type": "STRING", "description": "CRS of the source's horizontal coordinates"},
        "projection": {"type": "STRING", "description": "CRS of Isohypse's map frame (projected metres)"},
        "origin": {"type": "SCALAR", "componentType": "FLOAT64", "array": True, "count": 3,
                   "description": "projected-frame origin of the tiles' map frame (m)"},
        "verticalDatum": {"type": "STRING", "description": "what tile heights are measured from"},
    }
    values: dict[str, Any] = {"origin": [float(v) for v in origin]}
    if georef is not None:
        props["crsGeocentric"] = {"type": "STRING", "semantic": "TILESET_CRS_GEOCENTRIC"}
        props["frameOrigin"] = {"type": "SCALAR", "componentType": "FLOAT64", "array": True, "count": 2,
                                "description": "longitude, latitude (degrees) of the east-north-up frame of the tiles"}
        values.update(
            frame="earth-centred",
            crsGeocentric="EPSG:4978",
            sourceCrs=str(georef["sourceCrs"]),
            projection=str(georef["projection"]),
            frameOrigin=[float(v) for v in georef["lonlat"]],
            verticalDatum=str(georef["verticalDatum"]),
        )
    else:
        values.update(
            frame="local",
            sourceCrs=str(crs.get("kind", "local")),
            projection="none",
            verticalDatum="source heights, unknown datum",
        )
    schema = {"id": SCHEMA_ID, "classes": {"tileset": {"properties": props}}}
    return schema, {"class": "tileset", "properties": values}


def tileset_dict(
    records: list[TileRecord],
    origin: np.ndarray,
    extras: dict[str, Any],
    top_error: float,
    frame_transform: list[float] | None = None,
) -> dict[str, Any]:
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
    frame_transform : list of 16 float, optional
        F -> ECEF, column-major (georeferenced tilesets; records then carry
        frame bounds).
    """
    by_key = {(r.level, r.code): r for r in records}

    Bounds = tuple[np.ndarray, np.ndarray]

    def grow(b: Bounds, lo: np.ndarray | None, hi: np.ndarray | None) -> Bounds:
        assert lo is not None and hi is not None
        return np.minimum(b[0], lo), np.maximum(b[1], hi)

    def node(r: TileRecord) -> tuple[dict[str, Any], Bounds, Bounds, float]:
        keys = [(r.level + 1, 4 * r.code + k) for k in range(4)]
        kids = [node(by_key[k]) for k in keys if k in by_key]
        # A tile's volume holds its content and its children's volumes (in both frames).
        local: Bounds = (r.local_min.copy(), r.local_max.copy())
        frame: Bounds = (r.frame_min, r.frame_max) if frame_transform is not None else local  # type: ignore[assignment]
        frame = (frame[0].copy(), frame[1].copy())
        error = float(r.geometric_error)
        for _, klocal, kframe, kerr in kids:
            local = grow(local, *klocal)
            frame = grow(frame, *kframe)
            error = max(error, kerr)
        ext: dict[str, Any] = {"verticalError": float(r.geometric_error)}
        if r.slope > 0:
            ext["slope"] = float(r.slope)
        if frame_transform is not None:
            ext["box"] = _box(*local)
        d: dict[str, Any] = {
            "boundingVolume": {"box": _box(*frame)},
            "geometricError": error,
            "refine": "REPLACE",
            "content": {"uri": r.uri},
            "extras": {"isohypse": ext},
        }
        if kids:
            d["children"] = [k[0] for k in kids]
        return d, local, frame, error

    root, _, _, root_error = node(by_key[(0, 0)])
    o = [float(v) for v in origin]
    translation = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, o[0], o[1], o[2], 1.0]
    if frame_transform is not None:
        root["transform"] = list(frame_transform)
        root["extras"]["isohypse"]["transform"] = translation
    else:
        root["transform"] = translation
    schema, meta = metadata(extras.get("georef"), extras.get("crs") or {}, origin)
    return {
        "asset": {"version": "1.1", "generator": "isohypse", "extras": {"isohypse": extras}},
        "schema": schema,
        "metadata": meta,
        "geometricError": max(float(top_error), root_error),
        "root": root,
    }


def write_tileset(path: Path, doc: dict[str, Any]) -> int:
    """Write ``tileset.json``; returns its size in bytes."""
    data = json.dumps(doc, separators=(",", ":")).encode()
    path.write_bytes(data)
    return len(data)
