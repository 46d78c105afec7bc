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

import contextlib
import heapq
import multiprocessing
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .surface import Surface
from .tiling import TilingOptions, warm_up
from .tiling.encode import encode_tile
from .tiling.error import vertical_error
from .tiling.georef import frame_grid, georef_extras, georeference
from .tiling.partition import Partition, partition, unmorton
from .tiling.quantise import Grid, make_grid, vertical_deviation
from .tiling.shading import VertexShading, level_shading
from .tiling.simplify import index_dtype, simplify_node
from .tiling.tileset import (
    TileRecord,
    base_interval,
    histogram,
    median_slope,
    tileset_dict,
    write_tileset,
)

Progress = Callable[[float, str], None]

# Share of the progress bar per stage (they sum to 1).
_WEIGHTS = {"read": 0.05, "prepare": 0.03, "partition": 0.04, "tiles": 0.85, "publish": 0.03}


@dataclass
class BuildSummary:
    """What a build made and measured (docs/contracts.md, section 2).

    ``bytes_per_leaf_triangle`` is the size of the leaf tiles over the leaf
    (full-resolution) triangles; ``bytes_per_leaf_triangle_all_levels`` counts
    every tile and ``tileset.json``. ``max_leaf_error_m`` is the largest
    vertical distance of a decoded leaf vertex from the source;
    ``max_leaf_horizontal_error_m`` the same in x, y. ``stage_seconds`` are
    wall-clock seconds per stage in the calling process; the tile pyramid
    (simplify, error, encode) runs as one overlapping stage, and the CPU
    seconds of its three kinds of task, summed over workers, are in
    ``worker_seconds``.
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
    normal_bytes: int = 0
    slope_bytes: int = 0
    height_bytes: int = 0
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


class _Integers:
    """The grid integers of every vertex, made per tile from the decoded positions.

    Holding them for all vertices cost 24 bytes a vertex; a tile asks for
    its own vertices' (``q[verts]``) and gets exactly what
    :meth:`~isohypse.tiling.quantise.Grid.quantise_all` would have given.
    """

    def __init__(self, grid: Grid, decoded: np.ndarray) -> None:
        self.grid = grid
        self.decoded = decoded

    def __len__(self) -> int:
        return len(self.decoded)

    def __getitem__(self, index: np.ndarray) -> np.ndarray:
        return self.grid.integers(self.decoded[index])


# --- worker side ---------------------------------------------------------------

# Per-process read-only arrays, set once per worker (fork-inherited) or once
# for the in-process path; only the scratch array is written (and restored).
_SHARED: dict[str, Any] = {}


def _init_shared(shared: dict[str, Any]) -> None:
    _SHARED.clear()
    _SHARED.update(shared)
    _SHARED["scratch"] = np.zeros(len(shared["decoded"]), dtype=index_dtype(len(shared["decoded"])))


def _init_pool_child(shared: dict[str, Any], parent_pid: int) -> None:
    _pool_child(parent_pid)
    _init_shared(shared)


def _pool_child(parent_pid: int) -> None:
    """In a forked pool worker: die with the parent, and end at once on SIGTERM.

    The parent turns SIGTERM into an exception to clean up (``isohypse
    build``); a forked child inherits that handler, but a child has nothing
    to clean, and the parent's shutdown must not wait on it. A parent that
    dies without shutting the pool down takes the children with it.
    """
    import ctypes
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the parent shuts the pool down
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:  # it died before the request took effect
        os._exit(1)


def _simplify_task(level: int, code: int, parts: list[np.ndarray], target: int) -> tuple[str, int, int, np.ndarray, float]:
    """Simplify one node from its children's faces.

    The children's faces are joined here, when the task runs, not when it is
    queued: every node of a level is queued at once, and joined copies
    waiting in the queue were a second copy of every face.
    """
    t0 = time.process_time()
    faces = np.concatenate(parts) if len(parts) > 1 else parts[0]
    out = simplify_node(_SHARED["decoded"], faces, target, _SHARED["scratch"])
    del faces
    return "simplify", level, code, out, time.process_time() - t0


def _error_task(level: int, code: int, faces: np.ndarray, vstart: int, vend: int) -> tuple[str, int, int, float, float]:
    """Vertical error of a node over one range of its full-resolution vertices."""
    t0 = time.process_time()
    src = _SHARED["source_local"][_SHARED["vertex_order"][vstart:vend]]
    err = vertical_error(_SHARED["decoded"], faces, src)
    return "error", level, code, err, time.process_time() - t0


def _encode_task(
    level: int, code: int, faces: np.ndarray, error: float, path: str, shading: VertexShading | None
) -> tuple[str, int, int, tuple[TileRecord, dict[str, Any]], float]:
    """Encode and write one tile; ``shading`` None on a leaf: the leaf level's, shared."""
    t0 = time.process_time()
    if shading is None and level == _SHARED["leaf_level"]:
        shading = _SHARED["leaf_shading"]
    ix, iy = unmorton(np.array([code]))
    x, y = int(ix[0]), int(iy[0])
    enc = encode_tile(
        _SHARED["q"],
        faces,
        _SHARED["grid"],
        _SHARED["fields"],
        _SHARED["field_affines"],
        {"level": level, "x": x, "y": y, "geometricError": float(error)},
        _SHARED["scratch"],
        shading,
        _SHARED.get("frame"),
    )
    Path(path).write_bytes(enc.glb)
    rel = f"tiles/{level}/{x}_{y}.glb"
    rec = TileRecord(level, code, x, y, float(error), enc.local_min, enc.local_max, rel, enc.triangles, len(enc.glb),
                     median_slope(_SHARED["decoded"], faces), enc.frame_min, enc.frame_max)
    stats = {
        "kind": enc.kind,
        "position_bytes": enc.position_bytes,
        "index_bytes": enc.index_bytes,
        "field_bytes": enc.field_bytes,
        "normal_bytes": enc.normal_bytes,
        "slope_bytes": enc.slope_bytes,
        "height_bytes": enc.height_bytes,
    }
    return "encode", level, code, (rec, stats), time.process_time() - t0


class _Runner:
    """Runs tasks by priority, in-process or in a fork pool of ``workers``.

    Only as many tasks as there are workers are in flight, so a task made
    ready later with a higher priority (the next simplification, on the
    critical path) overtakes queued low-priority ones (leaf encodes).
    """

    def __init__(self, workers: int, shared: dict[str, Any]) -> None:
        self.workers = workers
        self.pool: ProcessPoolExecutor | None = None
        self.ready: list[tuple[tuple[int, int, int], int, Callable[..., Any], tuple[Any, ...]]] = []
        self.serial = 0
        self.inflight: set[Future[Any]] = set()
        if workers > 1:
            ctx = multiprocessing.get_context("fork")
            self.pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_pool_child,
                                            initargs=(shared, os.getpid()))
        else:
            _init_shared(shared)

    def submit(self, priority: tuple[int, int], fn: Callable[..., Any], *args: Any) -> None:
        self.serial += 1
        heapq.heappush(self.ready, ((*priority, self.serial), self.serial, fn, args))

    def results(self) -> Iterator[Any]:
        """Yield results until nothing is ready or running (callers submit more meanwhile)."""
        while self.ready or self.inflight:
            if self.pool is None:
                _, _, fn, args = heapq.heappop(self.ready)
                yield fn(*args)
                continue
            while self.ready and len(self.inflight) < self.workers:
                _, _, fn, args = heapq.heappop(self.ready)
                self.inflight.add(self.pool.submit(fn, *args))
            done, self.inflight = wait(self.inflight, return_when=FIRST_COMPLETED)
            for f in done:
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
    """Drop unused vertices and degenerate faces; merge coincident vertices of triangle soups.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (m, 3) int32, or int64 past 2**31 vertices
        Half the bytes of int64 for every face the rest of the build holds.
    fields : dict of str to (n,) float
    """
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
    if not keep.all():  # a copy of every face only when some go
        f = f[keep]
    del keep
    if len(f) == 0:
        raise InputError("surface has no faces with three distinct vertices")
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        f = remap[f]
        v = v[used]
        fields = {k: a[used] for k, a in fields.items()}
    return np.ascontiguousarray(v), np.ascontiguousarray(f, dtype=index_dtype(len(v))), fields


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

    warm_up()  # numba kernels compiled or loaded once, before workers fork
    t = time.perf_counter()
    vertices, faces, fields = _prepare(surface)
    # Memory: what the rest needs of the surface is taken now, and every
    # array is dropped as soon as its last use is done (bench/bench_jobres.py
    # measures the peak per node). A Surface read from a path goes here.
    surface_name, surface_units, surface_crs = surface.name, surface.units, surface.crs
    del surface
    n_vertices, n_faces = len(vertices), len(faces)
    zmin, zmax = float(vertices[:, 2].min()), float(vertices[:, 2].max())
    lo = vertices.min(axis=0)
    hi = vertices.max(axis=0)
    elevation_histogram = histogram(vertices[:, 2])
    grid = make_grid(vertices, opts.horizontal_step, opts.vertical_step)
    decoded, source_local, vertical_max, horizontal_dev = grid.decode_all(vertices)
    placed = georeference(vertices, surface_crs, grid.origin) if opts.georeference else None
    geo, frame = None, None
    if placed is not None:
        geo = placed[0]
        frame = (*frame_grid(placed[1], grid), geo.backmap)
    del placed  # the float64 F positions: only their grid integers are kept
    del vertices
    q = _Integers(grid, decoded)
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
    # Faces read here from a path are the build's own; a caller's Surface is not touched.
    part = partition(decoded, faces, opts.tile_triangles, in_place=not isinstance(source, Surface))
    del faces  # the partition holds them, reordered
    stages["partition"] = time.perf_counter() - t
    rep.finish("partition")

    nodes = _node_tables(part)
    t = time.perf_counter()
    shade = None
    leaf_shading = None
    if opts.vertex_shading:
        # NORMAL lives in the space of the stored positions: the F grid's when georeferenced
        nstep = grid.step if frame is None else frame[1].step

        def shade(level_faces: np.ndarray) -> VertexShading:
            return level_shading(decoded, level_faces, nstep, opts.normal_bits)

        # before the workers fork, so that they inherit it
        leaf_shading = level_shading(decoded, part.faces, nstep, opts.normal_bits, every_vertex=True)
    stages["shading"] = time.perf_counter() - t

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
            "leaf_level": part.depth,
            "leaf_shading": leaf_shading,
            "frame": frame,
        },
    )
    try:
        t = time.perf_counter()
        tiles, errors, records, stats = _pyramid(part.depth, nodes, runner, decoded, source_local, tmp, rep, worker_s, shade)
        stages["pyramid"] = time.perf_counter() - t
    except BaseException:
        runner.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    runner.close()

    try:
        t = time.perf_counter()
        leaf = [r for r in records if r.level == part.depth]
        leaf_bytes = sum(r.bytes for r in leaf)
        tile_bytes = sum(r.bytes for r in records)
        summary = BuildSummary(
            vertices=n_vertices,
            triangles=n_faces,
            levels=part.depth + 1,
            tiles=len(records),
            bytes=0,
            bytes_per_leaf_triangle=leaf_bytes / n_faces,
            max_leaf_error_m=vertical_max,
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
            normal_bytes=sum(s["normal_bytes"] for s in stats),
            slope_bytes=sum(s["slope_bytes"] for s in stats),
            height_bytes=sum(s["height_bytes"] for s in stats),
            workers=workers,
            stage_seconds=stages,
            worker_seconds=worker_s,
        )
        extras: dict[str, Any] = {
            "version": 1,
            "name": name or surface_name,
            "units": surface_units,
            "crs": surface_crs,
            "origin": [float(v) for v in grid.origin],
            "bounds": [[float(v) for v in lo], [float(v) for v in hi]],
            "elevation": {"min": zmin, "max": zmax},
            "seaLevel": float(sea_level) if sea_level is not None else 0.0,
            "baseInterval": base_interval(zmin, zmax),
            "histogram": elevation_histogram,
            "fields": fmeta,
            "levels": part.depth + 1,
            "leafTriangles": n_faces,
            "quantization": {"step": [float(s) for s in grid.step]},
        }
        if geo is not None:
            extras["georef"] = georef_extras(geo, surface_crs, frame)
        # the error of drawing nothing: the whole surface is missing
        top_error = max(float(np.hypot(hi[0] - lo[0], hi[1] - lo[1])), zmax - zmin, float(errors[(0, 0)]))
        # Size of tileset.json depends on the summary inside it: write twice.
        extras["summary"] = summary.to_dict()
        doc = tileset_dict(records, grid.origin, extras, top_error, None if geo is None else geo.matrix())
        ts_bytes = write_tileset(tmp / "tileset.json", doc)
        summary.bytes = tile_bytes + ts_bytes
        summary.bytes_per_leaf_triangle_all_levels = summary.bytes / n_faces
        stages["tileset"] = time.perf_counter() - t
        summary.seconds = time.perf_counter() - t_start
        extras["summary"] = summary.to_dict()
        summary.bytes = tile_bytes + write_tileset(tmp / "tileset.json", doc)
        summary.bytes_per_leaf_triangle_all_levels = summary.bytes / n_faces
        _publish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    summary.seconds = time.perf_counter() - t_start
    rep.finish("publish")
    return summary


# Points per error task: big nodes (the root measures every vertex) are split
# so that both workers share the last, otherwise serial, stretch.
_ERROR_CHUNK = 262144


@dataclass
class _Nodes:
    """The quadtree's nodes, taken from a :class:`Partition` once.

    Attributes
    ----------
    tiles : dict of (level, code) to (t, 3) faces
        The leaves' faces (views of ``Partition.faces``).
    kids : dict of (level, code) to list of (level, code)
        Children of every node above the leaves.
    vranges : dict of (level, code) to (start, end)
        Range in ``Partition.vertex_order`` of a node's full-resolution vertices.
    level_codes : dict of level to list of int
    """

    tiles: dict[tuple[int, int], np.ndarray]
    kids: dict[tuple[int, int], list[tuple[int, int]]]
    vranges: dict[tuple[int, int], tuple[int, int]]
    level_codes: dict[int, list[int]]


def _node_tables(part: Partition) -> _Nodes:
    """Every node's faces and vertices; then the partition's per-face and per-vertex codes are dropped.

    Done before the leaf shading, whose peak would otherwise hold the codes
    too (24 bytes a node the rest of the build does not read).
    """
    depth = part.depth
    nodes = _Nodes({}, {}, {}, {})
    for level in range(depth + 1):
        codes, start, end = part.nodes(level)
        nodes.level_codes[level] = codes.tolist()
        if level < depth:
            vs, ve = part.vertex_ranges(level, codes)
            for c, a, b in zip(codes.tolist(), vs.tolist(), ve.tolist(), strict=True):
                nodes.vranges[(level, c)] = (a, b)
        else:
            for c, a, b in zip(codes.tolist(), start.tolist(), end.tolist(), strict=True):
                nodes.tiles[(level, c)] = part.faces[a:b]
        if level > 0:
            for c in codes.tolist():
                nodes.kids.setdefault((level - 1, c >> 2), []).append((level, c))
    part.face_code = part.vertex_code = np.empty(0, dtype=np.int64)
    return nodes


def _pyramid(
    depth: int,
    nodes: _Nodes,
    runner: _Runner,
    decoded: np.ndarray,
    source_local: np.ndarray,
    tmp: Path,
    rep: _Reporter,
    worker_s: dict[str, float],
    shade: Callable[[np.ndarray], VertexShading] | None = None,
) -> tuple[dict[tuple[int, int], np.ndarray], dict[tuple[int, int], float], list[TileRecord], list[dict[str, Any]]]:
    """Simplify, measure and encode every node, as a dependency graph.

    A node is simplified once all its children are; its error is measured
    (in chunks of vertices) once it is simplified; it is encoded once its
    error and its children's are final (a parent is never reported better
    than its children: renderers assume errors shrink downwards, and the
    max is conservative). Leaves are final at once, so their encoding
    fills the gaps while the pyramid is built.

    With ``shade`` (the level's normals and slopes from all its triangles) a
    node above the leaves is encoded only once every node of its level is
    simplified: the vertices on its border need the neighbours' triangles.
    The leaves' shading is shared with the workers already.
    """
    tiles = nodes.tiles
    kids = nodes.kids
    vranges = nodes.vranges
    level_codes = nodes.level_codes
    own: dict[tuple[int, int], float] = {}
    final: dict[tuple[int, int], float] = {}
    pending_chunks: dict[tuple[int, int], int] = {}
    unsimplified = {level: len(level_codes[level]) if level < depth else 0 for level in range(depth + 1)}
    unencoded = dict(unsimplified)
    level_shade: dict[int, VertexShading] = {}
    waiting: dict[int, list[tuple[int, int]]] = {}
    n_tasks = len(kids) * 2 + len(kids) + len(tiles)
    records: list[TileRecord] = []
    stats: list[dict[str, Any]] = []
    (tmp / "tiles").mkdir()
    for level in range(depth + 1):
        (tmp / "tiles" / str(level)).mkdir()

    def encode(key: tuple[int, int]) -> None:
        level, code = key
        shading = None
        if shade is not None and level < depth:
            if unsimplified[level] > 0:
                waiting.setdefault(level, []).append(key)
                return
            shading = level_shade[level].subset(np.unique(tiles[key]))
            unencoded[level] -= 1
            if unencoded[level] == 0:
                del level_shade[level]  # n rows: not kept once the level is out
        ix, iy = unmorton(np.array([code]))
        path = tmp / "tiles" / str(level) / f"{int(ix[0])}_{int(iy[0])}.glb"
        runner.submit((2, level), _encode_task, level, code, tiles[key], final[key], str(path), shading)

    def level_simplified(level: int) -> None:
        # The level's mesh is complete: its shading, then the encodes that waited.
        if shade is None:
            return
        level_shade[level] = shade(np.concatenate([tiles[(level, c)] for c in level_codes[level]]))
        for key in waiting.pop(level, []):
            encode(key)

    def try_final(key: tuple[int, int]) -> None:
        # Own error complete (every chunk in) and every child final.
        if key in final or key not in own or pending_chunks.get(key, 0) > 0:
            return
        ch = kids.get(key, [])
        if any(k not in final for k in ch):
            return
        final[key] = max(own[key], *(final[k] for k in ch))
        encode(key)
        if key[0] > 0:
            try_final((key[0] - 1, key[1] >> 2))

    def try_simplify(key: tuple[int, int]) -> None:
        ch = kids[key]
        if any(k not in tiles for k in ch):
            return
        parts = [tiles[k] for k in ch]
        count = sum(len(p) for p in parts)
        runner.submit((0, -key[0]), _simplify_task, key[0], key[1], parts, max(1, count // 4))

    for key, f in tiles.items():
        own[key] = float(vertical_deviation(decoded[f], source_local[f]).max())
        final[key] = own[key]
        encode(key)
    for key in kids:
        if key[0] == depth - 1:
            try_simplify(key)

    for done, (kind, level, code, result, seconds) in enumerate(runner.results(), start=1):
        key = (level, code)
        if kind == "simplify":
            worker_s["simplify"] += seconds
            tiles[key] = result
            unsimplified[level] -= 1
            if unsimplified[level] == 0:
                level_simplified(level)
            a, b = vranges[key]
            bounds = list(range(a, b, _ERROR_CHUNK)) + [b]
            pending_chunks[key] = max(1, len(bounds) - 1)
            own[key] = 0.0
            if b <= a:
                pending_chunks[key] = 0
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
                runner.submit((1, level), _error_task, level, code, result, lo, hi)
            if level > 0:
                parent = (level - 1, code >> 2)
                try_simplify(parent)
            if pending_chunks[key] == 0:
                own[key] = float(vertical_deviation(decoded[result], source_local[result]).max())
                try_final(key)
        elif kind == "error":
            worker_s["error"] += seconds
            own[key] = max(own[key], result)
            pending_chunks[key] -= 1
            if pending_chunks[key] == 0:
                try_final(key)
        else:
            worker_s["encode"] += seconds
            rec, st = result
            records.append(rec)
            stats.append(st)
        rep.stage("tiles", done / n_tasks)
    rep.finish("tiles")
    return tiles, final, records, stats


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
