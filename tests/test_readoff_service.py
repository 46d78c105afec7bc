"""Read-off at full resolution on built tilesets: the honest error bound on a steep surface, and the measure route.

The steep surface is a 1.5:1 slope with ridges and hollows on an irregular
0.5 m grid (swissALTI3D spacing) away from the origin, so that the 6.9 cm
quantisation grid moves every vertex: the heights read differ from the
source's by up to 4.9 cm times the slope, and the bound must say so.
"""

from __future__ import annotations

import json
import shutil
import uuid
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from isohypse import crs as crs_mod
from isohypse.annotations.heights import sample_mesh
from isohypse.build import build
from isohypse.readoff import MeshSet, measure_line, measure_polygon
from isohypse.readoff.fullres import FullResolution, MeasureLimits
from isohypse.store import open_stores
from isohypse.surface import Surface
from isohypse.tiling import TilingOptions
from readoff_support import ORIGIN, UTM, grid_mesh, steep_surface
from service_support import run_with_client, test_settings


def plane_surface() -> Surface:
    pos, tri = grid_mesh(40, 200.0, lambda u, v: 0.2 * u - 0.1 * v + 30.0, ORIGIN)
    return Surface(vertices=pos, faces=tri, name="plane", crs=UTM).validate()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Surface, Path]]:
    root = tmp_path_factory.mktemp("readoff")
    out = {}
    for name, surface in (("steep", steep_surface()), ("plane", plane_surface())):
        build(surface, root / name, options=TilingOptions(tile_triangles=2000))
        out[name] = (surface, root / name)
    return out


def test_point_bound_holds_on_a_steep_surface_and_is_not_loose(built: dict[str, Any]) -> None:
    surface, folder = built["steep"]
    full = FullResolution(folder, MeasureLimits(vertices=4000))
    assert 0.045 < full.horizontal < 0.05, "the default grid moves vertices by up to 4.9 cm"
    rng = np.random.default_rng(0)
    lo, hi = surface.vertices[:, :2].min(axis=0) + 0.3, surface.vertices[:, :2].max(axis=0) - 0.3
    xy = rng.uniform(lo, hi, (4000, 2))
    got = full.measure("point", xy, 0.0)
    source = sample_mesh(surface.vertices, surface.faces, xy)
    ok = np.array([z is not None for z in got["z"]]) & np.isfinite(source)
    assert ok.mean() > 0.99
    z = np.array([got["z"][i] for i in np.flatnonzero(ok)])
    bound = np.array([got["bound"][i] for i in np.flatnonzero(ok)])
    diff = np.abs(z - source[ok])
    vertical = got["error"]["vertical"]
    # before: the stated error was the vertical error alone, and most points broke it
    assert vertical < 0.002 and np.mean(diff > vertical) > 0.5
    assert diff.max() > 0.03, "the steep surface shows the horizontal error"
    ratio = diff / bound
    print(f"steep: max |read - source| {diff.max() * 100:.2f} cm, stated before {vertical * 1000:.2f} mm "
          f"(broken at {np.mean(diff > vertical):.0%} of points); bound {bound.min() * 100:.2f}..{bound.max() * 100:.2f} cm, "
          f"largest share used {ratio.max():.3f}, median {np.median(ratio):.3f}")
    assert ratio.max() <= 1.0, f"bound broken by {ratio.max():.3f}"
    assert ratio.max() > 0.4, f"bound loose: at most {ratio.max():.3f} of it is ever used"


def test_measure_matches_the_leaves_and_keeps_within_its_bound(built: dict[str, Any]) -> None:
    surface, folder = built["plane"]
    full = FullResolution(folder)
    x0, y0 = ORIGIN
    ring = np.array([[x0 + 20.3, y0 + 10.7], [x0 + 170.1, y0 + 40.2], [x0 + 120.9, y0 + 180.4], [x0 + 35.5, y0 + 150.0]])
    m = full.measure("polygon", ring, 25.0)
    # the plane itself: fill-free, volume = area x (height at the centroid - level)
    src = measure_polygon(MeshSet([(surface.vertices, surface.faces)]), ring, 25.0)
    assert abs(m["area"] - src["area"]) < 1e-9 * src["area"]
    assert abs(m["above"] - src["above"]) <= m["volumeBound"]
    assert m["error"]["level"] >= 1 and m["error"]["bound"] < 0.02
    line = full.measure("line", ring[:3], 0.0)
    ref = measure_line(MeshSet([(surface.vertices, surface.faces)]), ring[:3])
    assert abs(line["horizontal"] - ref["horizontal"]) < 1e-9 * ref["horizontal"]
    assert abs(line["surface"] - ref["surface"]) < 1e-5 * ref["surface"]
    assert len(line["runs"]) == 1 and len(line["runs"][0]) > 40


def test_limits(built: dict[str, Any]) -> None:
    from isohypse.errors import LimitExceeded

    _, folder = built["plane"]
    small = FullResolution(folder, MeasureLimits(vertices=3, triangles=500))
    x0, y0 = ORIGIN
    with pytest.raises(LimitExceeded, match="at most 3 positions"):
        small.measure("line", np.array([[x0, y0]] * 4, dtype=np.float64), 0.0)
    with pytest.raises(LimitExceeded, match="full-resolution triangles"):
        small.measure("polygon", np.array([[x0, y0], [x0 + 200, y0], [x0 + 200, y0 + 200]]), 0.0)


def _install(settings: Any, folder: Path, visibility: str = "public") -> str:
    """A ready dataset whose tileset is a copy of ``folder``, made before the app (and its job worker) starts."""
    stores = open_stores(settings, run_migrations=True)
    try:
        return _install_into(stores, folder, visibility)
    finally:
        stores.close()


def _install_into(stores: Any, folder: Path, visibility: str) -> str:
    ds = uuid.uuid4().hex
    stores.datasets.create(ds, name="plane", filename="plane.asc", size_bytes=1, visibility=visibility)
    claimed = stores.datasets.claim_next()
    assert claimed is not None and claimed.id == ds
    target = stores.files.build_dir(ds)
    shutil.copytree(folder, target)
    stores.files.publish(ds, target)
    assert stores.datasets.mark_ready(ds, claimed.attempt, {"triangles": 1})
    return ds


def test_measure_route(built: dict[str, Any], tmp_path: Path) -> None:
    surface, folder = built["plane"]
    x0, y0 = ORIGIN
    ring_xy = np.array([[x0 + 20.0, y0 + 10.0], [x0 + 150.0, y0 + 30.0], [x0 + 90.0, y0 + 170.0]])
    lon, lat = crs_mod.to_lonlat(ring_xy[:, 0], ring_xy[:, 1], UTM)
    ring = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    ref = measure_polygon(MeshSet([(surface.vertices, surface.faces)]), ring_xy, 40.0)

    settings = test_settings(tmp_path)
    ds = _install(settings, folder)

    async def check(c: httpx.AsyncClient, app: Any) -> None:
        url = f"/api/datasets/{ds}/measure"
        poly = {"type": "Polygon", "coordinates": [[*ring, ring[0]]]}
        r = await c.get(url, params={"geometry": json.dumps(poly), "level": "40"})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["kind"] == "polygon" and body["frame"] == "wgs84" and body["level"] == 40.0
        assert abs(body["area"] - ref["area"]) < 1e-6 * ref["area"]  # through lon/lat and back
        assert abs(body["below"] - ref["below"]) <= body["volumeBound"] + 1e-6 * ref["below"]
        assert set(body["error"]) == {"level", "vertical", "horizontal", "slope", "bound"}
        # projected positions, a line: the profile
        line = {"type": "LineString", "coordinates": ring_xy.tolist()}
        r = await c.get(url, params={"geometry": json.dumps(line), "frame": "projected"})
        assert r.status_code == 200, r.text
        prof = r.json()["runs"][0]
        assert prof[0]["d"] == 0.0 and abs(prof[-1]["d"] - r.json()["horizontal"]) < 1e-9
        pt = {"type": "Point", "coordinates": ring[0]}
        r = await c.get(url, params={"geometry": json.dumps(pt)})
        z = r.json()["z"][0]
        assert abs(z - (0.2 * 20 - 0.1 * 10 + 30)) <= r.json()["bound"][0]
        # bad input: one line each, never a traceback
        for params, status in (({"geometry": "{"}, 422),
                               ({"geometry": json.dumps({"type": "Polygon", "coordinates": [[*ring, ring[0]], ring]})}, 422),
                               ({"geometry": json.dumps({"type": "LineString", "coordinates": [[0, 91], [0, 0]]})}, 422),
                               ({"geometry": json.dumps({"type": "LineString", "coordinates": [[1, 2]] * 2100})}, 413),
                               ({"geometry": json.dumps(poly), "frame": "mercator"}, 422),
                               ({"geometry": json.dumps(poly), "level": "nan"}, 422),
                               ({}, 422)):
            r = await c.get(url, params=params)
            assert r.status_code == status, (params, r.text)
            assert set(r.json()) == {"detail", "error"} and "\n" not in r.json()["detail"]

    run_with_client(settings, check)


def test_measure_route_keeps_private_datasets_private(built: dict[str, Any], tmp_path: Path) -> None:
    _, folder = built["plane"]
    pt = json.dumps({"type": "Point", "coordinates": [ORIGIN[0] + 5, ORIGIN[1] + 5]})

    settings = test_settings(tmp_path, public=False)
    private = _install(settings, folder, "private")

    async def check(c: httpx.AsyncClient, app: Any) -> None:
        r = await c.get(f"/api/datasets/{private}/measure", params={"geometry": pt, "frame": "projected"})
        assert r.status_code == 404 and r.json()["error"] == "NotFound"

    run_with_client(settings, check)
