"""Heights of the surface under horizontal positions, from the full-resolution tiles.

A GeoJSON import without z, or a line to be draped over the surface, needs
the elevation at arbitrary x, y. The leaf tiles of a tileset are the mesh at
full resolution (within the quantisation step); this module finds the leaf
triangle under each position and interpolates its vertices' heights
linearly, in float64, in the tileset's projected frame.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import InvalidParameter
from ..render.glb import read_glb
from ..render.tileset import TileNode, Tileset, projected_positions

F64 = npt.NDArray[np.float64]

#: Barycentric slack: a position on an edge, give or take rounding, is inside.
_EPS = 1e-9


def _leaf_geometry(tileset: Tileset, node: TileNode) -> tuple[F64, npt.NDArray[np.int64]]:
    """Positions (n, 3) in the tileset frame and triangles (m, 3) of one leaf tile."""
    g = read_glb(tileset.content(node))
    local = projected_positions(g, tileset.backmap)
    world = local @ node.transform[:3, :3].T + node.transform[:3, 3]
    return world, g.indices.astype(np.int64)


def sample_mesh(positions: F64, triangles: npt.NDArray[np.int64], xy: F64) -> F64:
    """Heights of a triangle mesh under horizontal positions.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertices, z up.
    triangles : (m, 3) int64
        Vertex indices.
    xy : (k, 2) float64
        Where to sample.

    Returns
    -------
    (k,) float64
        The z of the triangle containing each position, interpolated
        linearly; NaN where no triangle contains it.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out = np.full(xy.shape[0], np.nan)
    pts, tri, w = locate_mesh(positions, triangles, xy)
    t = triangles[tri]
    z = positions[:, 2]
    out[pts] = w[:, 0] * z[t[:, 0]] + w[:, 1] * z[t[:, 1]] + w[:, 2] * z[t[:, 2]]
    return out


def locate_mesh(positions: F64, triangles: npt.NDArray[np.int64],
                xy: F64) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], F64]:
    """The triangle under each horizontal position, and its barycentric weights there.

    Parameters
    ----------
    positions : (n, 3) float64
    triangles : (m, 3) int64
    xy : (k, 2) float64

    Returns
    -------
    points : (j,) int64
        Positions inside some triangle (indices into ``xy``).
    tris : (j,) int64
        The first triangle containing each (on a shared edge both give the same z).
    weights : (j, 3) float64
        Barycentric weights of the triangle's corners. A uniform grid over
        the mesh narrows each position to a few candidate triangles.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
    if triangles.shape[0] == 0 or xy.shape[0] == 0:
        return none
    # Work near the origin: projected coordinates reach 1e7 m.
    origin = positions[:, :2].min(axis=0)
    p2 = positions[:, :2] - origin
    q = xy - origin
    a, b, c = p2[triangles[:, 0]], p2[triangles[:, 1]], p2[triangles[:, 2]]
    tmin = np.minimum(np.minimum(a, b), c)
    tmax = np.maximum(np.maximum(a, b), c)
    extent = np.maximum(tmax.max(axis=0), 1e-12)
    cells = max(1, int(np.sqrt(triangles.shape[0])))
    size = extent / cells

    def cell_of(v: F64) -> npt.NDArray[np.int64]:
        out: npt.NDArray[np.int64] = np.clip(np.floor(v / size).astype(np.int64), 0, cells - 1)
        return out

    i0, i1 = cell_of(tmin), cell_of(tmax)
    w = i1[:, 0] - i0[:, 0] + 1
    h = i1[:, 1] - i0[:, 1] + 1
    counts = w * h
    tri_of = np.repeat(np.arange(triangles.shape[0]), counts)
    local = np.arange(tri_of.size) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = i0[tri_of, 0] + local % w[tri_of]
    cy = i0[tri_of, 1] + local // w[tri_of]
    cell = cy * cells + cx
    order = np.argsort(cell, kind="stable")
    cell_sorted, tri_sorted = cell[order], tri_of[order]
    starts = np.searchsorted(cell_sorted, np.arange(cells * cells + 1))

    inside_grid = np.all((q >= -size) & (q <= extent + size), axis=1)
    pts = np.flatnonzero(inside_grid & np.isfinite(q).all(axis=1))
    if pts.size == 0:
        return none
    pc = cell_of(q[pts])
    pcell = pc[:, 1] * cells + pc[:, 0]
    n_cand = starts[pcell + 1] - starts[pcell]
    pt_of = np.repeat(pts, n_cand)
    offs = np.arange(pt_of.size) - np.repeat(np.cumsum(n_cand) - n_cand, n_cand)
    cand = tri_sorted[np.repeat(starts[pcell], n_cand) + offs]

    pa, pb, pcc = a[cand], b[cand], c[cand]
    pq = q[pt_of]
    e1, e2, d = pb - pa, pcc - pa, pq - pa
    den = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(den) > 0
    den = np.where(ok, den, 1.0)
    wb = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / den
    wc = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / den
    wa = 1.0 - wb - wc
    hit = ok & (wa >= -_EPS) & (wb >= -_EPS) & (wc >= -_EPS)
    if not hit.any():
        return none
    hit_idx = np.flatnonzero(hit)
    first_pt, first = np.unique(pt_of[hit_idx], return_index=True)
    j = hit_idx[first]
    return first_pt.astype(np.int64), cand[j].astype(np.int64), np.c_[wa[j], wb[j], wc[j]]


class HeightSampler:
    """Heights under positions from the leaf tiles of one tileset; decoded leaves are kept.

    Parameters
    ----------
    tileset_dir : Path
        Folder of ``tileset.json``.
    max_tiles : int
        Decoded leaf tiles kept between calls (most recently used).
    """

    def __init__(self, tileset_dir: Path, max_tiles: int = 16) -> None:
        self.tileset = Tileset(Path(tileset_dir))
        self.leaves = [n for n in self.tileset.root.walk() if not n.children and n.content]
        boxes = [n.corners() for n in self.leaves]
        self._lo = np.array([b.min(axis=0)[:2] for b in boxes]).reshape(-1, 2)
        self._hi = np.array([b.max(axis=0)[:2] for b in boxes]).reshape(-1, 2)
        self._cache: OrderedDict[int, tuple[F64, npt.NDArray[np.int64]]] = OrderedDict()
        self.max_tiles = max_tiles

    def _geometry(self, i: int) -> tuple[F64, npt.NDArray[np.int64]]:
        hit = self._cache.get(i)
        if hit is not None:
            self._cache.move_to_end(i)
            return hit
        geom = _leaf_geometry(self.tileset, self.leaves[i])
        self._cache[i] = geom
        while len(self._cache) > self.max_tiles:
            self._cache.popitem(last=False)
        return geom

    def sample(self, xy: npt.ArrayLike) -> F64:
        """Heights under ``xy`` ((n, 2) float64, projected frame); (n,) float64, NaN off the surface."""
        pts = np.asarray(xy, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise InvalidParameter(f"positions must be (n, 2), got {pts.shape}")
        out = np.full(pts.shape[0], np.nan)
        # Boxes are padded by a millimetre: their corners are rounded like everything in JSON.
        pad = 1e-3
        for i in range(len(self.leaves)):
            todo = np.flatnonzero(np.isnan(out)
                                  & np.all(pts >= self._lo[i] - pad, axis=1)
                                  & np.all(pts <= self._hi[i] + pad, axis=1))
            if todo.size == 0:
                continue
            positions, triangles = self._geometry(i)
            out[todo] = sample_mesh(positions, triangles, pts[todo])
        return out


def sample_heights(tileset_dir: Path, xy: npt.ArrayLike) -> F64:
    """Elevation of the surface under horizontal positions.

    Parameters
    ----------
    tileset_dir : Path
        Folder holding ``tileset.json`` (``FileStore.tileset_path``).
    xy : (n, 2) float64
        Positions in the tileset's projected frame (metres).

    Returns
    -------
    (n,) float64
        Data elevation (metres, no exaggeration) linearly interpolated in the
        full-resolution triangle under each position; NaN outside the surface.

    Raises
    ------
    NotFound
        No tileset in ``tileset_dir``.
    InvalidParameter
        ``xy`` is not (n, 2).
    """
    return HeightSampler(tileset_dir).sample(xy)
