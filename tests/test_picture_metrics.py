"""The picture metrics on synthetic images whose answers are known, good ones and bad ones."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

import picture_metrics as pm

F64 = npt.NDArray[np.float64]
RED = (224, 16, 16)
PAPER = (244, 242, 238)


def coverage_of_line(shape: tuple[int, int], p0: tuple[float, float], p1: tuple[float, float], width: float,
                     ss: int = 4) -> F64:
    """Anti-aliased coverage (supersampled ``ss`` x ``ss``) of a segment of ``width`` px, (h, w)."""
    h, w = shape
    y, x = np.mgrid[0 : h * ss, 0 : w * ss]
    x, y = (x + 0.5) / ss, (y + 0.5) / ss
    a, b = np.asarray(p0), np.asarray(p1)
    t = (b - a) / np.linalg.norm(b - a)
    rx, ry = x - a[0], y - a[1]
    along = rx * t[0] + ry * t[1]
    across = np.abs(-rx * t[1] + ry * t[0])
    inside = (across < width / 2) & (along >= 0) & (along <= np.linalg.norm(b - a))
    return inside.reshape(h, ss, w, ss).mean(axis=(1, 3))


def hard_line(shape: tuple[int, int], p0: tuple[float, float], p1: tuple[float, float], width: float) -> F64:
    """Pixels whose centre lies within ``width / 2`` of the segment: 0/1, (h, w)."""
    return coverage_of_line(shape, p0, p1, width, ss=1)


def paint(strength: F64, colour: tuple[int, int, int] = RED,
          ground: tuple[int, int, int] | npt.NDArray[np.uint8] = PAPER) -> npt.NDArray[np.uint8]:
    """``(1 - a) * ground + a * colour``, rounded: what the shader's mix leaves, (h, w, 3)."""
    g = np.broadcast_to(np.asarray(ground, dtype=np.float64), strength.shape + (3,))
    img = (1 - strength[..., None]) * g + strength[..., None] * np.asarray(colour, dtype=np.float64)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def circle(cx: float, cy: float, r: float, n: int = 720) -> F64:
    t = np.linspace(0, 2 * math.pi, n + 1)
    return np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1)


def ring(shape: tuple[int, int], cx: float, cy: float, r: float, width: float, ss: int = 4) -> F64:
    h, w = shape
    y, x = np.mgrid[0 : h * ss, 0 : w * ss]
    d = np.hypot((x + 0.5) / ss - cx, (y + 0.5) / ss - cy)
    return (np.abs(d - r) <= width / 2).reshape(h, ss, w, ss).mean(axis=(1, 3))


# ------------------------------------------------------------------ ink


def test_ink_strength_unmixes_a_line_from_varying_tints() -> None:
    rng = np.random.default_rng(1)
    ground = rng.integers(60, 230, size=(40, 40, 3)).astype(np.uint8)
    ground[..., 0] = np.minimum(ground[..., 0], 150)  # keep the ground away from red
    a = np.zeros((40, 40))
    a[10:20, 5:35] = 0.6
    img = paint(a, RED, ground)
    s = pm.ink_strength(img, "#e01010", background=ground)
    assert np.abs(s[10:20, 5:35] - 0.6).max() < 0.03
    assert s[25:, :].max() < 0.03
    # without the ground only the colour distance is left: a 60 % line over tints is weaker
    s2 = pm.ink_strength(img, RED)
    assert s2[12, 10] < 0.9


def test_ink_strength_ignores_transparent_pixels() -> None:
    img = np.zeros((4, 4, 4), dtype=np.uint8)
    img[..., :3] = RED
    img[:2, :, 3] = 255
    s = pm.ink_strength(img, RED)
    assert np.all(s[:2] == 1) and np.all(s[2:] == 0)


# ------------------------------------------------------------------ camera and contours


def test_pixel_mapping_of_an_orthographic_top_view() -> None:
    from isohypse.render.camera import orthographic

    # world x in [-50, 50] -> 0..200 px, y in [-25, 25] -> 100..0 px (y down)
    m = orthographic(-50, 50, 25, -25, 0, 100)
    view = np.eye(4)
    view[2, 3] = -50  # camera at z = 50 looking down
    project = pm.pixel_mapping(m @ view, 200, 100)
    p = project(np.array([[-50.0, 25.0, 0.0], [50.0, -25.0, 0.0], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(p[:, :2], [[0, 0], [200, 100], [100, 50]], atol=1e-9)
    assert np.allclose(p[:, 2], 0.5)


def test_exact_contours_of_a_plane_and_a_cone() -> None:
    n = 21
    x, y = np.meshgrid(np.linspace(0, 10, n), np.linspace(0, 10, n))
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    plane = np.column_stack([x.ravel(), y.ravel(), x.ravel() * 2.0])
    lines = pm.exact_contours(plane, faces, [5.0, 13.0])
    for level, ls in lines.items():
        pts = np.concatenate(ls)
        assert np.allclose(pts[:, 0], level / 2.0) and np.allclose(pts[:, 2], level)
        assert pts[:, 1].min() == pytest.approx(0) and pts[:, 1].max() == pytest.approx(10)
    cone = np.column_stack([x.ravel(), y.ravel(), -np.hypot(x.ravel() - 5, y.ravel() - 5)])
    ls = pm.exact_contours(cone, faces, [-3.0])[-3.0]
    r = np.hypot(np.concatenate(ls)[:, 0] - 5, np.concatenate(ls)[:, 1] - 5)
    assert np.abs(r - 3).max() < 0.1  # chords of a circle on a 0.5 grid
    # a field: lines of the field, z of the surface
    f = pm.exact_contours(plane, faces, [3.0], values=y.ravel())[3.0]
    pts = np.concatenate(f)
    assert np.allclose(pts[:, 1], 3.0) and np.allclose(pts[:, 2], pts[:, 0] * 2.0)


def test_tier_levels() -> None:
    np.testing.assert_allclose(pm.tier_levels(10, 5, -12, 31), [-5, 5, 15, 25])
    np.testing.assert_allclose(pm.tier_levels(10, 0, 0, 20, sea_level=2), [2, 12])


def test_walk_drops_what_is_outside_or_hidden() -> None:
    line = np.array([[-50.0, 50.0, 0.2], [150.0, 50.0, 0.2]])
    w = pm.walk([line], (100, 100), step=1.0, margin=2.0)
    assert len(w.points) == 1 and w.length == pytest.approx(96, abs=1)
    hidden = pm.walk([line], (100, 100), visible=lambda p: p[:, 0] < 30)
    assert hidden.length == pytest.approx(27, abs=1)
    behind = pm.walk([np.array([[10.0, 10, 0.5], [np.nan, np.nan, np.nan], [20, 10, 0.5], [40, 10, 0.5]])], (100, 100))
    assert len(behind.points) == 1 and behind.length == pytest.approx(20)


def test_depth_visibility_hides_points_behind_the_surface() -> None:
    depth = np.ones((10, 10), dtype=np.float32)
    depth[:, :5] = 0.5
    vis = pm.depth_visibility(depth, 1.0, 100.0, orthographic=True, rel_tol=0.0, abs_tol=0.5)
    pts = np.array([[2.5, 5, 0.5], [2.5, 5, 0.6], [8.5, 5, 0.2]])
    assert vis(pts).tolist() == [True, False, False]


# ------------------------------------------------------------------ (a) widths


@pytest.mark.parametrize("width", [1.0, 2.0, 3.0, 5.0])
@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0, 80.0])
def test_line_width_of_straight_lines(width: float, angle: float) -> None:
    t = math.radians(angle)
    c, d = np.array([100.1, 100.3]), 80 * np.array([math.cos(t), math.sin(t)])
    m = hard_line((200, 200), tuple(c - d), tuple(c + d), width) > 0.5
    got = pm.line_width(m)
    # a digital line of width w is w +- a third of a pixel wide, whatever its direction
    assert abs(got - max(width, 1.0)) < 0.45, (width, angle, got)


def test_line_width_tells_a_thick_tier_from_a_thin_one() -> None:
    thin = np.zeros((200, 200))
    thick = np.zeros((200, 200))
    for k in range(4):
        thin = np.maximum(thin, ring((200, 200), 100, 100, 20 + 20 * k, 1.2))
        thick = np.maximum(thick, ring((200, 200), 100, 100, 30 + 20 * k, 3.0))
    w_thin, w_thick = pm.line_width(thin > 0.5), pm.line_width(thick > 0.5)
    assert 0.8 < w_thin < 1.6 and 2.5 < w_thick < 3.5
    assert w_thick / w_thin > 2


def test_line_width_across_reads_anti_aliased_lines() -> None:
    shape = (160, 160)
    for width in (1.3, 2.5, 4.0):
        s = ring(shape, 80, 80, 50, width)
        w = pm.walk([circle(80, 80, 50)], shape)
        assert pm.line_width_across(s, w) == pytest.approx(width, abs=0.15)


def test_line_width_across_skips_blobs_and_gaps() -> None:
    shape = (160, 160)
    s = ring(shape, 80, 80, 50, 2.0)
    s[:80] = 0.0  # half the circle has no ink
    s[100:, :40] = 1.0  # a fill over part of the other half
    w = pm.walk([circle(80, 80, 50)], shape)
    assert pm.line_width_across(s, w) == pytest.approx(2.0, abs=0.2)
    assert math.isnan(pm.line_width_across(np.zeros(shape), w))


# ------------------------------------------------------------------ (b) abrupt ends


def test_a_whole_line_has_no_abrupt_ends() -> None:
    shape = (200, 200)
    s = ring(shape, 100, 100, 70, 2.0)
    w = pm.walk([circle(100, 100, 70)], shape)
    r = pm.abrupt_ends(s, w)
    assert r.count == 0 and r.per_1000 == 0 and r.coverage > 0.99
    assert r.length == pytest.approx(2 * math.pi * 70, rel=0.02)


def test_a_drawn_line_a_pixel_off_the_exact_one_is_still_whole() -> None:
    shape = (200, 200)
    s = ring(shape, 100.8, 100, 70, 1.5)
    r = pm.abrupt_ends(s, pm.walk([circle(100, 100, 70)], shape))
    assert r.count == 0


def test_dashes_are_counted_two_ends_each() -> None:
    shape = (200, 200)
    s = ring(shape, 100, 100, 70, 2.0)
    yy, xx = np.mgrid[0:200, 0:200]
    ang = np.degrees(np.arctan2(yy + 0.5 - 100, xx + 0.5 - 100)) % 360
    gaps = (ang % 30) < 6  # 12 gaps of about 7 px
    dashed = np.where(gaps, 0.0, s)
    r = pm.abrupt_ends(dashed, pm.walk([circle(100, 100, 70)], shape))
    assert r.count == 24
    assert r.per_1000 == pytest.approx(24 / (2 * math.pi * 70) * 1000, rel=0.05)
    assert 0.7 < r.coverage < 0.9


def test_a_gradual_fade_is_not_abrupt_but_a_cut_is() -> None:
    shape = (60, 300)
    line = np.array([[0.0, 30.0], [300.0, 30.0]])
    w = pm.walk([line], shape)
    s = hard_line(shape, (0, 30), (300, 30), 2.0)
    x = np.arange(300) + 0.5
    fade = np.clip((200 - x) / 60, 0, 1)  # full until x = 140, gone at x = 200
    r = pm.abrupt_ends(s * fade[None, :], w)
    assert r.count == 0
    cut = np.where(x < 170, 1.0, 0.0)
    r = pm.abrupt_ends(s * cut[None, :], w)
    assert r.count == 1
    steep = np.clip((172 - x) / 2, 0, 1)  # gone within 2 px: still a cut
    assert pm.abrupt_ends(s * steep[None, :], w).count == 1


# ------------------------------------------------------------------ (c) strays


def test_strays_on_a_plane() -> None:
    shape = (100, 100)
    lines = [np.array([[x, -5.0], [x, 105.0]]) for x in (20.5, 50.5, 80.5)]
    ink = np.zeros(shape, dtype=bool)
    for x in (20, 50, 80):
        ink[:, x - 1 : x + 2] = True
    clean = pm.stray_pixels(ink, lines, distance=3.0)
    assert clean.count == 0 and clean.ink == 900
    bad = ink.copy()
    bad[40:42, 33:35] = True  # a speck between two lines
    bad[70, 60:66] = True  # a dash along a diagonal would look like this
    s = pm.stray_pixels(bad, lines, distance=3.0)
    assert s.count == 4 + 6
    assert s.mask[40, 33] and not s.mask[0, 50]
    # with no contour at all every line pixel is a stray
    assert pm.stray_pixels(ink, [], distance=3.0).count == 900


# ------------------------------------------------------------------ (d) blobs


def test_blob_fraction_of_lines_and_of_a_fill() -> None:
    shape = (200, 200)
    lines = np.zeros(shape, dtype=bool)
    for k in range(5):
        lines |= ring(shape, 100, 100, 15 + 15 * k, 3.0) > 0.5
    assert pm.blob_fraction(lines, half_width=1.5) == 0.0
    blob = lines.copy()
    yy, xx = np.mgrid[0:200, 0:200]
    blob |= np.hypot(xx - 150, yy - 150) < 25  # lines merged into a filled patch
    f = pm.blob_fraction(blob, half_width=1.5)
    assert f > 0.2
    # a thinner allowance calls the 3 px lines themselves too fat
    assert pm.blob_fraction(lines, half_width=0.4) > 0.2
    assert pm.blob_fraction(np.zeros(shape, dtype=bool), 1.0) == 0.0


# ------------------------------------------------------------------ (e) seams


def test_seam_jump_finds_a_step_and_not_a_gradient() -> None:
    h, w = 80, 120
    x = np.arange(w)[None, :] + np.zeros((h, 1))
    smooth = np.clip(40 + x * 1.2, 0, 255)  # 1.2 per pixel everywhere
    img = np.repeat(smooth[..., None], 3, axis=2).astype(np.uint8)
    seam = pm.seam_jump(img, (60.0, 5.0), (60.0, 75.0))
    assert seam.ratio == pytest.approx(1.0, abs=0.35)
    stepped = smooth.copy()
    stepped[:, 60:] += 12  # the shading jumps between pixel columns 59 and 60
    img2 = np.repeat(np.clip(stepped, 0, 255)[..., None], 3, axis=2).astype(np.uint8)
    s2 = pm.seam_jump(img2, (60.0, 5.0), (60.0, 75.0))
    assert s2.mean > 10 and s2.ratio > 4
    assert s2.control_max < 4
    # an oblique seam
    yy, xx = np.mgrid[0:h, 0:w]
    diag = 100 + 20.0 * (xx - yy > 20)
    s3 = pm.seam_jump(diag, (30.0, 10.0), (80.0, 60.0))
    assert s3.mean > 5 and s3.ratio > 4
    # left out where not valid: the seam's lower half is off the surface
    valid = np.ones((h, w), dtype=bool)
    valid[40:] = False
    assert pm.seam_jump(img2, (60.0, 5.0), (60.0, 75.0), valid=valid).mean > 10
