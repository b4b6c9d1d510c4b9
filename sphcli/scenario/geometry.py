"""Model-independent geometry of a scene: square lattices in a region, obstacle masks and
depths."""

from __future__ import annotations

import math

import numpy as np

_LATTICE_CAP = 2**53  # columns or rows beyond this are only "too many" (and may be inf)


def lattice_shape(region: list[float], spacing: float) -> tuple[int, int]:
    """Columns and rows of a square lattice of `spacing` that fits in `region` (each
    capped at 2^53: a huge region over a tiny spacing overflows to inf)."""
    x0, y0, x1, y1 = region
    with np.errstate(over="ignore"):
        fx = min(float(np.float64(x1 - x0) / spacing) + 1e-9, _LATTICE_CAP)
        fy = min(float(np.float64(y1 - y0) / spacing) + 1e-9, _LATTICE_CAP)
    return max(int(math.floor(fx)), 0), max(int(math.floor(fy)), 0)


def inside_obstacles(sc, x: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Mask of points inside any obstacle of `sc` grown by `margin`."""
    mask = np.zeros(len(x), bool)
    for o in sc.obstacles:
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            mask |= ((x[:, 0] > x0 - margin) & (x[:, 0] < x1 + margin)
                     & (x[:, 1] > y0 - margin) & (x[:, 1] < y1 + margin))
        else:
            mask |= np.hypot(x[:, 0] - o.center[0], x[:, 1] - o.center[1]) < o.radius + margin
    return mask


def obstacle_depth(sc, x: np.ndarray) -> np.ndarray:
    """Depth of each point inside an obstacle (distance to its surface), 0 outside."""
    depth = np.zeros(len(x))
    for o in sc.obstacles:
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            d = np.minimum.reduce([x[:, 0] - x0, x1 - x[:, 0], x[:, 1] - y0, y1 - x[:, 1]])
        else:
            d = o.radius - np.hypot(x[:, 0] - o.center[0], x[:, 1] - o.center[1])
        depth = np.maximum(depth, d)
    return depth


def box_depth(sc, x: np.ndarray, sides) -> np.ndarray:
    """How deep each point is past the given sides of the box (0 inside), or inside an
    obstacle."""
    w, h = sc.domain.size
    depth = np.zeros(len(x))
    if "left" in sides:
        depth = np.maximum(depth, -x[:, 0])
    if "right" in sides:
        depth = np.maximum(depth, x[:, 0] - w)
    if "bottom" in sides:
        depth = np.maximum(depth, -x[:, 1])
    if "top" in sides:
        depth = np.maximum(depth, x[:, 1] - h)
    return np.maximum(depth, obstacle_depth(sc, x))
