#!/usr/bin/env python3
"""Synthetic topo-bathymetric meshes of any size, reproducible from a seed.

The repository's own generator, so that a clone alone runs its tests and
benchmarks. A fractal height field (power spectrum falling as ``f^-beta``,
made by filtering white noise in the Fourier domain) is sampled bilinearly
at jittered grid points, which are triangulated by Delaunay: unstructured
vertex placement like an ADCIRC or SMS grid, heights between ``zmin`` and
``zmax`` (a shallow estuary by default), and projected coordinates far from
the origin when ``--origin`` is given (the float32 precision trap).

    python3 bench/terrain.py --triangles 2000000 --out big.ply
    python3 bench/terrain.py --triangles 125000 --zmin -22.4 --zmax 8.2 --origin 780000,3260000 --out estuary.ply
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial import Delaunay

Array = npt.NDArray[np.float64]


def fractal_field(n: int, beta: float, seed: int) -> Array:
    """An ``(n, n)`` field in [0, 1] whose power spectrum falls as ``f^-beta``."""
    rng = np.random.default_rng(seed)
    noise = np.fft.rfft2(rng.standard_normal((n, n)))
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = np.inf  # no mean: the range is rescaled anyway
    field = np.fft.irfft2(noise * f ** (-beta / 2.0), s=(n, n))
    lo, hi = field.min(), field.max()
    out: Array = (field - lo) / (hi - lo if hi > lo else 1.0)
    return out


def bilinear(field: Array, u: Array, v: Array) -> Array:
    """``field`` at ``u, v`` in [0, 1] (rows along ``u``), bilinearly."""
    m = field.shape[0] - 1
    x = np.clip(u * m, 0.0, m - 1e-9)
    y = np.clip(v * m, 0.0, m - 1e-9)
    i = x.astype(np.int64)
    j = y.astype(np.int64)
    tx, ty = x - i, y - j
    top = field[i, j] * (1 - ty) + field[i, j + 1] * ty
    bottom = field[i + 1, j] * (1 - ty) + field[i + 1, j + 1] * ty
    out: Array = top * (1 - tx) + bottom * tx
    return out


def build(
    triangles: int,
    size: float = 20_000.0,
    zmin: float = -60.0,
    zmax: float = 40.0,
    origin: Sequence[float] = (0.0, 0.0),
    jitter: float = 0.35,
    beta: float = 3.2,
    seed: int = 7,
) -> tuple[Array, npt.NDArray[np.int64]]:
    """A terrain of about ``triangles`` triangles.

    Parameters
    ----------
    triangles : int
        Wanted triangle count (a square grid of about ``triangles / 2`` points).
    size : float
        Side of the square, metres.
    zmin, zmax : float
        Height range.
    origin : (2,) float
        South-west corner.
    jitter : float
        Random displacement of the inner points, in grid steps.
    beta : float
        Spectral slope; larger is smoother.
    seed : int
        Random seed.

    Returns
    -------
    points : (n, 3) float64
    faces : (m, 3) int64
        Counter-clockwise seen from above.
    """
    side = int(np.ceil(np.sqrt(triangles / 2.0))) + 1
    g = np.linspace(0.0, 1.0, side)
    u, v = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    rng = np.random.default_rng(seed + 1)
    inner = (u > 0) & (u < 1) & (v > 0) & (v < 1)
    step = 1.0 / (side - 1)
    u[inner] += rng.uniform(-jitter, jitter, int(inner.sum())) * step
    v[inner] += rng.uniform(-jitter, jitter, int(inner.sum())) * step
    field = fractal_field(int(min(2048, max(256, side))), beta, seed)
    z = zmin + (zmax - zmin) * bilinear(field, u, v)
    points = np.column_stack([origin[0] + u * size, origin[1] + v * size, z])
    faces = Delaunay(points[:, :2]).simplices.astype(np.int64)
    a, b, c = (points[faces[:, k], :2] for k in range(3))
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    faces[cw] = faces[cw][:, [0, 2, 1]]
    return points, faces


def write_ply(path: str | Path, points: Array, faces: npt.NDArray[np.int64]) -> None:
    """Binary little-endian PLY: float64 x, y, z; faces as uchar-counted int32 lists."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(points)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    rows = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rows["n"] = 3
    rows["i"] = faces
    with open(path, "wb") as f:
        f.write(header)
        f.write(np.ascontiguousarray(points, dtype="<f8").tobytes())
        f.write(rows.tobytes())


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: write one terrain as PLY."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triangles", type=int, default=200_000)
    ap.add_argument("--size", type=float, default=20_000.0, help="side length in metres")
    ap.add_argument("--zmin", type=float, default=-60.0)
    ap.add_argument("--zmax", type=float, default=40.0)
    ap.add_argument("--origin", default="0,0", help="x,y of the south-west corner")
    ap.add_argument("--jitter", type=float, default=0.35, help="vertex jitter, in grid steps")
    ap.add_argument("--beta", type=float, default=3.2, help="spectral slope; larger is smoother")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    origin = [float(s) for s in a.origin.split(",")]
    points, faces = build(a.triangles, a.size, a.zmin, a.zmax, origin, a.jitter, a.beta, a.seed)
    write_ply(a.out, points, faces)
    print(f"{a.out}: {len(points)} vertices, {len(faces)} triangles, z {points[:, 2].min():.3f}..{points[:, 2].max():.3f}")


if __name__ == "__main__":
    main()
