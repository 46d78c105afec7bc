"""A stitched mesh as Wavefront OBJ text: absolute projected coordinates, z up.

OBJ numbers are decimal text, so the positions keep what float64 holds:
metres with 6 decimals (a micrometre, far under the dataset's grid step). The CRS, origin and level are ``#`` comment lines at the top
(OBJ has no place for them); no material file is written.
"""

from __future__ import annotations

from pathlib import Path
from typing import IO

import numpy as np

from .mesh import StitchedMesh
from .writing import crs_name, describe_frame, write_atomically

#: Rows formatted per batch: bounded memory for the text of large meshes.
_BATCH = 1 << 16


def _rows(fh: IO[bytes], prefix: str, values: np.ndarray, fmt: str) -> None:
    line = prefix + " " + " ".join([fmt] * values.shape[1]) + "\n"
    for start in range(0, len(values), _BATCH):
        chunk = values[start:start + _BATCH]
        fh.write((line * len(chunk) % tuple(chunk.ravel().tolist())).encode("ascii"))


def write(mesh: StitchedMesh, out: Path) -> None:
    """Write ``mesh`` as ``out`` (a ``.obj``), atomically.

    Vertices ``v x y z`` (n lines, projected metres), faces ``f a b c``
    (m lines, 1-based, counter-clockwise seen from above).
    """
    frame = describe_frame(mesh)
    header = [
        "# isohypse export",
        f"# name {mesh.name}",
        f"# crs {crs_name(mesh.crs)}",
        f"# frame {frame['frame']}; units m",
        f"# origin {' '.join(repr(v) for v in frame['origin'])}",
        f"# level {mesh.level} ({mesh.tiles} tiles)",
        f"# vertices {len(mesh.positions)} faces {len(mesh.faces)}",
        f"o {''.join(c if c.isprintable() and not c.isspace() else '_' for c in mesh.name) or 'surface'}",
    ]

    def body(fh: IO[bytes]) -> None:
        fh.write(("\n".join(header) + "\n").encode("utf-8"))
        _rows(fh, "v", mesh.positions, "%.6f")
        _rows(fh, "f", mesh.faces + 1, "%d")

    write_atomically(out, body)
