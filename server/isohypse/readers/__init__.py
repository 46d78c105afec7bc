"""Every input format to one :class:`~isohypse.surface.Surface`.

:func:`read` recognises the format by content first (magic bytes, header
lines) and by file name second, dispatches to the module of its family and
returns a validated Surface; :func:`describe` summarises what it read for
``isohypse info``. Every failure is an :class:`~isohypse.errors.InputError`
(or :class:`~isohypse.errors.UnsupportedFormat`) with a one-line message.

Readers never open any file but the one given: external references (OBJ
``mtllib``, glTF buffer URIs, USD sublayers and references) are refused or
ignored.
"""

from __future__ import annotations

import importlib
import os
import re
import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, UnsupportedFormat
from ..surface import Surface

# format -> (module, function); the function takes (path, elevation_up=, name=).
READERS: dict[str, tuple[str, str]] = {
    "ply": ("mesh", "read_ply"),
    "stl": ("mesh", "read_stl"),
    "obj": ("mesh", "read_obj"),
    "off": ("mesh", "read_off"),
    "glb": ("mesh", "read_glb"),
    "gltf": ("mesh", "read_gltf"),
    "adcirc": ("adcirc", "read_adcirc"),
    "2dm": ("sms2dm", "read_2dm"),
    "usd": ("usd", "read_usd"),
    "usdz": ("usd", "read_usd"),
    "geotiff": ("geotiff", "read_geotiff"),
    "netcdf": ("netcdf", "read_netcdf"),
    "asc": ("asc", "read_asc"),
    "npy": ("npy", "read_npy"),
    "npz": ("npy", "read_npz"),
    "xyz": ("xyz", "read_xyz"),
}

# format -> (module, function) refusing from the header what the reader would refuse
# after decoding everything (a colour image offered as a DEM); run by detect().
CHECKS: dict[str, tuple[str, str]] = {
    "geotiff": ("geotiff", "check_geotiff"),
}

EXTENSIONS: dict[str, str] = {
    ".ply": "ply", ".stl": "stl", ".obj": "obj", ".off": "off", ".glb": "glb", ".gltf": "gltf",
    ".14": "adcirc", ".grd": "adcirc", ".gr3": "adcirc", ".ll": "adcirc", ".2dm": "2dm",
    ".usd": "usd", ".usda": "usd", ".usdc": "usd", ".usdz": "usdz",
    ".tif": "geotiff", ".tiff": "geotiff", ".gtiff": "geotiff",
    ".nc": "netcdf", ".nc4": "netcdf", ".cdf": "netcdf", ".netcdf": "netcdf",
    ".asc": "asc", ".npy": "npy", ".npz": "npz",
    ".xyz": "xyz", ".csv": "xyz", ".txt": "xyz", ".pts": "xyz", ".dat": "xyz",
}  # fmt: skip

_NUM = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?"
_INT_PAIR = re.compile(rb"^\s*\d+\s+\d+\b")
_NODE_LINE = re.compile(rb"^\s*\d+\s+" + _NUM + rb"\s+" + _NUM + rb"\s+" + _NUM)


def _zip_kind(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as zf:
            names = [n.lower() for n in zf.namelist()[:1000]]
    except (zipfile.BadZipFile, OSError, ValueError):
        raise InputError("zip archive is corrupt or truncated") from None
    if names and names[0].endswith((".usd", ".usda", ".usdc")):
        return "usdz"
    if names and all(n.endswith(".npy") for n in names):
        return "npz"
    if any(n.endswith((".usd", ".usda", ".usdc")) for n in names):
        return "usdz"
    return None


def sniff(path: Path) -> str | None:
    """Format recognised from the first bytes alone, or None.

    Parameters
    ----------
    path : Path

    Returns
    -------
    str or None
        A key of :data:`READERS`.
    """
    size = os.stat(path).st_size
    with open(path, "rb") as fh:
        head = fh.read(4096)
        if size >= 84:
            fh.seek(80)
            stl_n = struct.unpack("<I", fh.read(4))[0]
        else:
            stl_n = -1
    if head.startswith(b"ply\n") or head.startswith(b"ply\r\n"):
        return "ply"
    if head.startswith(b"glTF"):
        return "glb"
    if head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "geotiff"
    if head.startswith(b"\x89HDF\r\n\x1a\n") or head[:4] in (b"CDF\x01", b"CDF\x02", b"CDF\x05"):
        return "netcdf"
    if head.startswith(b"PXR-USDC") or head.startswith(b"#usda"):
        return "usd"
    if head.startswith(b"PK\x03\x04"):
        return _zip_kind(path)
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if stl_n >= 0 and size == 84 + 50 * stl_n and stl_n > 0:
        return "stl"
    text = head.lstrip()
    low = text[:64].lower()
    if low.startswith(b"solid") and b"facet" in head.lower():
        return "stl"
    if low.startswith((b"off", b"coff", b"noff")) and low[:4].split()[0] in (
        b"off",
        b"coff",
        b"noff",
    ):
        return "off"
    if low.startswith(b"ncols") or low.startswith(b"nrows"):
        return "asc"
    if low.startswith(b"mesh2d"):
        return "2dm"
    if text.startswith(b"{") and b'"asset"' in head:
        return "gltf"
    lines = head.replace(b"\r", b"").split(b"\n")
    if len(lines) >= 4 and _INT_PAIR.match(lines[1]) and _NODE_LINE.match(lines[2]):
        return "adcirc"
    if re.search(rb"(?m)^v\s+" + _NUM, head) and re.search(rb"(?m)^(f|o|g|vn|vt|mtllib)\s", head):
        return "obj"
    return None


def detect(path: str | os.PathLike[str]) -> str:
    """Format of a file, by content and then by name.

    Messages do not name the file; :func:`read` prefixes its name.

    Raises
    ------
    InputError
        Missing, unreadable or empty file, or one its format's header check
        (:data:`CHECKS`) refuses, such as a colour image offered as a DEM.
    UnsupportedFormat
        Neither content nor name match a reader.
    """
    p = Path(path)
    if not p.exists():
        raise InputError("no such file")
    if not p.is_file():
        raise InputError("not a regular file")
    if os.stat(p).st_size == 0:
        raise InputError("file is empty")
    by_content = sniff(p)
    name = p.name.lower()
    by_name = EXTENSIONS.get(p.suffix.lower())
    if name.startswith("fort.14") or name == "fort.14":
        by_name = "adcirc"
    if by_content == "usd" and by_name == "usdz":
        by_content = "usdz"
    if by_content is not None:
        if by_content in CHECKS:
            module, func = CHECKS[by_content]
            getattr(importlib.import_module(f"{__name__}.{module}"), func)(p)
        return by_content
    if by_name in ("ply", "glb", "geotiff", "netcdf", "usdz", "npy", "npz"):
        # These have a signature; its absence means the file is not what it says.
        raise InputError(f"named like {by_name.upper()} but does not start like one")
    if by_name == "usd" and p.suffix.lower() == ".usdc":
        raise InputError("named .usdc but lacks the 'PXR-USDC' signature")
    with open(p, "rb") as fh:
        magic = fh.read(4)
    if magic in (b"DSAA", b"DSRB", b"DSBB"):
        raise UnsupportedFormat("Surfer grids are not read; convert to GeoTIFF or NetCDF")
    if by_name is not None:
        return by_name
    raise UnsupportedFormat("format not recognised by name or content")


def _reader(fmt: str) -> Any:
    module, func = READERS[fmt]
    return getattr(importlib.import_module(f"{__name__}.{module}"), func)


def read(
    path: str | os.PathLike[str], *, elevation_up: bool = False, name: str | None = None
) -> Surface:
    """Read any supported file as a validated Surface.

    Parameters
    ----------
    path : str or PathLike
        The input file; no other file is ever opened.
    elevation_up : bool
        For formats that store depth positive down (ADCIRC, SCHISM, 2DM):
        take the values as elevation instead of negating them.
    name : str, optional
        Name for the surface; default from a title line or the file name.

    Returns
    -------
    Surface
        Vertices (n, 3) float64 in metres (lon/lat already projected),
        faces (m, 3) int64 counter-clockwise, fields (n,) float64.

    Raises
    ------
    InputError, UnsupportedFormat
        With a one-line message.
    """
    p = Path(path)
    try:
        fmt = detect(p)
        surface = _reader(fmt)(p, elevation_up=elevation_up, name=name)
    except InputError as exc:
        msg = " ".join(str(exc).split())
        raise type(exc)(f"{p.name}: {msg}") from None
    except MemoryError:
        raise InputError(f"{p.name}: too large to read in memory") from None
    except OSError as exc:
        raise InputError(f"{p.name}: cannot read ({exc.strerror or type(exc).__name__})") from None
    assert isinstance(surface, Surface)
    return surface


def summarize(surface: Surface) -> dict[str, Any]:
    """What ``isohypse info`` prints about a Surface (JSON-serialisable)."""
    b = surface.bounds()
    z = surface.vertices[:, 2]
    out: dict[str, Any] = {
        "name": surface.name,
        "format": surface.meta.get("format"),
        "vertices": surface.n_vertices,
        "faces": surface.n_faces,
        "bounds": [[float(c) for c in b[0]], [float(c) for c in b[1]]],
        "elevation": {"min": float(z.min()), "max": float(z.max()), "mean": float(z.mean())},
        "fields": {
            k: {"min": float(np.min(v)), "max": float(np.max(v))} for k, v in surface.fields.items()
        },
        "crs": dict(surface.crs),
        "units": surface.units,
        "meta": dict(surface.meta),
    }
    return out


def describe(path: str | os.PathLike[str], *, elevation_up: bool = False) -> dict[str, Any]:
    """Read a file and summarise it (format, counts, bounds, elevation, fields, crs).

    Returns
    -------
    dict
        Keys ``path``, ``name``, ``format``, ``vertices``, ``faces``,
        ``bounds`` ((2, 3) nested lists, metres), ``elevation``
        (min/max/mean), ``fields`` (name -> min/max), ``crs``, ``units``,
        ``meta``.
    """
    surface = read(path, elevation_up=elevation_up)
    out = {"path": str(path), **summarize(surface)}
    return out
