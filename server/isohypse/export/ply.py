"""A stitched mesh as binary little-endian PLY: float64 positions, absolute projected metres.

PLY takes doubles, so no offset is needed: x, y, z are the projected
coordinates themselves. Fields are extra float64 vertex properties; the
CRS, origin and level are ``comment`` lines of the header.
"""

from __future__ import annotations

from pathlib import Path
from typing import IO

import numpy as np

from .mesh import StitchedMesh
from .writing import crs_name, describe_frame, write_atomically


def _property_name(name: str, taken: set[str]) -> str:
    base = "".join(c if c.isalnum() or c == "_" else "_" for c in name) or "field"
    out, k = base, 1
    while out in taken:
        k += 1
        out = f"{base}_{k}"
    taken.add(out)
    return out


def write(mesh: StitchedMesh, out: Path) -> None:
    """Write ``mesh`` as ``out`` (a ``.ply``), atomically.

    ``element vertex n`` with ``double x, y, z`` (and one ``double`` per
    field), ``element face m`` with ``list uchar int vertex_indices``.
    """
    frame = describe_frame(mesh)
    taken = {"x", "y", "z"}
    names = [_property_name(n, taken) for n in mesh.fields]
    vdtype = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), *[(n, "<f8") for n in names]])
    vertices = np.empty(len(mesh.positions), dtype=vdtype)
    for i, axis in enumerate("xyz"):
        vertices[axis] = mesh.positions[:, i]
    for n, values in zip(names, mesh.fields.values(), strict=True):
        vertices[n] = values
    faces = np.empty(len(mesh.faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"] = 3
    faces["v"] = mesh.faces
    comment = " ".join(f"{v!r}" for v in frame["origin"])
    header = [
        "ply",
        "format binary_little_endian 1.0",
        "comment isohypse export",
        f"comment name {' '.join(mesh.name.split())}",
        f"comment crs {crs_name(mesh.crs)}",
        f"comment frame {frame['frame']}; units m",
        f"comment origin {comment}",
        f"comment level {mesh.level} ({mesh.tiles} tiles)",
        f"element vertex {len(vertices)}",
        *[f"property double {n}" for n in vdtype.names or ()],
        f"element face {len(faces)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]

    def body(fh: IO[bytes]) -> None:
        fh.write(("\n".join(header) + "\n").encode("ascii", "replace"))
        fh.write(vertices.tobytes())
        fh.write(faces.tobytes())

    write_atomically(out, body)
