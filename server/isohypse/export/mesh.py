"""One level of a tileset decoded and stitched into one mesh in the source's projected frame.

Tiles of one level share their border vertices: both sides store the same
grid integers (the build quantises every level on one dataset grid,
:class:`~isohypse.tiling.quantise.Grid`). Decoding each tile to float64
tileset-frame metres and rounding ``(position - origin) / step`` gives those
integers back exactly, so equal integers are one vertex, and the stitched
mesh has no duplicated border vertices and no cracks.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError, InvalidParameter
from ..render.glb import GlbTile, read_glb
from ..render.tileset import BackMap, TileNode, Tileset, projected_positions

F64 = npt.NDArray[np.float64]


@dataclass
class StitchedMesh:
    """A level of detail of a tileset as one indexed triangle mesh.

    Attributes
    ----------
    positions : (n, 3) float64
        Projected-frame metres (the tileset origin added back), z elevation
        in metres, positive up; every vertex on the dataset's grid.
    faces : (m, 3) int64
        Counter-clockwise seen from above.
    fields : dict of str to (n,) float64
        Per-vertex fields, dequantised.
    origin : (3,) float64
        The tileset's origin (``asset.extras.isohypse.origin``): where
        formats with float32 positions put their node translation.
    step : (3,) float64
        The dataset's grid step (m).
    crs : dict
        ``asset.extras.isohypse.crs`` (``{"kind": "local"}`` when absent).
    name : str
    level : int
        The tree depth of the tiles taken (the deepest for leaves).
    tiles : int
        How many tiles were stitched.
    """

    positions: F64
    faces: npt.NDArray[np.int64]
    fields: dict[str, F64]
    origin: F64
    step: F64
    crs: dict[str, Any]
    name: str
    level: int
    tiles: int
    sea_level: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)


def open_tileset(path: str | os.PathLike[str]) -> Tileset:
    """The tileset at ``path`` (its folder or ``tileset.json``), or a one-line error."""
    p = Path(path)
    folder = p.parent if p.name == "tileset.json" and p.is_file() else p
    if not (folder / "tileset.json").is_file():
        raise InvalidParameter(f"no tileset at {p.name or p} (a folder with tileset.json)")
    return Tileset(folder)


def cut(tileset: Tileset, level: int | None) -> tuple[list[TileNode], int]:
    """The tiles that draw the surface at ``level`` (tree depth; None: the leaves).

    A branch that ends above ``level`` contributes its leaf, as a REPLACE
    tileset refined to that depth would draw it.
    """
    nodes = tileset.root.walk()
    deepest = max(n.depth for n in nodes)
    if level is None:
        level = deepest
    if not 0 <= level <= deepest:
        raise InvalidParameter(f"level {level} is outside 0..{deepest} (0 is the root, {deepest} the leaves)")
    out = [n for n in nodes if n.content is not None and (n.depth == level or (n.depth < level and not n.children))]
    if not out:
        raise InputError("tileset: no tile content at that level")
    return out, level


def tile_positions(g: GlbTile, node: TileNode, backmap: BackMap | None = None) -> F64:
    """A decoded tile's positions in the tileset frame (projected metres, z up), (n, 3) float64.

    A georeferenced tile (earth-centred ``POSITION``, ``_H``) goes through the
    tileset's ``backmap`` (docs/contracts.md §3).
    """
    local = projected_positions(g, backmap)
    return local @ node.transform[:3, :3].T + node.transform[:3, 3]


def _fields(g: GlbTile, names: list[str]) -> list[F64]:
    affines = g.extras.get("fields") or []
    out = []
    for i, acc in enumerate(g.fields[: len(names)]):
        a, b = affines[i] if i < len(affines) else (1.0, 0.0)
        out.append(float(a) * acc.as_float()[:, 0] + float(b))
    return out


def stitch(tileset: Tileset, level: int | None = None) -> StitchedMesh:
    """Decode the tiles of one level and merge them into one mesh.

    Parameters
    ----------
    tileset : Tileset
    level : int, optional
        Tree depth, 0 the root; default the leaves (full resolution).

    Returns
    -------
    StitchedMesh

    Raises
    ------
    InvalidParameter
        ``level`` outside the tree.
    InputError
        A tile cannot be read or decoded.
    """
    meta = tileset.meta
    origin = np.asarray(meta.get("origin") or tileset.root.transform[:3, 3], dtype=np.float64)
    step = np.asarray((meta.get("quantization") or {}).get("step") or [0.0, 0.0, 0.0], dtype=np.float64)
    names = [str(f.get("name")) for f in meta.get("fields") or []]
    nodes, depth = cut(tileset, level)
    keys, tris, values = [], [], []
    # georeferenced tiles share their vertices' integers on the earth-centred grid
    fstep = np.asarray((meta.get("georef") or {}).get("frameStep") or [], dtype=np.float64)
    frame_keys: list[npt.NDArray[np.int64]] = []
    offset = 0
    for node in nodes:
        g = read_glb(tileset.content(node))
        keys.append(tile_positions(g, node, tileset.backmap) - origin)
        if g.height is not None and fstep.shape == (3,) and np.all(fstep > 0):
            frame_keys.append(np.rint(g.positions_local() / fstep).astype(np.int64))
        tris.append(g.indices.astype(np.int64) + offset)
        values.append(_fields(g, names))
        offset += len(g.position.values)
    local = np.concatenate(keys)
    faces = np.concatenate(tris)
    if frame_keys and len(frame_keys) == len(keys):
        # one vertex per frame grid point, at its back-mapped place (no second rounding)
        unique, first, inverse = np.unique(np.concatenate(frame_keys), axis=0, return_index=True, return_inverse=True)
        positions = local[first] + origin
        if step[2] > 0:  # elevations lie on the projected grid's vertical steps: the tiles' rounding goes
            positions[:, 2] = np.rint(local[first, 2] / step[2]) * step[2] + origin[2]
    elif np.all(step > 0):
        q = np.rint(local / step).astype(np.int64)
        # One vertex per grid point: tiles of a level share their border vertices' integers.
        unique, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
        positions = unique * step + origin
    else:  # a tileset without its grid: merge bit-identical positions only
        unique, first, inverse = np.unique(local, axis=0, return_index=True, return_inverse=True)
        positions = unique + origin
    faces = inverse.reshape(-1)[faces]
    fields = {n: np.concatenate([v[i] for v in values])[first] for i, n in enumerate(names)
              if all(len(v) > i for v in values)}
    return StitchedMesh(
        positions=np.ascontiguousarray(positions, dtype=np.float64),
        faces=np.ascontiguousarray(faces, dtype=np.int64),
        fields=fields,
        origin=origin,
        step=step,
        crs=dict(meta.get("crs") or {"kind": "local"}),
        name=str(meta.get("name") or tileset.folder.name),
        level=depth,
        tiles=len(nodes),
        sea_level=float(meta.get("seaLevel") or 0.0),
        meta=meta,
    )
