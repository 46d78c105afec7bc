"""The Python API: read a surface, describe it, build a tileset, render it, export it, show it.

``import isohypse`` exposes these functions lazily (:mod:`isohypse`'s
``__getattr__``), so importing the package costs nothing until one is called.
The command line is built on the same functions: ``isohypse info`` is
:func:`describe`, ``isohypse build`` is :func:`build`, ``isohypse render``
is :func:`render` and ``isohypse export`` is :func:`export`; what the
command adds is argument parsing, a progress bar and file writing.

Every error a caller can cause is an :class:`isohypse.errors.IsohypseError`
with a one-line message (the command line prints it and exits with 2).
"""

from __future__ import annotations

import io
import os
import re
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import InvalidParameter

if TYPE_CHECKING:
    from PIL.Image import Image

    from .build import BuildSummary
    from .export import ExportSummary
    from .notebook import IsohypseWidget
    from .render.tileset import Tileset
    from .surface import Surface
    from .tiling import TilingOptions

PathLike = str | os.PathLike[str]
#: ``progress(fraction, stage)``: fraction in 0..1, monotone; stage a short name.
Progress = Callable[[float, str], None]

_SIZE = re.compile(r"^\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*$")


def read(path: PathLike, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read any supported mesh, grid or raster file as a :class:`~isohypse.surface.Surface`.

    The format is recognised from the file's content first and its name
    second (``docs/formats.md``); lon/lat sources are projected to UTM
    metres, and stated length units are converted to metres.

    Parameters
    ----------
    path : str or PathLike
        The input file; no other file is ever opened.
    elevation_up : bool
        For formats that store depth positive down (ADCIRC, SCHISM, 2DM):
        take the values as elevation as they are instead of negating them.
    name : str, optional
        Name for the surface; default from a title line or the file name.

    Returns
    -------
    Surface
        ``vertices`` (n, 3) float64 metres, ``faces`` (m, 3) int64
        counter-clockwise, ``fields`` of (n,) float64, ``crs``, ``meta``.

    Raises
    ------
    InputError, UnsupportedFormat
        With a one-line message.

    Examples
    --------
    >>> import pathlib, tempfile, isohypse
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "hill.asc").write_text(
    ...     "ncols 3\\nnrows 3\\nxllcorner 500000\\nyllcorner 4000000\\ncellsize 10\\n"
    ...     "1 2 1\\n2 5 2\\n1 2 1\\n")
    >>> surface = isohypse.read(folder / "hill.asc")
    >>> surface.n_vertices, surface.n_faces
    (9, 8)
    >>> float(surface.vertices[:, 2].max())
    5.0
    """
    from . import readers

    return readers.read(Path(path), elevation_up=elevation_up, name=name)


def describe(path: PathLike, *, elevation_up: bool = False) -> dict[str, Any]:
    """What the reader sees in a file, without building anything (``isohypse info``).

    Parameters
    ----------
    path : str or PathLike
    elevation_up : bool
        As for :func:`read`.

    Returns
    -------
    dict
        JSON-serialisable: ``path``, ``name``, ``format``, ``vertices``,
        ``faces``, ``bounds`` ((2, 3) nested lists, metres), ``elevation``
        (``min``, ``max``, ``mean``), ``fields`` (name -> ``min``, ``max``),
        ``crs``, ``units``, ``meta`` (what the reader found: units, nodata,
        lon/lat bounds) and ``seconds`` (time to read).

    Examples
    --------
    >>> import pathlib, tempfile, isohypse
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "hill.asc").write_text(
    ...     "ncols 3\\nnrows 3\\nxllcorner 0\\nyllcorner 0\\ncellsize 10\\n1 2 1\\n2 5 2\\n1 2 1\\n")
    >>> d = isohypse.describe(folder / "hill.asc")
    >>> d["format"], d["vertices"], d["elevation"]["max"]
    ('asc', 9, 5.0)
    """
    import time

    from . import readers

    t0 = time.perf_counter()
    d = readers.describe(Path(path), elevation_up=elevation_up)
    d["seconds"] = time.perf_counter() - t0
    return d


def build(
    source: Surface | PathLike,
    out: PathLike,
    *,
    sea_level: float | None = None,
    elevation_up: bool = False,
    workers: int = 1,
    memory_mb: int | None = None,
    name: str | None = None,
    progress: Progress | None = None,
    options: TilingOptions | None = None,
) -> BuildSummary:
    """Build a surface (or a file :func:`read` reads) into a 3D Tiles tileset at ``out``.

    The tileset is written to a temporary sibling folder and moved into
    place only when complete: on any error ``out`` is left as it was.

    Parameters
    ----------
    source : Surface or str or PathLike
        A Surface (not modified) or an input file.
    out : str or PathLike
        Output folder; replaced when the new tileset is complete.
    sea_level : float, optional
        Sea level (m) recorded in the tileset (default 0).
    elevation_up : bool
        As for :func:`read` (only used when ``source`` is a path).
    workers : int
        Processes for the tile work (simplification, error, encoding).
    memory_mb : int, optional
        Memory the build may take (MiB): an input whose header says it needs
        more is refused at once (:class:`~isohypse.errors.LimitExceeded`), and
        this process's address space is limited to that much more for the
        build's duration (``RLIMIT_AS``, lifted afterwards). Default: no limit.
    name : str, optional
        Dataset name (default: the surface's).
    progress : callable(fraction, stage), optional
        Called often with a monotone fraction in 0..1 and the stage's name.
    options : TilingOptions, optional
        Tile size and tolerances (default: 64k triangles a tile, 1 mm
        vertical and 5 cm horizontal tolerance).

    Returns
    -------
    BuildSummary
        What was made and measured: ``vertices``, ``triangles``, ``levels``,
        ``tiles``, ``bytes``, ``bytes_per_leaf_triangle``,
        ``max_leaf_error_m``, ``seconds``, ... (``to_dict()`` for all).

    Raises
    ------
    InputError, LimitExceeded
        Bad input or over ``memory_mb``; nothing is left behind.

    Examples
    --------
    >>> import pathlib, tempfile, isohypse
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "hill.asc").write_text(
    ...     "ncols 3\\nnrows 3\\nxllcorner 0\\nyllcorner 0\\ncellsize 10\\n1 2 1\\n2 5 2\\n1 2 1\\n")
    >>> summary = isohypse.build(folder / "hill.asc", folder / "hill")
    >>> summary.triangles, summary.tiles, (folder / "hill" / "tileset.json").is_file()
    (8, 1, True)
    >>> summary.max_leaf_error_m < 0.001
    True
    """
    return limited_build(source, out, memory_mb=memory_mb, setting="memory_mb", sea_level=sea_level,
                         elevation_up=elevation_up, workers=workers, name=name, progress=progress,
                         options=options)


def limited_build(source: Surface | PathLike, out: PathLike, *, memory_mb: int | None, setting: str,
                  **kwargs: Any) -> BuildSummary:
    """:func:`build` whose memory refusal names ``setting`` (the command line's ``--memory-mb``)."""
    from .build import build as run_build
    from .limits import job_limits

    budget = None if memory_mb is None else int(memory_mb) * 1024 * 1024
    if budget is not None and isinstance(source, str | os.PathLike):
        # A Surface in memory has no header to estimate from; the limit below still holds.
        _refuse_over_budget(Path(source), budget, setting)
    if budget is not None:
        from .tiling import warm_up

        # Before the limit: numba's first dispatch imports scipy's BLAS, whose
        # start-up spins for ever, rather than fails, when it cannot map its buffers.
        warm_up()
    with job_limits(budget, None) if budget is not None else nullcontext():
        return run_build(source, out, **kwargs)


def _refuse_over_budget(path: Path, budget: int, setting: str) -> None:
    from .errors import IsohypseError
    from .limits import refuse_over
    from .readers import estimate

    try:
        refuse_over(estimate(path), budget, setting=setting)
    except IsohypseError as exc:
        raise type(exc)(f"{path.name}: {exc}") from None


def parse_size(size: str | tuple[int, int]) -> tuple[int, int]:
    """A picture size: ``"800x600"`` or ``(800, 600)``, each side 1..4096.

    Raises
    ------
    InvalidParameter
        Malformed, or a side outside 1..4096.
    """
    from .render.renderer import check_size

    if isinstance(size, str):
        m = _SIZE.match(size)
        if m is None:
            raise InvalidParameter(f"size must be WIDTHxHEIGHT (e.g. 800x600), got {size!r}")
        return check_size(int(m.group(1)), int(m.group(2)))
    if not isinstance(size, tuple | list) or len(size) != 2:
        raise InvalidParameter(f"size must be (width, height) or 'WIDTHxHEIGHT', got {size!r}")
    return check_size(size[0], size[1])


def tileset_folder(path: PathLike) -> Path | None:
    """The folder of a built tileset given as its folder or its ``tileset.json``; None if it is not one."""
    p = Path(path)
    if p.is_dir() and (p / "tileset.json").is_file():
        return p
    if p.is_file() and p.name == "tileset.json":
        return p.parent
    return None


@contextmanager
def _tileset_of(source: Surface | PathLike) -> Iterator[Path]:
    """A tileset folder for ``source``: itself, or a build of it in a temporary folder removed afterwards."""
    if isinstance(source, str | os.PathLike):
        folder = tileset_folder(source)
        if folder is not None:
            yield folder
            return
        if not Path(source).exists():
            raise InvalidParameter(f"no file or folder {os.fspath(source)!r}")
    with tempfile.TemporaryDirectory(prefix="isohypse-") as tmp:
        out = Path(tmp) / "tileset"
        build(source, out)
        yield out


def render(
    tileset: Surface | PathLike,
    view: str | None = None,
    size: str | tuple[int, int] = (800, 600),
    *,
    transparent: bool = False,
    marks: Iterable[Mapping[str, Any]] = (),
    geojson: PathLike | None = None,
    **params: Any,
) -> Image:
    """A picture of a tileset drawn with the viewer's shaders (no browser).

    Parameters
    ----------
    tileset : str or PathLike or Surface
        A built tileset (its folder or ``tileset.json``); any file
        :func:`read` reads, or a Surface, is built into a temporary folder
        first (removed afterwards).
    view : str, optional
        View state as in the viewer's URL hash (``"v1;p:3;i:60"``, a leading
        ``#`` is fine; ``docs/view-state.md``). Keys it leaves out keep the
        dataset's defaults (map view of the whole surface).
    size : str or (int, int)
        ``"WIDTHxHEIGHT"`` or ``(width, height)``, each 1..4096 pixels.
    transparent : bool
        Keep the background transparent (RGBA) instead of the map paper colour (RGB).
    marks : iterable of dict
        Marks to draw, as the API's Mark JSON records (``docs/contracts.md``).
    geojson : str or PathLike, optional
        A GeoJSON file of marks to draw too (as ``isohypse annotations
        export`` writes; lon/lat where the tileset's CRS is known).
    **params
        Camera and shading parameters applied over ``view``, by the names of
        ``shaders/params.json`` (``projection``, ``target``, ``distance``,
        ``heading``, ``tilt``, ``seaLevel``, ``exaggeration``, ``field``,
        ``mapping``, ``lut``, ``baseInterval``, ``contours``, ``tiers``,
        ``fading``, ``light``, ...), camelCase or snake_case
        (``sea_level=2``). Groups are dicts merged into the current values
        (``light={"azimuth": 300}``); ``tiers`` is a list of up to five dicts
        (None leaves a tier as it is). Each value is checked against the
        schema's type and range, as the viewer's ``setParams`` checks it.

    Returns
    -------
    PIL.Image.Image
        Mode ``"RGB"`` (``"RGBA"`` when ``transparent``), ``size`` pixels;
        ``info["marks"]`` is the number of marks drawn.

    Raises
    ------
    InvalidParameter
        Bad size, view state or parameter (one line naming it).
    NotFound, InputError
        No tileset there, or a damaged one.
    Unavailable
        No OpenGL on this machine.

    Examples
    --------
    >>> import pathlib, tempfile, isohypse
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "hill.asc").write_text(
    ...     "ncols 3\\nnrows 3\\nxllcorner 0\\nyllcorner 0\\ncellsize 10\\n1 2 1\\n2 5 2\\n1 2 1\\n")
    >>> _ = isohypse.build(folder / "hill.asc", folder / "hill")
    >>> image = isohypse.render(folder / "hill", "v1;p:3;i:50", size=(320, 200), exaggeration=2)
    >>> image.size, image.mode
    ((320, 200), 'RGB')
    >>> isohypse.render(folder / "hill", exaggeration=0)
    Traceback (most recent call last):
    ...
    isohypse.shading.schema.ParamError: exaggeration: 0 is out of range (> 0, <= 1000)
    """
    from PIL import Image as PILImage

    from .render.renderer import VIEWER_BACKGROUND
    from .render.service import RenderService
    from .render.views import is_saved_view_id

    w, h = parse_size(size)
    if is_saved_view_id(view):
        raise InvalidParameter("view: a saved view's id needs a dataset of a server's data directory "
                               "(isohypse render --data-dir)")
    if geojson is not None and not Path(geojson).is_file():
        raise InvalidParameter(f"geojson: no file {os.fspath(geojson)!r}")
    records = list(marks)
    with _tileset_of(tileset) as folder, RenderService(workers=1) as svc:
        state = view_state(svc.tileset(folder), view, params) if params else view
        if geojson is not None:
            records += _geojson_marks(Path(geojson), folder)
        background = None if transparent else VIEWER_BACKGROUND
        job = svc.job(folder, w, h, state, background, marks=records)  # a bad view fails before any GL work
        png = svc.render(job)
    image = PILImage.open(io.BytesIO(png))
    image.load()
    image.info["marks"] = len(job.marks)
    return image


def _geojson_marks(path: Path, folder: Path) -> list[dict[str, Any]]:
    """The marks of a GeoJSON file for the tileset in ``folder`` (lon/lat where its CRS is known)."""
    from .annotations.exchange import decode_geojson, tileset_crs
    from .annotations.geojson import parse_collection
    from .annotations.heights import HeightSampler

    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InvalidParameter(f"--marks: cannot read {path.name} ({exc.strerror})") from None
    parsed = parse_collection(decode_geojson(raw), tileset_crs(folder), HeightSampler(folder).sample)
    return [{**m.model_dump(), "id": f"{i:032x}", "version": 0} for i, m in enumerate(parsed.marks)]


def _camel(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(p[:1].upper() + p[1:] for p in rest)


def view_state(tileset: Tileset, view: str | None, params: Mapping[str, Any]) -> str:
    """The canonical view state of ``view`` with keyword ``params`` applied and checked.

    Parameters
    ----------
    tileset : Tileset
        Whose defaults fill what ``view`` leaves out.
    view : str or None
        A view state (``docs/view-state.md``) or None (the defaults).
    params : mapping
        As ``**params`` of :func:`render`.

    Returns
    -------
    str
        ``"v1;..."`` with every key, as the viewer's URL hash would hold it.

    Raises
    ------
    InvalidParameter
        An unknown name or a value the schema refuses.
    """
    from .render.renderer import scene_defaults
    from .shading.params import merge_params
    from .shading.schema import ParamError, get_at, parameters, problem
    from .shading.viewstate import REGISTRIES, decode_view_state, encode_view_state

    default_view, default_params = scene_defaults(tileset)
    defaults = {"view": default_view, "params": default_params}
    state = decode_view_state(view, defaults) if view else defaults
    groups: dict[str, set[str]] = {}
    for path in parameters():
        parts = path.replace("[]", "").split(".")
        if parts[0] == "view":
            groups.setdefault(parts[1], set())
        else:
            groups.setdefault(parts[0], set()).update(parts[1:2])
    camera: dict[str, Any] = {}
    patch: dict[str, Any] = {}
    for raw, value in params.items():
        key = _camel(raw)
        if key not in groups:
            raise ParamError(f"{raw}: unknown parameter (one of {', '.join(sorted(groups))})")
        members = groups[key]
        items = value if key == "tiers" and isinstance(value, list | tuple) else [value]
        for item in items:
            if members and isinstance(item, Mapping):
                unknown = sorted(set(item) - members)
                if unknown:
                    raise ParamError(f"{raw}: unknown member {unknown[0]!r} (one of {', '.join(sorted(members))})")
        if key in default_view:
            camera[key] = list(value) if isinstance(value, tuple) else value
        elif key == "tiers":
            if not isinstance(value, list | tuple) or len(value) > 5:
                raise ParamError(f"{raw}: expected a list of up to five tier dicts")
            patch[key] = list(value)
        else:
            patch[key] = dict(value) if isinstance(value, Mapping) else value
    state = {"view": {**state["view"], **camera}, "params": merge_params(state["params"], patch)}
    for path in parameters():
        tiers: list[int | None] = list(range(5)) if "[]" in path else [None]
        for tier in tiers:
            reason = problem(path, get_at(state, path, tier), state, REGISTRIES, tier)
            if reason:
                raise ParamError(reason)
    if state["view"]["projection"] == "map":
        state["view"]["tilt"] = 0.0
    return encode_view_state(state["view"], state["params"])


def show(source: Surface | PathLike, *, height: int = 480, **params: Any) -> IsohypseWidget:
    """The viewer inline in a Jupyter notebook (needs the ``notebook`` extra: anywidget).

    Parameters
    ----------
    source : Surface or str or PathLike
        A tileset folder, a surface file or a Surface (built into a
        temporary folder that goes with the widget; the kernel serves the
        tiles), or the URL of a running service's ``/view/<id>`` page or of
        a ``tileset.json``.
    height : int
        Pixels of the map.
    **params
        Initial shading parameters by ``setParams``'s names (``exaggeration=200``).

    Returns
    -------
    IsohypseWidget
        ``get_params()``, ``set_params()``, ``get_view()``, ``set_view()``,
        ``pick(x, y)`` and the synchronised traits ``params``, ``view``,
        ``state``, ``meta``, ``picked``, ``error`` (:mod:`isohypse.notebook`).

    Raises
    ------
    IsohypseError
        anywidget is not installed, or the source cannot be read or built.
    """
    from .errors import IsohypseError

    try:
        from .notebook import show as run_show
    except ImportError:
        raise IsohypseError("isohypse.show needs the notebook extra: pip install 'isohypse[notebook]'") from None
    return run_show(source, height=height, **params)


def export(
    tileset: PathLike,
    out: PathLike,
    format: str | None = None,
    **options: Any,
) -> ExportSummary:
    """Write a tileset as one plain mesh (glb, obj, ply) or as GeoJSON contour lines.

    See :func:`isohypse.export.export` for the formats and options.
    """
    from .export import export as run_export

    return run_export(tileset, out, format, **options)
