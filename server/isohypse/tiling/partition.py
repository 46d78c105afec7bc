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

from .simplify import index_dtype

MAX_DEPTH = 14


def morton(ix: np.ndarray, iy: np.ndarray, dtype: type[np.signedinteger] = np.int64) -> np.ndarray:
    """Interleave the bits of cell indices (x in even bits, y in odd bits).

    Parameters
    ----------
    ix, iy : (m,) int64
        Cell indices, each below 2**16.
    dtype : int64 or int32
        Of the codes; int32 holds the codes of cells below 2**15 (a
        partition's, at most :data:`MAX_DEPTH` levels deep).

    Returns
    -------
    (m,) dtype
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
    out = np.empty(len(ix), dtype=dtype)
    step = 1 << 16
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
    faces : (m, 3) int32 or int64
        The surface's faces (their index type), reordered so that each node is a range.
    face_code : (m,) int32
        Morton code of each reordered face's leaf cell (non-decreasing).
    vertex_code : (n,) int32
        Leaf cell of one face around each vertex; vertices sorted by it make
        each node a range of vertices too (see ``vertex_order``).
    vertex_order : (n,) int32, or int64 past 2**31 vertices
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
        codes : (k,) int32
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
        if _fullest_cell(ix, iy, MAX_DEPTH - depth, 1 << depth) <= 2 * tile_triangles:
            break
        depth += 1
    return depth


@numba.njit(cache=True, nogil=True)
def _fullest_cell(ix: np.ndarray, iy: np.ndarray, shift: int, k: int) -> int:  # pragma: no cover - compiled
    # Most faces in one cell of a k x k level: bincount's answer without its
    # (m,) int64 copy of the cell numbers.
    count = np.zeros(k * k, dtype=np.int32)
    fullest = 0
    for t in range(ix.shape[0]):
        c = (ix[t] >> shift) * k + (iy[t] >> shift)
        count[c] += 1
        fullest = max(fullest, count[c])
    return fullest


@numba.njit(cache=True, nogil=True)
def _counting_order(keys: np.ndarray, top: int, order: np.ndarray) -> None:  # pragma: no cover - compiled
    # The stable order of keys in 0..top-1 (argsort kind="stable"'s, which is unique).
    start = np.zeros(top + 1, dtype=np.int64)
    for i in range(keys.shape[0]):
        start[keys[i] + 1] += 1
    for c in range(top):
        start[c + 1] += start[c]
    for i in range(keys.shape[0]):
        order[start[keys[i]]] = i
        start[keys[i]] += 1


def _stable_order(keys: np.ndarray, top: int) -> np.ndarray:
    """Stable argsort of non-negative int32 keys below ``top``, as int32 where it fits.

    A counting sort where ``top`` is no more than the keys (a partition's
    cells are), in ``index_dtype`` (half of argsort's int64); else argsort.
    """
    if top <= max(len(keys), 1 << 16):
        order = np.empty(len(keys), dtype=index_dtype(len(keys)))
        _counting_order(keys, top, order)
        return order
    return np.argsort(keys, kind="stable")


def partition(vertices: np.ndarray, faces: np.ndarray, tile_triangles: int, *,
              in_place: bool = False) -> Partition:
    """Sort faces into a quadtree by centroid.

    Parameters
    ----------
    vertices : (n, 3) float64
        Tileset-local positions (m).
    faces : (m, 3) int32 or int64
    tile_triangles : int
        Target triangles per tile (see :class:`~isohypse.tiling.TilingOptions`).
    in_place : bool
        Reorder ``faces`` itself (C-contiguous int32 or int64) rather than a copy:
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
    if faces.dtype not in (np.int32, np.int64):
        faces = faces.astype(np.int64)
    fx, fy = _fine_cells(np.ascontiguousarray(vertices), np.ascontiguousarray(faces), x0, y0, side)
    depth = choose_depth(fx, fy, tile_triangles)
    shift = MAX_DEPTH - depth
    code = morton(fx >> shift, fy >> shift, np.int32)  # 2 * 14 bits
    del fx, fy
    order = _stable_order(code, 4**depth)
    if in_place and faces.flags.c_contiguous:
        for k in range(3):  # one column of temporaries at a time
            faces[:, k] = faces[order, k]
    else:
        faces = faces[order]
    code = code[order]
    del order
    vertex_code = np.full(len(vertices), -1, dtype=np.int32)
    # In blocks of faces, in order, so a shared vertex keeps the code of its
    # last face as before, without a (3 m,) temporary.
    step = 1 << 16
    for lo in range(0, len(faces), step):
        vertex_code[faces[lo : lo + step].ravel()] = np.repeat(code[lo : lo + step], 3)
    # Unused vertices (code -1) sort first and fall outside every node range.
    vertex_order = _stable_order(vertex_code + 1, 4**depth + 1)
    return Partition(depth, x0, y0, side, faces, code, vertex_code, vertex_order)
