"""The one integer grid shared by every tile and level.

A vertex is stored as integers ``q`` on a grid ``origin + q * step`` that is
the same for the whole dataset. A tile stores ``q - q_min`` (its own local
origin) and dequantises with its node's translation and scale, so a vertex on
a seam between two tiles, of the same or different levels, decodes to the
same position in both: there is no per-tile rounding to disagree.

Positions are never float32 in the projected frame: the grid origin is
subtracted in float64 before anything else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

UINT16_SPAN = 65535
# EXPONENTIAL filter mantissas are signed 24-bit; tiles keep q - q_min >= 0.
EXP_SPAN = (1 << 23) - 1


@dataclass(frozen=True)
class Grid:
    """Quantisation grid of a dataset.

    Attributes
    ----------
    origin : (3,) float64
        Projected-frame position of q = 0 (also the tileset's root translation).
    step : (3,) float64
        Grid step per axis (m): x, y, z.
    """

    origin: np.ndarray
    step: np.ndarray

    def quantise(self, vertices: np.ndarray) -> np.ndarray:
        """(n, 3) float64 projected positions to (n, 3) int64 grid integers.

        The rounding of :meth:`quantise_all`, so tests and the build agree to the bit.
        """
        return self.quantise_all(vertices)[0]

    def local(self, q: np.ndarray) -> np.ndarray:
        """(n, 3) int64 grid integers to (n, 3) float64 tileset-local positions (m)."""
        out: np.ndarray = q * self.step
        return out

    def integers(self, local: np.ndarray) -> np.ndarray:
        """Grid integers of decoded (tileset-local) positions: exactly ``q`` again.

        ``local`` is ``q * step``; dividing by ``step`` is within an ulp of
        ``q`` and rounding makes it exact (``|q| < 2**52``). The build keeps
        only the decoded positions and takes each tile's integers from them.
        """
        out: np.ndarray = np.rint(local / self.step).astype(np.int64)
        return out

    def decode_all(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        """:meth:`quantise_all` without the integers and the per-vertex deviations.

        The build holds neither (24 and 8 bytes a vertex): a tile's integers
        come from its decoded positions (:meth:`integers`), a vertex's
        deviation is ``|decoded z - source z|`` again.

        Returns
        -------
        decoded, source_local : (n, 3) float64
        vertical_max, horizontal_max : float
            Largest vertical and horizontal distance between decoded and source.
        """
        _, dec, src, vmax, hmax = _grid_pass(np.ascontiguousarray(vertices, dtype=np.float64), self.origin, self.step, False)
        return dec, src, vmax, hmax

    def quantise_all(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """Everything the build needs from the grid, in one compiled pass.

        Parameters
        ----------
        vertices : (n, 3) float64
            Projected-frame positions.

        Returns
        -------
        q : (n, 3) int64
            Grid integers.
        decoded : (n, 3) float64
            Their tileset-local positions.
        source_local : (n, 3) float64
            The source positions in the same frame.
        vertical_dev : (n,) float64
            ``|decoded z - source z|``.
        horizontal_max : float
            Largest horizontal distance between decoded and source.
        """
        q, dec, src, _, hmax = _grid_pass(np.ascontiguousarray(vertices, dtype=np.float64), self.origin, self.step, True)
        return q, dec, src, vertical_deviation(dec, src), hmax


def vertical_deviation(decoded: np.ndarray, source_local: np.ndarray) -> np.ndarray:
    """``|decoded z - source z|`` of some vertices: (k, 3) float64 each -> (k,) float64.

    What :meth:`Grid.quantise_all` returns for every vertex, and the grid
    pass's ``vertical_max`` is the largest of.
    """
    out: np.ndarray = np.abs(decoded[..., 2] - source_local[..., 2])
    return out


@numba.njit(cache=True, nogil=True)
def _grid_pass(v: np.ndarray, origin: np.ndarray, step: np.ndarray, with_q: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:  # pragma: no cover - compiled
    # The one rounding of positions to the grid: with_q False leaves the
    # integers out (an empty q), so the build's pass and quantise_all's
    # cannot round differently.
    n = v.shape[0]
    q = np.empty((n if with_q else 0, 3), dtype=np.int64)
    dec = np.empty((n, 3))
    src = np.empty((n, 3))
    vmax = 0.0
    hmax = 0.0
    for i in range(n):
        for k in range(3):
            s = v[i, k] - origin[k]
            qi = np.rint(s / step[k])
            if with_q:
                q[i, k] = np.int64(qi)
            dec[i, k] = qi * step[k]
            src[i, k] = s
        vmax = max(vmax, abs(dec[i, 2] - src[i, 2]))
        dx = dec[i, 0] - src[i, 0]
        dy = dec[i, 1] - src[i, 1]
        hmax = max(hmax, np.sqrt(dx * dx + dy * dy))
    return q, dec, src, vmax, hmax


def make_grid(vertices: np.ndarray, horizontal_step: float, vertical_step: float) -> Grid:
    """Grid for a surface: origin at the whole metre below its south-west corner, z = 0.

    The steps are the requested ones unless the surface is so large that its
    root tile would span more than 2^23 of them (the EXPONENTIAL filter's
    mantissa): beyond about 580 km across or 16 km of relief the step grows
    just enough, for the whole dataset, so that one grid still serves every
    tile and level (the build's summary reports the resulting leaf error).

    Parameters
    ----------
    vertices : (n, 3) float64
    horizontal_step, vertical_step : float
        Requested grid steps (m).
    """
    lo = vertices.min(axis=0)
    hi = vertices.max(axis=0)
    origin = np.array([np.floor(lo[0]), np.floor(lo[1]), 0.0])
    # Room for rounding at both ends and for the z range not starting at 0.
    room = EXP_SPAN - 4
    width = float(max(hi[0] - origin[0], hi[1] - origin[1]))
    relief = float(hi[2] - lo[2])
    h = max(horizontal_step, width / room)
    v = max(vertical_step, relief / room)
    return Grid(origin, np.array([h, h, v], dtype=np.float64))


@dataclass(frozen=True)
class TileQuantisation:
    """How one tile stores its positions.

    Attributes
    ----------
    kind : str
        ``"u16"``: unsigned short normalized (KHR_mesh_quantization);
        ``"exp"``: float32 holding the integers exactly, written with the
        meshopt EXPONENTIAL filter (tiles whose span in steps exceeds 16 bits).
    values : (v, 3) uint16 or float32
        Attribute in glTF axes: (q_x - min_x, q_z - min_z, max_y - q_y); the
        last one is mirrored so that glTF z = -Y keeps a positive scale.
    translation, scale : (3,) float64
        glTF node transform: glTF position = translation + scale * attribute
        (attribute normalized to 0..1 for ``"u16"``).
    h_scale, h_offset : float
        ``z_data = h_scale * POSITION.y + h_offset`` (float64).
    """

    kind: str
    values: np.ndarray
    translation: np.ndarray
    scale: np.ndarray
    h_scale: float
    h_offset: float


def quantise_tile(q: np.ndarray, grid: Grid) -> TileQuantisation:
    """Tile-local storage of grid integers.

    Parameters
    ----------
    q : (v, 3) int64
        Grid integers of the tile's vertices.
    grid : Grid
    """
    lo = q.min(axis=0)
    hi = q.max(axis=0)
    span = hi - lo
    a = np.empty((len(q), 3), dtype=np.int64)
    a[:, 0] = q[:, 0] - lo[0]
    a[:, 1] = q[:, 2] - lo[2]
    a[:, 2] = hi[1] - q[:, 1]
    sx, sy, sz = (float(s) for s in grid.step)
    translation = np.array([lo[0] * sx, lo[2] * sz + grid.origin[2], -hi[1] * sy])
    if span.max() <= UINT16_SPAN:
        unit = float(UINT16_SPAN)
        values: np.ndarray = a.astype(np.uint16)
        kind = "u16"
    elif span.max() <= EXP_SPAN:
        unit = 1.0
        values = a.astype(np.float32)
        kind = "exp"
    else:
        raise ValueError(f"tile spans {int(span.max())} grid steps, more than 2^23")
    scale = np.array([sx * unit, sz * unit, sy * unit])
    return TileQuantisation(kind, values, translation, scale, sz * unit, float(translation[1]))


def decode_tile(tq: TileQuantisation) -> np.ndarray:
    """Tileset-local (x, y, z) positions a reader of the tile gets, in float64.

    Returns
    -------
    (v, 3) float64
    """
    a = tq.values.astype(np.float64)
    if tq.kind == "u16":
        a = a / UINT16_SPAN
    g = tq.translation + tq.scale * a
    return np.column_stack([g[:, 0], -g[:, 2], g[:, 1]])
