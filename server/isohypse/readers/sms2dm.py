"""SMS ``.2dm`` meshes: ``ND`` nodes, ``E3T``/``E4Q``/``E6T``/``E8Q`` elements.

Cards are picked out with regular expressions over the whole file (no
per-line Python loop); node strings (``NS``) and model parameters are
skipped. Values are depth positive down, as for ADCIRC, unless
``elevation_up``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..surface import Surface
from ._base import default_name, finish, floats, fortran_floats

_S = rb"[ \t]+"
_T = rb"(\S+)"
_ND = re.compile(rb"(?m)^ND" + _S + _T + _S + _T + _S + _T + _S + _T)
_E3T = re.compile(rb"(?m)^E3T" + _S + _T + _S + _T + _S + _T + _S + _T)
_E4Q = re.compile(rb"(?m)^E4Q" + _S + _T + _S + _T + _S + _T + _S + _T + _S + _T)
# Quadratic elements: corners are every other node.
_E6T = re.compile(rb"(?m)^E6T" + _S + _T + (_S + _T) * 6)
_E8Q = re.compile(rb"(?m)^E8Q" + _S + _T + (_S + _T) * 8)


def _table(matches: list[tuple[bytes, ...]], width: int, dtype: type, what: str) -> np.ndarray:
    if not matches:
        return np.zeros((0, width), dtype=dtype)
    block = fortran_floats(b" ".join(t for m in matches for t in m))
    values = floats(block, what, expected=len(matches) * width)
    if dtype is np.int64:
        if not np.isfinite(values).all() or (values != np.round(values)).any():
            raise InputError(f"{what}: node ids must be integers")
        return values.astype(np.int64).reshape(-1, width)
    return values.reshape(-1, width)


def read_2dm(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read an SMS 2DM mesh.

    Returns
    -------
    Surface
        Nodes (n, 3) with z = -value (or value with ``elevation_up``);
        triangles, quads split in two (element counts in ``meta``).
    """
    with open(path, "rb") as fh:
        data = fh.read().replace(b"\r", b"")
    if not data.lstrip().upper().startswith(b"MESH2D"):
        raise InputError("2DM file must start with MESH2D")
    nd = _table(_ND.findall(data), 4, np.float64, "ND cards")
    if nd.shape[0] == 0:
        raise InputError("2DM file has no ND (node) cards")
    e3 = _table(_E3T.findall(data), 4, np.int64, "E3T cards")[:, 1:]
    e4 = _table(_E4Q.findall(data), 5, np.int64, "E4Q cards")[:, 1:]
    e6 = _table(_E6T.findall(data), 7, np.int64, "E6T cards")[:, [1, 3, 5]]
    e8 = _table(_E8Q.findall(data), 9, np.int64, "E8Q cards")[:, [1, 3, 5, 7]]
    quads = np.concatenate([e4, e8])
    tris = np.concatenate([e3, e6, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    if tris.shape[0] == 0:
        raise InputError("2DM file has no elements (zero faces)")
    ids = nd[:, 0]
    if not np.isfinite(ids).all() or (ids != np.round(ids)).any():
        raise InputError("2DM node ids must be integers")
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order].astype(np.int64)
    if (np.diff(sorted_ids) == 0).any():
        raise InputError("2DM node ids are not unique")
    pos = np.clip(np.searchsorted(sorted_ids, tris.ravel()), 0, len(sorted_ids) - 1)
    missing = sorted_ids[pos] != tris.ravel()
    if missing.any():
        raise InputError(
            f"element refers to node id {int(tris.ravel()[np.argmax(missing)])}, which has no ND card"
        )
    faces = order[pos].reshape(-1, 3)
    z = nd[:, 3] if elevation_up else -nd[:, 3]
    meta: dict[str, Any] = {
        "triangles": int(e3.shape[0] + e6.shape[0]),
        "quads": int(quads.shape[0]),
        "value": "elevation (as stored)" if elevation_up else "elevation = -depth",
    }
    return finish(
        np.column_stack([nd[:, 1], nd[:, 2], z]),
        faces,
        name=name or default_name(path),
        fmt="2dm",
        meta=meta,
        maybe_geographic=True,
    )
