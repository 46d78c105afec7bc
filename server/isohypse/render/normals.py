"""Smooth vertex normals in data space, rebuilt the way the browser viewer rebuilds them.

Tiles store no normals (contract 3). A transcription of ``smoothNormals`` in
``web/src/three/quantised.ts``: from the dequantised positions in metres
(node scale and translation applied, tileset frame, before vertical
exaggeration) each face's cross product (twice its area, so area-weighted),
turned to face up where it points down (a height field faces up), is summed
over the face's three vertices; the sums are normalised, and a vertex with a
zero sum gets (0, 0, 1). Sums in float64, result float32, as in the browser.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def smooth_normals(
    positions: npt.NDArray[np.float64], faces: npt.NDArray[np.uint32]
) -> npt.NDArray[np.float32]:
    """Area-weighted smooth normals.

    Parameters
    ----------
    positions : (n, 3) float64
        Vertex positions in metres (tileset frame, z up).
    faces : (m, 3) integer
        Counter-clockwise triangles.

    Returns
    -------
    (n, 3) float32
        Unit normals; vertices of no (or only degenerate) faces get (0, 0, 1).

    Notes
    -----
    The browser adds the three corners' contributions face by face; the sum
    here runs per vertex in another order, so float64 sums may differ in the
    last bits, far below float32 resolution.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    acc = np.zeros_like(p)
    if f.size:
        a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
        fn = np.cross(b - a, c - a)
        fn[fn[:, 2] < 0] *= -1.0  # a height field faces up
        idx = f.reshape(-1)  # each face's normal goes to its three corners
        w = np.repeat(fn, 3, axis=0)
        for d in range(3):
            acc[:, d] = np.bincount(idx, weights=w[:, d], minlength=len(p))
    length = np.linalg.norm(acc, axis=1)
    ok = length > 0
    out = np.zeros_like(p)
    out[ok] = acc[ok] / length[ok, None]
    out[~ok] = (0.0, 0.0, 1.0)
    return out.astype(np.float32)
