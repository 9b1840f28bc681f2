"""The organised connected components (clustering.grid_connected_components, smallest_members)
and region growing's segment neighbours against plain references: scipy's sparse-graph
components on every linked pixel pair, and a per-segment sort of the candidate pairs."""
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import toolkit.perception.region_growing as rg
from toolkit.perception.clustering import grid_connected_components, organized_features, smallest_members


@pytest.mark.parametrize("seed", range(4))
def test_smallest_members_are_the_components_minima(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    m = int(rng.integers(0, 2 * n))
    a, b = rng.integers(0, n, m), rng.integers(0, n, m)
    got = smallest_members(n, a, b)
    _, comp = connected_components(coo_matrix((np.ones(m), (a, b)), shape=(n, n)), directed=False)
    want = np.full(comp.max() + 1, n)
    np.minimum.at(want, comp, np.arange(n))
    np.testing.assert_array_equal(got, want[comp])


def reference_grid_components(valid, features, groups, connectivity):
    """Labels (H, W) of the valid pixels linked to their 4 or 8 neighbours when every group's
    squared feature distance is within its threshold, numbered by first pixel (row-major)."""
    h, w = valid.shape
    idx = np.arange(h * w).reshape(h, w)
    steps = [(0, 1), (1, 0)] + ([(1, 1), (1, -1)] if connectivity == 8 else [])
    a, b = [], []
    for dr, dc in steps:
        for r in range(h - dr):
            for c in range(max(0, -dc), min(w, w - dc)):
                p, q = (r, c), (r + dr, c + dc)
                if valid[p] and valid[q] and all(
                        ((features[ch][:, p[0], p[1]] - features[ch][:, q[0], q[1]]) ** 2).sum() <= t
                        for ch, t in groups):
                    a.append(idx[p]), b.append(idx[q])
    n = h * w
    _, comp = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
    comp = comp.reshape(h, w)
    out = np.full((h, w), -1)
    order = {}
    for p in zip(*np.nonzero(valid)):
        out[p] = order.setdefault(comp[p], len(order))
    return out, len(order)


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("seed", range(3))
def test_grid_connected_components_match_the_pixel_graph(seed, connectivity):
    rng = np.random.default_rng(seed)
    h, w = 17, 23
    # Few colour levels and a depth step: many small components, joined diagonally at places.
    cols = rng.integers(0, 3, (h, w, 3)).astype(np.uint8) * 20
    xx, yy = np.meshgrid(np.arange(w) * 0.01, np.arange(h) * 0.01)
    pts = np.dstack([xx, yy, np.where(rng.random((h, w)) < 0.2, 1.1, 1.0)])
    valid = rng.random((h, w)) > 0.1
    features = organized_features(pts.astype(np.float32), cols)
    groups = [(slice(3, 6), 10.0 ** 2), (slice(0, 3), 0.03 ** 2)]
    got, n = grid_connected_components(valid, features, groups, connectivity)
    want, n_want = reference_grid_components(valid, features, groups, connectivity)
    assert n == n_want and n > 20
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", range(3))
def test_segment_neighbors_nearest_segments_per_segment(seed):
    rng = np.random.default_rng(seed)
    n_seg, m, k = 30, 2000, 4
    src, dst = rng.integers(0, n_seg, m), rng.integers(0, n_seg, m)
    dist = rng.integers(0, 20, m) * 0.01  # ties on purpose
    got = rg._segment_neighbors(n_seg, src, dst, dist, k)
    want = []
    for s in range(n_seg):
        best = {}
        for d, t in zip(dist[(src == s) & (dst != s)], dst[(src == s) & (dst != s)]):
            best[t] = min(best.get(t, np.inf), d)
        # nearest first, equal distances by segment
        want += [(s, t, d) for t, d in sorted(best.items(), key=lambda kv: (kv[1], kv[0]))[:k]]
    np.testing.assert_array_equal(np.column_stack(got), np.array(want, dtype=float).reshape(-1, 3))
