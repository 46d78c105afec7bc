"""Every input format to one :class:`~isohypse.surface.Surface`.

:func:`read` recognises the format by content first (magic bytes, header
lines) and by file name second, as the table of
:mod:`isohypse.readers.formats` says, dispatches to the format's module and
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
import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, UnsupportedFormat
from ..limits import Estimate
from ..surface import Surface
from .formats import BY_EXTENSION, BY_KEY, FORMATS


def _zip_kind(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as zf:
            names = [n.lower() for n in zf.namelist()[:1000]]
    except (zipfile.BadZipFile, OSError, ValueError, NotImplementedError):
        # NotImplementedError: an unknown "version needed" (found by tests/fuzz).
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
        A key of :data:`~isohypse.readers.formats.BY_KEY`.
    """
    size = os.stat(path).st_size
    with open(path, "rb") as fh:
        head = fh.read(4096)
        if size >= 84:
            fh.seek(80)
            stl_n = struct.unpack("<I", fh.read(4))[0]
        else:
            stl_n = -1
    for fmt in FORMATS:
        if fmt.magic and head.startswith(fmt.magic):
            return fmt.key
    if head.startswith(b"PK\x03\x04"):
        return _zip_kind(path)
    if stl_n >= 0 and size == 84 + 50 * stl_n and stl_n > 0:
        return "stl"  # binary STL: 80-byte header, count, 50 bytes per facet
    for fmt in FORMATS:
        if fmt.header is not None and fmt.header(head):
            return fmt.key
    return None


def detect(path: str | os.PathLike[str], *, check: bool = True) -> str:
    """Format of a file, by content and then by name.

    Messages do not name the file; :func:`read` prefixes its name.

    Parameters
    ----------
    path : str or PathLike
    check : bool
        Run the format's header check (``Format.check``); :func:`read`
        skips it because each reader refuses the same files itself.

    Raises
    ------
    InputError
        Missing, unreadable or empty file, or one its format's header check
        (``Format.check``) refuses, such as a colour image offered as a DEM.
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
    by_name = BY_EXTENSION.get(p.suffix.lower())
    if name.startswith("fort.14") or name == "fort.14":
        by_name = "adcirc"
    if by_content == "usd" and by_name == "usdz":
        by_content = "usdz"
    if by_content is not None:
        header_check = BY_KEY[by_content].check
        if check and header_check is not None:
            _function(by_content, header_check)(p)
        return by_content
    if by_name is not None and BY_KEY[by_name].signed:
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


def _function(fmt: str, name: str) -> Any:
    return getattr(importlib.import_module(f"{__name__}.{BY_KEY[fmt].module}"), name)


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
        fmt = detect(p, check=False)
        surface = _function(fmt, BY_KEY[fmt].reader)(p, elevation_up=elevation_up, name=name)
    except InputError as exc:
        msg = " ".join(str(exc).split())
        raise type(exc)(f"{p.name}: {msg}") from None
    except MemoryError:
        # Past the job's address-space limit (or the machine's): the caller
        # says which limit; a reader's partial arrays are freed on the way up.
        raise MemoryError(f"{p.name}: out of memory while reading") from None
    except OSError as exc:
        raise InputError(f"{p.name}: cannot read ({exc.strerror or type(exc).__name__})") from None
    assert isinstance(surface, Surface)
    return surface


def estimate(path: str | os.PathLike[str]) -> Estimate | None:
    """What building the file would cost, from its header alone (no value is decoded).

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    Estimate or None
        None for formats whose cost a header does not tell (OBJ, glTF, USD,
        XYZ, 2DM: bounded by their file size and the job's memory limit), or
        a header the reader would refuse anyway (it says why when it reads).

    Raises
    ------
    InputError, UnsupportedFormat
        As :func:`detect`.
    """
    p = Path(path)
    fmt = detect(p, check=False)
    name = BY_KEY[fmt].estimate
    if name is None:
        return None
    try:
        result = _function(fmt, name)(p)
    except Exception:  # noqa: BLE001 - the read reports the problem in its own words
        # A header's libraries raise what they like (tifffile: a TypeError for
        # a tuple of SamplesPerPixel, found by tests/fuzz); the estimate only
        # refuses what it can read, and never answers an upload with a 500.
        return None
    assert result is None or isinstance(result, Estimate)
    return result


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
