"""Stock CesiumJS (npm ``cesium``, no ion token, no base layer, no globe) places a
built Galveston tileset on the earth: tiles are requested and drawn, and the
position picked on the drawn surface above a known source node is within 1 m of
its longitude and latitude (issue 11)."""

from __future__ import annotations

import json
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

from isohypse import readers
from isohypse.build import build
from isohypse.crs import to_lonlat
from isohypse.tiling import TilingOptions

from .conftest import REPO, real_sample

PAGE = """<!doctype html><html><head><meta charset="utf-8">
<script>window.CESIUM_BASE_URL = '/cesium/';</script>
<script src="/cesium/Cesium.js"></script>
<style>html, body, #c { margin: 0; width: 480px; height: 360px; overflow: hidden }</style>
</head><body><div id="c"></div><script>
Cesium.Ion.defaultAccessToken = '';
window.run = async (lon, lat, h) => {
  const w = new Cesium.CesiumWidget('c', { baseLayer: false, globe: false, skyBox: false, skyAtmosphere: false,
    requestRenderMode: false, useBrowserRecommendedResolution: true });
  const ts = await Cesium.Cesium3DTileset.fromUrl('/ts/tileset.json');
  let loaded = 0;
  ts.tileLoad.addEventListener(() => { loaded++; });
  // the node is compared with the full-resolution surface: refine down to the leaves
  ts.maximumScreenSpaceError = 0.01;
  w.scene.primitives.add(ts);
  // oblique, from the south-west: the ray to the node is not the plumb line through it;
  // close, so that a pixel (whose one depth the pick reads) spans a few decimetres
  const eye = Cesium.Cartesian3.fromDegrees(lon - 0.0008, lat - 0.0008, h + 120);
  w.camera.setView({ destination: eye, orientation: { heading: Cesium.Math.toRadians(40), pitch: Cesium.Math.toRadians(-45), roll: 0 } });
  const t0 = performance.now();
  let drawn = 0;
  while (performance.now() - t0 < 60000) {
    w.scene.render();
    drawn = Math.max(drawn, ts.statistics.numberOfCommands);
    if (ts.tilesLoaded && drawn > 0) break;
    await new Promise((r) => setTimeout(r, 50));
  }
  for (let i = 0; i < 3; i++) w.scene.render();
  const node = Cesium.Cartesian3.fromDegrees(lon, lat, h);
  const win = Cesium.SceneTransforms.worldToWindowCoordinates(w.scene, node);
  const p = w.scene.pickPosition(win);
  const c = p ? Cesium.Cartographic.fromCartesian(p) : null;
  return { loaded, drawn, tilesLoaded: ts.tilesLoaded, win: win ? [win.x, win.y] : null,
    gap: p ? Cesium.Cartesian3.distance(p, node) : null,
    picked: c ? [Cesium.Math.toDegrees(c.longitude), Cesium.Math.toDegrees(c.latitude), c.height] : null };
};
</script></body></html>"""


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args) -> None:  # noqa: A002 - stdlib signature
        pass


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cesium = REPO / "node_modules" / "cesium" / "Build" / "Cesium"
    if not cesium.is_dir():
        pytest.fail("npm package cesium is missing: run scripts/setup.sh")
    root = tmp_path_factory.mktemp("cesium-site")
    (root / "cesium").symlink_to(cesium)
    build(real_sample("galveston-bay-adcirc/fort.14"), root / "ts", options=TilingOptions(tile_triangles=4000))
    (root / "index.html").write_text(PAGE)
    return root


def test_cesium_draws_galveston_and_picks_a_node_within_1m(browser, site: Path) -> None:
    surface = readers.read(real_sample("galveston-bay-adcirc/fort.14"))
    v = surface.vertices
    # a land node near the middle of the grid, away from steep banks
    centre = 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))
    cand = np.flatnonzero(v[:, 2] > 1.0)
    k = cand[np.argmin(np.hypot(*(v[cand, :2] - centre).T))]
    lon, lat = (float(a[0]) for a in to_lonlat(v[[k], 0], v[[k], 1], surface.crs))
    server = ThreadingHTTPServer(("127.0.0.1", 0), partial(_Quiet, directory=str(site)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    page = browser.new_page(viewport={"width": 480, "height": 360})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(f"http://127.0.0.1:{server.server_address[1]}/index.html")
        res = page.evaluate("([lon, lat, h]) => window.run(lon, lat, h)", [lon, lat, float(v[k, 2])])
    finally:
        page.close()
        server.shutdown()
    assert not errors, errors
    assert res["loaded"] >= 3 and res["drawn"] >= 1 and res["tilesLoaded"], json.dumps(res)
    assert res["picked"] is not None, json.dumps(res)
    _, _, d = Geod(ellps="WGS84").inv(lon, lat, res["picked"][0], res["picked"][1])
    assert abs(d) <= 1.0, json.dumps({**res, "node": [lon, lat, float(v[k, 2])], "distance_m": d})
    # no geoid is applied: the picked point is the node itself, height included
    assert res["gap"] <= 1.0, json.dumps(res)
