"""The free-surface measures of sphcli/numerics/fronts.py on constructed particle sets with
a known answer, against a brute-force O(N^2) cluster oracle."""

import numpy as np
import pytest

from sphcli.numerics.fronts import bulk_mask, cluster_labels, column_height, leading_edge

DX = 0.1


def block(x0, y0, nx, ny, dx=DX):
    gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * dx, y0 + (np.arange(ny) + 0.5) * dx)
    return np.stack([gx.ravel(), gy.ravel()], 1)


def naive_labels(x, link):
    """Flood fill over all pairs; label = lowest index of the cluster."""
    n = len(x)
    d = np.hypot(*(x[:, None, :] - x[None, :, :]).transpose(2, 0, 1))
    adj = d < link
    labels = np.full(n, -1)
    for i in range(n):
        if labels[i] >= 0:
            continue
        stack, labels[i] = [i], i
        while stack:
            k = stack.pop()
            for j in np.nonzero(adj[k] & (labels < 0))[0]:
                labels[j] = i
                stack.append(j)
    return labels


def test_leading_edge_follows_a_thin_tongue_and_ignores_a_droplet_ahead():
    """A 10 x 20 block (faces at x = 1.0) with a one-particle-thick tongue along the floor
    to x = 1.55 and a three-particle droplet detached 0.3 ahead of the tongue: the leading
    edge is the tongue's tip; a 99th percentile of x is neither."""
    bulk = block(0.0, 0.0, 10, 20)
    tongue = np.stack([1.05 + DX * np.arange(6), np.full(6, 0.05)], 1)  # tip x = 1.55
    drop = np.array([[1.85, 0.05], [1.95, 0.05], [1.9, 0.12]])
    x = np.concatenate([bulk, tongue, drop])
    assert leading_edge(x, DX) == pytest.approx(1.55)
    assert abs(np.percentile(x[:, 0], 99) - 1.55) > DX  # the percentile is neither
    assert x[:, 0].max() == pytest.approx(1.95)  # the plain maximum takes the spray
    # a gap just above the link length (1.5 dx) detaches the tongue's tip, one below keeps it
    far = x.copy()
    far[len(bulk) + 5, 0] = 1.45 + 1.51 * DX
    assert leading_edge(far, DX) == pytest.approx(1.45)
    near = x.copy()
    near[len(bulk) + 5, 0] = 1.45 + 1.49 * DX
    assert leading_edge(near, DX) == pytest.approx(1.45 + 1.49 * DX)


def test_the_bulk_is_the_largest_cluster_or_the_one_at_the_wall():
    """A small blob at the wall and a large pool away from it: 'largest' takes the pool,
    'wall' the blob."""
    blob = block(0.0, 0.0, 2, 2)
    pool = block(1.0, 0.0, 10, 3)
    x = np.concatenate([blob, pool])
    assert leading_edge(x, DX) == pytest.approx(1.95)
    assert leading_edge(x, DX, anchor="wall", x_wall=0.0) == pytest.approx(0.15)
    with pytest.raises(ValueError, match="anchor"):
        bulk_mask(x, DX, anchor="middle")


def test_column_height_is_the_top_of_the_bulk_next_to_the_wall():
    """A collapsing column: 10 wide, 5 rows next to the wall (top centre y = 0.45), a
    taller step further out (not in the band), and a drop above the wall (not connected)."""
    low = block(0.0, 0.0, 2, 5)                 # x centres 0.05, 0.15: within 2 dx
    step = block(0.2, 0.0, 8, 12)               # x >= 0.25: outside the band
    drop = np.array([[0.05, 1.5]])
    x = np.concatenate([low, step, drop])
    assert column_height(x, DX, x_wall=0.0) == pytest.approx(0.45)
    assert column_height(x, DX, x_wall=0.0, y_floor=0.05) == pytest.approx(0.40)
    assert column_height(x, DX, x_wall=0.0, band=3.0) == pytest.approx(1.15)
    # nothing of the bulk at the wall: height 0
    assert column_height(step, DX, x_wall=0.0) == 0.0


def test_cluster_labels_match_a_brute_force_oracle_on_random_points():
    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 2.0, size=(400, 2))
    for link in (0.05, 0.08, 0.12):
        np.testing.assert_array_equal(cluster_labels(x, link), naive_labels(x, link))


def test_labels_do_not_depend_on_the_particles_order_beyond_their_names():
    """Permuting the input permutes the clusters (same partition), deterministic."""
    rng = np.random.default_rng(5)
    x = rng.uniform(0.0, 1.0, size=(300, 2))
    perm = rng.permutation(len(x))
    a = cluster_labels(x, 0.07)
    b = cluster_labels(x[perm], 0.07)
    # same partition: particles together in one are together in the other
    same_a = a[:, None] == a[None, :]
    same_b = b[:, None] == b[None, :]
    np.testing.assert_array_equal(same_a[np.ix_(perm, perm)], same_b)
    np.testing.assert_array_equal(cluster_labels(x, 0.07), a)


def test_degenerate_inputs():
    assert np.isnan(leading_edge(np.zeros((0, 2)), DX))
    assert leading_edge(np.array([[0.3, 0.2]]), DX) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="finite"):
        cluster_labels(np.array([[0.0, np.nan], [1.0, 1.0]]), 0.1)
    # a diverged state: the non-finite particles belong to no cluster, the rest is measured
    x = np.concatenate([block(0.0, 0.0, 3, 3), [[np.inf, 0.0], [np.nan, np.nan]]])
    assert leading_edge(x, DX) == pytest.approx(0.25)
    assert column_height(x, DX, x_wall=0.0) == pytest.approx(0.25)
    assert np.isnan(leading_edge(np.full((2, 2), np.nan), DX))
