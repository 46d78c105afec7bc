"""Quadtree partition of a surface's triangles by centroid.

Triangles go to the leaf cell holding their centroid, so no triangle is cut
and neighbouring tiles share the vertices on their common border. Faces are
sorted by the Morton code of their leaf cell: every quadtree node, at any
level, is then one contiguous range of faces, and a parent's range is the
union of its children's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

MAX_DEPTH = 14


def morton(ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """Interleave the bits of cell indices (x in even bits, y in odd bits).

    Parameters
    ----------
    ix, iy : (m,) int64
        Cell indices, each below 2**16.

    Returns
    -------
    (m,) int64
    """

    def spread(v: np.ndarray) -> np.ndarray:
        v = v.astype(np.int64) & 0xFFFF
        v = (v | (v << 8)) & 0x00FF00FF
        v = (v | (v << 4)) & 0x0F0F0F0F
        v = (v | (v << 2)) & 0x33333333
        v = (v | (v << 1)) & 0x55555555
        return v

    # In blocks: the shifts' temporaries of all faces at once were the
    # partition's largest peak.
    out = np.empty(len(ix), dtype=np.int64)
    step = 1 << 20
    for lo in range(0, len(ix), step):
        out[lo : lo + step] = spread(ix[lo : lo + step]) | (spread(iy[lo : lo + step]) << 1)
    return out


def unmorton(code: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`morton`: (m,) int64 codes to cell indices ix, iy."""

    def compact(v: np.ndarray) -> np.ndarray:
        v = v & 0x55555555
        v = (v | (v >> 1)) & 0x33333333
        v = (v | (v >> 2)) & 0x0F0F0F0F
        v = (v | (v >> 4)) & 0x00FF00FF
        v = (v | (v >> 8)) & 0x0000FFFF
        return v

    code = np.asarray(code, dtype=np.int64)
    return compact(code), compact(code >> 1)


@dataclass
class Partition:
    """Faces in quadtree order and the nodes of every level.

    Attributes
    ----------
    depth : int
        Level of the leaves (root is level 0).
    x0, y0, side : float
        South-west corner and side (m, tileset-local frame) of the root square.
    faces : (m, 3) int64
        The surface's faces, reordered so that each node is a range.
    face_code : (m,) int64
        Morton code of each reordered face's leaf cell (non-decreasing).
    vertex_code : (n,) int64
        Leaf cell of one face around each vertex; vertices sorted by it make
        each node a range of vertices too (see ``vertex_order``).
    vertex_order : (n,) int64
        Vertices sorted by ``vertex_code``.
    """

    depth: int
    x0: float
    y0: float
    side: float
    faces: np.ndarray
    face_code: np.ndarray
    vertex_code: np.ndarray
    vertex_order: np.ndarray

    def nodes(self, level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Non-empty nodes of a level.

        Returns
        -------
        codes : (k,) int64
            Morton code of each node at that level.
        start, end : (k,) int64
            Face range of each node in :attr:`faces`.
        """
        shift = 2 * (self.depth - level)
        c = self.face_code >> shift
        # face_code is sorted, so runs of equal codes are the nodes.
        start = np.flatnonzero(np.concatenate([[True], c[1:] != c[:-1]]))
        end = np.append(start[1:], len(c))
        return c[start], start.astype(np.int64), end.astype(np.int64)

    def vertex_ranges(self, level: int, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Range in :attr:`vertex_order` of the vertices assigned to each node.

        Parameters
        ----------
        codes : (k,) int64
            Node codes at ``level`` (from :meth:`nodes`).

        Returns
        -------
        start, end : (k,) int64
        """
        shift = 2 * (self.depth - level)
        vc = self.vertex_code[self.vertex_order] >> shift
        start = np.searchsorted(vc, codes, side="left")
        end = np.searchsorted(vc, codes, side="right")
        return start.astype(np.int64), end.astype(np.int64)

    def cell_box(self, level: int, code: int) -> tuple[float, float, float]:
        """South-west corner and side (m) of a node's cell."""
        ix, iy = unmorton(np.array([code]))
        size = self.side / (1 << level)
        return self.x0 + int(ix[0]) * size, self.y0 + int(iy[0]) * size, size


@numba.njit(cache=True, nogil=True)
def _fine_cells(v: np.ndarray, faces: np.ndarray, x0: float, y0: float, side: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    k = 1 << MAX_DEPTH
    m = faces.shape[0]
    ix = np.empty(m, dtype=np.int32)
    iy = np.empty(m, dtype=np.int32)
    f = k / side
    for t in range(m):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        cx = (v[a, 0] + v[b, 0] + v[c, 0]) / 3.0
        cy = (v[a, 1] + v[b, 1] + v[c, 1]) / 3.0
        ix[t] = min(k - 1, max(0, int((cx - x0) * f)))
        iy[t] = min(k - 1, max(0, int((cy - y0) * f)))
    return ix, iy


def fine_cells(centroids: np.ndarray, x0: float, y0: float, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell of each centroid at :data:`MAX_DEPTH` (coarser levels: shift right).

    Parameters
    ----------
    centroids : (m, 2) float64

    Returns
    -------
    ix, iy : (m,) int32
    """
    k = 1 << MAX_DEPTH
    ix = np.clip(((centroids[:, 0] - x0) / side * k).astype(np.int64), 0, k - 1)
    iy = np.clip(((centroids[:, 1] - y0) / side * k).astype(np.int64), 0, k - 1)
    return ix.astype(np.int32), iy.astype(np.int32)


def choose_depth(ix: np.ndarray, iy: np.ndarray, tile_triangles: int) -> int:
    """Leaf level: deep enough for the root and the fullest leaf.

    The root, a quarter of the triangles per level up, must hold at most
    ``tile_triangles``; and no leaf cell may hold more than twice that (dense
    patches of unstructured grids).

    Parameters
    ----------
    ix, iy : (m,) int32
        Triangle cells at :data:`MAX_DEPTH` (:func:`fine_cells`).
    """
    m = len(ix)
    depth = 0
    while m / 4**depth > tile_triangles and depth < MAX_DEPTH:
        depth += 1
    while depth < MAX_DEPTH:
        shift = MAX_DEPTH - depth
        k = 1 << depth
        cell = (ix >> shift).astype(np.int64)
        cell *= k  # in place: one (m,) int64 temporary, not three
        cell += iy >> shift
        fullest = np.bincount(cell).max()
        del cell
        if fullest <= 2 * tile_triangles:
            break
        depth += 1
    return depth


def _stable_order(keys: np.ndarray, top: int) -> np.ndarray:
    """Stable argsort of non-negative keys below ``top``; 16-bit keys sort by radix."""
    if top <= 65535:
        return np.argsort(keys.astype(np.uint16), kind="stable")
    return np.argsort(keys, kind="stable")


def partition(vertices: np.ndarray, faces: np.ndarray, tile_triangles: int, *,
              in_place: bool = False) -> Partition:
    """Sort faces into a quadtree by centroid.

    Parameters
    ----------
    vertices : (n, 3) float64
        Tileset-local positions (m).
    faces : (m, 3) int64
    tile_triangles : int
        Target triangles per tile (see :class:`~isohypse.tiling.TilingOptions`).
    in_place : bool
        Reorder ``faces`` itself (C-contiguous int64) rather than a copy:
        the build has no other use for it, and a second copy of every face
        was its largest peak.
    """
    xy = vertices[:, :2]
    lo = xy.min(axis=0)
    hi = xy.max(axis=0)
    side = float(max(hi[0] - lo[0], hi[1] - lo[1]))
    if side <= 0:
        side = 1.0
    # A hair larger so the north/east edge falls inside the last cell.
    side *= 1.0 + 1e-9
    x0, y0 = float(lo[0]), float(lo[1])
    fx, fy = _fine_cells(np.ascontiguousarray(vertices), np.ascontiguousarray(faces, dtype=np.int64), x0, y0, side)
    depth = choose_depth(fx, fy, tile_triangles)
    shift = MAX_DEPTH - depth
    code = morton(fx >> shift, fy >> shift)
    del fx, fy
    order = _stable_order(code, 4**depth)
    if in_place and faces.dtype == np.int64 and faces.flags.c_contiguous:
        for k in range(3):  # one column of temporaries at a time
            faces[:, k] = faces[order, k]
    else:
        faces = faces[order]
    code = code[order]
    del order
    vertex_code = np.full(len(vertices), -1, dtype=np.int64)
    # In blocks of faces, in order, so a shared vertex keeps the code of its
    # last face as before, without a (3 m,) temporary.
    step = 1 << 20
    for lo in range(0, len(faces), step):
        vertex_code[faces[lo : lo + step].ravel()] = np.repeat(code[lo : lo + step], 3)
    # Unused vertices (code -1) sort first and fall outside every node range.
    vertex_order = _stable_order(vertex_code + 1, 4**depth + 1)
    return Partition(depth, x0, y0, side, faces, code, vertex_code, vertex_order)
