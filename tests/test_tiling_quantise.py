"""The shared quantisation grid and per-tile storage."""

from __future__ import annotations

import numpy as np
import pytest

from isohypse.tiling import TilingOptions
from isohypse.tiling.quantise import UINT16_SPAN, Grid, decode_tile, make_grid, quantise_tile


def grid_and_points() -> tuple[Grid, np.ndarray]:
    rng = np.random.default_rng(0)
    v = np.column_stack([
        780000 + rng.uniform(0, 4000, 5000),
        3260000 + rng.uniform(0, 4000, 5000),
        rng.uniform(-60, 40, 5000),
    ])
    o = TilingOptions()
    return make_grid(v, o.horizontal_step, o.vertical_step), v


def test_default_steps_meet_the_tolerances() -> None:
    grid, v = grid_and_points()
    q = grid.quantise(v)
    d = grid.local(q) + grid.origin - v
    assert np.abs(d[:, 2]).max() <= 0.001
    assert np.hypot(d[:, 0], d[:, 1]).max() <= 0.05
    assert list(grid.origin) == [780000.0, 3260000.0, 0.0]


def test_seam_vertex_decodes_alike_in_tiles_with_different_local_origins() -> None:
    grid, v = grid_and_points()
    q = grid.quantise(v)
    west = np.flatnonzero(v[:, 0] < 780000 + 2100)
    east = np.flatnonzero(v[:, 0] > 780000 + 1900)
    shared = np.intersect1d(west, east)
    assert len(shared) > 10
    a, b = quantise_tile(q[west], grid), quantise_tile(q[east], grid)
    assert a.kind == b.kind == "u16"
    assert not np.allclose(a.translation, b.translation)
    da = decode_tile(a)[np.searchsorted(west, shared)]
    db = decode_tile(b)[np.searchsorted(east, shared)]
    assert np.abs(da - db).max() < 1e-9
    # As a GPU does it, in float32 from each tile's own transform: far below a step.
    fa = (a.translation.astype(np.float32) + a.scale.astype(np.float32) * (a.values.astype(np.float32) / np.float32(UINT16_SPAN)))
    fb = (b.translation.astype(np.float32) + b.scale.astype(np.float32) * (b.values.astype(np.float32) / np.float32(UINT16_SPAN)))
    gap = np.abs(fa[np.searchsorted(west, shared)] - fb[np.searchsorted(east, shared)]).max()
    assert gap < 0.002


def test_axes_mirror_and_positive_scale() -> None:
    grid, v = grid_and_points()
    q = grid.quantise(v[:100])
    t = quantise_tile(q, grid)
    assert (t.scale > 0).all()
    g = t.translation + t.scale * t.values.astype(np.float64) / UINT16_SPAN
    local = grid.local(q)
    # glTF (x, y, z) = tileset (X, Z, -Y)
    assert np.allclose(g[:, 0], local[:, 0]) and np.allclose(g[:, 1], local[:, 2]) and np.allclose(g[:, 2], -local[:, 1])
    assert np.allclose(t.h_scale * t.values[:, 1] / UINT16_SPAN + t.h_offset, local[:, 2], atol=1e-9)


def test_wide_tiles_use_exact_float_integers() -> None:
    grid, _ = grid_and_points()
    q = np.array([[0, 0, -30000], [200000, 5, 90000], [7, 150000, 3]], dtype=np.int64)
    t = quantise_tile(q, grid)
    assert t.kind == "exp" and t.values.dtype == np.float32
    assert (t.values.astype(np.int64) == np.array([[0, 0, 150000], [200000, 120000, 149995], [7, 30003, 0]])).all()
    assert np.abs(decode_tile(t) - grid.local(q)).max() < 1e-9
    with pytest.raises(ValueError):
        quantise_tile(np.array([[0, 0, 0], [1 << 24, 0, 0]]), grid)


def test_continent_sized_surfaces_get_a_coarser_grid_that_still_fits() -> None:
    rng = np.random.default_rng(2)
    v = np.column_stack([rng.uniform(0, 2.4e6, 1000), rng.uniform(0, 1.9e6, 1000), rng.uniform(-5000, 4800, 1000)])
    o = TilingOptions()
    grid = make_grid(v, o.horizontal_step, o.vertical_step)
    assert grid.step[0] > o.horizontal_step and grid.step[2] == o.vertical_step
    t = quantise_tile(grid.quantise(v), grid)
    assert t.kind == "exp"
    assert np.abs(decode_tile(t) - (v - grid.origin)).max() <= grid.step[0] / 2 + 1e-9


def test_quantise_all_is_rint_of_the_offset_over_the_step_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    v = np.c_[rng.uniform(780000, 790000, 5000), rng.uniform(3260000, 3270000, 5000), rng.uniform(-60, 40, 5000)]
    grid = make_grid(v, 0.05, 0.00195)
    v[:10] = grid.origin + (np.arange(10)[:, None] + 0.5) * grid.step  # exact ties
    q, decoded, source_local, vertical_dev, horizontal_max = grid.quantise_all(v)
    assert np.array_equal(q, np.rint((v - grid.origin) / grid.step).astype(np.int64))
    assert np.array_equal(grid.quantise(v), q)
    assert np.array_equal(decoded, grid.local(q))
    assert np.array_equal(source_local, v - grid.origin)
    assert np.array_equal(vertical_dev, np.abs(decoded[:, 2] - source_local[:, 2]))
    assert horizontal_max == float(np.hypot(*(decoded - source_local)[:, :2].T).max())
    # The build's pass (no integers kept) is the same kernel: the same positions to the bit.
    dec2, src2, vertical_max, h2 = grid.decode_all(v)
    assert np.array_equal(dec2, decoded) and np.array_equal(src2, source_local)
    assert vertical_max == float(vertical_dev.max()) and h2 == horizontal_max
