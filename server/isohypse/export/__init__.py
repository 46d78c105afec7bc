"""``isohypse export``: a tileset as one plain mesh or as contour lines, for tools that read neither meshopt nor 3D Tiles.

One module per format: :mod:`.glb` (glTF 2.0 binary, float32 positions
under a float64 node translation), :mod:`.obj` (text, absolute metres),
:mod:`.ply` (binary, float64 absolute metres) and :mod:`.contours`
(GeoJSON LineStrings with an ``elevation`` property). The meshes are one
level of detail (default the leaves, full resolution) stitched by
:mod:`.mesh`: shared border vertices merged, positions in the source's
projected frame with the origin added back, uncompressed, one buffer.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InvalidParameter

#: format -> (file suffix, module under isohypse.export)
FORMATS: dict[str, tuple[str, str]] = {
    "glb": (".glb", "glb"),
    "obj": (".obj", "obj"),
    "ply": (".ply", "ply"),
    "geojson-contours": (".geojson", "contours"),
}


@dataclass
class ExportSummary:
    """What an export wrote.

    Attributes
    ----------
    format : str
    path : str
    bytes : int
        Size of the file written.
    vertices, triangles : int
        Of the stitched mesh (after merging shared border vertices).
    level : int
        Tree depth exported (the deepest for the leaves).
    tiles : int
        Tiles stitched.
    seconds : float
    contours : dict
        For ``geojson-contours``: ``lines``, ``levels``, ``interval``, ``frame``.
    """

    format: str
    path: str
    bytes: int
    vertices: int
    triangles: int
    level: int
    tiles: int
    seconds: float
    contours: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def format_of(out: Path, format: str | None) -> str:
    """The format asked for, or the one ``out``'s suffix names; else :class:`InvalidParameter`."""
    if format is not None:
        if format not in FORMATS:
            raise InvalidParameter(f"unknown export format {format!r} (one of {', '.join(FORMATS)})")
        return format
    suffix = out.suffix.lower()
    for name, (ext, _module) in FORMATS.items():
        if suffix == ext or (name == "geojson-contours" and suffix == ".json"):
            return name
    raise InvalidParameter(f"cannot tell the format from {out.name!r}: give one of {', '.join(FORMATS)}")


def export(
    tileset: str | os.PathLike[str],
    out: str | os.PathLike[str],
    format: str | None = None,
    *,
    level: int | None = None,
    levels: Sequence[float] | None = None,
    interval: float | None = None,
    frame: str | None = None,
) -> ExportSummary:
    """Write a tileset as one plain mesh (glb, obj, ply) or as GeoJSON contour lines.

    Parameters
    ----------
    tileset : str or PathLike
        A built tileset: its folder or its ``tileset.json``.
    out : str or PathLike
        The file to write (replaced only once it is complete).
    format : {"glb", "obj", "ply", "geojson-contours"}, optional
        Default from ``out``'s suffix (``.geojson`` for contours).
    level : int, optional
        Level of detail: tree depth, 0 the root (coarsest); default the
        leaves (full resolution).
    levels : sequence of float, optional
        ``geojson-contours``: the elevations (m) to draw.
    interval : float, optional
        ``geojson-contours``: draw every ``interval`` metres from sea level
        (default the tileset's base interval).
    frame : {"wgs84", "projected"}, optional
        ``geojson-contours``: lon/lat (default when the CRS is known) or the
        projected frame.

    Returns
    -------
    ExportSummary

    Raises
    ------
    InvalidParameter
        Unknown format, no tileset at ``tileset``, a missing output folder,
        a level outside the tree, options the format does not take.
    InputError
        A damaged tile.

    Examples
    --------
    >>> import pathlib, tempfile, isohypse
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "hill.asc").write_text(
    ...     "ncols 3\\nnrows 3\\nxllcorner 0\\nyllcorner 0\\ncellsize 10\\n1 2 1\\n2 5 2\\n1 2 1\\n")
    >>> _ = isohypse.build(folder / "hill.asc", folder / "hill")
    >>> s = isohypse.export(folder / "hill", folder / "hill.ply")
    >>> s.format, s.vertices, s.triangles
    ('ply', 9, 8)
    >>> s = isohypse.export(folder / "hill", folder / "hill.geojson", interval=1.5)
    >>> s.contours["levels"], s.contours["lines"], s.contours["frame"]  # 4 corner arcs at 1.5 m, rings at 3, 4.5
    (3, 6, 'projected')
    """
    from .mesh import open_tileset, stitch

    t0 = time.perf_counter()
    out_path = Path(out)
    name = format_of(out_path, format)
    if name != "geojson-contours" and (levels is not None or interval is not None or frame is not None):
        raise InvalidParameter("levels, interval and frame are options of geojson-contours only")
    if level is not None and (isinstance(level, bool) or not isinstance(level, int)):
        raise InvalidParameter(f"level must be an integer tree depth, got {level!r}")
    if not out_path.parent.resolve().is_dir():
        raise InvalidParameter(f"output folder {out_path.parent} does not exist")
    if out_path.is_dir():
        raise InvalidParameter(f"{out_path.name} is a folder; give a file to write")
    mesh = stitch(open_tileset(tileset), level)
    writer = importlib.import_module(f"{__name__}.{FORMATS[name][1]}")
    contours: dict[str, Any] = {}
    if name == "geojson-contours":
        contours = writer.write(mesh, out_path, levels=levels, interval=interval, frame=frame)
    else:
        writer.write(mesh, out_path)
    return ExportSummary(
        format=name, path=str(out_path), bytes=out_path.stat().st_size,
        vertices=len(mesh.positions), triangles=len(mesh.faces), level=mesh.level, tiles=mesh.tiles,
        seconds=time.perf_counter() - t0, contours=contours,
    )
