"""Rendering pictures of tilesets on request: view-state parsing, the pool, the PNG cache.

:class:`RenderService` is what the CLI and the thumbnail route use. It
checks a request (size, view state) in the caller's thread so that a bad
request fails at once with :class:`~isohypse.errors.InvalidParameter`, looks
the PNG up in the on-disk cache, and otherwise queues the render on its pool
of GL workers (:mod:`.pool`), each with its own context and GPU buffers,
sharing one in-memory store of decoded tiles.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Iterable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InvalidParameter
from ..shading import includes
from ..shading.viewstate import decode_view_state, encode_view_state
from .cache import PngCache, cache_key
from .marks import (
    Heights,
    Mark,
    MarkStyle,
    mark_from_record,
    marks_digest,
    style_fingerprint,
    surface_heights,
)
from .pool import RenderPool
from .renderer import (
    VIEWER_BACKGROUND,
    Scene,
    TerrainRenderer,
    check_size,
    encode_png,
    scene_defaults,
)
from .tileset import Tileset, TileStore

#: Bumped when the renderer's output changes for the same inputs (invalidates caches).
RENDER_VERSION = 1


def shader_fingerprint(shaders_dir: Path = includes.SHADERS_DIR) -> str:
    """Hash of the program sources and uniform map: a changed shader changes every cache key."""
    h = hashlib.sha256()
    for p in sorted(shaders_dir.rglob("*")):
        if p.is_file() and p.suffix in (".glsl", ".json"):
            h.update(p.relative_to(shaders_dir).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class RenderJob:
    """One picture: everything is resolved and validated already (``marks`` drawn in their order)."""

    tileset: Tileset
    view: dict[str, Any]
    params: dict[str, Any]
    width: int
    height: int
    background: tuple[int, int, int] | None
    marks: tuple[Mark, ...] = ()


class _Worker:
    def __init__(self, store: TileStore, shaders_dir: Path) -> None:
        self.renderer = TerrainRenderer(store, shaders_dir=shaders_dir)
        self.renderer.warm_up()
        self.samplers: OrderedDict[str, Heights] = OrderedDict()

    def _heights(self, ts: Tileset) -> Heights:
        """The surface sampler of a tileset, kept between pictures (it keeps the leaves it decoded)."""
        key = f"{ts.folder}|{ts.identity}"
        hit = self.samplers.get(key)
        if hit is None:
            hit = self.samplers[key] = surface_heights(ts.folder)
            while len(self.samplers) > 4:
                self.samplers.popitem(last=False)
        self.samplers.move_to_end(key)
        return hit

    def run(self, job: RenderJob) -> bytes:
        heights = self._heights(job.tileset) if job.marks else None
        img = self.renderer.render(
            Scene(job.tileset, job.view, job.params, job.width, job.height, job.background, job.marks, heights)
        )
        return encode_png(img)

    def close(self) -> None:
        self.renderer.close()


class RenderService:
    """Thread-safe front of the render pool.

    Parameters
    ----------
    workers : int
        GL contexts (threads) rendering in parallel.
    tile_bytes : int
        Memory budget of decoded tiles shared by the workers.
    max_queue : int
        Requests waiting beyond this are refused (:class:`~isohypse.errors.Unavailable`).
    """

    def __init__(self, workers: int = 2, tile_bytes: int = 1 << 30, max_queue: int = 64,
                 shaders_dir: Path = includes.SHADERS_DIR) -> None:
        self.store = TileStore(tile_bytes)
        self.shaders_dir = shaders_dir
        self.fingerprint = shader_fingerprint(shaders_dir)
        self.mark_style = MarkStyle.load()
        self.mark_fingerprint = style_fingerprint()
        self._tilesets: OrderedDict[str, Tileset] = OrderedDict()
        self._lock = threading.Lock()
        self.pool: RenderPool[RenderJob, bytes] = RenderPool(
            lambda: _Worker(self.store, shaders_dir), workers=workers, max_queue=max_queue
        )

    def close(self) -> None:
        self.pool.close()

    def __enter__(self) -> RenderService:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def tileset(self, folder: Path) -> Tileset:
        """The parsed tileset of ``folder``, re-read when ``tileset.json`` changed."""
        folder = Path(folder).resolve()
        ts_json = folder / "tileset.json"
        try:
            st = ts_json.stat()
            ident = f"{st.st_size}:{st.st_mtime_ns}"
        except OSError:
            ident = "missing"
        key = f"{folder}|{ident}"
        with self._lock:
            ts = self._tilesets.get(key)
            if ts is not None:
                self._tilesets.move_to_end(key)
                return ts
        ts = Tileset(folder)  # raises NotFound / InputError
        with self._lock:
            self._tilesets[key] = ts
            while len(self._tilesets) > 32:
                self._tilesets.popitem(last=False)
        return ts

    def job(self, folder: Path, width: Any, height: Any, view: str | None = None,
            background: tuple[int, int, int] | None = VIEWER_BACKGROUND,
            marks: Iterable[Mark | Mapping[str, Any]] = ()) -> RenderJob:
        """Validate a request: size 1..4096, view state decoded over the dataset's defaults.

        ``marks`` are :class:`~.marks.Mark` or the contract's Mark JSON
        (checked: kind, vertex count, finite coordinates).
        """
        drawn = tuple(m if isinstance(m, Mark) else mark_from_record(m, self.mark_style) for m in marks)
        w, h = check_size(width, height)
        ts = self.tileset(folder)
        default_view, default_params = scene_defaults(ts)
        if view:
            state = decode_view_state(view, {"view": default_view, "params": default_params})
            v, p = state["view"], state["params"]
        else:
            v, p = default_view, default_params
        field = p.get("field")
        names = [f.get("name") for f in ts.meta.get("fields") or []]
        if field is not None and field not in names:
            # The viewer would quietly tint elevation instead; a request naming a field wants that field.
            have = ", ".join(repr(n) for n in names) or "none"
            raise InvalidParameter(f"f: dataset has no field {field!r} (fields: {have})")
        return RenderJob(ts, v, p, w, h, background, drawn)

    def key(self, job: RenderJob, dataset: str) -> str:
        """Cache key: dataset, its build, every parameter (canonical view state), size, shaders, marks.

        Marks enter with everything drawn of them (ids, versions, geometry,
        titles, colours) and the style file, so a changed mark is a new picture.
        """
        parts: dict[str, Any] = {
            "dataset": dataset,
            "build": job.tileset.identity,
            "state": encode_view_state(job.view, job.params),
            "size": [job.width, job.height],
            "background": list(job.background) if job.background else None,
            "shaders": self.fingerprint,
            "renderer": RENDER_VERSION,
        }
        if job.marks:  # pictures without marks keep the keys they had
            parts["marks"] = marks_digest(job.marks)
            parts["mark_style"] = self.mark_fingerprint
        return cache_key(parts)

    def submit(self, job: RenderJob) -> Future[bytes]:
        return self.pool.submit(job)

    def render(self, job: RenderJob, timeout: float | None = 120.0) -> bytes:
        """PNG bytes of ``job`` (blocking)."""
        return self.pool.run(job, timeout)

    def cached(self, job: RenderJob, cache: PngCache, dataset: str,
               timeout: float | None = 120.0) -> tuple[bytes, bool]:
        """PNG bytes from ``cache`` or rendered and stored; and whether it was a hit."""
        key = self.key(job, dataset)
        hit = cache.get(key)
        if hit is not None:
            return hit, True
        png = self.render(job, timeout)
        cache.put(key, png)
        return png, False
