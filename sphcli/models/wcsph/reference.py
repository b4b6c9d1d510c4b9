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


# Ghia, Ghia & Shin 1982, J. Comput. Phys. 48, 387-411, Re = 100: Table I, u on the
# vertical centre line x = 0.5 (y, u / U); Table II, v on the horizontal centre line
# y = 0.5 (x, v / U); unit square, lid y = 1 moving at U in +x. The end points (the walls'
# values 0 and the lid's 1) are boundary conditions, not results: left out.
GHIA_RE100_U = (
    (0.9766, 0.84123), (0.9688, 0.78871), (0.9609, 0.73722), (0.9531, 0.68717),
    (0.8516, 0.23151), (0.7344, 0.00332), (0.6172, -0.13641), (0.5000, -0.20581),
    (0.4531, -0.21090), (0.2813, -0.15662), (0.1719, -0.10150), (0.1016, -0.06434),
    (0.0703, -0.04775), (0.0625, -0.04192), (0.0547, -0.03717))
GHIA_RE100_V = (
    (0.9688, -0.05906), (0.9609, -0.07391), (0.9531, -0.08864), (0.9453, -0.10313),
    (0.9063, -0.16914), (0.8594, -0.22445), (0.8047, -0.24533), (0.5000, 0.05454),
    (0.2344, 0.17527), (0.2266, 0.17507), (0.1563, 0.16077), (0.0938, 0.12317),
    (0.0781, 0.10890), (0.0703, 0.10091), (0.0625, 0.09233))
CAVITY_RE = 100.0


def interpolate_velocity(x: np.ndarray, v: np.ndarray, points: np.ndarray,
                         radius: float) -> np.ndarray:
    """The fluid velocity at `points` by a first-order moving least-squares fit
    v(p) ~ a + B (x_j - p) over the particles within `radius`, weights (1 - r/radius)^4
    (1 + 4 r/radius) (Wendland C2's shape): exact for a linear field, also next to a wall
    where the neighbourhood is one-sided (a Shepard average is not). NaN where fewer than
    3 particles are in reach."""
    out = np.full((len(points), 2), np.nan)
    for k, p in enumerate(points):
        d = x - p
        r = np.hypot(d[:, 0], d[:, 1])
        near = r < radius
        if np.count_nonzero(near) < 3:
            continue
        q = r[near] / radius
        w = (1.0 - q) ** 4 * (1.0 + 4.0 * q)
        basis = np.column_stack([np.ones(np.count_nonzero(near)), d[near]])
        m = basis.T @ (basis * w[:, None])
        rhs = basis.T @ (v[near] * w[:, None])
        out[k] = np.linalg.solve(m, rhs)[0]
    return out


def cavity_errors(sc: Scenario, x: np.ndarray, v: np.ndarray, radius: float
                  ) -> tuple[float, float]:
    """Lid-driven cavity against Ghia, Ghia & Shin 1982 (Re = 100): (max over Table I's
    points of |u(0.5 L, y) - u_Ghia| / U, the same for v(x, 0.5 L) of Table II), the
    velocity interpolated at each point (interpolate_velocity, `radius` = the kernel
    support); L the box side, U the lid speed (sph.wall_velocity.top)."""
    size = sc.domain.size[0]
    lid = sc.sph.wall_velocity.top[0]
    yu = np.array([[0.5, y] for y, _ in GHIA_RE100_U]) * size
    xv = np.array([[xx, 0.5] for xx, _ in GHIA_RE100_V]) * size
    u = interpolate_velocity(x, v, yu, radius)[:, 0] / lid
    vv = interpolate_velocity(x, v, xv, radius)[:, 1] / lid
    eu = np.abs(u - np.array([g for _, g in GHIA_RE100_U]))
    ev = np.abs(vv - np.array([g for _, g in GHIA_RE100_V]))
    return float(np.max(eu)), float(np.max(ev))
def taylor_green_speed(sc: Scenario, t: float) -> float:
    """The largest speed of the Taylor-Green vortex at time t, U exp(-8 pi^2 nu t / L^2)
    (u = -U cos(2 pi x / L) sin(2 pi y / L), ...; the Navier-Stokes solution in a periodic
    L x L box decays at nu (k_x^2 + k_y^2) = 8 pi^2 nu / L^2)."""
    length = sc.domain.size[0]
    return sc.sph.taylor_green * math.exp(-8.0 * math.pi**2 * sc.sph.viscosity * t / length**2)


def taylor_green_error(sc: Scenario, v: np.ndarray, t: float) -> float:
    """max_i |v_i| / (U exp(-8 pi^2 nu t / L^2)) - 1: the relative error of the largest
    particle speed against the analytic decay (signed: < 0 decays too fast)."""
    return float(np.sqrt(np.max(np.sum(v * v, 1))) / taylor_green_speed(sc, t) - 1.0)


def body_force_profile(sc: Scenario, y: np.ndarray) -> np.ndarray:
    """The steady x velocity u(y) that nu u'' = -f(y) gives in a box periodic along y, f the
    x acceleration of sph.body_force along the vertical centre line x = W/2 (plus
    gravity's x component), with zero mean (the initial momentum): solved spectrally on
    4096 points, exact for the piecewise-constant force of the reverse Poiseuille flow
    (u = F y (H - y) / (2 nu) in the half where the force is +F, H the half height)."""
    w, height = sc.domain.size
    m = 4096
    s = (np.arange(m) + 0.5) * height / m
    f = np.full(m, sc.sph.gravity[0])
    for b in sc.sph.body_force:
        x0, y0, x1, y1 = b.region
        if x0 <= 0.5 * w < x1:
            f += np.where((s >= y0) & (s < y1), b.acceleration[0], 0.0)
    k = 2.0 * np.pi * np.fft.rfftfreq(m, height / m)
    fh = np.fft.rfft(f)
    uh = np.zeros_like(fh)
    uh[1:] = fh[1:] / (sc.sph.viscosity * k[1:] ** 2)
    u = np.fft.irfft(uh, m)
    return np.interp(y, s, u, period=height)


def reverse_poiseuille_error(sc: Scenario, x: np.ndarray, v: np.ndarray, dx: float) -> float:
    """max over rows |mean_row(u_x) - u(y_row)| / max |u|: the x velocity of every row of
    particles (rows dx high, floor(y / dx)) against the steady profile u(y)
    (body_force_profile) at the row's mean height."""
    row = np.floor(x[:, 1] / dx).astype(np.int64)
    row -= row.min()
    counts = np.bincount(row)
    has = counts > 0
    u_row = np.bincount(row, weights=v[:, 0])[has] / counts[has]
    y_row = np.bincount(row, weights=x[:, 1])[has] / counts[has]
    exact = body_force_profile(sc, y_row)
    scale = np.max(np.abs(body_force_profile(sc, np.linspace(0, sc.domain.size[1], 1001))))
    return float(np.max(np.abs(u_row - exact)) / scale)


def taylor_green_field(sc: Scenario, x: np.ndarray, t: float) -> np.ndarray:
    """The analytic velocity of the vortex at the particle positions x and time t."""
    length = sc.domain.size[0]
    k = 2.0 * math.pi / length
    u = taylor_green_speed(sc, t)
    return np.stack([-u * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1]),
                     u * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])], 1)


def taylor_green_amplitude_error(sc: Scenario, x: np.ndarray, v: np.ndarray, t: float) -> float:
    """A / U(t) - 1, A = sum_i v_i . e_i / sum_i e_i . e_i the amplitude of the analytic
    mode e (the field of unit amplitude at the particles) in the particle velocities: the
    decay of the vortex itself, which particle noise does not bias (it does the max)."""
    e = taylor_green_field(sc, x, t) / taylor_green_speed(sc, t)
    amplitude = float(np.sum(v * e) / np.sum(e * e))
    return amplitude / taylor_green_speed(sc, t) - 1.0


def taylor_green_l2(sc: Scenario, x: np.ndarray, v: np.ndarray, t: float) -> float:
    """sqrt(mean_i |v_i - v_exact(x_i, t)|^2) / U(t): the velocity field's error."""
    d = v - taylor_green_field(sc, x, t)
    return float(np.sqrt(np.mean(np.sum(d * d, 1))) / taylor_green_speed(sc, t))


def poiseuille_series(y: np.ndarray, t: float, force: float, nu: float, gap: float,
                      terms: int = 200) -> np.ndarray:
    """Start-up of plane Poiseuille flow between plates y = 0 and y = L at rest, driven
    from t = 0 by a body force F along x (Morris, Fox & Zhu 1997 eq. 21):
        u(y, t) = F / (2 nu) y (L - y)
                  - sum_n 4 F L^2 / (nu pi^3 (2n + 1)^3) sin(pi y (2n + 1) / L)
                    exp(-(2n + 1)^2 pi^2 nu t / L^2)."""
    y = np.asarray(y, np.float64)
    u = force / (2.0 * nu) * y * (gap - y)
    for n in range(terms):
        k = 2 * n + 1
        u -= (4.0 * force * gap**2 / (nu * np.pi**3 * k**3) * np.sin(np.pi * y * k / gap)
              * np.exp(-k * k * np.pi**2 * nu * t / gap**2))
    return u


def poiseuille_error(sc: Scenario, x: np.ndarray, v: np.ndarray, t: float) -> float:
    """The velocity profile against poiseuille_series at time t: the largest |mean u of a
    particle row - u(y_row, t)| over the rows (dx high, y_row the row's mean height),
    relative to the steady centre-line speed F L^2 / (8 nu); F = sph.gravity[0], L the box
    height (the plates are the bottom and top walls)."""
    gap = sc.domain.size[1]
    force = sc.sph.gravity[0]
    nu = sc.sph.viscosity
    u_max = force * gap**2 / (8.0 * nu)
    row = np.floor(x[:, 1] / sc.simulation.spacing).astype(np.int64)
    row -= row.min()
    counts = np.bincount(row)
    keep = counts > 0
    y_mean = np.bincount(row, weights=x[:, 1])[keep] / counts[keep]
    u_mean = np.bincount(row, weights=v[:, 0])[keep] / counts[keep]
    exact = poiseuille_series(y_mean, t, force, nu, gap)
    return float(np.max(np.abs(u_mean - exact)) / abs(u_max))
