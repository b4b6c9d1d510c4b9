"""End-state metrics computed from positions (used by tests, sweeps and summaries)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from sphcli.numerics.grid import build_sorted, cell_of


@njit(cache=True, parallel=True)
def _nearest(xs, inv_cell, ncx, ncy, cell_start, out):
    n = xs.shape[0]
    for i in prange(n):
        cx, cy = cell_of(xs[i, 0], xs[i, 1], inv_cell, ncx, ncy)
        best = np.inf
        for gy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                c = gy * ncx + gx
                for j in range(cell_start[c], cell_start[c + 1]):
                    if j != i:
                        dx = xs[j, 0] - xs[i, 0]
                        dy = xs[j, 1] - xs[i, 1]
                        d2 = dx * dx + dy * dy
                        if d2 < best:
                            best = d2
        out[i] = np.sqrt(best)


def nearest_neighbour_distances(x: np.ndarray, search_radius: float) -> np.ndarray:
    """Distance of each particle to its nearest other particle; inf where none lies within
    `search_radius` (the grid only looks that far)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    lo = x.min(axis=0)
    xs = x - lo
    w, h = (xs.max(axis=0) + search_radius).tolist()
    order, cell_start, (inv_cell, ncx, ncy) = build_sorted(xs, search_radius, w, h)
    out = np.empty(x.shape[0])
    _nearest(xs[order], inv_cell, ncx, ncy, cell_start, out)
    res = np.empty_like(out)
    res[order] = out
    return res


def mean_nearest_neighbour_distance(x: np.ndarray, search_radius: float) -> float:
    """Mean over particles that have a neighbour within the search radius."""
    d = nearest_neighbour_distances(x, search_radius)
    d = d[np.isfinite(d)]
    return float(d.mean()) if d.size else float("nan")


def height_percentile(x: np.ndarray, q: float = 98.0) -> float:
    return float(np.percentile(x[:, 1], q)) if x.shape[0] else float("nan")


@njit(cache=True, parallel=True)
def _count_within(xs, r2, inv_cell, ncx, ncy, cell_start, out):
    n = xs.shape[0]
    for i in prange(n):
        cx, cy = cell_of(xs[i, 0], xs[i, 1], inv_cell, ncx, ncy)
        m = 0
        for gy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                c = gy * ncx + gx
                for j in range(cell_start[c], cell_start[c + 1]):
                    dx = xs[j, 0] - xs[i, 0]
                    dy = xs[j, 1] - xs[i, 1]
                    if j != i and dx * dx + dy * dy < r2:
                        m += 1
        out[i] = m


def neighbour_counts(x: np.ndarray, radius: float) -> np.ndarray:
    """Number of other particles within `radius` of each particle."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    xs = x - x.min(axis=0)
    w, h = (xs.max(axis=0) + radius).tolist()
    order, cell_start, (inv_cell, ncx, ncy) = build_sorted(xs, radius, w, h)
    out = np.empty(x.shape[0], np.int64)
    _count_within(xs[order], radius * radius, inv_cell, ncx, ncy, cell_start, out)
    res = np.empty_like(out)
    res[order] = out
    return res
