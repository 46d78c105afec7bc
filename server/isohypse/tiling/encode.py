"""A tile's triangles to GLB bytes: order, quantise, compress.

Per tile: triangles in vertex-cache order, vertices in first-use order (both
meshopt), positions on the shared grid (:mod:`.quantise`), then every
bufferView through the meshopt codecs: mode 0 (ATTRIBUTES, bitstream v0) for
vertices, mode 1 (TRIANGLES) for indices. Positions that span more than 16
bits of grid steps are float32 integers under the EXPONENTIAL filter with
exponent 0, whose bytes are the plain 24-bit integers and compress like them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import meshopt
from .glb import (
    BYTE,
    FLOAT,
    SHORT,
    UNSIGNED_INT,
    UNSIGNED_SHORT,
    Accessor,
    TileGltf,
    View,
    glb_bytes,
)
from .quantise import UINT16_SPAN, Grid, TileQuantisation, decode_tile, quantise_tile
from .shading import SLOPE_ANGLE, VertexShading
from .simplify import compact


@dataclass
class EncodedTile:
    """A tile's GLB and what was measured while making it.

    Attributes
    ----------
    glb : bytes
    vertices, triangles : int
    kind : str
        Position storage, ``"u16"`` or ``"exp"``.
    position_bytes, index_bytes, field_bytes, normal_bytes, slope_bytes : int
        Compressed sizes of the views.
    local_min, local_max : (3,) float64
        Decoded bounds in the tileset-local frame (x, y, z).
    """

    glb: bytes
    vertices: int
    triangles: int
    kind: str
    position_bytes: int
    index_bytes: int
    field_bytes: int
    local_min: np.ndarray
    local_max: np.ndarray
    normal_bytes: int = 0
    slope_bytes: int = 0
    frame_min: np.ndarray | None = None
    frame_max: np.ndarray | None = None
    height_bytes: int = 0


def order_tile(faces: np.ndarray, scratch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Tile vertices and triangles in cache / fetch order.

    Parameters
    ----------
    faces : (t, 3) int64
        Global vertex indices.
    scratch : (n,) int64, optional
        Zeros, see :func:`~isohypse.tiling.simplify.compact`.

    Returns
    -------
    vertices : (v,) int64
        Global index of each tile vertex, in storage order.
    local : (t, 3) uint32
        Triangles over the tile vertices.
    """
    used, local = compact(faces, scratch)
    local, remap = meshopt.optimise_order(local, len(used))
    perm = np.empty(len(used), dtype=np.int64)
    perm[remap.astype(np.int64)] = np.arange(len(used))
    return used[perm], local


def position_view(tq: TileQuantisation) -> View:
    """Position bytes: u16 x 3 padded to 8, or exp-filtered float32 x 3."""
    n = len(tq.values)
    if tq.kind == "u16":
        a = np.zeros((n, 4), dtype=np.uint16)
        a[:, :3] = tq.values
        return View(meshopt.encode_vertices(a.view(np.uint8)), n, 8, "ATTRIBUTES")
    # EXPONENTIAL filter word: exponent (int8) << 24 | mantissa (int24); exponent 0.
    m = tq.values.astype(np.int64).astype(np.uint32)
    return View(meshopt.encode_vertices(m.view(np.uint8).reshape(n, 12)), n, 12, "ATTRIBUTES", "EXPONENTIAL")


def height_view(qz: np.ndarray, grid: Grid) -> tuple[View, int, bool, float, float]:
    """``_H``: a tile's elevations as grid integers (the projected grid's vertical ones).

    Parameters
    ----------
    qz : (v,) int64
        Vertical grid integers of the tile's vertices.
    grid : Grid
        The projected grid.

    Returns
    -------
    view, component type, normalized, hScale, hOffset
        ``z = hScale * _H + hOffset`` (``_H`` as the shader receives it):
        unsigned short normalized when the tile spans at most 65535 steps,
        else float32 integers under the EXPONENTIAL filter (exponent 0).
    """
    lo = int(qz.min())
    a = qz - lo
    sz = float(grid.step[2])
    offset = lo * sz + float(grid.origin[2])
    if int(a.max()) <= UINT16_SPAN:
        return scalar_view(a.astype(np.uint16)), UNSIGNED_SHORT, True, sz * UINT16_SPAN, offset
    m = a.astype(np.uint32)
    view = View(meshopt.encode_vertices(m.view(np.uint8).reshape(len(a), 4)), len(a), 4, "ATTRIBUTES", "EXPONENTIAL")
    return view, FLOAT, False, sz, offset


def scalar_view(values: np.ndarray) -> View:
    """A u16 scalar attribute, padded to the 4-byte vertex stride."""
    a = np.zeros((len(values), 2), dtype=np.uint16)
    a[:, 0] = values
    return View(meshopt.encode_vertices(a.view(np.uint8)), len(values), 4, "ATTRIBUTES")


def encode_tile(
    q: np.ndarray,
    faces: np.ndarray,
    grid: Grid,
    fields: list[np.ndarray],
    field_affines: list[tuple[float, float]],
    extras: dict[str, Any],
    scratch: np.ndarray | None = None,
    shading: VertexShading | None = None,
    frame: tuple[np.ndarray, Grid, Any] | None = None,
) -> EncodedTile:
    """Encode one tile.

    Parameters
    ----------
    q : (n, 3) int64
        Grid integers of all the surface's vertices.
    faces : (t, 3) int64
        The tile's triangles, global indices.
    grid : Grid
    fields : list of (n,) uint16
        Quantised per-vertex fields of all vertices (``_F0``, ``_F1``, ...).
    field_affines : list of (a, b)
        ``value = a * _Fi + b`` (``_Fi`` normalized to 0..1).
    extras : dict
        ``level``, ``x``, ``y``, ``geometricError`` of the node; ``hScale``,
        ``hOffset`` and ``fields`` are added here.
    scratch : (n,) int64, optional
        Zeros, for the vertex numbering.
    shading : VertexShading, optional
        The level's encoded normals and slopes, rows for (at least) the
        tile's vertices: stored as ``NORMAL`` and ``_SLOPE`` (none if absent).
    frame : ((n, 3) int32, Grid, BackMap), optional
        Georeferenced tilesets (:mod:`.georef`): every vertex's integers on
        the grid of the earth-centred frame F, that grid, and the map back
        to projected metres (the tile's projected bounds are what readers
        get through it). ``POSITION``
        then holds F positions, elevation goes to ``_H`` and ``hScale``,
        ``hOffset`` refer to it. ``shading`` must then be encoded under the
        F grid's steps (``NORMAL`` lives in the space of the stored positions).
    """
    verts, local = order_tile(faces, scratch)
    qt = q[verts]
    tq = quantise_tile(qt if frame is None else frame[0][verts].astype(np.int64), grid if frame is None else frame[1])
    views = [position_view(tq)]
    span = tq.values.max(axis=0).astype(float).tolist()
    attributes = {
        "POSITION": Accessor(
            0,
            UNSIGNED_SHORT if tq.kind == "u16" else FLOAT,
            "VEC3",
            len(verts),
            normalized=tq.kind == "u16",
            min=[0.0, 0.0, 0.0] if tq.kind == "exp" else [0, 0, 0],
            max=span if tq.kind == "exp" else [int(s) for s in span],
        )
    }
    field_bytes = 0
    for i, f in enumerate(fields):
        v = scalar_view(f[verts])
        field_bytes += len(v.data)
        views.append(v)
        attributes[f"_F{i}"] = Accessor(len(views) - 1, UNSIGNED_SHORT, "SCALAR", len(verts), normalized=True)
    height_bytes = 0
    h_scale, h_offset = float(tq.h_scale), float(tq.h_offset)
    if frame is not None:
        hv, htype, hnorm, h_scale, h_offset = height_view(qt[:, 2], grid)
        views.append(hv)
        height_bytes = len(hv.data)
        attributes["_H"] = Accessor(len(views) - 1, htype, "SCALAR", len(verts), normalized=hnorm)
    normal_bytes = slope_bytes = 0
    if shading is not None:
        oct_rows, slope = shading.take(verts)
        nv = View(meshopt.encode_vertices(oct_rows), len(verts), oct_rows.shape[1], "ATTRIBUTES", "OCTAHEDRAL")
        views.append(nv)
        attributes["NORMAL"] = Accessor(
            len(views) - 1, SHORT if oct_rows.shape[1] == 8 else BYTE, "VEC3", len(verts), normalized=True
        )
        sv = scalar_view(slope)
        views.append(sv)
        attributes["_SLOPE"] = Accessor(len(views) - 1, UNSIGNED_SHORT, "SCALAR", len(verts), normalized=True)
        normal_bytes, slope_bytes = len(nv.data), len(sv.data)
    wide = len(verts) > 65535
    iview = View(meshopt.encode_triangles(local, len(verts)), local.size, 4 if wide else 2, "TRIANGLES")
    views.append(iview)
    indices = Accessor(len(views) - 1, UNSIGNED_INT if wide else UNSIGNED_SHORT, "SCALAR", local.size)
    node_extras = {
        "isohypse": {
            **extras,
            "hScale": h_scale,
            "hOffset": h_offset,
            "fields": [[float(a), float(b)] for a, b in field_affines],
            **({"slopeAngle": [float(v) for v in SLOPE_ANGLE]} if shading is not None else {}),
        }
    }
    tile = TileGltf(
        views,
        attributes,
        indices,
        [float(t) for t in tq.translation],
        [float(s) for s in tq.scale],
        node_extras,
        # integer NORMAL needs the extension as much as integer POSITION does
        ["KHR_mesh_quantization"] if tq.kind == "u16" or shading is not None else [],
    )
    decoded = decode_tile(tq)
    # bounds in the projected tileset-local frame: what a reader decodes there
    if frame is None:
        local_min, local_max = decoded.min(axis=0), decoded.max(axis=0)
    else:
        xy = frame[2].apply(decoded)
        z = qt[:, 2] * grid.step[2] + grid.origin[2]
        local_min = np.r_[xy.min(axis=0), z.min()]
        local_max = np.r_[xy.max(axis=0), z.max()]
    return EncodedTile(
        glb_bytes(tile),
        len(verts),
        len(local),
        tq.kind,
        len(views[0].data),
        len(iview.data),
        field_bytes,
        local_min,
        local_max,
        normal_bytes,
        slope_bytes,
        decoded.min(axis=0) if frame is not None else None,
        decoded.max(axis=0) if frame is not None else None,
        height_bytes,
    )
