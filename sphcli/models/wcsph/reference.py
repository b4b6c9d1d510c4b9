"""The WCSPH reference measures of the validation cases ([reference]): the hydrostatic
pressure profile and the dam-break surge front (docs/models/wcsph.md)."""

from __future__ import annotations

import math

import numpy as np

from sphcli.numerics.fronts import column_height
from sphcli.scenario.schema import Scenario


def _interior(sc: Scenario, x: np.ndarray, press: np.ndarray, margin: float, g: float):
    """(y, p - rho0 |g(t)| (H - y), rho0 |g| H) of the interior particles: more than
    `margin` (one kernel support) from the side walls, the floor and the block's top H."""
    p = sc.sph
    w, _ = sc.domain.size
    top = sc.fluid[0].region[3]
    scale = p.rest_density * math.hypot(*p.gravity) * top
    inner = ((x[:, 0] > margin) & (x[:, 0] < w - margin) & (x[:, 1] > margin)
             & (x[:, 1] < top - margin))
    y = x[inner, 1]
    return y, press[inner] - p.rest_density * g * (top - y), scale


def hydrostatic_error(sc: Scenario, x: np.ndarray, press: np.ndarray, margin: float,
                      g: float) -> float:
    """The pressure profile's error per particle row: max over rows of
    |mean_row(p) - rho0 |g(t)| (H - y_row)| / (rho0 |g| H), over the interior particles
    (more than `margin`, one kernel support, from the walls and the block's top H). Rows are
    dx high, one per lattice row ((i + 1/2) dx: row floor(y / dx)); y_row is the row's mean
    y (the row mean of p - p_exact(y) is exactly mean_row(p) - p_exact(y_row)). Rows, not
    thicker layers: a layer of several rows averages away a checkerboard between rows.
    `g` is |g(t)| (the ramped gravity at the frame's time)."""
    y, err, scale = _interior(sc, x, press, margin, g)
    if len(y) == 0 or scale == 0:
        return float("nan")
    row = np.floor(y / sc.simulation.spacing).astype(np.int64)
    row -= row.min()
    sums = np.bincount(row, weights=err)
    counts = np.bincount(row)
    means = sums[counts > 0] / counts[counts > 0]
    return float(np.max(np.abs(means)) / scale)


def hydrostatic_error_max(sc: Scenario, x: np.ndarray, press: np.ndarray, margin: float,
                          g: float) -> float:
    """max over single interior particles of |p - rho0 |g(t)| (H - y)| / (rho0 |g| H): sees
    a checkerboard along a row too (interior as in hydrostatic_error)."""
    y, err, scale = _interior(sc, x, press, margin, g)
    if len(y) == 0 or scale == 0:
        return float("nan")
    return float(np.max(np.abs(err)) / scale)


def front_excess(sc: Scenario, front: float, t: float) -> float:
    """(x_front - a) - 2 sqrt(|g| H) t for a column [x0, 0, a, H]: the shallow-water
    (Ritter 1892) front speed 2 sqrt(g H) bounds the surge; <= 0 when the bound holds.
    x_front: the surge_front observable, the leading edge of the connected bulk."""
    x0, y0, a, top = sc.fluid[0].region
    g = math.hypot(*sc.sph.gravity)
    return float((front - a) - 2.0 * math.sqrt(g * (top - y0)) * t)


def dam_break_column(sc: Scenario, x: np.ndarray, dx: float) -> float:
    """The residual column height at the back wall x0 of the column [x0, y0, a, H]: the
    highest centre of the connected bulk within 2 dx of the wall, above y0
    (sphcli/numerics/fronts.py column_height)."""
    x0, y0, _, _ = sc.fluid[0].region
    return column_height(x, dx, x0, y0)
