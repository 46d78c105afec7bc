"""Pictures of the real samples: a contact sheet per sample and the picture metrics per zoom.

Every sample of ``../shared/data/real/*/`` (or ``$ISOHYPSE_REAL_DATA``; its
largest file other than SOURCE.md) is read and built once into ``bench/out/pictures/builds/``, keyed
by the input's size and mtime and by a hash of the reader/tiling/build code,
so reruns only render. Each sample is then drawn by the server renderer
(in-process, one GL context) at 1x, 4x, 16x and 64x of the default map
distance, zooming about the most line-dense spot (the steepest stretch of the
mesh, see :func:`interesting_point`) so that it stays where it was on the
screen, in the map view and in 3D (tilt 55 degrees), contours only (surface
opacity 0 over the page colour) and with tints, all else at the dataset's
defaults. The sheets go to ``bench/out/pictures/<sample>.png``: rows are
zooms, columns map/contours, map/tints, 3D/contours, 3D/tints, each picture
captioned with its numbers.

The numbers (``tests/picture_metrics.py``) come from a second picture of the
same view with every tier in its own colour (weights and fading unchanged):
over the page (map) or, in 3D, over the same view drawn with contours off
(the lines are un-mixed from the tints exactly, and its depth buffer hides
the contours behind hills). The exact contours are matplotlib's tricontour of
the full-resolution mesh at each tier's levels; levels shared with a coarser
tier (every tenth minor line lies under a major one) are left out.

- ``Wmaj``/``Wmin``/``Wfin``: median line width across the exact contours,
  px, of tier 1 (major, red), tier 3 (minor, red) and tier 5 (finest, gray);
- ``ends``: abrupt line ends per 1000 px of exact contour, tiers 1+2 / 3+4 / 5
  (ink present to absent within 3 px; '-' where the tier draws nothing
  there, e.g. faded out by density);
- ``cov``: share of each group's exact contour (maj/min/fin) with ink on it (a tier faded out counts 0: fewer ends from a hidden tier show here);
- ``blob``: share of all ink deeper than a 3 px line allows (lines merged into fills);
- ``stray``: share of ink farther than 3 px + half its width from every exact contour of
  the drawn tiers.

    .venv/bin/python bench/bench_pictures.py [--size 512] [--quick] [--only NAME]

``--quick``: 256 px pictures, zooms 1x and 16x. The default run (512 px
pictures, four zooms, 224 renders) took 170 s on the shared 2-core machine
(load average 5-7) with the builds cached; building the eight samples adds
about 10 s. The pictures are 512 px rather than a thumbnail's 800 to keep it
there.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import shutil
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "server"))
sys.path.insert(0, str(REPO / "tests"))

import picture_metrics as pm  # noqa: E402

#: The real samples, read in place (as tests/conftest.py finds them).
SAMPLES = Path(os.environ.get("ISOHYPSE_REAL_DATA") or REPO.parent / "shared" / "data" / "real")
OUT = REPO / "bench" / "out" / "pictures"
PAPER = (0xF4, 0xF2, 0xEE)  # the viewer page behind a transparent surface
#: One colour per tier for the measuring pictures: far from each other and from the page.
MEASURE_COLOURS = ["#e01010", "#1010e0", "#10a010", "#e09000", "#a010e0"]
#: Tier groups of the table: index lists into the five tiers.
GROUPS = {"maj": [0, 1], "min": [2, 3], "fin": [4]}
ZOOMS = (1, 4, 16, 64)
TILT = 55.0
#: Lines wider than this are blobs (a generous major weight, px).
BLOB_WIDTH = 3.0
#: What the drawn (simplified) tiles may be off the full-resolution contours, px.
SLACK_PX = 3.0
#: Levels of one tier in view above which its contours are not computed (density fading must hide most).
MAX_LEVELS = 400
#: Levels x visible triangles above which a tier's exact contours are not computed (seconds each).
MAX_CONTOUR_WORK = 1e8

F64 = npt.NDArray[np.float64]


# ------------------------------------------------------------------ builds


def code_version() -> str:
    """Hash of the code a build depends on (readers, surface, tiling, build)."""
    h = hashlib.sha1()
    root = REPO / "server" / "isohypse"
    files = [root / "build.py", root / "surface.py", *sorted((root / "readers").rglob("*.py")),
             *sorted((root / "tiling").rglob("*.py"))]
    for f in files:
        if f.is_file():
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def sample_input(folder: Path) -> Path:
    """The sample's data file: its largest file other than SOURCE.md."""
    files = [f for f in folder.iterdir() if f.is_file() and f.name != "SOURCE.md"]
    return max(files, key=lambda f: f.stat().st_size)


@dataclass
class Built:
    name: str
    source: Path
    tileset: Path
    vertices: F64
    faces: npt.NDArray[np.int64]
    seconds: float
    cached: bool


def build_sample(folder: Path, version: str) -> Built:
    """Read and build a sample, or reuse the cached build of the same input and code."""
    from isohypse.build import build
    from isohypse.readers import read

    src = sample_input(folder)
    st = src.stat()
    key = hashlib.sha1(f"{src.name}|{st.st_size}|{st.st_mtime_ns}|{version}".encode()).hexdigest()[:12]
    base = OUT / "builds"
    here = base / f"{folder.name}-{key}"
    mesh = here / "surface.npz"
    t0 = time.perf_counter()
    if (here / "tileset" / "tileset.json").is_file() and mesh.is_file():
        d = np.load(mesh)
        return Built(folder.name, src, here / "tileset", d["vertices"], d["faces"], 0.0, True)
    for old in base.glob(f"{folder.name}-*"):  # an older input or code version
        shutil.rmtree(old, ignore_errors=True)
    here.mkdir(parents=True, exist_ok=True)
    surface = read(src)
    build(surface, here / "tileset", workers=1)
    np.savez(mesh, vertices=surface.vertices, faces=surface.faces)
    return Built(folder.name, src, here / "tileset", np.asarray(surface.vertices, dtype=np.float64),
                 np.asarray(surface.faces, dtype=np.int64), time.perf_counter() - t0, False)


# ------------------------------------------------------------------ views


def interesting_point(vertices: F64, faces: npt.NDArray[np.int64], bins: int = 24) -> F64:
    """Where contour lines are densest: the steepest cell of a ``bins`` x ``bins`` grid.

    Each triangle's slope (rise over run of its plane) is averaged, weighted
    by its area, per grid cell over the horizontal bounds; cells less than a
    quarter covered by the mesh are left out (a few sliver triangles on a
    shore would win otherwise). The point returned is the mesh vertex nearest
    to the slope-weighted centroid of the winning cell, (3,).
    """
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    area = 0.5 * np.abs(n[:, 2])
    slope = np.hypot(n[:, 0], n[:, 1]) / np.maximum(np.abs(n[:, 2]), 1e-12)
    slope = np.minimum(slope, 10.0)  # vertical walls say nothing about line density
    cen = (a + b + c) / 3
    lo, hi = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    ij = np.clip(((cen[:, :2] - lo) / span * bins).astype(int), 0, bins - 1)
    cell = ij[:, 0] * bins + ij[:, 1]
    w = np.bincount(cell, area, bins * bins)
    s = np.bincount(cell, area * slope, bins * bins)
    cell_area = span[0] * span[1] / bins**2
    score = np.where(w > 0.25 * cell_area, s / np.maximum(w, 1e-300), -1.0)
    best = int(np.argmax(score))
    sel = cell == best
    wt = area[sel] * slope[sel] + 1e-300
    target = (cen[sel, :2] * wt[:, None]).sum(axis=0) / wt.sum()
    k = int(np.argmin(np.linalg.norm(vertices[:, :2] - target, axis=1)))
    return np.asarray(vertices[k], dtype=np.float64)


def zoomed_view(default: dict[str, Any], point: F64, zoom: float, projection: str) -> dict[str, Any]:
    """The default view zoomed ``zoom`` times about ``point``, which keeps its place on the screen."""
    centre = np.asarray(default["target"], dtype=np.float64)
    target = centre + (point - centre) * (1 - 1 / zoom)
    v = dict(default)
    v["target"] = [float(x) for x in target]
    v["distance"] = float(default["distance"]) / zoom
    v["projection"] = projection
    v["tilt"] = TILT if projection == "3d" else 0.0
    v["heading"] = 0.0
    return v


def variant(params: dict[str, Any], *, opacity: float | None = None, contours: bool | None = None,
            measure: bool = False) -> dict[str, Any]:
    import copy

    p = copy.deepcopy(params)
    if opacity is not None:
        p["opacity"] = opacity
    if contours is not None:
        p["contours"] = contours
    if measure:
        for t, c in zip(p["tiers"], MEASURE_COLOURS, strict=True):
            t["color"] = c
    return p


# ------------------------------------------------------------------ measuring


@dataclass
class Row:
    sample: str
    zoom: int
    view: str
    widths: dict[str, float] = field(default_factory=dict)
    ends: dict[str, float] = field(default_factory=dict)
    coverage: dict[str, float] = field(default_factory=dict)
    blob: float = math.nan
    stray: float = math.nan
    seconds: float = 0.0


def visible_faces(vertices: F64, faces: npt.NDArray[np.int64], project: Any, size: int) -> npt.NDArray[np.int64]:
    """Faces with a corner inside the picture (plus a margin), (k, 3): the contours worth computing."""
    px = project(vertices)
    m = 0.1 * size
    inside = np.all(np.isfinite(px), axis=1) & (px[:, 0] > -m) & (px[:, 0] < size + m) & (px[:, 1] > -m) & (px[:, 1] < size + m)
    return faces[inside[faces].any(axis=1)]


def tier_lines(built: Built, faces: npt.NDArray[np.int64], resolved: list[dict[str, Any]], sea: float,
               project: Any) -> dict[int, list[F64]]:
    """Projected exact contours of each enabled tier, without levels a coarser tier draws."""
    used = np.unique(faces)
    if len(used) == 0:
        return {}
    z = built.vertices[used, 2]
    lo, hi = float(z.min()), float(z.max())
    out: dict[int, list[F64]] = {}
    taken: list[tuple[float, float]] = []  # (interval, offset) of coarser enabled tiers
    order = sorted(range(len(resolved)), key=lambda i: -resolved[i]["interval"])
    for i in order:
        t = resolved[i]
        if not t["enabled"]:
            continue
        D, o = float(t["interval"]), float(t["offset"])
        levels = pm.tier_levels(D, o, lo, hi, sea)
        if len(levels) > MAX_LEVELS or len(levels) * len(faces) > MAX_CONTOUR_WORK:
            # so many lines that density fading must hide them all; not measured (their ink is left out)
            taken.append((D, o))
            continue
        keep = [lv for lv in levels
                if not any(abs(((lv - sea - oo) / dd) - round((lv - sea - oo) / dd)) < 1e-6 for dd, oo in taken)]
        taken.append((D, o))
        lines = pm.exact_contours(built.vertices, faces, keep) if keep else {}
        out[i] = [project(p) for ls in lines.values() for p in ls]
    return out


def measure(img: npt.NDArray[np.uint8], ground: Any, lines: dict[int, list[F64]],
            visible: pm.Visibility | None) -> tuple[dict[str, float], dict[str, float], dict[str, float], float, float]:
    shape = img.shape[:2]
    strengths = {i: pm.ink_strength(img, MEASURE_COLOURS[i], background=ground) for i in range(5)}
    widths: dict[str, float] = {}
    ends: dict[str, float] = {}
    cov: dict[str, float] = {}
    for g, idx in GROUPS.items():
        count, length, on, inked, longest = 0, 0.0, 0.0, 0.0, 0.0
        for i in idx:
            if not lines.get(i):
                continue
            w = pm.walk(lines[i], shape, visible=visible)
            if w.length < 50:
                continue
            r = pm.abrupt_ends(strengths[i], w, reach=2.0)
            inked += r.coverage * r.length
            on += r.length
            if r.coverage <= 0.02:  # the tier draws nothing here (faded out)
                continue
            count += r.count
            length += r.length
            if r.length > longest:  # the width of the tier with the most line in view
                longest = r.length
                widths[g] = pm.line_width_across(strengths[i], w)
        ends[g] = 1000 * count / length if length > 0 else math.nan
        widths.setdefault(g, math.nan)
        cov[g] = inked / on if on > 0 else math.nan
    ink = np.zeros(shape, dtype=bool)
    for i, s in strengths.items():
        if i in lines:  # a tier too dense to contour would count as strays
            ink |= pm.ink_mask(s)
    blob = pm.blob_fraction(ink, BLOB_WIDTH / 2)
    every = [p for ls in lines.values() for p in ls]
    wmax = max([x for x in widths.values() if math.isfinite(x)], default=2.0)
    st = pm.stray_pixels(ink, every, distance=SLACK_PX + wmax / 2)
    stray = st.count / st.ink if st.ink else math.nan
    return widths, ends, cov, blob, stray


# ------------------------------------------------------------------ sheet


def caption(r: Row) -> str:
    def f(x: float, fmt: str) -> str:
        return "-" if not math.isfinite(x) else format(x, fmt)

    w = "/".join(f(r.widths.get(g, math.nan), ".1f") for g in GROUPS)
    e = "/".join(f(r.ends.get(g, math.nan), ".1f") for g in GROUPS)
    return f"W {w} px  ends {e}  blob {f(100 * r.blob, '.1f')}%  stray {f(100 * r.stray, '.1f')}%"


def contact_sheet(name: str, tiles: dict[tuple[int, str], npt.NDArray[np.uint8]], rows: dict[tuple[int, str], Row],
                  zooms: tuple[int, ...], size: int, note: str) -> Any:
    from PIL import Image, ImageDraw, ImageFont

    cols = [("map", "contours"), ("map", "tints"), ("3d", "contours"), ("3d", "tints")]
    pad, head, cap, side = 6, 44, 18, 48
    W = side + len(cols) * (size + pad) + pad
    H = head + len(zooms) * (size + cap + pad) + pad
    sheet = Image.new("RGB", (W, H), (255, 255, 255))
    d = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=13)
        big = ImageFont.load_default(size=16)
    except TypeError:  # Pillow without FreeType sizes
        font = big = ImageFont.load_default()
    d.text((pad, 4), f"{name}   {note}", fill=(0, 0, 0), font=big)
    for j, (v, kind) in enumerate(cols):
        d.text((side + pad + j * (size + pad), 26), f"{'3D tilt 55' if v == '3d' else 'map'}, {kind}", fill=(0, 0, 0), font=font)
    for i, z in enumerate(zooms):
        y = head + i * (size + cap + pad)
        d.text((6, y + size // 2), f"{z}x", fill=(0, 0, 0), font=big)
        for j, (v, kind) in enumerate(cols):
            x = side + pad + j * (size + pad)
            img = tiles.get((z, f"{v}-{kind}"))
            if img is not None:
                sheet.paste(Image.fromarray(img[..., :3]), (x, y))
            if kind == "contours" and (z, v) in rows:
                d.text((x, y + size + 2), caption(rows[(z, v)]), fill=(0, 0, 0), font=font)
    return sheet


# ------------------------------------------------------------------ main


def run_sample(r: Any, built: Built, size: int, zooms: tuple[int, ...]) -> tuple[list[Row], Any]:
    from isohypse.render.renderer import Scene, camera_for, scene_defaults
    from isohypse.render.tileset import Tileset
    from isohypse.shading import tiers

    ts = Tileset(built.tileset)
    v0, p0 = scene_defaults(ts)
    point = interesting_point(built.vertices, built.faces)
    sea = float(p0["seaLevel"])
    tiles: dict[tuple[int, str], npt.NDArray[np.uint8]] = {}
    rows: dict[tuple[int, str], Row] = {}
    out: list[Row] = []
    for z in zooms:
        for proj in ("map", "3d"):
            t0 = time.perf_counter()
            view = zoomed_view(v0, point, z, proj)

            def draw(params: dict[str, Any], depth: bool = False, view: dict[str, Any] = view) -> Any:
                return r._draw(Scene(ts, view, params, size, size, background=PAPER), PAPER, read_depth=depth)

            tiles[(z, f"{proj}-contours")] = draw(variant(p0, opacity=0.0)).image
            tinted = draw(p0, depth=proj == "3d")
            tiles[(z, f"{proj}-tints")] = tinted.image
            cam, group = camera_for(Scene(ts, view, p0, size, size))
            project = pm.pixel_mapping(cam.projection @ cam.view @ group, size, size)
            if proj == "map":
                img = draw(variant(p0, opacity=0.0, measure=True)).image
                ground: Any = PAPER
                visible = None
            else:
                img = draw(variant(p0, measure=True)).image
                ground = draw(variant(p0, contours=False)).image
                assert tinted.depth is not None
                slack = tinted.slack + 0.002 * float(view["distance"])
                visible = pm.depth_visibility(tinted.depth, cam.near, cam.far, cam.orthographic,
                                              rel_tol=0.0, abs_tol=slack)
            # the tiers this view drew: with the visible base interval they follow the zoom
            drawn_base = r.last.base_interval if r.last is not None else None
            faces = visible_faces(built.vertices, built.faces, project, size)
            lines = tier_lines(built, faces, tiers.resolve_tiers(p0, ts.meta, drawn_base), sea, project)
            widths, ends, cov, blob, stray = measure(img, ground, lines, visible)
            row = Row(built.name, z, proj, widths, ends, cov, blob, stray, time.perf_counter() - t0)
            rows[(z, proj)] = row
            out.append(row)
    note = (f"{built.source.name}, {len(built.faces):,} triangles; zoom about "
            f"({point[0]:.0f}, {point[1]:.0f}, {point[2]:.1f}); numbers: W maj/min/fin px, "
            "ends per 1000 px maj/min/fin")
    return out, contact_sheet(built.name, tiles, rows, zooms, size, note)


def fmt(x: float, spec: str = ".1f") -> str:
    return "-" if not math.isfinite(x) else format(x, spec)


def table(rows: list[Row]) -> str:
    head = ("| sample | zoom | view | Wmaj | Wmin | Wfin | ends maj | ends min | ends fin | cov maj | cov min | cov fin"
            " | blob % | stray % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r.sample} | {r.zoom}x | {r.view} | {fmt(r.widths.get('maj', math.nan))} | "
            f"{fmt(r.widths.get('min', math.nan))} | {fmt(r.widths.get('fin', math.nan))} | "
            f"{fmt(r.ends.get('maj', math.nan))} | {fmt(r.ends.get('min', math.nan))} | {fmt(r.ends.get('fin', math.nan))} | "
            + " | ".join(fmt(r.coverage.get(g, math.nan), ".2f") for g in GROUPS)
            + f" | {fmt(100 * r.blob)} | {fmt(100 * r.stray)} |"
        )
    return "\n".join(lines)


def medians(rows: list[Row], zooms: tuple[int, ...]) -> str:
    def med(xs: list[float]) -> float:
        xs = [x for x in xs if math.isfinite(x)]
        return statistics.median(xs) if xs else math.nan

    lines = ["| zoom | view | Wmaj | Wmin | Wfin | ends maj | ends min | ends fin | cov maj | cov min | cov fin"
             " | blob % | stray % |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for z in zooms:
        for v in ("map", "3d"):
            sel = [r for r in rows if r.zoom == z and r.view == v]
            lines.append(
                f"| {z}x | {v} | " + " | ".join(fmt(med([r.widths.get(g, math.nan) for r in sel])) for g in GROUPS)
                + " | " + " | ".join(fmt(med([r.ends.get(g, math.nan) for r in sel])) for g in GROUPS)
                + " | " + " | ".join(fmt(med([r.coverage.get(g, math.nan) for r in sel]), ".2f") for g in GROUPS)
                + f" | {fmt(med([100 * r.blob for r in sel]))} | {fmt(med([100 * r.stray for r in sel]))} |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=512, help="picture side, px (default 512)")
    ap.add_argument("--quick", action="store_true", help="256 px, zooms 1x and 16x")
    ap.add_argument("--only", action="append", default=[], help="sample folder name (part of it); repeatable")
    a = ap.parse_args()
    size = 256 if a.quick else a.size
    zooms = (1, 16) if a.quick else ZOOMS

    from isohypse.render.context import create_context, describe
    from isohypse.render.renderer import TerrainRenderer
    from isohypse.render.tileset import TileStore

    t_all = time.perf_counter()
    if not SAMPLES.is_dir():
        sys.exit(f"no real samples at {SAMPLES} (set ISOHYPSE_REAL_DATA)")
    folders = sorted(p for p in SAMPLES.iterdir() if p.is_dir() and (not a.only or any(s in p.name for s in a.only)))
    version = code_version()
    OUT.mkdir(parents=True, exist_ok=True)
    ctx = create_context()
    r = TerrainRenderer(TileStore(), ctx=ctx)
    gl = describe(ctx)
    rows: list[Row] = []
    timings: list[tuple[str, float, float, bool]] = []
    try:
        r.warm_up()
        for folder in folders:
            try:
                built = build_sample(folder, version)
            except Exception as exc:  # a sample the readers refuse is a finding, not a crash
                print(f"{folder.name}: not built: {exc}", file=sys.stderr)
                continue
            t0 = time.perf_counter()
            got, sheet = run_sample(r, built, size, zooms)
            sheet.save(OUT / f"{built.name}.png", optimize=False, compress_level=1)
            rows.extend(got)
            timings.append((built.name, built.seconds, time.perf_counter() - t0, built.cached))
            print(f"{built.name}: {time.perf_counter() - t0:.1f} s -> {OUT / (built.name + '.png')}", file=sys.stderr)
    finally:
        r.close()
    print(f"renderer: {gl.get('renderer', gl) if isinstance(gl, dict) else gl}; pictures {size}x{size}; zooms {zooms}")
    print()
    print(table(rows))
    print()
    print("medians over the samples:")
    print()
    print(medians(rows, zooms))
    print()
    print("| sample | build s | render+measure s |\n|---|---|---|")
    for name, b, s, cached in timings:
        print(f"| {name} | {'cached' if cached else f'{b:.1f}'} | {s:.1f} |")
    print(f"\nwall time {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
