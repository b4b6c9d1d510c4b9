"""The WCSPH reference measures of the validation cases ([reference]): the hydrostatic
pressure profile and the dam-break surge front (docs/models/wcsph.md)."""

from __future__ import annotations

import math

import numpy as np

from sphcli.numerics.fronts import column_height
from sphcli.scenario.schema import Scenario


def hydrostatic_error(sc: Scenario, x: np.ndarray, press: np.ndarray, margin: float,
                      g: float) -> float:
    """The pressure profile's error: max over horizontal layers (one kernel support thick) of
    |mean p - rho0 |g(t)| (H - y)| / (rho0 |g| H), interior particles only (more than one
    support from the walls and the free surface); H = the fluid block's top. Layer means,
    not single particles: WCSPH pressure carries acoustic noise ~ rho0 c0 |v|. `g` is
    |g(t)| (the ramped gravity at the frame's time)."""
    p = sc.sph
    w, _ = sc.domain.size
    top = sc.fluid[0].region[3]
    scale = p.rest_density * math.hypot(*p.gravity) * top
    inner = ((x[:, 0] > margin) & (x[:, 0] < w - margin) & (x[:, 1] > margin)
             & (x[:, 1] < top - margin))
    if not np.any(inner) or scale == 0:
        return float("nan")
    y = x[inner, 1]
    err = press[inner] - p.rest_density * g * (top - y)
    layer = np.floor((y - margin) / margin).astype(np.int64)
    sums = np.bincount(layer, weights=err)
    counts = np.bincount(layer)
    means = sums[counts > 0] / counts[counts > 0]
    return float(np.max(np.abs(means)) / scale)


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
