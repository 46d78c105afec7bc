"""``build()``: a surface file (or :class:`Surface`) to a published tileset.

Stages: read, prepare (quantise on the shared grid), partition (quadtree by
centroid), simplify + measure error (level by level, leaves up), encode and
write every tile, write ``tileset.json``, publish. The output is written to a
temporary sibling folder and renamed into place only when complete; on any
error the temporary folder is removed and ``out_dir`` is left as it was.

Parallel work (``workers > 1``) runs in forked processes that inherit the
read-only arrays (positions, grid integers, fields) instead of pickling them;
only face arrays and small results cross the process boundary.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .surface import Surface
from .tiling import TilingOptions
from .tiling.encode import encode_tile
from .tiling.error import vertical_error
from .tiling.partition import Partition, partition, unmorton
from .tiling.quantise import Grid, make_grid
from .tiling.simplify import simplify_node
from .tiling.tileset import TileRecord, base_interval, histogram, tileset_dict, write_tileset

Progress = Callable[[float, str], None]

# Share of the progress bar per stage (they sum to 1).
_WEIGHTS = {"read": 0.05, "prepare": 0.03, "partition": 0.04, "simplify": 0.45, "encode": 0.40, "publish": 0.03}


@dataclass
class BuildSummary:
    """What a build made and measured (docs/contracts.md, section 2).

    ``bytes_per_leaf_triangle`` is the size of the leaf tiles over the leaf
    (full-resolution) triangles; ``bytes_per_leaf_triangle_all_levels`` counts
    every tile and ``tileset.json``. ``max_leaf_error_m`` is the largest
    vertical distance of a decoded leaf vertex from the source;
    ``max_leaf_horizontal_error_m`` the same in x, y. ``stage_seconds`` are
    wall-clock seconds per stage in the calling process (with workers the
    simplify and error stages overlap; their worker CPU seconds are in
    ``worker_seconds``).
    """

    vertices: int
    triangles: int
    levels: int
    tiles: int
    bytes: int
    bytes_per_leaf_triangle: float
    max_leaf_error_m: float
    seconds: float
    elevation_min: float
    elevation_max: float
    leaf_bytes: int = 0
    bytes_per_leaf_triangle_all_levels: float = 0.0
    max_leaf_horizontal_error_m: float = 0.0
    root_triangles: int = 0
    root_error_m: float = 0.0
    tiles_float_positions: int = 0
    position_bytes: int = 0
    index_bytes: int = 0
    field_bytes: int = 0
    workers: int = 1
    stage_seconds: dict[str, float] = field(default_factory=dict)
    worker_seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Reporter:
    """Monotone progress over weighted stages."""

    def __init__(self, progress: Progress | None) -> None:
        self.progress = progress
        self.done = 0.0
        self.last = -1.0

    def stage(self, name: str, fraction: float) -> None:
        if self.progress is None:
            return
        f = min(1.0, self.done + _WEIGHTS[name] * min(max(fraction, 0.0), 1.0))
        if f >= self.last:
            self.last = f
            self.progress(f, name)

    def finish(self, name: str) -> None:
        self.stage(name, 1.0)
        self.done += _WEIGHTS[name]


# --- worker side ---------------------------------------------------------------

# Per-process read-only arrays, set once per worker (fork-inherited) or once
# for the in-process path; never mutated after.
_SHARED: dict[str, Any] = {}


def _init_shared(shared: dict[str, Any]) -> None:
    _SHARED.clear()
    _SHARED.update(shared)


def _simplify_task(level: int, code: int, faces: np.ndarray, target: int, vstart: int, vend: int) -> tuple[int, int, np.ndarray, float, float, float]:
    """Simplify one node from its children's faces and measure its error."""
    t0 = time.perf_counter()
    pos = _SHARED["decoded"]
    out = simplify_node(pos, faces, target)
    t1 = time.perf_counter()
    src = _SHARED["source_local"][_SHARED["vertex_order"][vstart:vend]]
    err = vertical_error(pos, out, src)
    t2 = time.perf_counter()
    return level, code, out, err, t1 - t0, t2 - t1


def _encode_task(level: int, code: int, faces: np.ndarray, error: float, path: str) -> tuple[TileRecord, dict[str, Any], float]:
    t0 = time.perf_counter()
    ix, iy = unmorton(np.array([code]))
    x, y = int(ix[0]), int(iy[0])
    enc = encode_tile(
        _SHARED["q"],
        faces,
        _SHARED["grid"],
        _SHARED["fields"],
        _SHARED["field_affines"],
        {"level": level, "x": x, "y": y, "geometricError": float(error)},
    )
    Path(path).write_bytes(enc.glb)
    rel = f"tiles/{level}/{x}_{y}.glb"
    rec = TileRecord(level, code, x, y, float(error), enc.local_min, enc.local_max, rel, enc.triangles, len(enc.glb))
    stats = {
        "kind": enc.kind,
        "position_bytes": enc.position_bytes,
        "index_bytes": enc.index_bytes,
        "field_bytes": enc.field_bytes,
    }
    return rec, stats, time.perf_counter() - t0


class _Runner:
    """Runs tasks in-process or in a fork pool, yielding results as they finish."""

    def __init__(self, workers: int, shared: dict[str, Any]) -> None:
        self.pool: ProcessPoolExecutor | None = None
        if workers > 1:
            ctx = multiprocessing.get_context("fork")
            self.pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_shared, initargs=(shared,))
        else:
            _init_shared(shared)

    def map(self, fn: Callable[..., Any], jobs: Iterable[tuple[Any, ...]]) -> Iterator[Any]:
        if self.pool is None:
            for j in jobs:
                yield fn(*j)
            return
        futures: list[Future[Any]] = [self.pool.submit(fn, *j) for j in jobs]
        for f in futures:
            yield f.result()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
        _SHARED.clear()


# --- main side -----------------------------------------------------------------


def _load(source: str | os.PathLike[str] | Surface, elevation_up: bool, name: str | None) -> Surface:
    if isinstance(source, Surface):
        return source.validate()
    from . import readers  # the reader stack is only needed for paths

    return readers.read(Path(source), elevation_up=elevation_up, name=name)


def _prepare(surface: Surface) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Drop unused vertices and degenerate faces; merge coincident vertices of triangle soups."""
    v, f = surface.vertices, surface.faces
    fields = dict(surface.fields)
    if len(v) > len(f):
        # A triangle soup (e.g. STL) has ~3 vertices per face; a surface ~0.5.
        # Merge exact duplicates so shared edges are not mistaken for borders.
        uniq, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
        v = uniq
        f = inverse.reshape(-1)[f]
        fields = {k: a[first] for k, a in fields.items()}
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    if len(f) == 0:
        raise InputError("surface has no faces with three distinct vertices")
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        f = remap[f]
        v = v[used]
        fields = {k: a[used] for k, a in fields.items()}
    return np.ascontiguousarray(v), np.ascontiguousarray(f, dtype=np.int64), fields


def _field_quantise(values: np.ndarray) -> tuple[np.ndarray, tuple[float, float], dict[str, Any]]:
    """One field on a dataset-wide u16 scale (the same for every tile)."""
    finite = np.isfinite(values)
    if not finite.any():
        raise InputError("a per-vertex field has no finite values")
    lo, hi = float(values[finite].min()), float(values[finite].max())
    vals = np.where(finite, values, lo)
    a = hi - lo
    qv = np.zeros(len(values), dtype=np.uint16) if a == 0 else np.rint((vals - lo) / a * 65535.0).astype(np.uint16)
    return qv, (a, lo), {"min": lo, "max": hi, "histogram": histogram(vals)}


def build(
    source: str | os.PathLike[str] | Surface,
    out_dir: str | os.PathLike[str],
    *,
    sea_level: float | None = None,
    elevation_up: bool = False,
    workers: int = 1,
    progress: Progress | None = None,
    name: str | None = None,
    options: TilingOptions | None = None,
) -> BuildSummary:
    """Build a tileset from a surface and publish it atomically at ``out_dir``.

    Parameters
    ----------
    source : path or Surface
        A file for :func:`isohypse.readers.read`, or a Surface.
    out_dir : path
        Final folder; replaced if it exists, only once the new one is complete.
    sea_level : float, optional
        Recorded as ``seaLevel`` (default 0).
    elevation_up : bool
        Passed to the reader (depth-positive formats).
    workers : int
        Processes for simplification, error measurement and encoding.
    progress : callable(fraction, stage), optional
        Called often with a monotone fraction in 0..1.
    name : str, optional
        Dataset name (default: the surface's).
    options : TilingOptions, optional
        Tile size and tolerances (tests use small tiles).

    Returns
    -------
    BuildSummary

    Raises
    ------
    InputError
        Bad input; nothing is left behind.
    """
    opts = options or TilingOptions()
    out = Path(out_dir)
    workers = max(1, int(workers))
    rep = _Reporter(progress)
    stages: dict[str, float] = {}
    worker_s = {"simplify": 0.0, "error": 0.0, "encode": 0.0}
    t_start = time.perf_counter()

    rep.stage("read", 0.0)
    surface = _load(source, elevation_up, name)
    stages["read"] = time.perf_counter() - t_start
    rep.finish("read")

    t = time.perf_counter()
    vertices, faces, fields = _prepare(surface)
    grid = make_grid(vertices, opts.horizontal_step, opts.vertical_step)
    q = grid.quantise(vertices)
    decoded = grid.local(q)
    source_local = vertices - grid.origin
    dev = np.abs(decoded - source_local)
    vertical_dev = dev[:, 2]
    horizontal_dev = float(np.hypot(dev[:, 0], dev[:, 1]).max())
    field_names = list(fields)
    fq, faff, fmeta = [], [], []
    for k in field_names:
        qv, aff, meta = _field_quantise(fields[k])
        fq.append(qv)
        faff.append(aff)
        fmeta.append({"name": k, **meta})
    stages["prepare"] = time.perf_counter() - t
    rep.finish("prepare")

    t = time.perf_counter()
    part = partition(decoded, faces, opts.tile_triangles)
    stages["partition"] = time.perf_counter() - t
    rep.finish("partition")

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    runner = _Runner(
        workers,
        {
            "decoded": decoded,
            "source_local": source_local,
            "vertex_order": part.vertex_order,
            "q": q,
            "grid": grid,
            "fields": fq,
            "field_affines": faff,
        },
    )
    try:
        tiles, errors = _simplify_levels(part, runner, opts, vertical_dev, rep, stages, worker_s)
        records, stats = _encode_all(tiles, errors, tmp, runner, rep, stages, worker_s)
    except BaseException:
        runner.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    runner.close()

    try:
        t = time.perf_counter()
        zmin, zmax = float(vertices[:, 2].min()), float(vertices[:, 2].max())
        leaf = [r for r in records if r.level == part.depth]
        leaf_bytes = sum(r.bytes for r in leaf)
        tile_bytes = sum(r.bytes for r in records)
        summary = BuildSummary(
            vertices=len(vertices),
            triangles=len(faces),
            levels=part.depth + 1,
            tiles=len(records),
            bytes=0,
            bytes_per_leaf_triangle=leaf_bytes / len(faces),
            max_leaf_error_m=float(vertical_dev.max()),
            seconds=0.0,
            elevation_min=zmin,
            elevation_max=zmax,
            leaf_bytes=leaf_bytes,
            max_leaf_horizontal_error_m=horizontal_dev,
            root_triangles=int(len(tiles[(0, 0)])),
            root_error_m=float(errors[(0, 0)]),
            tiles_float_positions=sum(1 for s in stats if s["kind"] == "exp"),
            position_bytes=sum(s["position_bytes"] for s in stats),
            index_bytes=sum(s["index_bytes"] for s in stats),
            field_bytes=sum(s["field_bytes"] for s in stats),
            workers=workers,
            stage_seconds=stages,
            worker_seconds=worker_s,
        )
        lo = vertices.min(axis=0)
        hi = vertices.max(axis=0)
        extras: dict[str, Any] = {
            "version": 1,
            "name": name or surface.name,
            "units": surface.units,
            "crs": surface.crs,
            "origin": [float(v) for v in grid.origin],
            "bounds": [[float(v) for v in lo], [float(v) for v in hi]],
            "elevation": {"min": zmin, "max": zmax},
            "seaLevel": float(sea_level) if sea_level is not None else 0.0,
            "baseInterval": base_interval(zmin, zmax),
            "histogram": histogram(vertices[:, 2]),
            "fields": fmeta,
            "levels": part.depth + 1,
            "leafTriangles": len(faces),
            "quantization": {"step": [float(s) for s in grid.step]},
        }
        top_error = max(zmax - zmin, float(errors[(0, 0)]))
        # Size of tileset.json depends on the summary inside it: write twice.
        extras["summary"] = summary.to_dict()
        doc = tileset_dict(records, grid.origin, extras, top_error)
        ts_bytes = write_tileset(tmp / "tileset.json", doc)
        summary.bytes = tile_bytes + ts_bytes
        summary.bytes_per_leaf_triangle_all_levels = summary.bytes / len(faces)
        stages["tileset"] = time.perf_counter() - t
        summary.seconds = time.perf_counter() - t_start
        extras["summary"] = summary.to_dict()
        summary.bytes = tile_bytes + write_tileset(tmp / "tileset.json", doc)
        summary.bytes_per_leaf_triangle_all_levels = summary.bytes / len(faces)
        _publish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    summary.seconds = time.perf_counter() - t_start
    rep.finish("publish")
    return summary


def _simplify_levels(
    part: Partition,
    runner: _Runner,
    opts: TilingOptions,
    vertical_dev: np.ndarray,
    rep: _Reporter,
    stages: dict[str, float],
    worker_s: dict[str, float],
) -> tuple[dict[tuple[int, int], np.ndarray], dict[tuple[int, int], float]]:
    """Faces and measured error of every node, leaves up."""
    t = time.perf_counter()
    depth = part.depth
    tiles: dict[tuple[int, int], np.ndarray] = {}
    errors: dict[tuple[int, int], float] = {}
    codes, start, end = part.nodes(depth)
    for c, s, e in zip(codes.tolist(), start.tolist(), end.tolist(), strict=True):
        f = part.faces[s:e]
        tiles[(depth, c)] = f
        errors[(depth, c)] = float(vertical_dev[f].max())
    total = sum(len(part.nodes(lv)[0]) for lv in range(depth))
    done = 0
    for level in range(depth - 1, -1, -1):
        codes, _, _ = part.nodes(level)
        vs, ve = part.vertex_ranges(level, codes)
        jobs = []
        for c, a, b in zip(codes.tolist(), vs.tolist(), ve.tolist(), strict=True):
            kids = [tiles[(level + 1, 4 * c + k)] for k in range(4) if (level + 1, 4 * c + k) in tiles]
            faces = np.concatenate(kids) if len(kids) > 1 else kids[0]
            target = max(1, len(faces) // 4)
            jobs.append((level, c, faces, target, a, b))
        for lv, c, f, err, ts, te in runner.map(_simplify_task, jobs):
            tiles[(lv, c)] = f
            kid_err = [errors[(lv + 1, 4 * c + k)] for k in range(4) if (lv + 1, 4 * c + k) in errors]
            # A parent is never reported better than its children (renderers
            # assume errors shrink downwards); the max is conservative.
            errors[(lv, c)] = max(err, *kid_err)
            worker_s["simplify"] += ts
            worker_s["error"] += te
            done += 1
            rep.stage("simplify", done / max(total, 1))
    stages["simplify+error"] = time.perf_counter() - t
    rep.finish("simplify")
    return tiles, errors


def _encode_all(
    tiles: dict[tuple[int, int], np.ndarray],
    errors: dict[tuple[int, int], float],
    tmp: Path,
    runner: _Runner,
    rep: _Reporter,
    stages: dict[str, float],
    worker_s: dict[str, float],
) -> tuple[list[TileRecord], list[dict[str, Any]]]:
    t = time.perf_counter()
    jobs = []
    for (level, code), f in sorted(tiles.items()):
        d = tmp / "tiles" / str(level)
        d.mkdir(parents=True, exist_ok=True)
        ix, iy = unmorton(np.array([code]))
        jobs.append((level, code, f, errors[(level, code)], str(d / f"{int(ix[0])}_{int(iy[0])}.glb")))
    records: list[TileRecord] = []
    stats: list[dict[str, Any]] = []
    for i, (rec, st, sec) in enumerate(runner.map(_encode_task, jobs)):
        records.append(rec)
        stats.append(st)
        worker_s["encode"] += sec
        rep.stage("encode", (i + 1) / len(jobs))
    stages["encode"] = time.perf_counter() - t
    rep.finish("encode")
    return records, stats


def _publish(tmp: Path, out: Path) -> None:
    """Rename the finished folder into place, replacing an older build."""
    if out.exists() or out.is_symlink():
        old = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(out, old)
        os.replace(tmp, out)
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink()
    else:
        os.replace(tmp, out)


__all__ = ["BuildSummary", "Grid", "build"]
