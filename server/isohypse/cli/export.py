"""``isohypse export TILESET -o FILE [--format glb|obj|ply|geojson-contours]``: :func:`isohypse.export` on the command line."""

from __future__ import annotations

from pathlib import Path

import click

# isohypse.export.FORMATS, named here for --help without importing the exporters; the
# API checks the value, so a bad one is one line like every other refusal.
_FORMATS = ["glb", "obj", "ply", "geojson-contours"]


@click.command("export")
@click.argument("tileset", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="File to write (replaced only when complete).")
@click.option("--format", "fmt", default=None,
              help=f"Output format, one of {', '.join(_FORMATS)} [from the output's suffix: .glb .obj .ply .geojson].")
@click.option("--level", type=int, default=None,
              help="Level of detail: tree depth, 0 the root (coarsest) [the leaves, full resolution].")
@click.option("--interval", type=float, default=None,
              help="geojson-contours: a line every this many metres from sea level [the tileset's base interval].")
@click.option("--levels", "levels_text", default=None,
              help="geojson-contours: the elevations to draw, comma-separated (e.g. -5,0,5,10).")
@click.option("--frame", default=None,
              help="geojson-contours: wgs84 (longitude/latitude) or projected [wgs84 when the CRS is known].")
def export(tileset: Path, out: Path, fmt: str | None, level: int | None, interval: float | None,
           levels_text: str | None, frame: str | None) -> None:
    """Write TILESET as one plain mesh (glb, obj, ply) or as GeoJSON contour lines.

    Meshes are one level of detail stitched into one mesh (shared border
    vertices merged), uncompressed float positions in one buffer, in the
    source's projected frame with the origin added back: for tools that
    read neither meshopt nor 3D Tiles.
    """
    from ..contours.levels import parse_levels
    from ..public import export as run_export

    s = run_export(tileset, out, fmt, level=level, levels=parse_levels(levels_text), interval=interval, frame=frame)
    what = (f"{s.contours['lines']:,} lines at {s.contours['levels']} levels"
            if s.format == "geojson-contours" else f"{s.vertices:,} vertices, {s.triangles:,} triangles")
    click.echo(f"wrote {out} ({s.format}, level {s.level} of {s.tiles} tiles, {what}, "
               f"{s.bytes:,} bytes, {s.seconds:.2f} s)")
