"""Read-off on a built tileset at full resolution: the leaf tiles under a geometry.

The leaves are the source mesh on the quantisation grid; what is read from
them is within their vertical error plus the horizontal error times the
steepest slope of the vertices read (:mod:`.error`). Only the leaves whose
boxes meet the geometry's are decoded, and at most
:attr:`MeasureLimits.triangles` of their triangles, so a request's memory
and time are bounded whatever the dataset.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import LimitExceeded
from ..render.glb import read_glb
from ..render.tileset import TileNode, Tileset, projected_positions
from .error import ReadoffError, horizontal_error, readoff_error
from .measure import MeshSet, measure_line, measure_polygon

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class MeasureLimits:
    """Bounds on one measurement request.

    Attributes
    ----------
    vertices : int
        Positions in the geometry.
    triangles : int
        Full-resolution triangles decoded for it (about 100 bytes each while measured).
    """

    vertices: int = 2000
    triangles: int = 4_000_000


@dataclass
class _Leaf:
    node: TileNode
    lo: F64
    hi: F64


class FullResolution:
    """The leaf tiles of one tileset, decoded on demand for a measurement.

    Parameters
    ----------
    folder : Path
        Folder of ``tileset.json``.
    limits : MeasureLimits
    """

    def __init__(self, folder: Path, limits: MeasureLimits | None = None) -> None:
        self.tileset = Tileset(Path(folder))
        self.limits = limits or MeasureLimits()
        self.horizontal = horizontal_error(self.tileset.meta)
        self.leaves: list[_Leaf] = []
        for n in self.tileset.root.walk():
            if not n.children and n.content:
                box = n.corners()
                self.leaves.append(_Leaf(n, box.min(axis=0)[:2], box.max(axis=0)[:2]))
        self.level = max((leaf.node.depth for leaf in self.leaves), default=0)
        self._slopes: F64 = np.zeros(0)

    def _mesh(self, lo: F64, hi: F64) -> tuple[MeshSet, ReadoffError]:
        """The leaves meeting box [lo, hi] as one MeshSet, and the error bound of reading them."""
        pad = 1e-3  # boxes in JSON are rounded like everything in it
        meshes: list[tuple[F64, npt.NDArray[np.int64]]] = []
        all_slopes: list[F64] = []
        vertical = slope = 0.0
        count = 0
        level = 0
        for leaf in self.leaves:
            if np.any(leaf.lo - pad > hi) or np.any(leaf.hi + pad < lo):
                continue
            g = read_glb(self.tileset.content(leaf.node))
            count += len(g.indices)
            if count > self.limits.triangles:
                raise LimitExceeded(f"the geometry covers more than {self.limits.triangles} full-resolution "
                                    "triangles; measure a smaller area")
            # projected metres: a georeferenced tile through the back-map (docs/contracts.md §3)
            pos = projected_positions(g, self.tileset.backmap) @ leaf.node.transform[:3, :3].T + leaf.node.transform[:3, 3]
            tri = g.indices.astype(np.int64)
            meshes.append((pos, tri))
            vertical = max(vertical, float(g.extras.get("geometricError", 0.0) or 0.0))
            level = max(level, int(g.extras.get("level", leaf.node.depth)))
            slopes = g.stored_slopes()
            if slopes is None:
                from ..render.normals import max_incident_slope
                slopes = max_incident_slope(pos, g.indices)
            all_slopes.append(np.asarray(slopes, dtype=np.float64))
            inside = np.all((pos[:, :2] >= lo - pad) & (pos[:, :2] <= hi + pad), axis=1)
            # the vertices in the box and every vertex of a triangle that has one there
            used = np.zeros(len(pos), dtype=bool)
            touched = inside[tri].any(axis=1)
            used[tri[touched].ravel()] = True
            if used.any():
                slope = max(slope, float(np.max(slopes[used])))
        self._slopes = np.concatenate(all_slopes) if all_slopes else np.zeros(0)
        return MeshSet(meshes), readoff_error(level, vertical, self.horizontal, slope)

    def _points(self, mesh: MeshSet, err: ReadoffError, xy: F64) -> dict[str, Any]:
        """Heights under positions, each with the bound of its own triangle (as the viewer's pick)."""
        from ..annotations.heights import locate_mesh

        pts, tris, w = locate_mesh(mesh.positions, mesh.triangles, xy)
        z: list[float | None] = [None] * len(xy)
        bound: list[float | None] = [None] * len(xy)
        corners = mesh.triangles[tris]
        zs = (w * mesh.positions[corners, 2]).sum(axis=1)
        slope = self._slopes[corners].max(axis=1) if len(corners) else np.zeros(0)
        for k, i in enumerate(pts):
            z[int(i)] = float(zs[k])
            bound[int(i)] = readoff_error(err.level, err.vertical, err.horizontal, float(slope[k])).bound
        return {"z": z, "bound": bound}

    def measure(self, kind: str, xy: F64, level: float) -> dict[str, Any]:
        """Measure a ``point``, ``line`` or ``polygon`` given as (k, 2) positions of the tileset frame.

        Returns
        -------
        dict
            ``measure_line``/``measure_polygon`` results (points: ``z`` and
            ``bound`` per position, from the slope of its own triangle,
            ``null`` off the surface), with ``error``: the
            :class:`ReadoffError` of what was read (``bound`` m per height;
            polygons also ``volumeBound`` = bound x covered area, m³).
        """
        if len(xy) > self.limits.vertices:
            raise LimitExceeded(f"at most {self.limits.vertices} positions, got {len(xy)}")
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        mesh, err = self._mesh(lo, hi)
        out: dict[str, Any]
        if kind == "point":
            out = self._points(mesh, err, xy)
        elif kind == "line":
            out = measure_line(mesh, xy)
        else:
            out = dict(measure_polygon(mesh, xy, level))
            out["volumeBound"] = err.bound * out["covered"]
        out["error"] = err.to_dict()
        return out
