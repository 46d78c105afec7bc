"""Point clouds as XYZ/CSV text, triangulated by Delaunay on x, y.

Separators may be whitespace, commas, semicolons or tabs; one optional
header line names the columns (``x,y,z``, ``lon,lat,depth``, ...). Columns
past the third become fields. Longitude/latitude points are projected before
triangulating, so the triangulation is made in metres.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import crs as crs_mod
from ..errors import InputError
from ..surface import Surface
from ._base import default_name, finish, floats

_SEP = re.compile(rb"[,;\t]")
MAX_POINTS = 50_000_000


def triangulate_points(
    points: np.ndarray,
    *,
    name: str,
    fmt: str,
    meta: dict[str, Any] | None = None,
    fields: dict[str, np.ndarray] | None = None,
    maybe_geographic: bool = True,
    geographic: bool | None = None,
) -> Surface:
    """Delaunay-triangulate points on x, y.

    Parameters
    ----------
    points : (n, 3) float64
        x, y, elevation.
    name, fmt : str
    meta : dict, optional
    fields : dict of str to (n,) float64, optional
    maybe_geographic : bool
        Project first when x, y look like lon/lat.
    geographic : bool, optional
        Known from column names: True lon/lat, False metric, None unknown.

    Returns
    -------
    Surface
        Points that Qhull drops (exact duplicates) are left out.
    """
    from scipy.spatial import Delaunay, QhullError

    meta = dict(meta or {})
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must be (n, 3), got {pts.shape}")
    if pts.shape[0] < 3:
        raise InputError(f"{pts.shape[0]} points cannot be triangulated (need 3)")
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        raise InputError(f"{int((~finite).sum())} points have NaN or infinite coordinates")
    crs: dict[str, Any] = {"kind": "local"}
    if geographic or (
        geographic is None and maybe_geographic and crs_mod.looks_geographic(pts[:, 0], pts[:, 1])
    ):
        meta["lonlat_bounds"] = [
            [float(pts[:, 0].min()), float(pts[:, 1].min())],
            [float(pts[:, 0].max()), float(pts[:, 1].max())],
        ]
        x, y, crs = crs_mod.project(pts[:, 0], pts[:, 1])
        pts = np.column_stack([x, y, pts[:, 2]])
    centre = pts[:, :2].mean(axis=0)
    try:
        tri = Delaunay(pts[:, :2] - centre)
    except (QhullError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "degenerate"
        raise InputError(
            f"points cannot be triangulated (collinear or too few): {first[:100]}"
        ) from None
    meta["points"] = int(pts.shape[0])
    return finish(
        pts, tri.simplices.astype(np.int64), name=name, fmt=fmt, fields=fields, crs=crs, meta=meta
    )


def read_xyz(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read an XYZ/CSV point cloud and triangulate it.

    Returns
    -------
    Surface
        One vertex per point, Delaunay triangles; a ``depth`` column is
        negated unless ``elevation_up``.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    data = data.replace(b"\r", b"")
    lines = data.split(b"\n", 50)
    skip = 0
    names: list[str] | None = None
    # Leading comment lines and at most one header line of column names.
    while skip < len(lines) - 1 and (
        lines[skip].lstrip().startswith(b"#") or not lines[skip].strip()
    ):
        skip += 1
    first = _SEP.sub(b" ", lines[skip]).split()
    try:
        [float(t) for t in first]
    except ValueError:
        names = [t.decode("latin-1").strip().strip('"').lower() for t in first]
        skip += 1
    body = data.split(b"\n", skip)[-1] if skip else data
    # Drop comment lines anywhere, then separators to spaces.
    if b"#" in body:
        body = re.sub(rb"(?m)#.*$", b"", body)
    sample = next((ln for ln in body.split(b"\n", 20) if ln.strip()), b"")
    ncols = len(_SEP.sub(b" ", sample).split())
    if ncols < 3:
        raise InputError(f"point lines need at least 3 columns (x y z), found {ncols}")
    if len(body) > MAX_POINTS * 3 * 2:
        raise InputError(f"point file larger than the {MAX_POINTS:,} point limit allows")
    values = floats(_SEP.sub(b" ", body), "point table")
    if values.size % ncols:
        raise InputError(f"{values.size} values do not split into rows of {ncols} columns")
    table = values.reshape(-1, ncols)
    if names is None or len(names) != ncols:
        names = ["x", "y", "z"] + [f"field{i}" for i in range(3, ncols)]
    geographic: bool | None = None
    if names[0] in ("lon", "longitude", "long") or names[1] in ("lat", "latitude"):
        geographic = True
    elif names[0] in ("x", "easting", "e") or names[1] in ("y", "northing", "n"):
        geographic = None  # x/y say nothing about units
    meta: dict[str, Any] = {"columns": names}
    z = table[:, 2]
    if names[2] in ("depth", "d") and not elevation_up:
        z = -z
        meta["value"] = "elevation = -depth"
    fields = {names[i]: table[:, i] for i in range(3, ncols)}
    return triangulate_points(
        np.column_stack([table[:, 0], table[:, 1], z]),
        name=name or default_name(path),
        fmt="xyz",
        meta=meta,
        fields=fields,
        geographic=geographic,
    )
