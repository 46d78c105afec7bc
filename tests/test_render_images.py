"""What the server renderer draws, checked against geometry computed independently.

The icosahedron (heights -1.618..1.618, base interval 1) is convex, so the
elevation under every pixel can be found by intersecting the pixel's ray with
its 20 face planes, without the renderer. Red pixels must then lie on the
levels -1, 0 and +1 (tier 1, thick red), and pixels well between levels must
not be red.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from conftest import OUTPUT
from isohypse.errors import InvalidParameter
from isohypse.render.camera import CameraView, build_camera
from isohypse.render.renderer import TerrainRenderer, encode_png
from isohypse.render.service import RenderJob, RenderService
from isohypse.render.tileset import TileStore
from test_render_fixtures import build_tileset, hill, icosahedron_subdivided

GRAY_LUT = "l:classic,s," + ",".join(["b0b0b0"] * 20)
ONLY_TIER_1 = "2:0,a,a,141414,a;3:0,a,a,e01010,a;4:0,a,a,141414,a;5:0,a,a,808080,a"


@pytest.fixture(scope="module")
def ico(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tileset(icosahedron_subdivided(3), tmp_path_factory.mktemp("ico") / "tileset")


@pytest.fixture(scope="module")
def service() -> RenderService:
    svc = RenderService(workers=1)
    yield svc  # type: ignore[misc]
    svc.close()


def save_on_failure(name: str, img: npt.NDArray[np.uint8]) -> Path:
    OUTPUT.mkdir(parents=True, exist_ok=True)
    p = OUTPUT / f"render-{name}.png"
    p.write_bytes(encode_png(img))
    return p


def render(service: RenderService, folder: Path, state: str, w: int, h: int,
           background: tuple[int, int, int] | None = (255, 255, 255)) -> tuple[npt.NDArray[np.uint8], RenderJob]:
    from io import BytesIO

    from PIL import Image

    job = service.job(folder, w, h, state, background)
    png = service.render(job)
    return np.asarray(Image.open(BytesIO(png))), job


def is_red(img: npt.NDArray[np.uint8]) -> npt.NDArray[np.bool_]:
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 150) & (g < 110) & (b < 110) & (r - g > 80)


def icosahedron_planes() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Outward unit normals and offsets of the 20 faces (n . x = d)."""
    from test_render_fixtures import icosahedron

    s = icosahedron()
    a, b, c = (s.vertices[s.faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    d = np.einsum("ij,ij->i", n, a)
    flip = d < 0
    n[flip] *= -1
    d[flip] *= -1
    return n, d


def elevation_under_pixels(job: RenderJob) -> npt.NDArray[np.float64]:
    """Elevation of the first surface hit by each pixel's ray (NaN where none), (h, w)."""
    meta = job.tileset.meta
    lo, hi = np.asarray(meta["bounds"])
    v = job.view
    ex = float(job.params["exaggeration"])
    assert ex == 1.0
    cam = build_camera(
        CameraView(tuple(v["target"]), v["distance"], v["heading"], v["tilt"], v["projection"]),
        job.width, job.height, tuple(meta["origin"]), float(max(hi[0] - lo[0], hi[1] - lo[1])),
        (float(lo[2]), float(hi[2])), ex,
    )
    inv = np.linalg.inv(cam.projection @ cam.view)
    j, i = np.meshgrid(np.arange(job.width) + 0.5, np.arange(job.height) + 0.5)
    ndc_x, ndc_y = j / job.width * 2 - 1, 1 - i / job.height * 2
    pts = []
    for z in (-1.0, 1.0):
        clip = np.stack([ndc_x, ndc_y, np.full_like(ndc_x, z), np.ones_like(ndc_x)], axis=-1)
        world = clip @ inv.T
        pts.append(world[..., :3] / world[..., 3:4])
    origin = np.asarray(meta["origin"], float)
    o = pts[0] + origin  # world = tileset - origin (E = 1)
    d = pts[1] - pts[0]
    n, off = icosahedron_planes()
    nd = d @ n.T  # (h, w, 20)
    t = (off - o @ n.T) / np.where(nd == 0, 1e-30, nd)
    t_in = np.where(nd < 0, t, -np.inf).max(axis=2)
    t_out = np.where(nd > 0, t, np.inf).min(axis=2)
    hit = t_in <= t_out
    z = o[..., 2] + t_in * d[..., 2]
    return np.where(hit, z, np.nan)


def test_icosahedron_three_thick_red_lines_at_minus1_0_plus1(service: RenderService, ico: Path) -> None:
    state = f"v1;p:3;i:80;h:20;x:1;{GRAY_LUT};{ONLY_TIER_1}"
    img, job = render(service, ico, state, 320, 240)
    h = elevation_under_pixels(job)
    red = is_red(img)
    level = np.rint(h)
    off = np.abs(h - level)
    try:
        assert np.isfinite(h).mean() > 0.2, "the icosahedron should fill a good part of the frame"
        # every red pixel lies on a level line (quantisation and the line width allow some slack)
        assert red.sum() > 0
        assert np.nanmax(np.where(red, off, 0.0)) < 0.2, "a red pixel lies between levels"
        # rasterisation and this ray cast may disagree on a silhouette pixel: one pixel of slack
        on = np.isfinite(h)
        near = on.copy()
        near[1:] |= on[:-1]
        near[:-1] |= on[1:]
        near[:, 1:] |= on[:, :-1]
        near[:, :-1] |= on[:, 1:]
        assert not np.any(red & ~near), "red outside the surface"
        counts = {k: int((red & (level == k) & (off < 0.2)).sum()) for k in (-1, 0, 1)}
        assert all(c > 40 for c in counts.values()), counts
        # far from any level there is no red
        assert not np.any(red & (off > 0.25))
    except AssertionError:
        save_on_failure("icosahedron-lines", img)
        raise


def test_tier_off_removes_its_colour(service: RenderService, ico: Path) -> None:
    base = f"v1;p:3;i:55;h:20;x:1;{GRAY_LUT}"
    on, _ = render(service, ico, f"{base};{ONLY_TIER_1}", 200, 150)
    off, _ = render(service, ico, f"{base};1:0,a,a,e01010,a;{ONLY_TIER_1}", 200, 150)
    assert is_red(on).sum() > 100
    assert is_red(off).sum() == 0


def test_contours_only_draws_lines_over_the_background(service: RenderService, ico: Path) -> None:
    bg = (244, 242, 238)
    img, _ = render(service, ico, "v1;p:m;q:0", 240, 240, background=bg)
    flat = img.reshape(-1, 3).astype(int)
    background = np.all(flat == bg, axis=1)
    # only lines are drawn: mostly background, some line pixels, none of the gray-green tint
    assert 0.5 < background.mean() < 0.995
    line = ~background
    r, g, b = flat[line].T
    tint_like = (g > r + 20) & (g > b + 20)  # greens of the land tint
    assert tint_like.mean() < 0.02
    # with the surface opaque the same view has no background inside the outline
    opaque, _ = render(service, ico, "v1;p:m;q:1", 240, 240, background=bg)
    assert np.all(opaque.reshape(-1, 3).astype(int) == bg, axis=1).mean() < background.mean() - 0.2


def test_default_map_view_frames_the_whole_surface(tmp_path: Path, service: RenderService) -> None:
    folder = build_tileset(hill(65, size=1000.0), tmp_path / "hill")
    w, h = 300, 200
    img, job = render(service, folder, "", w, h, background=(255, 0, 255))
    covered = ~np.all(img.astype(int) == (255, 0, 255), axis=2)
    rows, cols = np.nonzero(covered)
    # square 1000 m surface, 10 % margin, 200 px high: 200 / 1.1 = 182 px square, centred
    side = h / 1.1
    assert abs((rows.max() - rows.min() + 1) - side) <= 2
    assert abs((cols.max() - cols.min() + 1) - side) <= 2
    assert abs((rows.min() + rows.max()) / 2 - (h - 1) / 2) <= 1.5
    assert abs((cols.min() + cols.max()) / 2 - (w - 1) / 2) <= 1.5
    assert covered[rows.min():rows.max() + 1, cols.min():cols.max() + 1].mean() > 0.999


def test_sea_level_moves_the_shore(tmp_path: Path, service: RenderService) -> None:
    folder = build_tileset(hill(65), tmp_path / "hill")

    def blue_share(state: str) -> float:
        img, _ = render(service, folder, state, 160, 160)
        r, g, b = (img[..., k].astype(int) for k in range(3))
        return float(((b > r + 30) & (b > g)).mean())

    low, high = blue_share("v1;s:-10;c:0"), blue_share("v1;s:30;c:0")
    assert high > low + 0.1, (low, high)


def test_every_level_of_detail_is_drawn_without_cracks(tmp_path: Path) -> None:
    """Zoomed in, finer tiles replace the root, and the surface stays closed across their seams."""
    folder = build_tileset(hill(257), tmp_path / "hill")
    store = TileStore()
    r = TerrainRenderer(store)
    svc = RenderService(workers=1)
    try:
        job_far = svc.job(folder, 200, 200, "v1;p:m", (255, 0, 255))
        job_near = svc.job(folder, 400, 400, "v1;p:m;d:30;c:1", (255, 0, 255))
        from isohypse.render.renderer import Scene

        far = r.render(Scene(job_far.tileset, job_far.view, job_far.params, 200, 200, (255, 0, 255)))
        levels_far = list(r.last.levels)
        near = r.render(Scene(job_near.tileset, job_near.view, job_near.params, 400, 400, (255, 0, 255)))
        levels_near = list(r.last.levels)
    finally:
        r.close()
        svc.close()
    assert max(levels_near) > min(levels_far), (levels_far, levels_near)
    # zoomed into the middle of the surface: not one background pixel may show through
    magenta = np.all(near.astype(int) == (255, 0, 255), axis=2)
    assert magenta.sum() == 0, f"{magenta.sum()} background pixels show through seams"
    assert not np.all(far.astype(int) == (255, 0, 255), axis=2).all()
    assert math.isfinite(float(near.mean()))


def test_a_scalar_field_replaces_elevation(tmp_path: Path, service: RenderService) -> None:
    """f:slope tints and contours the field: another picture, and lines follow the field."""
    folder = build_tileset(hill(65), tmp_path / "hill")
    elev, _ = render(service, folder, "v1;p:m", 160, 160)
    field, job = render(service, folder, "v1;p:m;f:slope,a", 160, 160)
    assert job.params["field"] == "slope"
    diff = np.abs(elev.astype(int) - field.astype(int)).max(axis=2)
    assert (diff > 40).mean() > 0.2
    # an unknown field is refused with the reason, not drawn as elevation
    with pytest.raises(InvalidParameter, match="no field 'slopes'"):
        service.job(folder, 10, 10, "v1;f:slopes,a")
