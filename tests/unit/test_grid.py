"""Unit: the cell-grid neighbour search equals the brute-force oracle."""

import numpy as np
import pytest

from sphcli.numerics.grid import build_sorted, grid_shape, neighbour_lists
from tests.naive import neighbours_brute_force


def grid_neighbours(x, radius, width, height):
    order, cell_start, (inv_cell, ncx, ncy) = build_sorted(x, radius, width, height)
    xs = x[order]
    nbr = np.zeros((len(x), len(x) + 1), np.int64)
    cnt = np.zeros(len(x), np.int64)
    overflow = neighbour_lists(xs, radius, inv_cell, ncx, ncy, cell_start, len(x) + 1, nbr, cnt)
    assert not overflow
    # back to original indices
    return [set(order[nbr[k, :cnt[k]]].tolist()) for k in np.argsort(order)], order, cell_start


CASES = {
    "random": lambda rng: rng.uniform(0, 50, (400, 2)),
    "outside_box": lambda rng: rng.uniform(-30, 80, (300, 2)),
    "coincident": lambda rng: np.repeat(rng.uniform(0, 50, (20, 2)), 10, axis=0),
    "cell_borders": lambda rng: np.stack(np.meshgrid(np.arange(0, 50, 3.0), np.arange(0, 50, 6.0)), -1).reshape(-1, 2),
    "one": lambda rng: np.array([[1.0, 2.0]]),
    "two_at_radius": lambda rng: np.array([[10.0, 10.0], [16.0, 10.0]]),
    "two_inside": lambda rng: np.array([[10.0, 10.0], [15.999, 10.0]]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_grid_equals_brute_force(case):
    rng = np.random.default_rng(7)
    x = CASES[case](rng).astype(np.float64)
    got, _, _ = grid_neighbours(x, 6.0, 50.0, 50.0)
    assert got == neighbours_brute_force(x, 6.0)


def test_counting_sort_is_stable_and_complete():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 50, (500, 2))
    order, cell_start, (inv_cell, ncx, ncy) = build_sorted(x, 6.0, 50.0, 50.0)
    assert sorted(order.tolist()) == list(range(500))
    assert cell_start[0] == 0 and cell_start[-1] == 500
    keys = (np.clip(np.floor(x[:, 1] * inv_cell), 0, ncy - 1) * ncx
            + np.clip(np.floor(x[:, 0] * inv_cell), 0, ncx - 1)).astype(int)
    sk = keys[order]
    assert np.all(np.diff(sk) >= 0)
    # stable: within a cell, original order is kept
    for c in np.unique(sk):
        idx = order[sk == c]
        assert np.all(np.diff(idx) > 0)


def test_tiny_radius_does_not_allocate_millions_of_cells():
    cell, ncx, ncy, reach = grid_shape(100.0, 100.0, 1e-6, 10)
    assert ncx * ncy <= 4096 + 2 * 64 + 1
    assert cell >= 1e-6
