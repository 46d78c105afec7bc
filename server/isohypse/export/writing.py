"""What every exporter shares: the frame description and writing a file atomically."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from .mesh import StitchedMesh


def describe_frame(mesh: StitchedMesh) -> dict[str, Any]:
    """The facts a reader needs to place the positions: CRS, units, origin, level."""
    return {
        "name": mesh.name,
        "crs": mesh.crs,
        "units": "m",
        "frame": "source projected frame, z elevation up" if mesh.crs.get("kind") != "local"
                 else "local frame of the source (no CRS)",
        "origin": [float(v) for v in mesh.origin],
        "level": mesh.level,
        "seaLevel": mesh.sea_level,
    }


def crs_name(crs: dict[str, Any]) -> str:
    """A short name of a ``Surface.crs``: ``EPSG:32615``, the PROJ string, or ``local``."""
    if crs.get("epsg"):
        return f"EPSG:{int(crs['epsg'])}"
    if crs.get("proj"):
        return str(crs["proj"])
    if crs.get("wkt"):
        return "WKT " + " ".join(str(crs["wkt"]).split())[:200]
    return "local (no CRS)"


def write_atomically(out: Path, write: Callable[[IO[bytes]], Any]) -> None:
    """Call ``write`` on a hidden sibling file and rename it to ``out`` only when it succeeded."""
    partial = out.with_name(f".{out.name}.partial")
    try:
        with open(partial, "wb") as fh:
            write(fh)
        os.replace(partial, out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
