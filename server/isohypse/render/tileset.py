"""A tileset of contract 3 on disk: the tile tree, and decoded tile meshes ready to draw.

:class:`Tileset` reads ``tileset.json`` into :class:`TileNode` records
(bounding box and transform in float64, geometric error, content path).
:class:`TileStore` decodes GLBs into :class:`TileMesh` (attributes as stored,
data-space smooth normals, the float64 model matrix) and keeps the most
recently used ones in memory, shared by every render worker.
"""

from __future__ import annotations

import json
import math
import os
import threading
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NotFound
from ..tiling.georef import evaluate, n_terms
from .glb import GlbTile, read_glb
from .normals import max_incident_slope, smooth_normals

# glTF y-up -> 3D Tiles z-up: (x, y, z)_gltf -> (x, -z, y)_tiles
Y_UP_TO_Z_UP = np.array(
    [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64
)


def _ext(t: dict[str, Any]) -> dict[str, Any]:
    e = (t.get("extras") or {}).get("isohypse") or {}
    return e if isinstance(e, dict) else {}


def _slope(t: dict[str, Any]) -> float:
    """``extras.isohypse.slope`` of a tile JSON object, 0 when absent or not a positive number."""
    x = _ext(t).get("slope")
    return float(x) if isinstance(x, int | float) and math.isfinite(x) and x > 0 else 0.0


def _vertical_error(t: dict[str, Any]) -> float:
    """The tile's own vertical deviation: ``extras.isohypse.verticalError``, else ``geometricError`` (older tilesets)."""
    x = _ext(t).get("verticalError")
    if isinstance(x, int | float) and math.isfinite(x) and x >= 0:
        return float(x)
    return float(t.get("geometricError", 0.0))


class BackMap:
    """``asset.extras.isohypse.georef.backMap``: earth-centred frame F -> projected tileset-local x, y.

    The polynomial of :func:`isohypse.tiling.georef.monomials`, evaluated in
    float64 (the build measured its residual over every vertex).
    """

    def __init__(self, doc: Any, frame_step: Any = None) -> None:
        # F positions are snapped to the frame grid first: a seam vertex then
        # maps to the same projected position, to the bit, in every tile.
        try:
            fs = np.asarray(frame_step if frame_step else [], dtype=np.float64)
        except (TypeError, ValueError):
            fs = np.zeros(0)
        self.frame_step = fs if fs.shape == (3,) and np.all(fs > 0) and np.isfinite(fs).all() else None
        try:
            self.degree = int(doc["degree"])
            self.unit = float(doc["unit"])
            self.coef = np.column_stack([np.asarray(doc["x"], np.float64), np.asarray(doc["y"], np.float64)])
        except (KeyError, TypeError, ValueError):
            raise InputError("tileset: georef.backMap is malformed") from None

        if not (1 <= self.degree <= 8 and self.unit > 0 and self.coef.shape[0] == n_terms(self.degree) and np.isfinite(self.coef).all()):
            raise InputError("tileset: georef.backMap is malformed")

    def apply(self, f: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if self.frame_step is not None:
            f = np.rint(f / self.frame_step) * self.frame_step
        return evaluate(f, self.degree, self.unit, self.coef)


def projected_positions(g: GlbTile, backmap: BackMap | None) -> npt.NDArray[np.float64]:
    """A tile's vertices in the projected tileset-local frame (z up, metres), float64, (n, 3).

    Georeferenced tiles (``_H`` stored) map their earth-centred positions back
    through ``backmap`` and take elevation from ``_H``; others are projected already.
    """
    if g.height is None:
        return g.positions_local()
    if backmap is None:
        raise InputError("tileset: a georeferenced tile needs asset.extras.isohypse.georef.backMap")
    xy = backmap.apply(g.positions_local())
    z = float(g.extras.get("hScale", 1.0)) * g.height.as_float()[:, 0] + float(g.extras.get("hOffset", 0.0))
    return np.column_stack([xy, z])


@dataclass
class TileNode:
    """One tile of the tree.

    Attributes
    ----------
    box : (12,) float64
        ``boundingVolume.box`` in the tile's own frame (centre, three half-axes).
    transform : (4, 4) float64
        Tile frame -> tileset frame (column vectors), all ancestors composed.
    geometric_error : float
        Metres of vertical deviation from full resolution.
    content : str or None
        Path of the GLB relative to the tileset folder.
    children : list of TileNode
    depth : int
        0 at the root.
    slope : float
        The build's median slope of the tile (``extras.isohypse.slope``), 0 if absent.
    """

    box: npt.NDArray[np.float64]
    transform: npt.NDArray[np.float64]
    geometric_error: float
    content: str | None
    children: list[TileNode] = field(default_factory=list)
    depth: int = 0
    refine: str = "REPLACE"
    slope: float = 0.0

    def corners(self) -> npt.NDArray[np.float64]:
        """The 8 corners of the bounding box in the tileset frame, (8, 3)."""
        c, a = self.box[:3], self.box[3:].reshape(3, 3)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        local = c + signs @ a
        h = np.c_[local, np.ones(8)]
        out: npt.NDArray[np.float64] = (h @ self.transform.T)[:, :3]
        return out

    def centre(self) -> npt.NDArray[np.float64]:
        """Centre of the box in the tileset frame, (3,)."""
        out: npt.NDArray[np.float64] = (self.transform @ np.r_[self.box[:3], 1.0])[:3]
        return out

    def walk(self) -> list[TileNode]:
        out = [self]
        for ch in self.children:
            out.extend(ch.walk())
        return out


def _matrix(m: Any) -> npt.NDArray[np.float64]:
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (16,):
        raise InputError("tileset: a transform must have 16 numbers")
    return a.reshape(4, 4).T  # glTF / 3D Tiles store column-major


class Tileset:
    """``tileset.json`` of a built dataset.

    Parameters
    ----------
    folder : Path
        The folder holding ``tileset.json`` and ``tiles/``.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder).resolve()
        path = self.folder / "tileset.json"
        try:
            doc = json.loads(path.read_text("utf-8"))
        except FileNotFoundError:
            raise NotFound(f"no tileset at {self.folder}") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"tileset: cannot read {path.name} ({exc})") from None
        self.doc: dict[str, Any] = doc
        self.meta: dict[str, Any] = dict(doc.get("asset", {}).get("extras", {}).get("isohypse", {}))
        st = path.stat()
        self.identity = f"{st.st_size}:{st.st_mtime_ns}"
        geo = self.meta.get("georef")
        self.backmap = BackMap(geo["backMap"], geo.get("frameStep")) if isinstance(geo, dict) and "backMap" in geo else None
        self.root = self._node(doc.get("root") or {}, np.eye(4), 0)

    def _node(self, t: dict[str, Any], parent: npt.NDArray[np.float64], depth: int) -> TileNode:
        # Drawn in the projected frame: a georeferenced tile's box and
        # transform there are in its extras (the standard ones are earth-centred).
        ext = _ext(t)
        tr = ext.get("transform", t.get("transform"))
        transform = parent @ _matrix(tr) if tr is not None else parent
        box = ext.get("box", t.get("boundingVolume", {}).get("box"))
        if box is None or len(box) != 12:
            raise InputError("tileset: every tile needs a boundingVolume.box")
        content = t.get("content", {}).get("uri") if isinstance(t.get("content"), dict) else None
        if content is not None:
            content = str(content)
            p = (self.folder / content).resolve()
            if self.folder not in p.parents:
                raise InputError(f"tileset: content {content!r} points outside the tileset")
        node = TileNode(
            box=np.asarray(box, dtype=np.float64),
            transform=transform,
            geometric_error=_vertical_error(t),
            content=content,
            depth=depth,
            refine=str(t.get("refine", "REPLACE")).upper(),
            slope=_slope(t),
        )
        node.children = [self._node(c, transform, depth + 1) for c in t.get("children", [])]
        return node

    def content(self, node: TileNode) -> bytes:
        """The bytes of a tile's content (its GLB).

        Raises
        ------
        InputError
            The file cannot be read; the message names it relative to the tileset.
        """
        assert node.content is not None
        try:
            return (self.folder / node.content).read_bytes()
        except OSError as exc:
            raise InputError(f"tileset: cannot read {node.content} ({exc.strerror})") from None

    def bounds(self) -> npt.NDArray[np.float64]:
        """``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` of the surface in the projected frame."""
        b = self.meta.get("bounds")
        if b is not None:
            return np.asarray(b, dtype=np.float64)
        c = self.root.corners()
        return np.stack([c.min(axis=0), c.max(axis=0)])


@dataclass
class TileMesh:
    """A decoded tile, ready for upload.

    Attributes
    ----------
    position : (n, 3) float32
        ``POSITION`` as the shader receives it: a normalized integer ``q``
        becomes ``q / (2^b - 1)`` correctly rounded to float32, which is what
        GL's fixed-point normalisation yields (decoded here, off the GL thread).
    normalized : bool
        Whether the stored attribute was a normalized integer.
    normal : (n, 3) float32
        Smooth data-space normals, unit length.
    slope : (n,) float32
        Largest slope of each vertex's triangles, rise over run (``a_slope``).
    fields : list of ((n,) float32, bool)
        ``_F0``, ``_F1``, ... as the shader receives them, and whether stored normalized.
    indices : (m, 3) uint32
    model : (4, 4) float64
        Stored attribute -> tileset frame (metres, z up, including the tile
        transforms): what three.js's ``matrixWorld`` of the mesh is.
    extras : dict
        Node ``extras.isohypse`` (``hScale``, ``hOffset``, ``fields``, ...).
    geometric_error : float
    """

    position: npt.NDArray[Any]
    normalized: bool
    normal: npt.NDArray[np.float32]
    slope: npt.NDArray[np.float32]
    fields: list[tuple[npt.NDArray[Any], bool]]
    indices: npt.NDArray[np.uint32]
    model: npt.NDArray[np.float64]
    extras: dict[str, Any]
    geometric_error: float
    key: str = ""

    @property
    def nbytes(self) -> int:
        return int(
            self.position.nbytes + self.normal.nbytes + self.slope.nbytes + self.indices.nbytes
            + sum(f.nbytes for f, _ in self.fields)
        )


def node_matrix(g: GlbTile) -> npt.NDArray[np.float64]:
    """The node's TRS (translation and scale only) as a 4x4 matrix."""
    m = np.diag(np.r_[g.scale, 1.0])
    m[:3, 3] = g.translation
    return m


def decode_tile(data: bytes, node: TileNode, key: str = "", backmap: BackMap | None = None) -> TileMesh:
    """Decode a GLB of ``node`` into a :class:`TileMesh`.

    A georeferenced tile is rebuilt in the projected frame: float32 x, y
    relative to the tile's corner (from the back-map, in float64) and ``_H``
    as stored for y, under a node scale ``(1, hScale, 1)``, so that the
    shader's ``h = hScale * a_position.y + hOffset`` is the stored affine.
    """
    g = read_glb(data)
    model = node.transform @ Y_UP_TO_Z_UP @ node_matrix(g)
    pos = g.position.as_float().astype(np.float32)
    normalized = g.position.normalized
    projected = None
    if g.height is not None:
        projected = projected_positions(g, backmap)
        hq = g.height.as_float()[:, 0]
        t = np.array([projected[:, 0].min(), float(g.extras.get("hOffset", 0.0)), -projected[:, 1].max()])
        pos = np.column_stack([projected[:, 0] - t[0], hq, -projected[:, 1] - t[2]]).astype(np.float32)
        m = np.diag([1.0, float(g.extras.get("hScale", 1.0)), 1.0, 1.0])
        m[:3, 3] = t
        model = node.transform @ Y_UP_TO_Z_UP @ m
        normalized = False
    # The tile's own NORMAL and _SLOPE (the whole level's, alike on both sides
    # of a tile border) where stored, else rebuilt from the tile alone.
    normal = g.stored_normals()
    slope = g.stored_slopes()
    if normal is None or slope is None:
        # Data-space positions (metres, the tile frame): float64 before any exaggeration.
        world = projected if projected is not None else g.positions_local()
        if normal is None:
            normal = smooth_normals(world, g.indices)
        if slope is None:
            slope = max_incident_slope(world, g.indices)
    err = float(g.extras.get("geometricError", node.geometric_error))
    return TileMesh(
        position=pos,
        normalized=normalized,
        normal=normal,
        slope=slope,
        fields=[(f.as_float()[:, 0].astype(np.float32), f.normalized) for f in g.fields],
        indices=g.indices,
        model=model,
        extras=g.extras,
        geometric_error=err,
        key=key,
    )


class TileStore:
    """Decoded tiles of any number of tilesets, least recently used dropped first.

    Thread-safe; a tile being decoded by one worker is awaited by the others
    rather than decoded twice.

    Parameters
    ----------
    max_bytes : int
        Budget of decoded tile memory.
    """

    def __init__(self, max_bytes: int = 1 << 30) -> None:
        self.max_bytes = max_bytes
        self._lock = threading.Lock()
        self._tiles: OrderedDict[str, TileMesh] = OrderedDict()
        self._pending: dict[str, threading.Event] = {}
        self._bytes = 0
        self.hits = 0
        self.misses = 0
        self._executor: ThreadPoolExecutor | None = None

    def get_many(self, tileset: Tileset, nodes: list[TileNode]) -> list[TileMesh]:
        """Like :meth:`get` for several tiles; missing ones are decoded in parallel.

        Decoding is numpy and the meshopt C library (ctypes releases the GIL),
        so a cold render decodes its tiles on every core.
        """
        if len(nodes) <= 1:
            return [self.get(tileset, n) for n in nodes]
        with self._lock:
            if self._executor is None:
                self._executor = ThreadPoolExecutor(
                    max_workers=max(1, min(4, os.cpu_count() or 1)), thread_name_prefix="isohypse-decode"
                )
            ex = self._executor
        return list(ex.map(lambda n: self.get(tileset, n), nodes))

    def get(self, tileset: Tileset, node: TileNode) -> TileMesh:
        if node.content is None:
            raise InputError("tileset: tile has no content")
        key = f"{tileset.folder}|{tileset.identity}|{node.content}"
        while True:
            with self._lock:
                mesh = self._tiles.get(key)
                if mesh is not None:
                    self._tiles.move_to_end(key)
                    self.hits += 1
                    return mesh
                ev = self._pending.get(key)
                if ev is None:
                    ev = threading.Event()
                    self._pending[key] = ev
                    self.misses += 1
                    break
            ev.wait()
        try:
            mesh = decode_tile(tileset.content(node), node, key, tileset.backmap)
            with self._lock:
                self._tiles[key] = mesh
                self._bytes += mesh.nbytes
                while self._bytes > self.max_bytes and len(self._tiles) > 1:
                    _, old = self._tiles.popitem(last=False)
                    self._bytes -= old.nbytes
            return mesh
        finally:
            with self._lock:
                self._pending.pop(key, None)
            ev.set()
