"""GeoJSON export and import of one dataset's marks, over the stores (the route and the CLI)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import InputError, InvalidParameter, LimitExceeded, NotFound
from ..render.tileset import Tileset
from ..store import Stores
from .facts import load_facts
from .geojson import export_collection, parse_collection
from .heights import HeightSampler


def tileset_crs(folder: Path | None) -> dict[str, Any] | None:
    """``asset.extras.isohypse.crs`` of a built tileset; None without a tileset or a CRS."""
    if folder is None:
        return None
    try:
        crs = Tileset(folder).meta.get("crs")
    except (NotFound, InputError):
        return None
    return dict(crs) if isinstance(crs, dict) else None


def export_dataset(stores: Stores, dataset_id: str) -> dict[str, Any]:
    """The FeatureCollection of every mark of ``dataset_id`` (NotFound if no such dataset)."""
    ds = stores.datasets.require(dataset_id)
    crs = tileset_crs(stores.files.tileset_path(dataset_id))
    return export_collection(stores.annotations.list_marks(dataset_id), crs, name=ds.name)


def decode_geojson(raw: bytes) -> Any:
    """The decoded body of an import (at most ``limits.importBytes``)."""
    limit = load_facts().limit("importBytes")
    if len(raw) > limit:
        raise LimitExceeded(f"GeoJSON larger than {limit} bytes")
    try:
        return json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidParameter(f"not JSON: {str(exc)[:120]}") from None
    except RecursionError:
        raise InvalidParameter("JSON nested too deeply") from None


def import_dataset(stores: Stores, dataset_id: str, doc: Any, *, author: str,
                   share_id: str | None = None) -> dict[str, Any]:
    """Add the features of ``doc`` to ``dataset_id`` as marks, all in one transaction.

    Returns ``{"imported": n, "annotations": [Mark...], "skipped": [{"index", "reason"}...]}``.
    """
    stores.datasets.require(dataset_id)
    folder = stores.files.tileset_path(dataset_id)
    sampler = HeightSampler(folder) if folder is not None else None
    parsed = parse_collection(doc, tileset_crs(folder), sampler.sample if sampler else None)
    marks = stores.annotations.create_marks(
        dataset_id, parsed.marks, author=author, share_id=share_id,
        provenance=parsed.provenance) if parsed.marks else []
    return {"imported": len(marks), "annotations": [m.to_dict() for m in marks],
            "skipped": parsed.skipped}
