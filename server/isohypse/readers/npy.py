"""NumPy ``.npy`` / ``.npz``: height grids, point clouds or vertex/face meshes.

- a 2-D array ``(rows, cols)``: heights on a unit grid (row 0 at the top);
- a ``(n, 3)`` array: x, y, z points, triangulated (Delaunay on x, y);
- an ``.npz`` with ``vertices`` (n, 3) and ``faces`` (m, 3), extra (n,)
  arrays becoming fields; or ``z``/``elevation`` (rows, cols) with optional
  1-D ``x``, ``y`` axes (and ``dx``/``dy``/``x0``/``y0`` scalars).

Nothing is unpickled; headers are checked against the stored size first.
"""

from __future__ import annotations

import warnings
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..limits import Estimate, grid_estimate, mesh_estimate
from ..surface import Surface
from ._base import default_name, file_size, finish
from .grid import axis, check_grid_size, grid_mesh
from .xyz import triangulate_points

MAX_ARRAY_BYTES = 8 << 30


def _header(fh: Any, stored: int, what: str) -> tuple[tuple[int, ...], np.dtype[Any]]:
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
    except Exception as exc:  # numpy parses the header with ast: any error means malformed
        raise InputError(f"{what}: not a valid .npy header ({type(exc).__name__})") from None
    if dtype.hasobject:
        raise InputError(f"{what}: object arrays are not read (they need unpickling)")
    nbytes = int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
    if nbytes > stored or nbytes > MAX_ARRAY_BYTES:
        raise InputError(
            f"{what}: header claims shape {tuple(shape)} ({nbytes} bytes) but holds {stored} bytes"
        )
    return tuple(shape), dtype


def _load_npy(path: Path) -> np.ndarray:
    size = file_size(path)
    with open(path, "rb") as fh:
        _header(fh, size, ".npy")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # old-format header notices
            return np.asarray(np.load(path, allow_pickle=False))
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"cannot read .npy: {str(exc).splitlines()[0][:120]}") from None


def _npz_headers(zf: zipfile.ZipFile, label: str) -> dict[str, tuple[tuple[int, ...], np.dtype[Any], zipfile.ZipInfo]]:
    """Shape, dtype and entry of every ``.npy`` member, from the headers alone."""
    out: dict[str, tuple[tuple[int, ...], np.dtype[Any], zipfile.ZipInfo]] = {}
    for info in zf.infolist():
        if not info.filename.endswith(".npy"):
            continue
        key = info.filename[:-4]
        if info.flag_bits & 0x1:  # zipfile would raise RuntimeError (found by tests/fuzz)
            raise InputError(f"npz member {key[:60]!r} is encrypted")
        with zf.open(info) as fh:
            shape, dtype = _header(fh, info.file_size, f"{label}:{key}")
        out[key] = (shape, dtype, info)
    return out


_AXES = ("x", "y", "dx", "dy", "x0", "y0")
_GRID_KEYS = ("z", "elevation", "height", "heights", "dem", "topo")


def _needed(shapes: dict[str, tuple[tuple[int, ...], np.dtype[Any]]]) -> set[str]:
    """Members :func:`_surface_from_arrays` reads: others are never decoded.

    An archive may carry anything beside the surface (a 1.6 GB unused member
    once took as much memory); only what makes the surface is loaded.
    """
    low = {k.lower(): k for k in shapes}
    if "vertices" in low and "faces" in low:
        vshape = shapes[low["vertices"]][0]
        n = vshape[0] if len(vshape) == 2 else -1
        return {low["vertices"], low["faces"]} | {
            k for k, (shape, dtype) in shapes.items()
            if len(shape) == 1 and shape[0] == n and dtype.kind in "iuf"
        }  # fmt: skip
    grid = next((low[k] for k in _GRID_KEYS if k in low), None)
    if grid is None and len(shapes) == 1:
        grid = next(iter(shapes))
    if grid is None:
        return set()
    return {grid} | {low[k] for k in _AXES if k in low}


def _load_npz(path: Path) -> tuple[dict[str, np.ndarray], list[str]]:
    """The members that make the surface, and the names of all members."""
    out: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            headers = _npz_headers(zf, path.name)
            needed = _needed({k: (shape, dtype) for k, (shape, dtype, _) in headers.items()})
            for key, (_, _, info) in headers.items():
                if key not in needed:
                    continue
                with zf.open(info) as fh, warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    out[key] = np.asarray(np.lib.format.read_array(fh, allow_pickle=False))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, zlib.error):
        raise InputError("npz archive is corrupt or uses an unsupported compression") from None
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"cannot read .npz member: {str(exc).splitlines()[0][:120]}") from None
    return out, sorted(headers)


def _estimate(shapes: dict[str, tuple[tuple[int, ...], np.dtype[Any]]]) -> Estimate | None:
    needed = _needed(shapes)
    loaded = sum(int(np.prod(shapes[k][0], dtype=np.float64)) * shapes[k][1].itemsize for k in needed)
    low = {k.lower(): k for k in needed}
    if "vertices" in low and "faces" in low:
        nv, nf = shapes[low["vertices"]][0][:1], shapes[low["faces"]][0][:1]
        return mesh_estimate(int(nv[0]) if nv else 0, int(nf[0]) if nf else 0, extra_bytes=loaded)
    grid = next((low[k] for k in _GRID_KEYS if k in low), None)
    if grid is None and len(needed) == 1:
        grid = next(iter(needed))
    if grid is None:
        return None
    shape = shapes[grid][0]
    if len(shape) == 2 and shape[1] == 3 and shape[0] > 3 and "x" not in low:
        return mesh_estimate(shape[0], 2 * shape[0], extra_bytes=loaded)  # points: Delaunay
    if len(shape) != 2:
        return None
    return grid_estimate(shape[0], shape[1], extra_bytes=loaded)


def estimate_npy(path: Path) -> Estimate | None:
    """Cost of the array its header declares."""
    with open(path, "rb") as fh:
        shape, dtype = _header(fh, file_size(path), ".npy")
    return _estimate({"z": (shape, dtype)})


def estimate_npz(path: Path) -> Estimate | None:
    """Cost of the members that make the surface, from their headers."""
    try:
        with zipfile.ZipFile(path) as zf:
            headers = _npz_headers(zf, path.name)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError):
        return None
    return _estimate({k: (shape, dtype) for k, (shape, dtype, _) in headers.items()})


def _surface_from_arrays(
    arrays: dict[str, np.ndarray], path: Path, name: str | None, fmt: str,
    names: list[str] | None = None,
) -> Surface:
    meta: dict[str, Any] = {"arrays": names if names is not None else sorted(arrays)}
    low = {k.lower(): v for k, v in arrays.items()}
    if "vertices" in low and "faces" in low:
        v = np.asarray(low["vertices"], dtype=np.float64)
        f = np.asarray(low["faces"])
        if f.dtype.kind not in "iu":
            raise InputError("faces array must hold integers")
        n = v.shape[0] if v.ndim == 2 else -1
        fields = {
            k: np.asarray(a, dtype=np.float64)
            for k, a in arrays.items()
            if k.lower() not in ("vertices", "faces") and a.ndim == 1 and a.shape[0] == n
            and a.dtype.kind in "iuf"
        }  # fmt: skip
        return finish(v, f, name=name or default_name(path), fmt=fmt, fields=fields, meta=meta)
    grid_key: str | None = next((k for k in _GRID_KEYS if k in low), None)
    if grid_key is None and len(arrays) == 1:
        grid_key = next(iter(low))
    if grid_key is None:
        raise InputError(f"no 'vertices'+'faces' or 'z' array among {meta['arrays'][:8]}")
    z = np.asarray(low[grid_key])
    if z.dtype.kind not in "iuf":
        raise InputError(f"array {grid_key!r} is not numeric")
    if z.ndim == 2 and z.shape[1] == 3 and z.shape[0] > 3 and "x" not in low:
        return triangulate_points(z.astype(np.float64), name=name or default_name(path), fmt=fmt,
                                  meta=meta, maybe_geographic=False)  # fmt: skip
    if z.ndim != 2:
        raise InputError(f"array {grid_key!r} has shape {z.shape}; expected (rows, cols) or (n, 3)")
    rows, cols = z.shape
    check_grid_size(rows, cols)

    def scalar(key: str, default: float) -> float:
        a = low.get(key)
        return float(np.ravel(a)[0]) if a is not None and a.size else default

    if "x" in low and "y" in low:
        x = np.asarray(low["x"], dtype=np.float64).ravel()
        y = np.asarray(low["y"], dtype=np.float64).ravel()
        if x.size != cols or y.size != rows:
            raise InputError(
                f"x/y axes of {x.size}/{y.size} values do not fit z of {cols} x {rows}"
            )
    else:
        dx, dy = scalar("dx", 1.0), scalar("dy", scalar("dx", 1.0))
        x = axis(scalar("x0", 0.0), dx, cols)
        y = axis(scalar("y0", 0.0) + (rows - 1) * dy, -dy, rows)
        meta["grid"] = f"unit spacing {dx} x {dy}" if "dx" in low else "unit spacing (1 per node)"
    vertices, faces = grid_mesh(z.astype(np.float64), x, y)
    return finish(vertices, faces, name=name or default_name(path), fmt=fmt, meta=meta)


def read_npy(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """A single array: (rows, cols) heights or (n, 3) points."""
    return _surface_from_arrays({"z": _load_npy(path)}, path, name, "npy")


def read_npz(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """An archive of named arrays (see the module docstring)."""
    arrays, names = _load_npz(path)
    return _surface_from_arrays(arrays, path, name, "npz", names)
