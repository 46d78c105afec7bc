"""ADCIRC ``fort.14`` / ``.grd`` and SCHISM ``hgrid.gr3`` grids.

Layout: a title line, ``NE NP``, NP lines ``id x y depth``, NE lines
``id nv n1 .. nv``, then open and land boundary sections, which are counted
for ``meta`` and never parsed as nodes. Depth is positive down, so elevation
is ``-depth`` unless ``elevation_up``. Coordinates in degrees (ICS=2 grids)
are projected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..limits import Estimate, mesh_estimate
from ..surface import Surface
from ._base import (
    check_count,
    default_name,
    file_size,
    finish,
    floats,
    fortran_floats,
    numbers,
    parse_int,
)

# Shortest possible node line "1 0 0 0\n" and element line "1 3 1 2 3\n".
MIN_NODE_BYTES = 8
MIN_ELEMENT_BYTES = 10


def _split_lines(data: bytes) -> list[bytes]:
    if b"\r" in data:
        data = data.replace(b"\r", b"")
    return data.split(b"\n")


def _node_table(lines: list[bytes]) -> np.ndarray:
    """(np, 4) float64 of ``id x y depth`` from the node lines."""
    n = len(lines)
    block = fortran_floats(b" ".join(lines))
    values = floats(block, "node table")
    if values.size == 4 * n:
        return values.reshape(n, 4)
    # Some writers add columns; take the first four of each line.
    rows = [ln.split()[:4] for ln in lines]
    short = next((i for i, r in enumerate(rows) if len(r) < 4), None)
    if short is not None:
        raise InputError(f"node line {short + 1} has fewer than 4 values (id x y depth)")
    flat = [t for r in rows for t in r]
    return numbers(flat, np.float64, "node table").reshape(n, 4)


def _element_table(lines: list[bytes]) -> np.ndarray:
    """(k, 3) int64 triangles (node ids, 1-based as written) from element lines."""
    n = len(lines)
    values = floats(b" ".join(lines), "element table")
    if values.size == 5 * n:
        if not np.isfinite(values).all() or (values != np.round(values)).any():
            raise InputError("element table holds non-integer node ids")
        table = values.astype(np.int64).reshape(n, 5)
        if (table[:, 1] != 3).any():
            i = int(np.argmax(table[:, 1] != 3))
            raise InputError(f"element {i + 1} claims {int(table[i, 1])} nodes but lists 3")
        return table[:, 2:5]
    # Mixed triangles and quads (SCHISM): parse line by line.
    rows = [ln.split() for ln in lines]
    tris: list[list[bytes]] = []
    for i, r in enumerate(rows):
        if len(r) < 2:
            raise InputError(f"element line {i + 1} is empty or truncated")
        nv = parse_int(r[1], "node count")
        if nv not in (3, 4) or len(r) < 2 + nv:
            raise InputError(f"element {i + 1} has {nv} nodes; only triangles and quads are read")
        if nv == 3:
            tris.append(r[2:5])
        else:
            tris.append([r[2], r[3], r[4]])
            tris.append([r[2], r[4], r[5]])
    flat = [t for r in tris for t in r]
    return numbers(flat, np.int64, "element table").reshape(-1, 3)


def _boundaries(lines: list[bytes]) -> dict[str, Any]:
    """Count open and land boundary segments (their node lists are skipped)."""
    out: dict[str, Any] = {}
    pos = 0

    def first_int(i: int) -> int:
        return int(lines[i].split()[0])

    try:
        for kind in ("open", "land"):
            while pos < len(lines) and not lines[pos].strip():
                pos += 1
            if pos >= len(lines):
                break
            segments = first_int(pos)
            pos += 2  # count line, total-nodes line
            nodes = 0
            for _ in range(segments):
                k = first_int(pos)
                if k < 0 or pos + 1 + k > len(lines):
                    raise ValueError
                nodes += k
                pos += 1 + k
            out[f"{kind}_boundaries"] = segments
            out[f"{kind}_boundary_nodes"] = nodes
    except (ValueError, IndexError):
        out["boundaries"] = "unreadable"
    return out


def estimate_adcirc(path: Path) -> Estimate | None:
    """Cost of the ``NE NP`` counts on the second line (quads count twice)."""
    with open(path, "rb") as fh:
        lines = _split_lines(fh.read(4096))
    head = lines[1].split() if len(lines) > 1 else []
    if len(head) < 2 or not (head[0].isdigit() and head[1].isdigit()):
        return None
    # The text and its lines are held while the tables are parsed.
    return mesh_estimate(int(head[1]), 2 * int(head[0]), extra_bytes=3 * file_size(path))


def read_adcirc(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read an ADCIRC/SCHISM grid.

    Parameters
    ----------
    path : Path
    elevation_up : bool
        Values are elevation (positive up) rather than depth.
    name : str, optional

    Returns
    -------
    Surface
        Vertices (NP, 3) with z = -depth (or depth as is), triangles (NE, 3)
        (quads split in two); boundary counts in ``meta``.
    """
    size = file_size(path)
    with open(path, "rb") as fh:
        data = fh.read()
    lines = _split_lines(data)
    if len(lines) < 3:
        raise InputError("ADCIRC grid too short: needs a title line, 'NE NP' and nodes")
    title = lines[0].decode("latin-1").strip()
    head = lines[1].split()
    if len(head) < 2:
        raise InputError("ADCIRC grid: second line must be 'NE NP' (element and node counts)")
    ne = parse_int(head[0], "element count NE")
    nn = parse_int(head[1], "node count NP")
    check_count(nn, MIN_NODE_BYTES, size, "nodes")
    check_count(ne, MIN_ELEMENT_BYTES, size - nn * MIN_NODE_BYTES, "elements")
    if nn == 0:
        raise InputError("ADCIRC grid has no nodes")
    if ne == 0:
        raise InputError("ADCIRC grid has no elements (zero faces)")
    if len(lines) < 2 + nn + ne:
        raise InputError(
            f"ADCIRC grid truncated: header claims {nn} nodes and {ne} elements, "
            f"file has {len(lines) - 2} lines after it"
        )
    nodes = _node_table(lines[2 : 2 + nn])
    elems = _element_table(lines[2 + nn : 2 + nn + ne])
    ids = nodes[:, 0]
    if not np.isfinite(ids).all():
        raise InputError("ADCIRC node ids must be integers")
    if not np.array_equal(ids, np.arange(1, nn + 1, dtype=np.float64)):
        if (ids != np.round(ids)).any():
            raise InputError("ADCIRC node ids must be integers")
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order]
        if (np.diff(sorted_ids) == 0).any():
            raise InputError("ADCIRC node ids are not unique")
        pos = np.searchsorted(sorted_ids, elems.ravel())
        pos_c = np.clip(pos, 0, nn - 1)
        if (sorted_ids[pos_c] != elems.ravel()).any():
            bad = int(elems.ravel()[np.argmax(sorted_ids[pos_c] != elems.ravel())])
            raise InputError(f"element refers to node id {bad}, which is not in the node table")
        faces = order[pos_c].reshape(-1, 3)
    else:
        if elems.min() < 1 or elems.max() > nn:
            raise InputError(
                f"element node ids out of range: {int(elems.min())}..{int(elems.max())} for {nn} nodes"
            )
        faces = elems - 1
    depth = nodes[:, 3]
    z = depth.copy() if elevation_up else -depth
    meta: dict[str, Any] = {
        "title": title,
        "declared_nodes": nn,
        "declared_elements": ne,
        "value": "elevation (as stored)" if elevation_up else "elevation = -depth",
    }
    meta.update(_boundaries(lines[2 + nn + ne :]))
    fmt = "schism-gr3" if path.suffix.lower() == ".gr3" else "adcirc"
    return finish(
        np.column_stack([nodes[:, 1], nodes[:, 2], z]),
        faces,
        name=name or default_name(path, title),
        fmt=fmt,
        meta=meta,
        maybe_geographic=True,
    )
