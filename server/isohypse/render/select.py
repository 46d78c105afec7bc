"""Which tiles to draw for a camera: the viewer's rule, as 3d-tiles-renderer applies it.

The browser's ``TerrainTiles`` (``web/src/three/tiles.ts``) refines a tile
(``refine: REPLACE``) when the larger of 3d-tiles-renderer's own screen-space
error and core's ``refinementError`` exceeds ``MAX_SCREEN_ERROR_PX``; tiles
outside the frustum are neither drawn nor refined. Distances are measured in
the tileset frame (the camera position taken back through the exaggerated
group transform), to the tile's oriented bounding box, as 3d-tiles-renderer
does. The rule itself is core's ``isohypse.shading.levels``; this module only
feeds it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..shading import levels, tiers
from ..shading.params import Meta, Params
from .camera import Camera
from .tileset import TileNode


@dataclass
class Frame:
    """What tile selection needs to know about a frame.

    Attributes
    ----------
    camera : Camera
    group : (4, 4) float64
        Tileset frame -> world (translation by -origin, z scaled by E).
    params, tiers : dict, list
        Shading parameters and core's resolved tiers.
    """

    camera: Camera
    group: npt.NDArray[np.float64]
    params: dict[str, Any]
    tiers: list[dict[str, Any]]

    def __post_init__(self) -> None:
        self.clip = self.camera.projection @ self.camera.view @ self.group
        self.eye_tileset = (np.linalg.inv(self.group) @ np.r_[self.camera.position, 1.0])[:3]
        p = self.camera.projection
        w, h = self.camera.width, self.camera.height
        if self.camera.orthographic:
            self.pixel_size = max((2 / p[1, 1]) / h, (2 / p[0, 0]) / w)
            self.sse_denominator = 0.0
        else:
            self.pixel_size = 0.0
            self.sse_denominator = (2 / p[1, 1]) / h
        self.lod_camera: dict[str, Any] = {
            "projection": "map" if self.camera.orthographic else "3d",
            "viewportHeight": h,
            "orthoHeight": self.camera.mpp * h,
            "exaggeration": float(self.params["exaggeration"]),
        }


def in_frustum(node: TileNode, clip: npt.NDArray[np.float64]) -> bool:
    """False when all 8 box corners lie outside one clip plane (conservative)."""
    c = np.c_[node.corners(), np.ones(8)] @ clip.T
    x, y, z, w = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    planes = (x < -w, x > w, y < -w, y > w, z < -w, z > w)
    return not any(outside.all() for outside in planes)


def box_distance(node: TileNode, point: npt.NDArray[np.float64]) -> float:
    """Distance from a tileset-frame point to the tile's oriented box (0 inside)."""
    centre = node.box[:3]
    axes = node.box[3:].reshape(3, 3)
    local = (np.linalg.inv(node.transform) @ np.r_[point, 1.0])[:3] - centre
    d2 = 0.0
    for a in axes:
        length = float(np.linalg.norm(a))
        if length == 0:
            continue
        t = float(np.dot(local, a) / length)
        excess = abs(t) - length
        if excess > 0:
            d2 += excess * excess
    return math.sqrt(d2)


def tile_slope(node: TileNode) -> float:
    b = node.box[3:].reshape(3, 3)
    return levels.slope_from_box(*(2 * float(np.linalg.norm(a)) for a in b))


def view_error(node: TileNode, frame: Frame) -> float:
    """The error 3d-tiles-renderer compares with its target: its own SSE, raised by core's rule."""
    e = node.geometric_error
    if frame.camera.orthographic:
        base = e / frame.pixel_size
        distance = math.inf
    else:
        distance = box_distance(node, frame.eye_tileset)
        base = math.inf if distance == 0 else e / (distance * frame.sse_denominator)
    # as the viewer: the tile's recorded slope statistic, else its box's
    slope = node.slope if node.slope > 0 else tile_slope(node)
    lod_tile = {"geometricError": e, "distance": distance, "slope": slope}
    ours = levels.refinement_error(frame.lod_camera, lod_tile, frame.tiers, frame.params)
    return float(max(base, ours))


def select_tiles(root: TileNode, frame: Frame, max_tiles: int = 20000) -> list[TileNode]:
    """Tiles to draw, coarse-to-fine traversal with REPLACE refinement."""
    out: list[TileNode] = []
    stack = [root]
    while stack:
        node = stack.pop()
        if not in_frustum(node, frame.clip):
            continue
        refine = bool(node.children) and (
            node.content is None or view_error(node, frame) > levels.MAX_SCREEN_ERROR_PX
        )
        if refine:
            stack.extend(reversed(node.children))
        elif node.content is not None:
            out.append(node)
            if len(out) > max_tiles:
                break
    return out


def box_heights(nodes: list[TileNode]) -> tuple[float, float] | None:
    """The height range of the tiles' bounding boxes."""
    return levels.visible_height_range([float(x) for x in n.box] for n in nodes)


def select_for_view(
    root: TileNode,
    camera: Camera,
    group: npt.NDArray[np.float64],
    params: Params,
    meta: Meta,
    heights: Callable[[list[TileNode]], tuple[float, float] | None] = box_heights,
    rounds: int = 6,
) -> tuple[list[TileNode], list[dict[str, Any]], float | None]:
    """Tiles to draw, the resolved tiers and the ``"visible"`` base interval they settle on.

    The viewer starts from the paper's interval (``initialVisibleBase``) and,
    each time its tiles have settled, applies ``visibleBaseInterval`` (with
    hysteresis against the interval in use) to the heights in view of the
    drawn tiles; the same steps are iterated here: select, take the heights
    in view (``heights``: the tiles' height grids inside the frustum, or
    their boxes), derive the interval, select again with it, until it no
    longer changes.

    Returns
    -------
    nodes : list of TileNode
    resolved : list of dict
        Core's resolved tiers, with the visible interval where it applies.
    visible : float or None
        The visible range's base interval (None when nothing is drawn).
    """
    visible: float | None = tiers.initial_visible_base(meta)
    for _ in range(rounds):
        resolved = tiers.resolve_tiers(params, meta, visible)
        nodes = select_tiles(root, Frame(camera=camera, group=group, params=params, tiers=resolved))
        rng = heights(nodes)
        nxt = visible if rng is None else tiers.visible_base_interval(rng[0], rng[1], visible)
        if nxt == visible or params.get("baseInterval") != "visible":
            return nodes, resolved, nxt
        visible = nxt
    resolved = tiers.resolve_tiers(params, meta, visible)
    return select_tiles(root, Frame(camera=camera, group=group, params=params, tiers=resolved)), resolved, visible
