"""Numbers measured on rendered pictures: line widths, abrupt line ends, strays, blobs, seams.

Pure functions on (h, w, 3|4) uint8 images, as the server renderer
(``TerrainRenderer.render``) and browser screenshots produce them, and, where
a measure needs the truth, on the surface (vertices, faces) and the camera
mapping from data coordinates to pixels. The exact contours are matplotlib's
``tricontour`` of the mesh (its contour generator, without a figure).

Pixel conventions: pixel ``(row, col)`` covers ``[col, col + 1) x [row, row + 1)``
with its centre at ``(col + 0.5, row + 0.5)``; projected points are
``(x, y, depth)`` with ``x`` to the right and ``y`` down, in pixels, depth the
window depth (0 near, 1 far) of OpenGL's default depth range.

How the measures are meant to be used (see ``bench/bench_pictures.py``):

- ``ink_strength`` turns a picture into per-pixel ink in [0, 1] for one line
  colour; given the same view drawn with contours off as ``background`` it
  un-mixes the line from whatever lies under it (tints, shading) exactly;
- ``line_width`` (image only) and ``line_width_across`` (along the exact
  contours) give a tier's weight in pixels;
- ``abrupt_ends`` counts places where the ink along an exact contour stops
  within a few pixels (a dash, a cut at a triangle edge), per 1000 px;
- ``stray_pixels`` counts ink far from every exact contour;
- ``blob_fraction`` is the share of ink deeper inside the ink than a line of
  the expected width can be;
- ``seam_jump`` compares the luminance step across a pixel line with the
  steps across parallel control lines.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

F64 = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]
Image = npt.NDArray[np.uint8]
#: Projected points (n, 3) -> visible (n,): e.g. :func:`depth_visibility`.
Visibility = Callable[[F64], Mask]


# ---------------------------------------------------------------- ink


def hex_colour(c: str) -> tuple[int, int, int]:
    """``"#e01010"`` or ``"e01010"`` -> (224, 16, 16)."""
    s = c.lstrip("#")
    return int(s[0:2], 16), int(s[2:4], 16), int(s[4:6], 16)


def ink_strength(
    img: Image,
    colour: Sequence[float] | str,
    background: Image | Sequence[float] | None = None,
    tol: float = 90.0,
) -> F64:
    """How much of each pixel is ink of ``colour``, in [0, 1].

    Parameters
    ----------
    img : (h, w, 3) or (h, w, 4) uint8
        RGB over a background, or straight-alpha RGBA (alpha 0 is no ink).
    colour : (3,) or hex string
        The tier's line colour.
    background : (h, w, 3|4) uint8 or (3,), optional
        What lies under the lines: the same view rendered with contours off,
        or the page colour of a contours-only picture. With it the pixel is
        un-mixed, ``p = (1 - a) * bg + a * colour``, and ``a`` is returned;
        pixels whose background is within 30 RGB units of the colour get 0
        (the line cannot be told from its ground there).
    tol : float
        Without a background: RGB distance at which the strength reaches 0
        (``1 - dist / tol``).

    Returns
    -------
    (h, w) float64
    """
    rgb = np.asarray(img[..., :3], dtype=np.float64)
    c = np.asarray(hex_colour(colour) if isinstance(colour, str) else colour, dtype=np.float64)[:3]
    if background is None:
        s = np.clip(1.0 - np.linalg.norm(rgb - c, axis=-1) / tol, 0.0, 1.0)
    else:
        bg = np.asarray(background, dtype=np.float64)
        bg = bg[..., :3] if bg.ndim == 3 else np.broadcast_to(bg[:3], rgb.shape)
        d = c - bg
        dd = np.einsum("...k,...k->...", d, d)
        a = np.einsum("...k,...k->...", rgb - bg, d) / np.maximum(dd, 1e-9)
        # what is left after removing the line's share must be small: else it is another colour
        resid = np.linalg.norm(rgb - bg - a[..., None] * d, axis=-1)
        a = np.where((dd > 30.0**2) & (resid < 40.0), a, 0.0)
        s = np.clip(a, 0.0, 1.0)
    if img.shape[-1] == 4:
        s = np.where(img[..., 3] > 0, s, 0.0)
    return np.asarray(s, dtype=np.float64)


def ink_mask(strength: F64, threshold: float = 0.5) -> Mask:
    """Pixels that are mostly ink, (h, w) bool."""
    return np.asarray(strength >= threshold)


# ---------------------------------------------------------------- camera and exact contours


def pixel_mapping(matrix: F64, width: int, height: int) -> Callable[[F64], F64]:
    """Data coordinates -> pixels through a 4x4 data -> clip matrix.

    Parameters
    ----------
    matrix : (4, 4)
        Column-vector convention, e.g. ``camera.projection @ camera.view @ group``
        of the server renderer.
    width, height : int
        Picture size.

    Returns
    -------
    callable
        (n, 3) data points -> (n, 3) ``(x, y, depth)``; points behind the
        camera get NaN.
    """
    m = np.asarray(matrix, dtype=np.float64)

    def project(points: F64) -> F64:
        p = np.asarray(points, dtype=np.float64)
        clip = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ m.T
        wc = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :3] / wc[:, None]
        out = np.stack([(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height, (ndc[:, 2] + 1) / 2], axis=1)
        out[~(wc > 0)] = np.nan
        return out

    return project


def depth_visibility(
    depth: npt.NDArray[np.float32] | F64, near: float, far: float, orthographic: bool, rel_tol: float = 0.01,
    abs_tol: float = 0.0,
) -> Visibility:
    """A visibility test of projected points against a rendered depth buffer.

    Parameters
    ----------
    depth : (h, w)
        Window depth, top row first (1 where nothing was drawn).
    near, far : float
        The camera's clip planes.
    orthographic : bool
    rel_tol, abs_tol : float
        A point is visible when its eye distance is at most the farthest
        drawn surface's within its 3x3 pixel neighbourhood times
        ``1 + rel_tol`` plus ``abs_tol`` (world units): depth varies across
        a pixel of a slope seen obliquely, and the drawn tiles may lie a
        little off the full-resolution surface the contours come from. An
        occluded point lies far behind the surface in front of it.

    Returns
    -------
    callable
        (n, 3) projected points -> (n,) bool; points off the surface are not visible.
    """
    d = np.asarray(depth, dtype=np.float64)

    def linear(z: F64) -> F64:
        if orthographic:
            return near + z * (far - near)
        ndc = 2 * z - 1
        return np.asarray(2 * near * far / (far + near - ndc * (far - near)))

    # the farthest drawn depth around each pixel; -inf where nothing is drawn near
    drawn = ndimage.maximum_filter(np.where(d < 1.0, d, -np.inf), size=3, mode="constant", cval=-np.inf)
    surface = linear(np.where(np.isfinite(drawn), drawn, 1.0))
    h, w = d.shape

    def visible(px: F64) -> Mask:
        ok = np.all(np.isfinite(px), axis=1)
        col = np.clip(np.floor(np.nan_to_num(px[:, 0])).astype(int), 0, w - 1)
        row = np.clip(np.floor(np.nan_to_num(px[:, 1])).astype(int), 0, h - 1)
        s = surface[row, col]
        hit = np.isfinite(drawn[row, col])
        z = linear(np.nan_to_num(px[:, 2]))
        return np.asarray(ok & hit & (z <= s * (1 + rel_tol) + abs_tol))

    return visible


def tier_levels(interval: float, offset: float, lo: float, hi: float, sea_level: float = 0.0) -> F64:
    """The levels ``sea_level + offset + k * interval`` inside ``[lo, hi]``, (m,)."""
    k0 = math.ceil((lo - sea_level - offset) / interval - 1e-9)
    k1 = math.floor((hi - sea_level - offset) / interval + 1e-9)
    return np.asarray(sea_level + offset + np.arange(k0, k1 + 1) * interval, dtype=np.float64)


def exact_contours(
    vertices: F64, faces: npt.NDArray[np.integer], levels: Sequence[float] | F64, values: F64 | None = None,
) -> dict[float, list[F64]]:
    """The exact contours of a triangle mesh (matplotlib's tricontour generator).

    Parameters
    ----------
    vertices : (n, 3)
        x, y, z in the data frame.
    faces : (m, 3) int
    levels : (k,)
        Values of the contours.
    values : (n,), optional
        The contoured quantity (a field); elevation ``vertices[:, 2]`` by default.

    Returns
    -------
    dict
        level -> list of (p, 3) polylines in data coordinates; the z of a
        point is the surface's elevation there (the level itself for elevation).
    """
    from matplotlib import _tri
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    v = np.asarray(vertices, dtype=np.float64)
    tri = Triangulation(v[:, 0], v[:, 1], np.asarray(faces, dtype=np.int64))
    q = v[:, 2] if values is None else np.asarray(values, dtype=np.float64)
    gen = _tri.TriContourGenerator(tri.get_cpp_triangulation(), q)
    zi = None if values is None else LinearTriInterpolator(tri, v[:, 2])
    out: dict[float, list[F64]] = {}
    for level in levels:
        segs, kinds = gen.create_contour(float(level))
        lines: list[F64] = []
        for seg_any, kind_any in zip(segs, kinds, strict=True):
            seg, kind = np.asarray(seg_any, dtype=np.float64), np.asarray(kind_any)
            starts = np.flatnonzero(kind == 1).tolist() + [len(seg)]
            for a, b in zip(starts[:-1], starts[1:], strict=True):
                xy = np.asarray(seg[a:b], dtype=np.float64)
                if len(xy) < 2:
                    continue
                if kind[b - 1] == 79:  # CLOSEPOLY: its vertex repeats the start
                    xy[-1] = xy[0]
                if zi is None:
                    z = np.full(len(xy), float(level))
                else:
                    z = np.asarray(np.ma.filled(zi(xy[:, 0], xy[:, 1]), np.nan), dtype=np.float64)
                lines.append(np.column_stack([xy, z]))
        out[float(level)] = lines
    return out


def project_polylines(lines: Sequence[F64], project: Callable[[F64], F64]) -> list[F64]:
    """Each (p, 3) data polyline through ``project`` (see :func:`pixel_mapping`)."""
    return [project(p) for p in lines]


def resample(polylines: Sequence[F64], step: float) -> tuple[F64, npt.NDArray[np.int64]]:
    """Points every ``step`` of arc length (in the first two columns) along every polyline, at once.

    A non-finite point (behind the camera) splits its line; a run shorter
    than ``step`` gives no sample.

    Parameters
    ----------
    polylines : list of (p, k)
        k >= 2; all lines are cut to the smallest k among them.

    Returns
    -------
    points : (n, k)
        Every column interpolated linearly along the arc.
    run : (n,) int
        Which unbroken run of which line each point lies on (increasing).
    """
    lines = [np.asarray(q, dtype=np.float64) for q in polylines if len(q) >= 2]
    if not lines:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    k = min(q.shape[1] for q in lines)
    gap = np.full((1, k), np.nan)
    allp = np.concatenate([x for q in lines for x in (q[:, :k], gap)])
    finite = np.all(np.isfinite(allp), axis=1)
    run_all = np.cumsum(~finite)
    pts, run = allp[finite], run_all[finite]
    if len(pts) < 2:
        return np.zeros((0, k)), np.zeros(0, dtype=np.int64)
    same = run[1:] == run[:-1]
    seg = np.where(same, np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1), 0.0)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    ids, first, counts = np.unique(run, return_index=True, return_counts=True)
    last = first + counts - 1
    length = arc[last] - arc[first]
    n = np.where(length >= step, np.floor(length / step + 1e-9).astype(np.int64) + 1, 0)
    if n.sum() == 0:
        return np.zeros((0, k)), np.zeros(0, dtype=np.int64)
    r = np.repeat(np.arange(len(ids)), n)
    local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    at = arc[first][r] + local * step
    j = np.searchsorted(arc, at, side="right") - 1
    j = np.clip(j, first[r], np.maximum(last[r] - 1, first[r]))
    span = arc[j + 1] - arc[j]
    t = np.where(span > 0, (at - arc[j]) / np.where(span > 0, span, 1.0), 0.0)
    out = pts[j] + t[:, None] * (pts[j + 1] - pts[j])
    return out, np.asarray(ids[r], dtype=np.int64)


@dataclass
class Walk:
    """Samples of contour polylines every ``step`` pixels, split where a line leaves the picture.

    Attributes
    ----------
    xy : (n, 2)
        x, y of every sample, piece after piece.
    piece : (n,) int
        Piece of each sample (0, 1, ...: consecutive samples of one piece).
    step : float
        Pixels between samples.
    """

    xy: F64
    piece: npt.NDArray[np.int64]
    step: float

    @property
    def points(self) -> list[F64]:
        """The samples of each visible piece, (s, 2) each."""
        if len(self.xy) == 0:
            return []
        cut = np.flatnonzero(np.diff(self.piece)) + 1
        return list(np.split(self.xy, cut))

    @property
    def length(self) -> float:
        """Pixels of contour walked (visible, inside the picture)."""
        pieces = len(np.unique(self.piece)) if len(self.piece) else 0
        return float((len(self.xy) - pieces) * self.step)

    def neighbours(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Index of the previous and next sample on the same piece (itself at a piece's end)."""
        i = np.arange(len(self.xy))
        prev = np.where((i > 0) & (np.roll(self.piece, 1) == self.piece), i - 1, i)
        nxt = np.where((i < len(i) - 1) & (np.roll(self.piece, -1) == self.piece), i + 1, i)
        return prev, nxt


def walk(
    polylines_px: Sequence[F64], shape: tuple[int, int], step: float = 1.0, margin: float = 2.0,
    visible: Visibility | None = None,
) -> Walk:
    """Resample projected polylines at ``step`` px of arc length, keeping the visible pieces.

    Parameters
    ----------
    polylines_px : list of (p, 2|3)
        Projected contours (x, y[, depth]); a non-finite point splits a line.
    shape : (h, w)
        Picture size.
    margin : float
        Samples closer than this to the picture's border are dropped.
    visible : callable, optional
        Samples it rejects (occluded, off the drawn surface) are dropped
        (needs the depth column).

    Returns
    -------
    Walk
        Pieces of at least two samples.
    """
    h, w = shape
    q, run = resample(polylines_px, step)
    keep = (q[:, 0] >= margin) & (q[:, 0] <= w - margin) & (q[:, 1] >= margin) & (q[:, 1] <= h - margin)
    if visible is not None and q.shape[1] >= 3 and len(q):
        keep &= visible(q)
    # a piece: consecutive kept samples of one run
    start = keep & ~np.concatenate([[False], keep[:-1] & (run[1:] == run[:-1])])
    piece = np.cumsum(start) - 1
    piece = piece[keep]
    xy = q[keep, :2]
    if len(xy):
        sizes = np.bincount(piece)
        ok = sizes[piece] >= 2
        xy, piece = xy[ok], piece[ok]
        piece = np.unique(piece, return_inverse=True)[1].astype(np.int64)
    return Walk(np.asarray(xy, dtype=np.float64), np.asarray(piece, dtype=np.int64), step)


def _sample(img: F64, xy: F64, order: int = 1) -> F64:
    """Values of ``img`` at pixel coordinates (x, y) (bilinear between pixel centres)."""
    return np.asarray(
        ndimage.map_coordinates(img, [xy[:, 1] - 0.5, xy[:, 0] - 0.5], order=order, mode="nearest"),
        dtype=np.float64,
    )


def _disk(radius: float) -> Mask:
    r = int(math.ceil(radius))
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    return np.asarray(x * x + y * y <= radius * radius + 1e-9)


# ---------------------------------------------------------------- (a) line width


def line_width(mask: Mask, min_pixels: int = 20) -> float:
    """Typical width in pixels of the lines in a mask, from the picture alone.

    For each 8-connected piece of ink, width ``w`` and length ``L`` solve
    ``w * L = area`` and ``2 * (L + w) = perimeter``, the perimeter being
    the Cauchy-Crofton estimate from ink/non-ink transitions along rows,
    columns and both diagonals (so a diagonal line measures as a straight
    one). The result is the length-weighted median over pieces of at least
    ``min_pixels`` pixels (specks would say nothing about a line's weight).

    Parameters
    ----------
    mask : (h, w) bool
        Ink of one tier (see :func:`ink_mask`).

    Returns
    -------
    float
        Pixels; NaN without ink.
    """
    m = np.pad(np.asarray(mask, dtype=bool), 1)
    labels, n = ndimage.label(m, structure=np.ones((3, 3)))
    if n == 0:
        return math.nan
    area = np.bincount(labels.ravel(), minlength=n + 1).astype(np.float64)
    cross = np.zeros(n + 1)
    # a transition between two pixels counts half for each piece it touches
    for a, b, spacing in (
        (labels[:, 1:], labels[:, :-1], 1.0),
        (labels[1:, :], labels[:-1, :], 1.0),
        (labels[1:, 1:], labels[:-1, :-1], 1 / math.sqrt(2)),
        (labels[1:, :-1], labels[:-1, 1:], 1 / math.sqrt(2)),
    ):
        diff = a != b
        for side in (a, b):
            cross += spacing * np.bincount(side[diff & (side > 0)], minlength=n + 1)
    perimeter = math.pi / 8 * cross
    widths, lengths = [], []
    for k in range(1, n + 1):
        if area[k] < min_pixels:
            continue
        half = perimeter[k] / 2
        disc = half * half - 4 * area[k]
        wk = (half - math.sqrt(disc)) / 2 if disc > 0 else 2 * area[k] / perimeter[k]
        widths.append(wk)
        lengths.append(area[k] / wk)
    if not widths:
        return math.nan
    return _weighted_median(np.asarray(widths), np.asarray(lengths))


def _weighted_median(x: F64, weight: F64) -> float:
    o = np.argsort(x)
    c = np.cumsum(weight[o])
    return float(x[o][np.searchsorted(c, c[-1] / 2)])


def line_width_across(
    strength: F64, contours: Walk, reach: float = 8.0, every: int = 4, floor: float = 0.05,
) -> float:
    """Median width in pixels of the ink across the exact contours.

    At every ``every``-th sample of the walk the ink strength is read along
    the contour's normal (quarter-pixel steps, ``reach`` pixels each way) and
    integrated over the run of ink (strength above ``floor``) that contains
    the strongest sample within 2 px of the contour: an anti-aliased line of
    width ``w`` integrates to ``w``. Samples without ink near the contour are
    left out (they are gaps, :func:`abrupt_ends` counts those).

    Parameters
    ----------
    strength : (h, w) float in [0, 1]
    contours : Walk
        The tier's exact contours in pixels.

    Returns
    -------
    float
        Pixels; NaN when no sample has ink.
    """
    du = 0.25
    u = np.arange(-reach, reach + du / 2, du)
    if len(contours.xy) == 0:
        return math.nan
    p = contours.xy
    prev, nxt = contours.neighbours()
    t = p[nxt] - p[prev]
    norm = np.linalg.norm(t, axis=1)
    first = np.concatenate([[0], np.flatnonzero(np.diff(contours.piece)) + 1])
    local = np.arange(len(p)) - first[contours.piece]
    idx = np.flatnonzero((norm > 0) & (local % every == 0))
    if len(idx) == 0:
        return math.nan
    t = t[idx] / norm[idx, None]
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    pts = p[idx, None, :] + u[None, :, None] * nrm[:, None, :]
    prof = _sample(strength, pts.reshape(-1, 2)).reshape(len(idx), len(u))
    centre = np.flatnonzero(np.abs(u) <= 2.0)
    c = centre[np.argmax(prof[:, centre], axis=1)]
    rows = np.arange(len(idx))
    peak = prof[rows, c]
    cols = np.arange(len(u))[None, :]
    gap = prof <= floor
    last_gap = np.maximum.accumulate(np.where(gap, cols, -1), axis=1)  # last gap at or before
    next_gap = np.minimum.accumulate(np.where(gap, cols, len(u))[:, ::-1], axis=1)[:, ::-1]
    lo, hi = last_gap[rows, c] + 1, next_gap[rows, c] - 1
    cs = np.concatenate([np.zeros((len(idx), 1)), np.cumsum(prof, axis=1)], axis=1)
    width = (cs[rows, hi + 1] - cs[rows, lo]) * du
    # no ink near the contour is a gap; ink running past the reach is a blob, not a line
    good = (peak >= 0.25) & (lo > 0) & (hi < len(u) - 1)
    return float(np.median(width[good])) if good.any() else math.nan


# ---------------------------------------------------------------- (b) abrupt ends


@dataclass
class AbruptEnds:
    """Abrupt line ends along exact contours.

    Attributes
    ----------
    count : int
        Places where the ink goes from present to absent (or back) within
        ``within`` pixels of contour.
    length : float
        Pixels of exact contour walked.
    coverage : float
        Share of the samples where the ink is present (a recall).
    """

    count: int
    length: float
    coverage: float

    @property
    def per_1000(self) -> float:
        """Abrupt ends per 1000 px of contour (NaN without contour)."""
        return 1000.0 * self.count / self.length if self.length > 0 else math.nan


def ink_along(strength: F64, contours: Walk, reach: float = 1.5) -> F64:
    """The strongest ink within ``reach`` px of each sample of the walk, (n,)."""
    near = ndimage.maximum_filter(strength, footprint=_disk(reach), mode="constant")
    return _sample(near, contours.xy, order=0) if len(contours.xy) else np.zeros(0)


def abrupt_ends(
    strength: F64, contours: Walk, present: float = 0.5, absent: float = 0.1, within: float = 3.0,
    reach: float = 1.5,
) -> AbruptEnds:
    """Count sudden cuts of the ink along the exact contours of a level or tier.

    Along each visible piece of contour, the ink at a sample is the strongest
    ink within ``reach`` px (the drawn line may sit a pixel off the exact
    one). A sample is *present* at or above ``present``, *absent* at or below
    ``absent``, in between otherwise. Every change from a present sample to
    an absent one, or back, whose in-between stretch is at most ``within``
    pixels long counts once: a dash counts 2, a gap in a line 2, a line that
    fades out over 20 px 0.

    Parameters
    ----------
    strength : (h, w) float in [0, 1]
        Ink of the tier's colour (:func:`ink_strength`).
    contours : Walk
        The exact contours of the tier's levels, in pixels (:func:`walk`).

    Returns
    -------
    AbruptEnds
    """
    ink = ink_along(strength, contours, reach)
    if len(ink) == 0:
        return AbruptEnds(0, contours.length, math.nan)
    state = np.where(ink >= present, 1, np.where(ink <= absent, -1, 0))
    i = np.flatnonzero(state != 0)
    a, b = i[:-1], i[1:]
    cut = (
        (contours.piece[a] == contours.piece[b])
        & (state[a] != state[b])
        & ((b - a - 1) * contours.step <= within)
    )
    return AbruptEnds(int(cut.sum()), contours.length, float((ink >= present).mean()))


# ---------------------------------------------------------------- (c) strays

#: Pixels beyond the picture on which :func:`distance_to_contours` rasterises the contours.
PAD = 16


def distance_to_contours(shape: tuple[int, int], polylines_px: Sequence[F64]) -> F64:
    """Distance in pixels from every pixel centre to the nearest exact contour, (h, w).

    The contours are rasterised at 0.25 px steps onto the pixel grid, so the
    distance is exact to about half a pixel; the grid reaches ``PAD`` px
    beyond the picture, so that a line whose centre runs just outside the
    frame still accounts for its ink inside. Infinite when there is no contour.
    """
    h, w = shape
    on = np.zeros((h + 2 * PAD, w + 2 * PAD), dtype=bool)
    q, _ = resample(polylines_px, 0.25)
    if len(q):
        q = q[np.all((q[:, :2] > -PAD) & (q[:, :2] < np.array([w, h]) + PAD), axis=1)]
        c, r = np.floor(q[:, 0]).astype(int) + PAD, np.floor(q[:, 1]).astype(int) + PAD
        ok = (c >= 0) & (c < w + 2 * PAD) & (r >= 0) & (r < h + 2 * PAD)
        on[r[ok], c[ok]] = True
    if not on.any():
        return np.full((h, w), np.inf)
    return np.asarray(ndimage.distance_transform_edt(~on), dtype=np.float64)[PAD:-PAD, PAD:-PAD]


@dataclass
class Strays:
    """Ink far from every exact contour.

    Attributes
    ----------
    count : int
        Stray pixels.
    mask : (h, w) bool
        Where they are (to save or show).
    ink : int
        All ink pixels, for a share.
    """

    count: int
    mask: Mask
    ink: int


def stray_pixels(mask: Mask, polylines_px: Sequence[F64], distance: float = 3.0) -> Strays:
    """Ink pixels farther than ``distance`` px from every exact contour.

    Parameters
    ----------
    mask : (h, w) bool
        Line-coloured pixels (every tier's colours together, for a plane).
    polylines_px : list of (p, 2|3)
        Every exact contour of every drawn level, projected.
    distance : float
        Pixels; a line's half-width plus the placement slack.
    """
    d = distance_to_contours(mask.shape, polylines_px)
    stray = np.asarray(mask & (d > distance))
    return Strays(int(stray.sum()), stray, int(mask.sum()))


# ---------------------------------------------------------------- (d) blobs


def blob_fraction(mask: Mask, half_width: float) -> float:
    """Share of the ink deeper inside the ink than a line of half-width ``half_width`` allows.

    The depth of an ink pixel is the distance from its centre to the nearest
    non-ink pixel centre (Euclidean distance transform): the centre pixel of
    a line ``w`` px wide has depth about ``w / 2 + 0.5``, up to half a pixel
    more where a digital line turns. Ink whose depth exceeds ``half_width + 1``
    belongs to lines merged into filled areas (or to lines far too heavy).

    Parameters
    ----------
    mask : (h, w) bool
        Ink of one tier (or all tiers).
    half_width : float
        The widest half-width the tier may have, pixels.

    Returns
    -------
    float
        In [0, 1]; 0 without ink.
    """
    m = np.asarray(mask, dtype=bool)
    total = int(m.sum())
    if total == 0:
        return 0.0
    depth = ndimage.distance_transform_edt(np.pad(m, 1))[1:-1, 1:-1]
    return float((depth[m] > half_width + 1.0).sum() / total)


# ---------------------------------------------------------------- (e) seams


def luminance(img: Image) -> F64:
    """Rec. 709 luma of the RGB channels, 0..255, (h, w)."""
    rgb = np.asarray(img[..., :3], dtype=np.float64)
    return np.asarray(rgb @ np.array([0.2126, 0.7152, 0.0722]), dtype=np.float64)


@dataclass
class SeamJump:
    """Luminance steps across a seam and across parallel control lines (0..255 units).

    Attributes
    ----------
    max, mean : float
        Over the samples of the seam.
    control_max, control_mean : float
        Over the samples of every control line together.
    """

    max: float
    mean: float
    control_max: float
    control_mean: float

    @property
    def ratio(self) -> float:
        """Mean step on the seam over the mean step on the controls."""
        return self.mean / self.control_mean if self.control_mean > 0 else math.inf


def seam_jump(
    img: Image | F64, p0: Sequence[float], p1: Sequence[float], controls: Sequence[float] = (-6, -4, 4, 6),
    valid: Mask | None = None,
) -> SeamJump:
    """Luminance step across the pixel line ``p0 -> p1`` against parallel control lines.

    At every pixel along the segment the luminance one pixel to each side
    (along the segment's normal) is read bilinearly and the absolute
    difference taken. Control lines are the same segment shifted by
    ``controls`` pixels along the normal: smooth shading steps as much there
    as on the seam; a seam steps more.

    Parameters
    ----------
    img : (h, w, 3|4) uint8 or (h, w) luminance
    p0, p1 : (2,)
        Ends of the seam in pixel coordinates (x, y).
    valid : (h, w) bool, optional
        Samples whose either side falls on a False pixel (background, a line)
        are left out.
    """
    lum = luminance(np.asarray(img)) if np.asarray(img).ndim == 3 else np.asarray(img, dtype=np.float64)
    a, b = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    t = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
    n = np.array([-t[1], t[0]])
    s = np.arange(0.0, float(np.linalg.norm(b - a)) + 1e-9, 1.0)
    ok_v = None if valid is None else np.asarray(valid, dtype=np.float64)

    def steps(offset: float) -> F64:
        base = a[None, :] + s[:, None] * t[None, :] + offset * n[None, :]
        lo, hi = base - n, base + n
        d = np.abs(_sample(lum, hi) - _sample(lum, lo))
        if ok_v is not None:
            good = (_sample(ok_v, lo, order=0) > 0.5) & (_sample(ok_v, hi, order=0) > 0.5) & (_sample(ok_v, base, order=0) > 0.5)
            d = d[good]
        return d

    on = steps(0.0)
    ctrl = np.concatenate([steps(float(o)) for o in controls]) if controls else np.zeros(0)

    def stat(x: F64, f: Callable[[F64], float]) -> float:
        return float(f(x)) if len(x) else math.nan

    return SeamJump(stat(on, np.max), stat(on, np.mean), stat(ctrl, np.max), stat(ctrl, np.mean))
