"""``isohypse annotations export|import DATASET_ID --data-dir D``: a dataset's marks as GeoJSON.

Works on the server's data directory (and its database) directly, for
operators: no key is needed, so keep it to people who may read that folder.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from ..errors import InvalidParameter

if TYPE_CHECKING:
    from ..store import Stores

_DATA_DIR = click.option("--data-dir", "data_dir", required=True,
                         type=click.Path(file_okay=False, path_type=Path),
                         help="The server's data directory.")
_DATABASE = click.option("--database-url", "database_url", default=None,
                         help="SQLAlchemy URL when the server uses PostgreSQL.")


def _stores(data_dir: Path, database_url: str | None) -> Stores:
    from ..settings import load_settings
    from ..store import open_stores

    if not data_dir.is_dir():
        raise InvalidParameter(f"no data directory at {data_dir}")
    settings = load_settings(data_dir=data_dir.resolve(), database_url=database_url, demo=False)
    if database_url is None and not (settings.data_dir / "isohypse.db").is_file():
        raise InvalidParameter(f"{data_dir} holds no Isohypse database (isohypse.db)")
    return open_stores(settings, run_migrations=True, pool=False)


def _check_id(dataset_id: str) -> str:
    from ..store.files import check_id

    return check_id(dataset_id)


@click.group("annotations")
def annotations_group() -> None:
    """Export or import the marks of a dataset as GeoJSON."""


@annotations_group.command("export")
@click.argument("dataset_id")
@_DATA_DIR
@_DATABASE
@click.option("-o", "--output", "out", default="-", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path),
              help="GeoJSON file to write ('-': standard output).")
def export(dataset_id: str, data_dir: Path, database_url: str | None, out: Path) -> None:
    """Write every mark of DATASET_ID as an RFC 7946 FeatureCollection."""
    from ..annotations.exchange import export_dataset

    _check_id(dataset_id)
    if str(out) != "-" and not out.parent.resolve().is_dir():
        raise InvalidParameter(f"output folder {out.parent} does not exist")
    stores = _stores(data_dir, database_url)
    try:
        doc = export_dataset(stores, dataset_id)
    finally:
        stores.close()
    text = json.dumps(doc, ensure_ascii=False, indent=1) + "\n"
    if str(out) == "-":
        sys.stdout.write(text)
        return
    partial = out.with_name(f".{out.name}.partial")
    partial.write_text(text, encoding="utf-8")
    partial.replace(out)
    click.echo(f"wrote {len(doc['features'])} marks to {out} "
               f"(frame {doc['isohypse:frame']})", err=True)


@annotations_group.command("import")
@click.argument("dataset_id")
@click.argument("source", type=click.Path(dir_okay=False, path_type=Path))
@_DATA_DIR
@_DATABASE
@click.option("--author", default="operator", show_default=True,
              help="Name recorded for marks the file gives no author, and for the change log.")
def import_(dataset_id: str, source: Path, data_dir: Path, database_url: str | None,
            author: str) -> None:
    """Add the features of SOURCE (GeoJSON) to DATASET_ID as marks."""
    from ..annotations.exchange import decode_geojson, import_dataset
    from ..annotations.facts import load_facts

    _check_id(dataset_id)
    if not source.is_file():
        raise InvalidParameter(f"no file {source}")
    limit = load_facts().limit("importBytes")
    if source.stat().st_size > limit:
        raise InvalidParameter(f"{source.name} is larger than {limit} bytes")
    doc = decode_geojson(source.read_bytes())
    stores = _stores(data_dir, database_url)
    try:
        result = import_dataset(stores, dataset_id, doc, author=author.strip()[:80] or "operator")
    finally:
        stores.close()
    click.echo(f"imported {result['imported']} marks into {dataset_id}")
    for s in result["skipped"]:
        click.echo(f"skipped feature {s['index']}: {s['reason']}")
