"""Marks (points, polylines, polygons) and their labels drawn over a rendered picture.

The picture's own camera places them: a vertex ``[x, y, z]`` of the
dataset's projected frame goes through the group matrix of
:mod:`.renderer` (origin, vertical exaggeration), the view and the
projection the GL pass used, to the canvas pixel the viewer's ``project``
gives (``((ndc + 1) / 2) * width``, top row first).

In map view (orthographic, straight down) a mark's edges are straight on
the picture and nothing can hide them. In a 3D (perspective) view an edge
is a curve over the surface: each one is clipped to the (slightly enlarged)
view frustum in clip space, where it is still straight, cut into pieces a
few pixels long, given the surface's height at every new vertex (``heights``,
else linear between the mark's own vertices), and every vertex is tested
against the depth buffer of the GL pass, so what terrain hides is not
drawn. A point, or a label's anchor, that terrain hides is not drawn either.

What is drawn, and in which order, is the viewer's overlay
(``web/src/ui/marksOverlay.ts``): polygon fills (a polygon wholly in view,
at ``polygonFillOpacity``), every line's white halo, the lines by colour,
the points' haloed discs, then labels. Colour: the category's, else the
mark's own. Labels hang at ``labelOffsetPx`` from the anchor (a point's
vertex, a polyline's middle, a polygon's centroid: :func:`label_anchor`),
placed greedily in the marks' order (the store's): one that would overlap an
earlier one, or not fit wholly in the picture, is left out. Every size and
colour comes from ``schema/annotations.json``.

Shapes are drawn 4x supersampled with Pillow and box-filtered down
(antialiasing, round joins and caps as the canvas's); labels are drawn at
1x with FreeType's antialiased glyphs of DejaVu Sans. A title is only ever
text: it is drawn glyph by glyph, never interpreted.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..annotations.facts import SCHEMA_PATH, load_facts
from ..errors import InvalidParameter
from ..shading.inert import inert, js_trim
from .camera import Camera

#: DejaVu Sans of Debian's ``fonts-dejavu-core`` (the ``labelFont`` of the schema).
FONT_PATH = Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")

SUPERSAMPLE = 4
#: Target length (canvas pixels) of the pieces a 3D edge is cut into.
DRAPE_SPACING_PX = 4.0
#: Most pieces one edge is cut into, and vertices one mark may reach after draping.
MAX_PIECES_PER_EDGE = 2048
MAX_DRAPED_VERTICES = 200_000
#: Side planes of the frustum an edge is clipped to, widened by this fraction
#: (the surface heights can move a vertex a little from the straight edge).
FRUSTUM_MARGIN = 0.25
#: Label candidates looked at and labels placed per picture (as the viewer's overlay).
MAX_LABEL_CANDIDATES = 1500
MAX_LABELS = 300
#: Cosine of the largest turn of a path drawn without a round join (15 degrees).
JOIN_COS = math.cos(math.radians(15))
#: Hi-res pixels per band of the supersampled overlay (bounds its memory).
BAND_PIXELS = 1 << 22

_HEX = re.compile(r"^#[0-9a-fA-F]{6}$")
#: What a canvas's fillText draws as a space (ASCII whitespace; U+000C is shown inert first).
_CANVAS_SPACE = re.compile(r"[\t\n\r]")

Heights = Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]
RGB = tuple[int, int, int]


def _rgb(text: str) -> RGB:
    if not _HEX.match(text):
        raise ValueError(f"not a #rrggbb colour: {text!r}")
    return (int(text[1:3], 16), int(text[3:5], 16), int(text[5:7], 16))


@dataclass(frozen=True)
class MarkStyle:
    """Sizes (canvas pixels) and colours of marks, from ``schema/annotations.json``."""

    point_radius: float
    line_width: float
    halo_width: float
    halo_colour: RGB
    fill_opacity: float
    label_font_px: int
    label_offset: tuple[float, float]
    label_halo: int
    label_colour: RGB
    label_padding: float
    label_limit: int
    default_category: str
    categories: tuple[tuple[str, RGB], ...]
    kinds: tuple[str, ...]
    min_vertices: tuple[tuple[str, int], ...]
    max_vertices: int

    @classmethod
    def load(cls, path: Path = SCHEMA_PATH) -> MarkStyle:
        """The style of ``schema/annotations.json``, read by core's one reader of it."""
        data = load_facts(path).raw
        s = data["style"]
        return cls(
            point_radius=float(s["pointRadiusPx"]),
            line_width=float(s["lineWidthPx"]),
            halo_width=float(s["haloWidthPx"]),
            halo_colour=_rgb(s["haloColour"]),
            fill_opacity=float(s["polygonFillOpacity"]),
            label_font_px=int(s["labelFontPx"]),
            label_offset=(float(s["labelOffsetPx"][0]), float(s["labelOffsetPx"][1])),
            label_halo=int(s["labelHaloPx"]),
            label_colour=_rgb(s["labelColour"]),
            label_padding=float(s["labelPaddingPx"]),
            label_limit=int(data["limits"]["label"]),
            default_category=str(data["defaultCategory"]),
            categories=tuple((str(c["id"]), _rgb(c["colour"])) for c in data["categories"]),
            kinds=tuple(str(k) for k in data["kinds"]),
            min_vertices=tuple((str(k), int(n)) for k, n in data["minVertices"].items()),
            max_vertices=int(data["maxVertices"]),
        )

    def category_colour(self, category: str) -> RGB:
        table = dict(self.categories)
        return table.get(category) or table[self.default_category]


@dataclass(frozen=True)
class Mark:
    """One mark as the renderer needs it: plain, immutable values.

    Attributes
    ----------
    id : str
    version : int
    kind : {"point", "polyline", "polygon"}
    coordinates : tuple of (x, y, z)
        Dataset frame, metres, z the data elevation; a polygon's ring is not closed.
    title : str
    category : str
    colour : str or None
        ``#rrggbb``; None draws the category's colour.
    """

    id: str
    version: int
    kind: str
    coordinates: tuple[tuple[float, float, float], ...]
    title: str = ""
    category: str = ""
    colour: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "version": self.version, "kind": self.kind,
                "coordinates": [list(c) for c in self.coordinates], "title": self.title,
                "category": self.category, "colour": self.colour}


def mark_from_record(record: Mapping[str, Any], style: MarkStyle) -> Mark:
    """A :class:`Mark` from the contract's Mark JSON (extra fields ignored).

    Raises
    ------
    InvalidParameter
        Unknown kind, too few or too many vertices, a non-finite coordinate.
    """
    kind = record.get("kind")
    if kind not in style.kinds:
        raise InvalidParameter(f"mark {record.get('id')!r}: kind must be one of {', '.join(style.kinds)}, got {kind!r}")
    try:
        coords = tuple(
            (float(c[0]), float(c[1]), float(c[2]) if len(c) > 2 and c[2] is not None else math.nan)
            for c in record.get("coordinates") or ()
        )
    except (TypeError, ValueError, IndexError):
        raise InvalidParameter(f"mark {record.get('id')!r}: coordinates must be [x, y, z] numbers") from None
    least = dict(style.min_vertices)[kind]
    if not least <= len(coords) <= style.max_vertices:
        raise InvalidParameter(
            f"mark {record.get('id')!r}: a {kind} has {least}..{style.max_vertices} vertices, got {len(coords)}"
        )
    if not all(math.isfinite(c[0]) and math.isfinite(c[1]) for c in coords):
        raise InvalidParameter(f"mark {record.get('id')!r}: coordinates must be finite")
    colour = record.get("colour")
    return Mark(
        id=str(record.get("id") or ""),
        version=int(record.get("version") or 0),
        kind=str(kind),
        coordinates=coords,
        title=str(record.get("title") or ""),
        category=str(record.get("category") or style.default_category),
        colour=colour if isinstance(colour, str) and _HEX.match(colour) else None,
    )


def marks_digest(marks: Sequence[Mark]) -> str | None:
    """Hash of everything drawn of ``marks`` (ids, versions, geometry, text, colour), None for none.

    Part of the cache key: editing, adding or removing a mark changes it.
    """
    if not marks:
        return None
    blob = json.dumps([m.to_json() for m in marks], separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def style_fingerprint(path: Path = SCHEMA_PATH, font_path: Path = FONT_PATH) -> str:
    """Hash of the style facts and the label font: part of the cache key of pictures with marks."""
    h = hashlib.sha256(Path(path).read_bytes())
    try:
        st = font_path.stat()
        h.update(f"{font_path}:{st.st_size}".encode())
    except OSError:
        h.update(b"no font")
    return h.hexdigest()[:16]


def surface_heights(tileset_dir: Path) -> Heights:
    """The surface's elevation under (n, 2) dataset points of ``tileset_dir`` (NaN outside).

    The full-resolution sampler of :mod:`isohypse.annotations.heights`, made
    at the first call (a map view never needs it) and kept for the picture:
    it keeps the leaf tiles it decoded.
    """
    from ..annotations.heights import HeightSampler

    sampler: list[HeightSampler] = []

    def heights(xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if not sampler:
            sampler.append(HeightSampler(tileset_dir))
        return np.asarray(sampler[0].sample(xy), dtype=np.float64)

    return heights


# --------------------------------------------------------------------------- projection


@dataclass
class _Projector:
    """Dataset frame -> clip space and canvas pixels for one picture."""

    camera: Camera
    group: npt.NDArray[np.float64]
    clip_matrix: npt.NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
        self.clip_matrix = self.camera.projection @ self.camera.view @ self.group
        self.width, self.height = self.camera.width, self.camera.height

    def clip(self, pts: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(n, 3) dataset points -> (n, 4) clip coordinates."""
        m = self.clip_matrix
        return np.asarray(pts @ m[:, :3].T + m[:, 3])

    def pixels(self, clip: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(n, 4) clip -> (n, 2) canvas pixels (x right, y down; pixel i spans [i, i + 1))."""
        w = clip[:, 3:4]
        ndc = clip[:, :2] / w
        return np.stack([(ndc[:, 0] + 1) / 2 * self.width, (1 - ndc[:, 1]) / 2 * self.height], axis=1)

    def eye_distance(self, clip: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Distance along the view axis of points given in clip space, (n,)."""
        p = self.camera.projection
        if self.camera.orthographic:
            return np.asarray((clip[:, 2] - p[2, 3]) / -p[2, 2])
        return np.asarray(clip[:, 3])

    def depth_distance(self, window_depth: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        """Window depth (0..1, the depth buffer) -> distance along the view axis."""
        p = self.camera.projection
        ndc = 2.0 * window_depth.astype(np.float64) - 1.0
        if self.camera.orthographic:
            return np.asarray((ndc - p[2, 3]) / -p[2, 2])
        with np.errstate(divide="ignore"):
            return np.asarray(p[2, 3] / (ndc + p[2, 2]))


def _clip_ranges(ca: npt.NDArray[np.float64], cb: npt.NDArray[np.float64]) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Parameter range [t0, t1] of each clip-space segment inside the widened frustum.

    Clip coordinates are linear along a straight 3D segment, so each plane
    ``d(c) >= 0`` cuts it at one ``t``. Returns t0 (s,), t1 (s,), and which
    segments keep anything (s,).
    """
    m = 1.0 + FRUSTUM_MARGIN

    def planes(c: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        x, y, z, w = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
        return np.stack([w + z, w - z, m * w + x, m * w - x, m * w + y, m * w - y], axis=1)

    da, db = planes(ca), planes(cb)
    t0 = np.zeros(len(ca))
    t1 = np.ones(len(ca))
    keep = ~np.any((da < 0) & (db < 0), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = da / (da - db)
    enter = (da < 0) & (db >= 0)
    leave = (da >= 0) & (db < 0)
    t0 = np.max(np.where(enter, t, 0.0), axis=1, initial=0.0)
    t1 = np.min(np.where(leave, t, 1.0), axis=1, initial=1.0)
    keep &= t0 < t1
    return t0, t1, keep


# --------------------------------------------------------------------------- geometry of one frame


@dataclass
class _Path:
    """Points (n, 3) a line is drawn through; per point, a new run starts there / it is new; whole ring."""

    pts: npt.NDArray[np.float64]
    brk: npt.NDArray[np.bool_]
    new: npt.NDArray[np.bool_]
    ring: bool


@dataclass
class _Shapes:
    """What to paint, in canvas pixels."""

    fills: list[tuple[npt.NDArray[np.float64], RGB]] = field(default_factory=list)  # closed pixel rings
    lines: list[tuple[list[npt.NDArray[np.float64]], RGB]] = field(default_factory=list)
    points: list[tuple[npt.NDArray[np.float64], RGB]] = field(default_factory=list)
    labels: list[tuple[str, npt.NDArray[np.float64]]] = field(default_factory=list)


class _Frame:
    """Places marks in one picture (projection, draping, occlusion)."""

    def __init__(self, proj: _Projector, depth: npt.NDArray[np.float32] | None,
                 heights: Heights | None, slack: float) -> None:
        self.proj = proj
        self.perspective = not proj.camera.orthographic
        self.depth = depth if self.perspective else None
        self.heights = heights
        self.slack = slack
        self._surface: npt.NDArray[np.float64] | None = None

    def _surface_distance(self) -> npt.NDArray[np.float64]:
        """Per pixel, the farthest view distance among its 3x3 neighbours (inf on background).

        The farthest neighbour, so that a line lying on a slope seen at a
        grazing angle, or on a silhouette, is not hidden by its own surface.
        """
        if self._surface is None:
            assert self.depth is not None
            d = _max3x3(self.depth)
            dist = self.proj.depth_distance(d)
            self._surface = np.where(d >= 1.0, np.inf, dist)
        return self._surface

    def visible(self, clip: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Whether points (n, 4 clip) are in front of the camera and not behind the drawn surface."""
        front = (clip[:, 3] > 0) & (clip[:, 2] >= -clip[:, 3]) if self.perspective else np.ones(len(clip), bool)
        if self.depth is None:
            return front
        pix = self.proj.pixels(np.where(front[:, None], clip, 1.0))
        h, w = self.depth.shape
        ix, iy = np.floor(pix[:, 0]), np.floor(pix[:, 1])
        inside = front & (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        out = front.copy()
        if inside.any():
            e = self.proj.eye_distance(clip[inside])
            surface = self._surface_distance()[iy[inside].astype(np.intp), ix[inside].astype(np.intp)]
            mpp = 2 * e * math.tan(math.radians(22.5)) / h  # FOV_DEG 45
            tol = 0.01 * e + 3 * mpp + self.slack
            out[inside] = e <= surface + tol
        return out

    def path(self, verts: npt.NDArray[np.float64], closed: bool) -> _Path:
        """The points a polyline (or ring) is drawn through, before surface heights."""
        if not self.perspective:
            v = np.concatenate([verts, verts[:1]]) if closed else verts
            return _Path(v, np.zeros(len(v), bool), np.zeros(len(v), bool), True)
        return _Path(*self._drape(verts, closed))

    def runs(self, path: _Path) -> tuple[list[npt.NDArray[np.float64]], bool]:
        """Visible pieces of a path as (k, 2) pixel arrays, k >= 2, and whether it is
        all visible (a ring then is its one run, closed)."""
        if len(path.pts) < 2:
            return [], False
        if not self.perspective:
            return [self.proj.pixels(self.proj.clip(path.pts))], True
        pts, brk, ring = path.pts, path.brk, path.ring
        clip = self.proj.clip(pts)
        keep = self.visible(clip)
        pix = self.proj.pixels(np.where(keep[:, None], clip, 1.0))
        # a run ends at a hidden point and where an edge lost its start to clipping
        run_id = np.cumsum(~keep | brk)
        kept = np.flatnonzero(keep)
        cuts = np.flatnonzero(np.diff(run_id[kept])) + 1
        out = [pix[g] for g in np.split(kept, cuts) if len(g) >= 2]
        if ring and len(out) >= 2 and keep[0] and keep[-1]:
            out = [np.concatenate([out[-1], out[0][1:]]), *out[1:-1]]  # the run through the ring's first vertex
        return out, ring and len(out) == 1 and bool(keep.all())

    def lift(self, xyz: list[npt.NDArray[np.float64]], which: list[npt.NDArray[np.bool_]]) -> None:
        """Surface heights for the points ``which`` selects in each array, in one call of the sampler.

        One call for the whole picture: the sampler then walks its tiles once.
        """
        if self.heights is None or not xyz:
            return
        xy = np.concatenate([p[w, :2] for p, w in zip(xyz, which, strict=True)])
        if len(xy) == 0:
            return
        z = np.asarray(self.heights(xy), dtype=np.float64)
        k = 0
        for p, w in zip(xyz, which, strict=True):
            n = int(w.sum())
            zz = z[k:k + n]
            p[w, 2] = np.where(np.isfinite(zz), zz, p[w, 2])
            k += n

    def _drape(self, verts: npt.NDArray[np.float64], closed: bool) -> tuple[
            npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], bool]:
        """Edges clipped to the frustum and cut into pieces to lie on the surface.

        Returns the (n, 3) points (z linear along each edge); per point,
        whether a new run starts there (the first point, and where an edge
        lost its start to clipping) and whether it is new (not one of the
        mark's vertices: it takes the surface's height); and whether the
        points are a whole unclipped ring (last point = first).
        """
        b = np.concatenate([verts[1:], verts[:1]]) if closed else verts[1:]
        a = verts[: len(b)]
        ca, cb = self.proj.clip(a), self.proj.clip(b)
        t0, t1, keep = _clip_ranges(ca, cb)
        idx = np.flatnonzero(keep)
        if len(idx) == 0:
            return np.zeros((0, 3)), np.zeros(0, bool), np.zeros(0, bool), False
        a, b, t0, t1 = a[idx], b[idx], t0[idx], t1[idx]
        # pixel length of each edge, measured on 16 sub-pieces (perspective is not linear in t)
        k = 16
        ts = t0[:, None] + (t1 - t0)[:, None] * np.linspace(0, 1, k + 1)[None, :]
        sub = a[:, None, :] + ts[..., None] * (b - a)[:, None, :]
        pix = self.proj.pixels(self.proj.clip(sub.reshape(-1, 3))).reshape(len(a), k + 1, 2)
        length = np.linalg.norm(np.diff(pix, axis=1), axis=2)  # (s, k)
        pieces = np.clip(np.ceil(length / DRAPE_SPACING_PX), 1, MAX_PIECES_PER_EDGE // k).astype(np.int64)
        total = int(pieces.sum())
        if total > MAX_DRAPED_VERTICES:
            pieces = np.maximum(1, pieces * MAX_DRAPED_VERTICES // total)
        # t of every new point: each sub-piece j of edge s split into pieces[s, j] equal steps
        counts = pieces.reshape(-1)
        starts = ts[:, :-1].reshape(-1)
        steps = np.diff(ts, axis=1).reshape(-1) / counts
        first = np.repeat(np.cumsum(counts) - counts, counts)
        local = np.arange(int(counts.sum())) - first
        t_all = np.repeat(starts, counts) + local * np.repeat(steps, counts)
        edge = np.repeat(np.repeat(np.arange(len(a)), k), counts)
        # every edge's end point closes it
        t_all = np.concatenate([t_all, t1])
        edge = np.concatenate([edge, np.arange(len(a))])
        order = np.lexsort((t_all, edge))
        t_all, edge = t_all[order], edge[order]
        pts = a[edge] + t_all[:, None] * (b - a)[edge]
        interior = (t_all > 0) & (t_all < 1)
        # a point where an edge begins is a new run unless the previous edge ended there
        after = np.zeros(len(idx), bool)  # edge j starts where edge j - 1 ended
        after[1:] = (t1[:-1] >= 1.0) & (np.diff(idx) == 1)
        new_edge = np.ones(len(edge), bool)
        new_edge[1:] = edge[1:] != edge[:-1]
        continues = (t0 <= 0) & after
        brk = new_edge & ~continues[edge]
        # the shared vertex of consecutive unclipped edges appears twice: keep one
        dup = new_edge & continues[edge]
        ring = closed and len(idx) == len(verts) and bool(np.all(t0 <= 0) and np.all(t1 >= 1))
        return pts[~dup], brk[~dup], interior[~dup], ring

    def point(self, v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | None:
        """Pixel of a point, or None when behind the camera or hidden."""
        clip = self.proj.clip(v[None, :])
        if not self.visible(clip)[0]:
            return None
        out: npt.NDArray[np.float64] = self.proj.pixels(clip)[0]
        return out


def label_anchor(kind: str, c: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Where a mark's label hangs (dataset frame), as the viewer's ``labelAnchor``.

    A point's vertex; the middle of a polyline by horizontal length; a
    polygon's horizontal area centroid with the mean z of its vertices (the
    vertex mean when it has no area).
    """
    if kind == "point" or len(c) == 1:
        return np.array(c[0], dtype=np.float64)
    if kind == "polyline":
        seg = np.hypot(*np.diff(c[:, :2], axis=0).T)
        half = seg.sum() / 2
        before = np.r_[0.0, np.cumsum(seg)[:-1]]
        for i in range(len(seg)):
            if seg[i] >= half - before[i] and seg[i] > 0:
                t = (half - before[i]) / seg[i]
                return np.asarray(c[i] + t * (c[i + 1] - c[i]), dtype=np.float64)
        return np.array(c[0], dtype=np.float64)
    # shoelace about the first vertex (projected coordinates lose digits otherwise)
    p = c[:, :2] - c[0, :2]
    q = np.roll(p, -1, axis=0)
    cr = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    a = cr.sum()
    z = float(c[:, 2].mean())
    if abs(a) < 1e-12:
        return np.array([c[:, 0].mean(), c[:, 1].mean(), z])
    cx = ((p[:, 0] + q[:, 0]) * cr).sum() / (3 * a)
    cy = ((p[:, 1] + q[:, 1]) * cr).sum() / (3 * a)
    return np.array([c[0, 0] + cx, c[0, 1] + cy, z])


def _label_text(title: str, limit: int) -> str:
    """A title as the viewer's overlay shows it, on one line, from at most ``limit`` characters.

    Trimmed as JavaScript trims, bidi controls and control characters shown
    as their codes (:func:`~isohypse.shading.inert.inert`: U+202E cannot
    reverse a label), tabs and line breaks drawn as spaces, as a canvas does.
    """
    return _CANVAS_SPACE.sub(" ", inert(js_trim(title)[:limit]))


# --------------------------------------------------------------------------- painting


class MarkPainter:
    """Draws marks over pictures; one per render worker (holds the loaded font).

    Parameters
    ----------
    style : MarkStyle, optional
        Loaded from ``schema/annotations.json`` when not given.
    font_path : Path
    """

    def __init__(self, style: MarkStyle | None = None, font_path: Path = FONT_PATH) -> None:
        from PIL import ImageFont

        self.style = style or MarkStyle.load()
        try:
            self.font = ImageFont.truetype(str(font_path), self.style.label_font_px)
        except OSError:
            raise RuntimeError(f"label font {font_path} is missing; install fonts-dejavu-core") from None

    def marks(self, records: Iterable[Mapping[str, Any]]) -> tuple[Mark, ...]:
        return tuple(mark_from_record(r, self.style) for r in records)

    def draw(
        self,
        img: npt.NDArray[np.uint8],
        marks: Sequence[Mark],
        camera: Camera,
        group: npt.NDArray[np.float64],
        depth: npt.NDArray[np.float32] | None = None,
        heights: Heights | None = None,
        slack: float = 0.0,
    ) -> npt.NDArray[np.uint8]:
        """``img`` with ``marks`` drawn over it.

        Parameters
        ----------
        img : (h, w, 3) or (h, w, 4) uint8
            The picture, top row first (RGBA: straight alpha).
        marks : sequence of Mark
        camera, group
            The picture's camera and the dataset -> world matrix (:func:`.renderer.camera_for`).
        depth : (h, w) float32, optional
            Window depth of the GL pass (top row first, 1 on background); in a
            3D view it hides what terrain hides and drapes polygon fills.
        heights : callable, optional
            ``heights(xy (n, 2) float64) -> (n,) float64`` surface elevation, NaN
            outside; new vertices along 3D edges take it (else linear z).
        slack : float
            World metres a vertex may lie behind the drawn surface and still
            show (the drawn tiles' vertical error times the exaggeration).

        Returns
        -------
        (h, w, 3) or (h, w, 4) uint8
        """
        if not marks:
            return img
        frame = _Frame(_Projector(camera, group), depth, heights, slack)
        shapes = self._place(marks, frame)
        out = np.array(img, dtype=np.uint8, copy=True)
        self._paint_shapes(out, shapes)
        self._paint_labels(out, shapes.labels)
        return out

    def _colour(self, m: Mark) -> RGB:
        """The category's colour, else the mark's own, else the default category's (as the viewer)."""
        table = dict(self.style.categories)
        if m.category in table:
            return table[m.category]
        return _rgb(m.colour) if m.colour else self.style.category_colour(self.style.default_category)

    def _place(self, marks: Sequence[Mark], frame: _Frame) -> _Shapes:
        kinds, verts = [], []
        for m in marks:
            v = np.asarray(m.coordinates, dtype=np.float64).reshape(-1, 3)
            kinds.append("point" if len(v) == 1 else m.kind)
            verts.append(v)
        # vertices without elevation (a GeoJSON without z) take the surface's, else the lowest given
        frame.lift(verts, [np.isnan(v[:, 2]) for v in verts])
        for v in verts:
            if np.isnan(v[:, 2]).any():
                v[:, 2] = np.nan_to_num(v[:, 2], nan=float(np.nanmin(v[:, 2])) if np.isfinite(v[:, 2]).any() else 0.0)
        paths = [frame.path(v, k == "polygon") if k != "point" else None for k, v in zip(kinds, verts, strict=True)]
        texts = [_label_text(m.title, self.style.label_limit) for m in marks]
        anchors = [label_anchor(k, v) if t else None for k, v, t in zip(kinds, verts, texts, strict=True)]
        # new vertices along 3D edges and the anchors of lines' labels lie on the surface
        if frame.perspective:
            lifted = [p.pts for p in paths if p is not None]
            which = [p.new for p in paths if p is not None]
            for k, a in zip(kinds, anchors, strict=True):
                if a is not None and k != "point":
                    lifted.append(a[None, :])
                    which.append(np.ones(1, bool))
            frame.lift(lifted, which)
        shapes = _Shapes()
        for m, kind, v, path, text, anchor in zip(marks, kinds, verts, paths, texts, anchors, strict=True):
            colour = self._colour(m)
            if path is None:
                at = frame.point(v[0])
                if at is None:
                    continue
                shapes.points.append((at, colour))
            else:
                runs, whole = frame.runs(path)
                if not runs:
                    continue
                shapes.lines.append((runs, colour))
                if kind == "polygon" and whole:  # a ring partly hidden or clipped is not filled
                    shapes.fills.append((runs[0], colour))
            if anchor is not None:
                at = frame.point(anchor)
                if at is not None:
                    shapes.labels.append((text, at))
        return shapes

    def _paint_shapes(self, out: npt.NDArray[np.uint8], shapes: _Shapes) -> None:
        """Fills, lines and points, supersampled in horizontal bands, composited over ``out``."""
        from PIL import Image

        if not (shapes.fills or shapes.lines or shapes.points):
            return
        h, w = out.shape[:2]
        s = SUPERSAMPLE
        st = self.style
        # only the part of the picture the shapes reach (their vertices, plus the widest stroke or disc)
        pts = np.concatenate([r for r, _ in shapes.fills] + [run for runs, _ in shapes.lines for run in runs]
                             + [c[None, :] for c, _ in shapes.points])
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) == 0:
            return
        reach = max(st.point_radius, st.line_width / 2) + st.halo_width + 1
        x_lo, y_lo = (int(v) for v in np.clip(np.floor(pts.min(axis=0) - reach), 0, [w, h]))
        x_hi, y_hi = (int(v) for v in np.clip(np.ceil(pts.max(axis=0) + reach), 0, [w, h]))
        if x_hi <= x_lo or y_hi <= y_lo:
            return
        rows = max(1, BAND_PIXELS // ((x_hi - x_lo) * s * s))
        lines = [([_Run.of(r) for r in runs], colour) for runs, colour in shapes.lines]
        line_colours = list(dict.fromkeys(c for _, c in lines))
        points = np.array([at for at, _ in shapes.points]).reshape(-1, 2)
        point_colours = [c for _, c in shapes.points]
        by_colour = {c: points[[k for k, pc in enumerate(point_colours) if pc == c]] for c in dict.fromkeys(point_colours)}
        for y0 in range(y_lo, y_hi, rows):
            y1 = min(y_hi, y0 + rows)
            band = _Band(Image.new("RGBA", ((x_hi - x_lo) * s, (y1 - y0) * s), (0, 0, 0, 0)), s, x_lo, y0, y1, reach)
            for ring, colour in shapes.fills:
                band.polygon(ring, (*colour, round(255 * st.fill_opacity)))
            for runs, _ in lines:
                for run in runs:
                    band.stroke(run, st.line_width + 2 * st.halo_width, st.halo_colour)
            for colour in line_colours:
                for runs, c in lines:
                    if c == colour:
                        for run in runs:
                            band.stroke(run, st.line_width, colour)
            band.discs(points, st.point_radius + st.halo_width, st.halo_colour)
            for colour, at in by_colour.items():
                band.discs(at, st.point_radius, colour)
            _over(out[y0:y1, x_lo:x_hi], np.asarray(band.image.convert("RGBa").reduce(s), dtype=np.float32))

    def place_labels(self, labels: Sequence[tuple[str, npt.NDArray[np.float64]]], width: int,
                     height: int) -> list[tuple[str, tuple[float, float], tuple[float, float, float, float]]]:
        """Greedy label placement: (text, start of its middle line, box) of each label drawn.

        As the viewer's ``placeLabels``: a label starts ``labelOffsetPx``
        from its anchor, its vertical middle there; its box is the text's
        advance by ``labelFontPx``, padded by ``labelPaddingPx``; it is drawn
        only when the box lies wholly in the picture and misses every box
        placed before it.
        """
        st = self.style
        pad = st.label_padding
        placed: list[tuple[str, tuple[float, float], tuple[float, float, float, float]]] = []
        for text, anchor in labels[:MAX_LABEL_CANDIDATES]:
            if len(placed) >= MAX_LABELS:
                break
            x = float(anchor[0]) + st.label_offset[0]
            y = float(anchor[1]) + st.label_offset[1]
            box = (x - pad, y - st.label_font_px / 2 - pad, x + self.font.getlength(text) + pad,
                   y + st.label_font_px / 2 + pad)
            if box[0] < 0 or box[1] < 0 or box[2] > width or box[3] > height:
                continue
            if any(box[0] < o[2] and o[0] < box[2] and box[1] < o[3] and o[1] < box[3] for _, _, o in placed):
                continue
            placed.append((text, (x, y), box))
        return placed

    def _paint_labels(self, out: npt.NDArray[np.uint8], labels: list[tuple[str, npt.NDArray[np.float64]]]) -> None:
        """The placed labels: dark text in a white halo, FreeType-antialiased, at 1x."""
        from PIL import Image, ImageDraw

        h, w = out.shape[:2]
        placed = self.place_labels(labels, w, h)
        if not placed:
            return
        st = self.style
        layer = Image.new("RGBA", (w, h), (0, 0, 0, 0))
        draw = ImageDraw.Draw(layer, "RGBA")
        for text, (x, y), _box in placed:
            # Pillow draws the characters of the string, nothing else: markup stays text
            draw.text((x, y), text, font=self.font, anchor="lm", fill=(*st.label_colour, 255),
                      stroke_width=st.label_halo, stroke_fill=(*st.halo_colour, 255))
        # the halo may reach past the padded box
        grow = st.label_halo + 1
        x0 = int(max(0, math.floor(min(b[0] for _, _, b in placed) - grow)))
        y0 = int(max(0, math.floor(min(b[1] for _, _, b in placed) - grow)))
        x1 = int(min(w, math.ceil(max(b[2] for _, _, b in placed) + grow)))
        y1 = int(min(h, math.ceil(max(b[3] for _, _, b in placed) + grow)))
        crop = layer.crop((x0, y0, x1, y1)).convert("RGBa")
        _over(out[y0:y1, x0:x1], np.asarray(crop, dtype=np.float32))


@dataclass
class _Run:
    """One stroked run: pixels (k, 2), the vertices that need a round join, its rows."""

    pts: npt.NDArray[np.float64]
    joins: npt.NDArray[np.float64]
    y0: float
    y1: float

    @classmethod
    def of(cls, pts: npt.NDArray[np.float64]) -> _Run:
        # Round joins where the path turns (the densified pieces of a draped edge
        # barely do: a disc at each would cost more than the whole line)
        d = np.diff(pts, axis=0)
        a, b = d[:-1], d[1:]
        n = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.einsum("ij,ij->i", a, b) / n
        turn = ~(cos > JOIN_COS)
        joins = np.concatenate([pts[:1], pts[1:-1][turn], pts[-1:]])
        return cls(pts, joins, float(pts[:, 1].min()), float(pts[:, 1].max()))


class _Band:
    """Rows ``y0..y1`` of the picture from column ``x0``, ``s`` times supersampled, drawn with Pillow."""

    def __init__(self, image: Any, s: int, x0: int, y0: int, y1: int, reach: float) -> None:
        from PIL import ImageDraw

        self.image = image
        self.draw = ImageDraw.Draw(image, "RGBA")
        self.s = s
        self.x0 = x0
        self.y0 = y0
        self.lo, self.hi = y0 - reach, y1 + reach

    def xy(self, p: npt.NDArray[np.float64]) -> list[float]:
        """Flat hi-res coordinates; canvas pixel i spans [i, i + 1), Pillow's pixel i is centred on i."""
        q = (p - (self.x0, self.y0)) * self.s - 0.5
        return [float(v) for v in q.ravel()]

    def discs(self, cs: npt.NDArray[np.float64], r: float, colour: RGB) -> None:
        cs = cs[(cs[:, 1] >= self.lo) & (cs[:, 1] <= self.hi)]
        rr = r * self.s - 0.5  # Pillow's ellipse takes both edge pixels of its box
        flat = self.xy(cs)
        for cx, cy in zip(flat[0::2], flat[1::2], strict=True):
            self.draw.ellipse((cx - rr, cy - rr, cx + rr, cy + rr), fill=(*colour, 255))

    def stroke(self, run: _Run, width: float, colour: RGB) -> None:
        """A polyline with round joins and caps."""
        if run.y1 < self.lo or run.y0 > self.hi:
            return
        self.draw.line(self.xy(run.pts), fill=(*colour, 255), width=max(1, round(width * self.s)))
        self.discs(run.joins, width / 2, colour)

    def polygon(self, ring: npt.NDArray[np.float64], rgba: tuple[int, int, int, int]) -> None:
        if ring[:, 1].max() < self.lo or ring[:, 1].min() > self.hi:
            return
        self.draw.polygon(self.xy(ring), fill=rgba)


def _max3x3(a: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """Largest value of each 3x3 neighbourhood (edges repeated), (h, w)."""
    p = np.pad(a, 1, mode="edge")
    h, w = a.shape
    out = a.copy()
    for dy in range(3):
        for dx in range(3):
            np.maximum(out, p[dy:dy + h, dx:dx + w], out=out)
    return out


def _over(dst: npt.NDArray[np.uint8], src_premultiplied: npt.NDArray[np.float32]) -> None:
    """Composite a premultiplied RGBA layer over ``dst`` in place (RGB, or straight-alpha RGBA)."""
    a = src_premultiplied[..., 3:4] / 255.0
    src = src_premultiplied[..., :3]
    d = dst.astype(np.float32)
    if dst.shape[2] == 3:
        dst[...] = np.clip(np.rint(src + (1 - a) * d), 0, 255).astype(np.uint8)
        return
    da = d[..., 3:4] / 255.0
    out_a = a + (1 - a) * da
    with np.errstate(divide="ignore", invalid="ignore"):
        rgb = np.where(out_a > 0, (src + (1 - a) * d[..., :3] * da) / np.maximum(out_a, 1e-6), 0.0)
    dst[..., :3] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    dst[..., 3:4] = np.clip(np.rint(out_a * 255.0), 0, 255).astype(np.uint8)
