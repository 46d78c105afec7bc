"""Quadtree partition: Morton codes, nodes as ranges, centroid assignment."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from isohypse.tiling.partition import choose_depth, fine_cells, morton, partition, unmorton


def test_morton_round_trip() -> None:
    rng = np.random.default_rng(1)
    ix = rng.integers(0, 1 << 14, 1000)
    iy = rng.integers(0, 1 << 14, 1000)
    code = morton(ix, iy)
    bx, by = unmorton(code)
    assert (bx == ix).all() and (by == iy).all()
    # A parent's code is the child's shifted by two bits.
    px, py = unmorton(code >> 2)
    assert (px == ix >> 1).all() and (py == iy >> 1).all()


def mesh(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 1000, (n, 2))
    v = np.column_stack([xy, rng.normal(0, 1, n)])
    return v, Delaunay(xy).simplices.astype(np.int64)


def test_nodes_are_ranges_and_faces_sit_in_their_cells() -> None:
    v, f = mesh(4000)
    p = partition(v, f, 500)
    assert p.depth >= 2
    assert sorted(map(tuple, np.sort(p.faces, axis=1))) == sorted(map(tuple, np.sort(f, axis=1)))
    cen = v[p.faces].mean(axis=1)
    for level in range(p.depth + 1):
        codes, start, end = p.nodes(level)
        assert start[0] == 0 and end[-1] == len(p.faces) and (start[1:] == end[:-1]).all()
        for c, s, e in zip(codes, start, end, strict=True):
            x0, y0, size = p.cell_box(level, int(c))
            cc = cen[s:e]
            assert (cc[:, 0] >= x0 - 1e-9).all() and (cc[:, 0] <= x0 + size + 1e-9).all()
            assert (cc[:, 1] >= y0 - 1e-9).all() and (cc[:, 1] <= y0 + size + 1e-9).all()
        if level > 0:
            pc, ps, pe = p.nodes(level - 1)
            # Every parent range is exactly the union of its children's.
            for c, s, e in zip(pc, ps, pe, strict=True):
                kids = (codes >> 2) == c
                assert start[kids].min() == s and end[kids].max() == e


def test_vertex_ranges_hold_each_vertex_once() -> None:
    v, f = mesh(3000, seed=2)
    p = partition(v, f, 400)
    for level in range(p.depth + 1):
        codes, _, _ = p.nodes(level)
        vs, ve = p.vertex_ranges(level, codes)
        assert (ve - vs).sum() == len(v)
        got = np.concatenate([p.vertex_order[a:b] for a, b in zip(vs, ve, strict=True)])
        assert sorted(got.tolist()) == list(range(len(v)))


def test_depth_bounds_root_and_fullest_leaf() -> None:
    rng = np.random.default_rng(4)
    uniform = rng.uniform(0, 1, (100_000, 2))
    assert choose_depth(*fine_cells(uniform, 0.0, 0.0, 1.0), 10_000) == 2  # 100k / 4^2 <= 10k
    # A dense cluster forces deeper leaves than the average alone would.
    cluster = np.vstack([uniform[:20_000], rng.uniform(0, 0.01, (80_000, 2))])
    d = choose_depth(*fine_cells(cluster, 0.0, 0.0, 1.0), 10_000)
    k = 1 << d
    cells = np.bincount((cluster[:, 0] * k).astype(int) * k + (cluster[:, 1] * k).astype(int))
    assert d > 2 and cells.max() <= 20_000


def test_counting_order_is_the_stable_argsort() -> None:
    from isohypse.tiling.partition import _stable_order

    rng = np.random.default_rng(3)
    for top in (1, 7, 4096, 1 << 17, 1 << 20):  # the last one past the counting sort
        keys = rng.integers(0, top, 200000).astype(np.int32)
        order = _stable_order(keys, top)
        assert np.array_equal(order, np.argsort(keys, kind="stable"))
