"""``isohypse render SOURCE -o out.png``: a picture without a browser.

SOURCE is a built tileset (its folder or its ``tileset.json``), any surface
``isohypse build`` reads (built into a temporary folder first, removed
afterwards), or, with ``--data-dir``, the id of a dataset of the server's
data directory. ``--view`` takes the viewer's URL-hash state (``v1;p:3;i:60``;
a leading ``#`` is fine) or, for a dataset, the id of a saved view: its state
and its marks. ``--marks`` adds the marks of a GeoJSON file (the export's
format). ``--size`` is ``WxH``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from ..errors import Conflict, InvalidParameter, NotFound


def _dataset(dataset_id: str, data_dir: Path | None, database_url: str | None,
             view: str | None) -> tuple[Path, str | None, list[dict[str, Any]]]:
    """Tileset folder, view state and marks of a ready dataset of the data directory."""
    from ..render.views import resolve_view
    from ..settings import load_settings
    from ..store import open_stores
    from ..store.files import check_id

    check_id(dataset_id)
    settings = load_settings(data_dir=data_dir.resolve() if data_dir else None, database_url=database_url, demo=False)
    if not settings.data_dir.is_dir():
        raise InvalidParameter(f"no data directory at {settings.data_dir}")
    if database_url is None and not (settings.data_dir / "isohypse.db").is_file():
        raise InvalidParameter(f"{settings.data_dir} holds no Isohypse database (isohypse.db)")
    stores = open_stores(settings, run_migrations=True, pool=False)
    try:
        ds = stores.datasets.get(dataset_id)
        if ds is None:
            raise NotFound(f"no dataset {dataset_id!r}")
        if ds.status != "ready":
            raise Conflict(f"dataset {dataset_id} is {ds.status}, not ready")
        folder = stores.files.tileset_path(dataset_id)
        if folder is None:
            raise NotFound(f"dataset {dataset_id} has no local tileset")
        state, marks = resolve_view(stores.annotations, dataset_id, view)
    finally:
        stores.close()
    return folder, state, marks


@click.command("render")
@click.argument("source", metavar="INPUT_OR_TILESET_OR_DATASET_ID")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG file to write.")
@click.option("--view", "view", default=None,
              help="View state as in the viewer's URL hash (v1;...), or a saved view's id (with --data-dir).")
@click.option("--size", "size", default="800x600", show_default=True, help="WIDTHxHEIGHT in pixels, at most 4096 each.")
@click.option("--transparent", is_flag=True, help="Keep the background transparent (RGBA) instead of the map paper colour.")
@click.option("--data-dir", "data_dir", default=None, type=click.Path(file_okay=False, path_type=Path),
              help="The server's data directory: SOURCE is then a dataset id.")
@click.option("--database-url", "database_url", default=None, help="SQLAlchemy URL when the server uses PostgreSQL.")
@click.option("--marks", "marks_file", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="GeoJSON file of marks to draw (as `isohypse annotations export` writes).")
def render(source: str, out: Path, view: str | None, size: str, transparent: bool, data_dir: Path | None,
           database_url: str | None, marks_file: Path | None) -> None:
    """Render SOURCE with the viewer's shaders (and marks) to a PNG."""
    from ..public import parse_size
    from ..public import render as render_image
    from ..render.views import is_saved_view_id

    parse_size(size)  # before anything is read or built
    if out.suffix.lower() != ".png":
        raise InvalidParameter(f"output must be a .png file, got {out.name!r}")
    if not out.parent.resolve().is_dir():
        raise InvalidParameter(f"output folder {out.parent} does not exist")
    if marks_file is not None and not marks_file.is_file():
        raise InvalidParameter(f"--marks: no file {marks_file}")
    marks: list[dict[str, Any]] = []
    target: Path
    if data_dir is not None or database_url is not None:
        target, view, marks = _dataset(source, data_dir, database_url, view)
    else:
        target = Path(source)
        if not target.exists():
            raise InvalidParameter(f"no file or folder {source!r} (a dataset id needs --data-dir)")
        if is_saved_view_id(view):
            raise InvalidParameter("--view: a saved view id needs a dataset id and --data-dir")
    image = render_image(target, view, size, transparent=transparent, marks=marks, geojson=marks_file)
    partial = out.with_name(f".{out.name}.partial")
    image.save(partial, format="PNG", compress_level=1)
    partial.replace(out)
    count = image.info["marks"]
    drawn = f", {count} marks" if count else ""
    click.echo(f"wrote {out} ({image.width}x{image.height}{drawn}, {out.stat().st_size:,} bytes)")
