"""``isohypse contours INPUT -o lines.geojson``: exact contour lines of a source surface.

INPUT is any file :func:`isohypse.readers.read` reads, whose full-resolution
mesh is contoured (:func:`isohypse.contours.contour`), or a built tileset
(its folder or ``tileset.json``), whose leaf tiles are stitched into one mesh
(:func:`isohypse.export.mesh.stitch`; positions on the build's quantisation
grid, so within its stated error of the source). The lines are written as a
GeoJSON FeatureCollection (:mod:`isohypse.contours.geojson`), atomically.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import click

from ..errors import InvalidParameter


@click.command()
@click.argument("input_path", metavar="INPUT", type=click.Path())
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="The GeoJSON file to write (.geojson or .json).")
@click.option("--interval", type=float, default=None, help="Spacing of the levels (m).")
@click.option("--offset", type=float, default=0.0, show_default=True,
              help="The level the interval counts from (m).")
@click.option("--levels", "levels_text", default=None, help="Levels (m), comma-separated; alone or with --interval.")
@click.option("--crs", "crs_choice", type=click.Choice(["lonlat", "source"]), default=None,
              help="lonlat: RFC 7946 longitude/latitude (default where the source's CRS is known); "
                   "source: the source's projected coordinates, with a crs member.")
@click.option("--elevation-up", is_flag=True, help="The source stores elevation positive up (as for build).")
@click.option("--threads", type=click.IntRange(1, 1024), default=None, help="Threads (default: every core).")
def contours(input_path: str, out: Path, interval: float | None, offset: float, levels_text: str | None,
             crs_choice: str | None, elevation_up: bool, threads: int | None) -> None:
    """Contour lines of INPUT (a source file, or a built tileset at its leaves) at every
    --interval metres (from --offset) or at --levels, as GeoJSON."""
    from ..contours import choose_levels, contour, geojson, parse_levels
    from ..readers import read

    if out.suffix.lower() not in (".geojson", ".json"):
        raise InvalidParameter(f"output must be a .geojson or .json file, got {out.name!r}")
    if not out.parent.resolve().is_dir():
        raise InvalidParameter(f"output folder {out.parent} does not exist")
    levels = parse_levels(levels_text)
    if interval is None and levels is None:
        raise InvalidParameter("give --interval or --levels")
    t0 = time.perf_counter()
    src = Path(input_path)
    if src.is_dir() or src.name == "tileset.json":
        from ..export.mesh import open_tileset, stitch

        mesh = stitch(open_tileset(src))
        vertices, faces, crs, name = mesh.positions, mesh.faces, mesh.crs, mesh.name
    else:
        surface = read(input_path, elevation_up=elevation_up)
        vertices, faces, crs, name = surface.vertices, surface.faces, surface.crs, surface.name
    frame = geojson.choose_frame(crs, {"lonlat": "wgs84", "source": "projected", None: None}[crs_choice])
    z = vertices[:, 2]
    chosen = choose_levels(float(z.min()), float(z.max()), interval=interval, offset=offset, levels=levels)
    t1 = time.perf_counter()
    lines = contour(vertices, faces, chosen, threads=threads)
    t2 = time.perf_counter()
    pos = geojson.positions(lines, crs, frame)
    members = {"name": f"{name} contours", "isohypse:crs": crs}
    partial = out.with_name(f".{out.name}.partial")
    try:
        with open(partial, "wb") as fh:
            for piece in geojson.pieces(lines, pos, crs, members):
                fh.write(piece)
        os.replace(partial, out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    t3 = time.perf_counter()
    km = float(lines.lengths().sum()) / 1000.0
    where = "longitude/latitude" if frame == "wgs84" else "the source's frame"
    click.echo(f"wrote {len(pos)} lines at {len(chosen)} levels ({km:,.3f} km) to {out} in {where}; "
               f"read {t1 - t0:.2f} s, contours {t2 - t1:.2f} s, write {t3 - t2:.2f} s")
