"""Earth-centred placement of a tileset: one east-north-up frame, exact vertices, a map back.

Standard 3D Tiles readers (CesiumJS, QGIS, loaders.gl) place content in
earth-centred, earth-fixed coordinates (EPSG:4978). A flat projected mesh
under one tangent-plane transform misses the ellipsoid by the earth's
curvature (hundreds of metres at the corners of a 100 km surface) and is
rotated by the projection's grid convergence, so every vertex is instead
transformed in float64, before quantisation:

    projected (x, y) --source CRS--> longitude, latitude
    (longitude, latitude, height) --WGS 84--> ECEF --rotation--> frame F

``F`` is the east-north-up frame at the surface's centre on the ellipsoid;
the root tile's ``transform`` is ``F -> ECEF``. All tiles quantise their
``F`` positions on one dataset grid (as the projected ones were), so a seam
vertex decodes to the same position in every tile. Heights: no geoid model
is installable here (pyproj's grids are not on the package registries this
project can reach), so source heights are placed as ellipsoidal heights and
the tileset records that (the geoid undulation, up to about 107 m on earth,
is the vertical offset a globe shows).

Isohypse's own readers keep drawing in the projected frame: elevation comes
from a stored attribute ``_H`` on the projected grid's vertical integers
(exactly the affine of before), and projected x, y from a polynomial in the
decoded ``F`` position fitted here in float64 (:class:`BackMap`), the same
for every tile (so seams stay closed in the projected frame too), whose
largest residual over every vertex is measured and recorded.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import crs as crs_mod
from .quantise import EXP_SPAN, Grid

GEOCENTRIC = "EPSG:4978"
GEODETIC_3D = "EPSG:4979"
# What tile heights are: the source's, unconverted (no geoid grid reachable).
VERTICAL_DATUM = "source heights (mean sea level or model datum) placed as WGS 84 ellipsoidal heights; no geoid applied"
# Largest |geoid undulation| of EGM96 on earth (m): the most a globe's vertical placement is off.
GEOID_BOUND = 107.0
# Largest residual of the map back to projected metres that a fit may keep
# before trying a higher degree (m).
BACKMAP_TOLERANCE = 0.001
MAX_DEGREE = 8
# F coordinates are divided by a unit before the polynomial (conditioning);
# the fit takes the surface's half extent, this is the default.
BACKMAP_UNIT = 100_000.0
# vertices transformed or rounded at a time: temporaries of a block, not of the surface
BLOCK = 1 << 16


def enu_rotation(lon_deg: float, lat_deg: float) -> np.ndarray:
    """Rows east, north, up (unit ECEF vectors) at a geodetic position, (3, 3)."""
    lon, lat = np.radians(lon_deg), np.radians(lat_deg)
    e = np.array([-np.sin(lon), np.cos(lon), 0.0])
    n = np.array([-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)])
    u = np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    return np.stack([e, n, u])


def monomials(f: np.ndarray, degree: int, unit: float = BACKMAP_UNIT) -> np.ndarray:
    """Terms of the back-map polynomial, (n, k) float64.

    ``u, v, w = F / unit``; terms ``w^k u^i v^j`` for ``k = 0, 1, 2`` and
    ``i + j <= degree - k`` (by ``k``, then total degree, then falling power
    of ``u``). Height enters as low powers: a point's horizontal place moves
    along its tilted normal with height, and F's own z holds the earth's
    curvature drop (kilometres on a large surface), whose square still
    matters. Mirrored by ``web/src/core/georef.ts`` (same order).

    Parameters
    ----------
    f : (n, 3) float64
        Positions in frame F (m).
    degree : int
    unit : float
        Metres per unit of ``u, v, w`` (the fit takes the surface's half extent).

    Returns
    -------
    (n, n_terms(degree)) float64
    """
    u, v, w = (np.asarray(f, dtype=np.float64) / unit).T
    n = len(u)
    # powers once, then one product per term (a column per term, filled in place)
    pu = [np.ones(n)]
    pv = [np.ones(n)]
    for _ in range(degree):
        pu.append(pu[-1] * u)
        pv.append(pv[-1] * v)
    out = np.empty((n_terms(degree), n)).T  # columns contiguous: each term is written in one pass
    c = 0
    for k in range(3):
        base = w**k
        for d in range(degree - k + 1):
            for j in range(d + 1):
                np.multiply(base * pu[d - j], pv[j], out=out[:, c])
                c += 1
    return out


def evaluate(f: np.ndarray, degree: int, unit: float, coef: np.ndarray) -> np.ndarray:
    """``monomials(f, degree, unit) @ coef`` without the (n, k) matrix, (n, 2) float64.

    The terms are summed one by one (memory of a few columns, not of all of
    them: 400,000 vertices at degree 7 would take 270 MB).
    """
    u, v, w = (np.asarray(f, dtype=np.float64) / unit).T
    pu = [np.ones_like(u)]
    pv = [np.ones_like(v)]
    for _ in range(degree):
        pu.append(pu[-1] * u)
        pv.append(pv[-1] * v)
    out = np.zeros((len(u), 2))
    t = np.empty_like(u)
    c = 0
    for k in range(3):
        base = w**k
        for d in range(degree - k + 1):
            for j in range(d + 1):
                np.multiply(base, pu[d - j], out=t)
                t *= pv[j]
                out[:, 0] += coef[c, 0] * t
                out[:, 1] += coef[c, 1] * t
                c += 1
    return out


def n_terms(degree: int) -> int:
    """Number of :func:`monomials` terms of a degree."""
    return sum((degree - k + 1) * (degree - k + 2) // 2 for k in range(3) if degree - k >= 0)


@dataclass(frozen=True)
class BackMap:
    """Frame F (m) to tileset-local projected x, y (m): ``monomials(F) @ coef``.

    Attributes
    ----------
    degree : int
    coef : (k, 2) float64
    residual : float
        Largest distance (m) between the map of a vertex's exact F position and
        its source projected position, over every vertex.
    """

    degree: int
    coef: np.ndarray
    residual: float
    unit: float = BACKMAP_UNIT

    def apply(self, f: np.ndarray) -> np.ndarray:
        """(n, 3) F positions to (n, 2) tileset-local projected x, y."""
        return evaluate(f, self.degree, self.unit, self.coef)

    def to_json(self) -> dict[str, Any]:
        return {
            "degree": self.degree,
            "unit": self.unit,
            "x": [float(c) for c in self.coef[:, 0]],
            "y": [float(c) for c in self.coef[:, 1]],
            "residual": self.residual,
        }


def _least_squares(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``argmin |a x - b|`` by normal equations with one step of refinement.

    LAPACK's SVD least squares took seconds here for 20,000 x 36 on a busy
    machine; the normal equations take milliseconds, and one refinement step
    recovers the accuracy they lose (the fit's residual is measured on every
    vertex afterwards in any case).

    Parameters
    ----------
    a : (n, k) float64
    b : (n, m) float64

    Returns
    -------
    (k, m) float64
    """
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    a = a / scale
    ata = a.T @ a
    x = np.linalg.solve(ata, a.T @ b)
    x += np.linalg.solve(ata, a.T @ (b - a @ x))
    out: np.ndarray = x / scale[:, None]
    return out


def fit_backmap(f: np.ndarray, xy: np.ndarray, tolerance: float = BACKMAP_TOLERANCE, sample: int = 20_000,
                offset: np.ndarray | None = None) -> BackMap:
    """Fit the smallest-degree polynomial whose residual is within tolerance.

    Parameters
    ----------
    f : (n, 3) float64
        Exact F positions.
    xy : (n, 2) or (n, 3) float64
        Projected x, y of the same vertices (further columns are ignored),
        tileset-local after subtracting ``offset``.
    tolerance : float
        Residual (m) at which a degree is good enough; otherwise the degree
        up to ``MAX_DEGREE`` with the least residual is kept.
    sample : int
        Vertices used for the least squares (every k-th; a few dozen
        coefficients need no more); the residual is measured over all of them.
    offset : (2,) float64, optional
        Subtracted from ``xy`` block by block (no local copy of the surface).
    """
    off = np.zeros(2) if offset is None else np.asarray(offset, dtype=np.float64)[:2]

    def local(rows: np.ndarray) -> np.ndarray:
        return rows[:, :2] - off

    step = max(1, len(f) // sample)
    # u, v within about [-1, 1]: powers up to MAX_DEGREE stay well conditioned
    unit = max(1000.0, float(np.abs(f[:, :2].min(axis=0)).max()), float(np.abs(f[:, :2].max(axis=0)).max()))
    best: BackMap | None = None

    def residual(fs: np.ndarray, xys: np.ndarray, degree: int, coef: np.ndarray) -> float:
        d = evaluate(fs, degree, unit, coef) - xys
        return float(np.hypot(d[:, 0], d[:, 1]).max())

    for degree in range(2, MAX_DEGREE + 1):
        coef = _least_squares(monomials(f[::step], degree, unit), local(xy[::step]))
        # a degree that misses on another sample cannot pass on all
        if degree < MAX_DEGREE and residual(f[step // 2 :: step], local(xy[step // 2 :: step]), degree, coef) > tolerance:
            continue
        # residual over every vertex, in chunks (bounded memory)
        res = 0.0
        for i in range(0, len(f), BLOCK):
            res = max(res, residual(f[i : i + BLOCK], local(xy[i : i + BLOCK]), degree, coef))
        if best is None or res < best.residual:
            best = BackMap(degree, coef, res, unit)
        if res <= tolerance:
            break
    assert best is not None
    return best


@dataclass(frozen=True)
class Georef:
    """How a tileset is placed on the earth.

    Attributes
    ----------
    frame_origin : (3,) float64
        ECEF position (m) of F's origin: the surface's centre on the ellipsoid.
    rotation : (3, 3) float64
        Rows: F's east, north, up axes in ECEF.
    lonlat : (2,) float64
        Degrees of F's origin.
    source : str
        The source CRS as pyproj reads it (EPSG code, WKT or PROJ string).
    backmap : BackMap
    """

    frame_origin: np.ndarray
    rotation: np.ndarray
    lonlat: np.ndarray
    source: str
    backmap: BackMap

    def matrix(self) -> list[float]:
        """F -> ECEF as a column-major 4x4 (the root tile's ``transform``)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T
        m[:3, 3] = self.frame_origin
        return [float(v) for v in m.T.reshape(-1)]


def _ecef(lon: np.ndarray, lat: np.ndarray, h: np.ndarray) -> np.ndarray:
    x, y, z = crs_mod._transformer(GEODETIC_3D, GEOCENTRIC).transform(lon, lat, h)
    return np.column_stack([x, y, z]).astype(np.float64)


def to_frame(vertices: np.ndarray, surface_crs: dict[str, Any], origin: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Projected-frame vertices (x, y, height) to frame F, in float64, (n, 3).

    Parameters
    ----------
    vertices : (n, 3) float64
        Source positions (projected metres, height in metres).
    surface_crs : dict
        ``Surface.crs`` (one that :func:`isohypse.crs.can_geolocate`).
    origin : (3,) float64
        ECEF of F's origin.
    rotation : (3, 3) float64
        F axes in ECEF (rows).
    """
    out = np.empty((len(vertices), 3))
    for i in range(0, len(vertices), BLOCK):  # temporaries of a block, not of the surface
        v = vertices[i : i + BLOCK]
        lon, lat = crs_mod.to_lonlat(v[:, 0], v[:, 1], surface_crs)
        out[i : i + len(v)] = (_ecef(lon, lat, v[:, 2]) - origin) @ rotation.T
    return out


def georeference(vertices: np.ndarray, surface_crs: dict[str, Any], projected_origin: np.ndarray) -> tuple[Georef, np.ndarray] | None:
    """Frame F for a surface and every vertex in it, or None without a CRS.

    Parameters
    ----------
    vertices : (n, 3) float64
        Source positions in the projected frame.
    surface_crs : dict
        ``Surface.crs``.
    projected_origin : (3,) float64
        The tileset origin in the projected frame (the back-map's target is
        relative to it).

    Returns
    -------
    (Georef, (n, 3) float64 F positions) or None
    """
    if not crs_mod.can_geolocate(surface_crs):
        return None
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
    lon0, lat0 = (float(a[0]) for a in crs_mod.to_lonlat(np.array([cx]), np.array([cy]), surface_crs))
    origin = _ecef(np.array([lon0]), np.array([lat0]), np.array([0.0]))[0]
    rotation = enu_rotation(lon0, lat0)
    f = to_frame(vertices, surface_crs, origin, rotation)
    # good enough once well under the frame grid's own rounding (grown on huge surfaces)
    span = float((f[:, :2].max(axis=0) - f[:, :2].min(axis=0)).max())
    tolerance = max(BACKMAP_TOLERANCE, 0.25 * span / (EXP_SPAN - 4))
    backmap = fit_backmap(f, vertices, tolerance, offset=projected_origin)
    return Georef(origin, rotation, np.array([lon0, lat0]), crs_mod._crs_source(surface_crs), backmap), f


def frame_grid(f: np.ndarray, grid: Grid) -> tuple[np.ndarray, Grid]:
    """Every vertex's integers on the F grid, and that grid.

    The grid's origin is F's own (so tile bounds are F coordinates) and its
    steps are the projected grid's, grown per axis only where the F extent
    would span more than the EXPONENTIAL filter's 2^23 steps: F's z also
    holds the earth's curvature drop (167 km at 1,460 km from the centre),
    so a continent-sized surface gets a coarser vertical step there while
    keeping its horizontal one. ``NORMAL`` is encoded under these steps.

    Parameters
    ----------
    f : (n, 3) float64
        Exact F positions.
    grid : Grid
        The projected grid.

    Returns
    -------
    (n, 3) int32, Grid
    """
    span = f.max(axis=0) - f.min(axis=0)
    room = EXP_SPAN - 4
    h = max(float(grid.step[0]), float(span[:2].max()) / room)
    v = max(float(grid.step[2]), float(span[2]) / room)
    fgrid = Grid(np.zeros(3), np.array([h, h, v]))
    # int32: at most 2^23 steps across, and 12 bytes a vertex the whole build holds;
    # rounded by blocks, so no float64 copy of the surface is made
    q = np.empty(f.shape, np.int32)
    for i in range(0, len(f), BLOCK):
        q[i : i + BLOCK] = np.rint(f[i : i + BLOCK] / fgrid.step)
    return q, fgrid


def georef_extras(geo: Georef, surface_crs: dict[str, Any], frame: tuple[Any, ...] | None) -> dict[str, Any]:
    """``asset.extras.isohypse.georef``: the frame, the map back and the vertical datum."""
    projection = f"EPSG:{int(surface_crs['epsg'])}" if surface_crs.get("epsg") else geo.source
    source = str(surface_crs.get("source") or projection)
    return {
        "frame": "earth-centred",
        "crsGeocentric": GEOCENTRIC,
        "sourceCrs": source,
        "projection": projection,
        "lonlat": [float(v) for v in geo.lonlat],
        "frameOrigin": [float(v) for v in geo.frame_origin],
        "frameStep": [] if frame is None else [float(s) for s in frame[1].step],
        "backMap": geo.backmap.to_json(),
        "verticalDatum": VERTICAL_DATUM,
        "geoid": None,
        "verticalOffsetBound": GEOID_BOUND,
    }
