"""OFF (also COFF/NOFF): a vectorised parser, polygons fanned into triangles."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..limits import Estimate, mesh_estimate
from ..surface import Surface
from ._base import check_count, default_name, file_size, finish, numbers, parse_int
from .polygons import fan, polygons_to_triangles


def estimate_off(path: Path) -> Estimate | None:
    """Cost of the counts after the ``OFF`` magic (the text is held and split into lines)."""
    with open(path, "rb") as fh:
        head = re.sub(rb"#[^\n]*", b"", fh.read(4096))
    m = re.match(rb"\s*[A-Z]*OFF\s+(\d+)\s+(\d+)", head, re.IGNORECASE)
    if m is None:
        return None
    return mesh_estimate(int(m.group(1)), int(m.group(2)), extra_bytes=3 * file_size(path))


def read_off(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read OFF (also COFF/NOFF: extra vertex columns ignored), polygons fanned.

    Counts are checked against the file size before anything is allocated,
    and a file with fewer vertex or face lines than its header says is
    refused as truncated.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    if b"#" in data:
        data = re.sub(rb"#[^\n]*", b"", data)
    lines = [ln for ln in data.replace(b"\r", b"").split(b"\n", 3) if ln.strip()][:2]
    magic = lines[0].split()[0].upper() if lines else b""
    if not magic.endswith(b"OFF"):
        raise InputError("OFF file must start with 'OFF'")
    # The counts may share the magic's line ("OFF 4 2 0") or follow it.
    body = data[data.index(magic[-3:]) + 3 if magic[-3:] in data else 0 :]
    head_end = 0
    counts: list[int] = []
    for _ in range(3):
        m = re.compile(rb"\s*(\S+)").match(body, head_end)
        if m is None:
            break
        counts.append(parse_int(m.group(1), "OFF count"))
        head_end = m.end()
    if len(counts) < 2:
        raise InputError("OFF header lacks vertex/face counts")
    nv, nf = counts[0], counts[1]
    check_count(nv, 6, len(body), "vertices")
    check_count(nf, 8, len(body) - 6 * nv, "faces")
    if nf == 0:
        raise InputError("OFF file has no faces")
    rest = body[head_end:].split(b"\n")
    rows = [ln for ln in rest if ln.strip()]
    if len(rows) < nv + nf:
        raise InputError(
            f"OFF truncated: header claims {nv} vertices and {nf} faces, file has {len(rows)} lines"
        )
    vtok = b" ".join(rows[:nv]).split()
    if len(vtok) == 3 * nv:
        vertices = numbers(vtok, np.float64, "OFF vertices").reshape(nv, 3)
    else:
        vertices = numbers(
            [t for r in rows[:nv] for t in r.split()[:3]], np.float64, "OFF vertices"
        )
        if vertices.size != 3 * nv:
            raise InputError("OFF vertex lines need 3 coordinates")
        vertices = vertices.reshape(nv, 3)
    ftok = b" ".join(rows[nv : nv + nf]).split()
    k = parse_int(ftok[0], "OFF face size")
    table = None
    if len(ftok) == nf * (k + 1):
        table = numbers(ftok, np.int64, "OFF faces").reshape(nf, k + 1)
        if (table[:, 0] != k).any():
            table = None
    if table is not None:
        faces = fan(table[:, 1:])
    else:
        polys = []
        for r in rows[nv : nv + nf]:
            parts = r.split()
            n = parse_int(parts[0], "OFF face size")
            if len(parts) < n + 1:
                raise InputError("OFF face line lists fewer indices than its count")
            polys.append(numbers(parts[1 : n + 1], np.int64, "OFF faces"))
        faces = polygons_to_triangles(polys)
    return finish(vertices, faces, name=name or default_name(path), fmt="off")
