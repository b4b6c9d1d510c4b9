"""Free-surface measures of a particle liquid that do not depend on the model: the leading
edge of the connected bulk (a dam break's surge front) and the column height at a wall.

The bulk is a cluster of the "link graph": two particles are linked when their centres are
closer than `link` (default LINK_FACTOR x spacing = 1.5 dx, between the lattice's nearest
(dx) and next-nearest (sqrt(2) dx = 1.41 dx) neighbours and below 2 dx, so a liquid at rest
density is one cluster, a one-particle-thick tongue stays connected, and a drop that has
left the bulk by more than half a spacing is not). The bulk is the largest cluster (ties:
the one holding the lowest particle index), or, with anchor = "wall", the cluster of the
particle nearest the back wall. Connected components by union-find over the pairs of a cell
grid (sphcli/numerics/grid.py); serial and in a fixed order, so deterministic. docs/validation.md
("The dam-break measures") gives the definitions and why a percentile of x is not one.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sphcli.numerics.grid import build_sorted, cell_of

LINK_FACTOR = 1.5     # link length / particle spacing
WALL_BAND = 2.0       # column height: particles whose centre is within this many spacings
                      # of the wall (the first two lattice columns at rest: dx/2, 3dx/2)


@njit(cache=True)
def _find(parent, i):
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@njit(cache=True)
def _link_clusters(xs, r2, inv_cell, ncx, ncy, cell_start, parent):
    """Union-find of the pairs closer than sqrt(r2), sorted particles; the root of every
    cluster is its lowest sorted index (union keeps the smaller root), parent[i] = root."""
    n = xs.shape[0]
    for i in range(n):
        parent[i] = i
    for i in range(n):
        cx, cy = cell_of(xs[i, 0], xs[i, 1], inv_cell, ncx, ncy)
        for gy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                c = gy * ncx + gx
                for j in range(cell_start[c], cell_start[c + 1]):
                    if j <= i:
                        continue
                    dx = xs[j, 0] - xs[i, 0]
                    dy = xs[j, 1] - xs[i, 1]
                    if dx * dx + dy * dy < r2:
                        a = _find(parent, i)
                        b = _find(parent, j)
                        if a < b:
                            parent[b] = a
                        elif b < a:
                            parent[a] = b
    for i in range(n):
        parent[i] = _find(parent, i)


def cluster_labels(x: np.ndarray, link: float) -> np.ndarray:
    """Cluster label of each particle (in the input's order) of the graph linking centres
    closer than `link`; a label is the lowest input index of its cluster."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = x.shape[0]
    if n == 0:
        return np.zeros(0, np.int64)
    if not link > 0:
        raise ValueError(f"link length must be > 0, got {link}")
    finite = np.all(np.isfinite(x), axis=1)
    if not np.all(finite):
        raise ValueError("positions must be finite")
    xs = x - x.min(axis=0)
    w, h = (xs.max(axis=0) + link).tolist()
    order, cell_start, (inv_cell, ncx, ncy) = build_sorted(xs, link, w, h)
    parent = np.empty(n, np.int64)
    _link_clusters(np.ascontiguousarray(xs[order]), link * link, inv_cell, ncx, ncy,
                   cell_start, parent)
    # sorted root -> lowest input index of the cluster
    roots = parent
    lowest = np.full(n, n, np.int64)
    np.minimum.at(lowest, roots, order)
    labels = np.empty(n, np.int64)
    labels[order] = lowest[roots]
    return labels


def bulk_mask(x: np.ndarray, spacing: float, link_factor: float = LINK_FACTOR,
              anchor: str = "largest", x_wall: float | None = None) -> np.ndarray:
    """Which particles belong to the connected bulk (see the module docstring). anchor:
    "largest" (the most particles) or "wall" (the cluster of the particle nearest x_wall,
    default the smallest x). Non-finite positions (a diverged state) belong to no cluster."""
    x = np.asarray(x, dtype=np.float64)
    finite = np.all(np.isfinite(x), axis=1)
    if not np.all(finite):
        out = np.zeros(len(x), bool)
        if np.any(finite):
            out[finite] = bulk_mask(x[finite], spacing, link_factor, anchor, x_wall)
        return out
    labels = cluster_labels(x, link_factor * spacing)
    if labels.size == 0:
        return np.zeros(0, bool)
    if anchor == "largest":
        counts = np.bincount(labels, minlength=labels.size)
        bulk = int(np.argmax(counts))  # ties: the lowest label
    elif anchor == "wall":
        ref = float(np.min(x[:, 0])) if x_wall is None else float(x_wall)
        bulk = int(labels[int(np.argmin(np.abs(x[:, 0] - ref)))])
    else:
        raise ValueError(f"anchor must be 'largest' or 'wall', got {anchor!r}")
    return labels == bulk


def leading_edge(x: np.ndarray, spacing: float, link_factor: float = LINK_FACTOR,
                 anchor: str = "largest", x_wall: float | None = None) -> float:
    """The largest x among the particles of the connected bulk (a particle centre: the
    liquid's edge is about spacing / 2 further). Spray detached by more than the link
    length is not counted; a connected tongue, however thin, is."""
    m = bulk_mask(x, spacing, link_factor, anchor, x_wall)
    return float(np.max(x[m, 0])) if np.any(m) else float("nan")


def column_height(x: np.ndarray, spacing: float, x_wall: float, y_floor: float = 0.0,
                  band: float = WALL_BAND, link_factor: float = LINK_FACTOR,
                  anchor: str = "largest") -> float:
    """The highest centre (y - y_floor) of the connected bulk within `band` spacings of the
    wall at x_wall (either side: |x - x_wall| < band dx); 0 when no bulk particle is there."""
    m = bulk_mask(x, spacing, link_factor, anchor, x_wall)
    if not np.any(m):
        return float("nan")
    near = m & (np.abs(x[:, 0] - x_wall) < band * spacing)
    if not np.any(near):
        return 0.0
    return float(np.max(x[near, 1]) - y_floor)
