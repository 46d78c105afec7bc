"""Helpers every reader shares: size checks, number parsing, finishing a Surface."""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .. import crs as crs_mod
from ..errors import InputError
from ..surface import Surface
from .units import units_note


def file_size(path: Path) -> int:
    return int(os.stat(path).st_size)


def check_count(count: int, min_bytes_each: float, available: int, what: str) -> None:
    """Refuse a declared count the file cannot hold, before anything is allocated.

    Parameters
    ----------
    count : int
        Number of records the header claims.
    min_bytes_each : float
        Fewest bytes one record can take in this encoding.
    available : int
        Bytes left in the file after the header.
    what : str
        Record name for the message ("vertices", "elements").
    """
    if count < 0:
        raise InputError(f"negative {what} count {count}")
    if count * min_bytes_each > available:
        raise InputError(
            f"header claims {count} {what} but the file holds only {available} bytes "
            "(truncated or corrupt)"
        )


def parse_int(token: bytes | str, what: str) -> int:
    try:
        return int(token)
    except ValueError:
        text = token.decode("latin-1") if isinstance(token, bytes) else token
        raise InputError(f"expected an integer {what}, got {text[:40]!r}") from None


def numbers(tokens: list[bytes], dtype: type, what: str) -> np.ndarray:
    """Parse whitespace-split tokens in one vectorised conversion.

    Parameters
    ----------
    tokens : list of bytes
        Number tokens; Fortran ``D`` exponents must already be ``E``.
    dtype : type
        ``np.float64`` or ``np.int64``.
    what : str
        Block name for the message.

    Returns
    -------
    (k,) ndarray of dtype
    """
    try:
        arr = np.array(tokens, dtype=np.bytes_)
        if dtype is np.int64:
            return arr.astype(np.int64)
        return arr.astype(np.float64)
    except (ValueError, OverflowError):
        bad = _first_bad(tokens, dtype)
        raise InputError(f"{what}: {bad!r} is not a number") from None


def _first_bad(tokens: list[bytes], dtype: type) -> str:
    for t in tokens:
        try:
            dtype(t.decode("latin-1"))
        except (ValueError, OverflowError):
            return t.decode("latin-1")[:40]
    return "?"


def floats(block: bytes, what: str, expected: int | None = None) -> np.ndarray:
    """Parse whitespace-separated numbers straight from bytes (C speed, no tokens).

    Parameters
    ----------
    block : bytes
        Numbers separated by any whitespace; ``nan``/``inf`` allowed.
    what : str
        Block name for the message.
    expected : int, optional
        How many numbers there must be.

    Returns
    -------
    (k,) float64
        Integers come back exact up to 2**53.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            values = np.fromstring(block, dtype=np.float64, sep=" ")
            partial = any("could not be read to its end" in str(w.message) for w in caught)
        except ValueError:
            values, partial = np.zeros(0), True
    if partial:
        bad = _first_bad(block.split(), float)
        raise InputError(f"{what}: {bad!r} is not a number")
    if expected is not None and values.size != expected:
        raise InputError(f"{what}: found {values.size} numbers, expected {expected}")
    return values


def fortran_floats(block: bytes) -> bytes:
    """Turn Fortran double exponents (``1.5D+03``) into ``E`` for parsing."""
    if b"D" in block or b"d" in block:
        block = block.replace(b"D", b"E").replace(b"d", b"e")
    return block


def orient_ccw(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Flip triangles that run clockwise seen from above.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    faces : (m, 3) int64
        Counter-clockwise in x, y (triangles with zero plan area untouched).
    flipped : int
        How many were flipped.
    """
    # Gathers from contiguous 1-D coordinate arrays are several times faster
    # than fancy-indexing rows of the (n, 3) array.
    x = np.ascontiguousarray(vertices[:, 0])
    y = np.ascontiguousarray(vertices[:, 1])
    cw = np.empty(faces.shape[0], dtype=bool)
    step = 1 << 16
    with np.errstate(over="ignore", invalid="ignore"):  # huge coordinates: judged by the error checks
        for lo in range(0, faces.shape[0], step):
            f = faces[lo : lo + step]
            i0, i1, i2 = f[:, 0], f[:, 1], f[:, 2]
            xa, ya = x.take(i0), y.take(i0)
            cross = (x.take(i1) - xa) * (y.take(i2) - ya) - (y.take(i1) - ya) * (x.take(i2) - xa)
            cw[lo : lo + step] = cross < 0
    n = int(cw.sum())
    if n:
        faces = faces.copy()
        faces[cw] = faces[cw][:, ::-1]
    return faces, n


def drop_unused(
    vertices: np.ndarray, faces: np.ndarray, fields: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], int]:
    """Remove vertices no face uses (they would stretch bounds and ranges).

    Returns
    -------
    vertices : (k, 3) float64
    faces : (m, 3) int64
    fields : dict of (k,) float64
    dropped : int
    """
    used = np.zeros(vertices.shape[0], dtype=bool)
    used[faces.ravel()] = True
    dropped = int(vertices.shape[0] - used.sum())
    if not dropped:
        return vertices, faces, fields, 0
    remap = np.cumsum(used) - 1
    return (
        vertices[used],
        remap[faces],
        {k: v[used] for k, v in fields.items()},
        dropped,
    )


def _degrees_note(stated: bool, crs: dict[str, Any]) -> dict[str, Any]:
    """Units note for lon/lat input projected by :func:`isohypse.crs.project`."""
    why = "stated by the file" if stated else "the numbers look like lon/lat"
    target = f"EPSG:{crs['epsg']}" if crs.get("epsg") else "transverse Mercator"
    text = f"degrees ({why}), projected to metres ({target})"
    return {"unit": "degrees", "source": why, "to_metres": 1.0, "text": text}


def finish(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    name: str,
    fmt: str,
    fields: dict[str, np.ndarray] | None = None,
    crs: dict[str, Any] | None = None,
    units: str = "m",
    meta: dict[str, Any] | None = None,
    maybe_geographic: bool = False,
) -> Surface:
    """Check, project (if lon/lat), orient and validate what a reader parsed.

    Parameters
    ----------
    vertices : (n, 3) float64
        x, y, elevation as read (elevation already positive up).
    faces : (m, 3) int64
        Triangles, any winding.
    name, fmt : str
        Surface name and format label (``meta["format"]``).
    fields : dict of str to (n,) float64, optional
    crs : dict, optional
        What the source says; ``None`` for unknown.
    units : str
    meta : dict, optional
    maybe_geographic : bool
        The format commonly stores degrees: project when x, y look like lon/lat
        and no CRS was stated.

    Returns
    -------
    Surface
        Validated.
    """
    fields = dict(fields or {})
    meta = dict(meta or {})
    meta["format"] = fmt
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise InputError(f"vertices must be (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"faces must be (m, 3), got {faces.shape}")
    if faces.shape[0] == 0:
        raise InputError("surface has no faces")
    if vertices.shape[0] < 3:
        raise InputError(f"surface has {vertices.shape[0]} vertices, needs at least 3")
    faces = faces.astype(np.int64, copy=False)
    fmin, fmax = int(faces.min()), int(faces.max())
    if fmin < 0 or fmax >= vertices.shape[0]:
        raise InputError(
            f"face indices out of range: {fmin}..{fmax} for {vertices.shape[0]} vertices"
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise InputError(f"{int(bad.sum())} vertices have NaN or infinite coordinates")
    for key, values in fields.items():
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (vertices.shape[0],):
            raise InputError(
                f"field {key!r} has shape {values.shape}, expected ({vertices.shape[0]},)"
            )
        fields[key] = values
    vertices, faces, fields, dropped = drop_unused(vertices, faces, fields)
    if dropped:
        meta["unused_vertices_dropped"] = dropped
    crs_out: dict[str, Any] = dict(crs) if crs else {"kind": "local"}
    if (
        maybe_geographic
        and crs_out.get("kind") in ("local", "geographic")
        and (
            crs_out.get("kind") == "geographic"
            or crs_mod.looks_geographic(vertices[:, 0], vertices[:, 1])
        )
    ):
        lon, lat = vertices[:, 0], vertices[:, 1]
        meta["lonlat_bounds"] = [
            [float(lon.min()), float(lat.min())],
            [float(lon.max()), float(lat.max())],
        ]
        x, y, crs_out = crs_mod.project(lon, lat)
        vertices = np.column_stack([x, y, vertices[:, 2]])
        units = "m"
        notes = meta.setdefault("units", {})
        if notes.get("xy", {}).get("unit") in (None, "degrees"):
            stated = bool(crs and crs.get("kind") == "geographic")
            notes["xy"] = _degrees_note(stated, crs_out)
    elif crs_out.get("kind") == "geographic":
        raise InputError("geographic coordinates outside the longitude/latitude range")
    faces, flipped = orient_ccw(vertices, faces)
    if flipped:
        meta["faces_flipped"] = flipped
    notes = meta.setdefault("units", {})
    for axis in ("xy", "z"):
        notes.setdefault(axis, units_note(None, None))
    return Surface(
        vertices=vertices,
        faces=faces,
        fields=fields,
        name=name,
        crs=crs_out,
        units=units,
        meta=meta,
    ).validate()


_GENERIC_STEMS = {"fort", "hgrid", "grid", "mesh", "dem", "example", "data", "surface", "input"}
_GENERIC_TITLES = {"grid", "mesh", "hgrid", "title", "untitled"}


def default_name(path: Path, title: str | None = None) -> str:
    """A human name: a meaningful title line, else the file stem, else its folder."""
    if title:
        t = title.strip()
        if len(t) >= 3 and t.lower() not in _GENERIC_TITLES:
            return t[:200]
    stem = path.name.split(".")[0] or path.stem
    if stem.lower() in _GENERIC_STEMS and path.parent.name:
        return path.parent.name
    return stem
