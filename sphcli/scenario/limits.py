"""Semantic checks at the extremes: the representable range of each precision, and
obstacles that leave no room. The models' own magnitude checks use these (their specs'
`check_values`).

A value is accepted only if every quantity derived from it is finite where it is computed
(simulation.precision) and where it is stored (output.precision, for the fields written):
otherwise a run would write inf or NaN into its file, or fail with an overflow, instead of
running or stopping cleanly. The bounds are worst cases (ddr: a density of N, every
particle within the radius), so they only reject absurd values.
"""

from __future__ import annotations

import math
import sys

FLOAT_MAX = {"float32": 3.4028234663852886e38, "float64": sys.float_info.max}


def fmt(v: float) -> str:
    return f"{v:.3g}"


def obstacle_errors(sc) -> list[tuple[str, str]]:
    """An obstacle that covers the whole box leaves the liquid nowhere to be."""
    w, h = sc.domain.size
    out = []
    for i, o in enumerate(sc.obstacles):
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            covers = x0 <= 0 and y0 <= 0 and x1 >= w and y1 >= h
        else:
            cx, cy = o.center
            covers = all(math.hypot(px - cx, py - cy) <= o.radius
                         for px in (0.0, w) for py in (0.0, h))
        if covers:
            out.append((f"obstacles.{i}", f"expected an obstacle that leaves room in the "
                        f"domain [0, 0, {w:g}, {h:g}], but it covers all of it"))
    return out


def where(compute: str, storage: str, stored: bool) -> str:
    if stored and FLOAT_MAX[storage] < FLOAT_MAX[compute]:
        return f"output.precision = \"{storage}\""
    return f"simulation.precision = \"{compute}\""
