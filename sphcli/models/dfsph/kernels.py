"""Numba kernels of the divergence-free SPH solver (model "dfsph"), SI units, float64.

Bender & Koschier 2015 (SCA) / 2017 (IEEE TVCG 23(3)) "Divergence-free SPH", Algorithm 1;
one step (`advance`):
    a_i = g - sum_j m Pi_ij grad_i W_ij                  non-pressure (Monaghan 1992 viscosity)
    dt = min(cfl dx / |v|max, cfl sqrt(dx / |a|max), h / (alpha c), dt_max)     (2017 eq. 14)
    v* = v + dt a
    constant-density solve on v*  (rho*_i = rho_i + dt Drho_i/Dt -> rho0)     (2017 alg. 3)
    x += dt v*;  sort into the cell grid;  rho_i, A_i, Drho_i/Dt at the new x
    divergence-free solve on v    (Drho_i/Dt -> 0)                             (2017 alg. 2)

Both solves apply a pressure through beta_i = kappa_i / rho_i (= p_i / rho_i^2):
    v_i -= dt m [ sum_f (beta_i + beta_j) grad W_ij + beta_i sum_w grad W_iw ]      (kick)
with the walls w mirroring the fluid's pressure (Akinci et al. 2012, SIGGRAPH: p_w = p_i)
and carrying the fluid particle mass m (they sit on the fluid lattice, models/walls.py).
Drho_i/Dt = m [ sum_f (v_i - v_j) . grad W_ij + sum_w v_i . grad W_iw ]         (rate)
An iteration (Jacobi: every particle from the previous iterate, so any order and thread
count give the same numbers) sets, for the residual e_i,
    beta_i = e_i rho0 / dt^2 A_i,    A_i = 1 / (m^2 (|sum_all grad W_ij|^2 + sum_f |grad W_ij|^2))
(Bender & Koschier 2017 eq. 9/11, alpha_i / rho_i there), with
    density:     e_i = max(rho_i + dt Drho_i/Dt - rho0, 0) / rho0
    divergence:  e_i = dt max(Drho_i/Dt, 0) / rho0
(only compression is corrected: summation density is deficient at a free surface), and
stops when mean_i e_i is at most the tolerance (after min_iterations). The mean is summed
per fixed chunk, then the chunks in order (`_mean`): thread-independent. Warm start: each
solve first applies the total beta of its previous solve (2017 sec. 4.4).

The pair passes are lane-structured and branch-free like wcsph's (numerics/lanes.py): each
gathers per particle over fluid and wall spans; a wall row of zeros stands for the walls'
velocity and beta, so one span function serves both. The kernel id is dispatched outside
the chunk loops (`_span`), so each loop holds one kernel's arithmetic.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from sphcli.numerics.grid import cell_of, row_span, sort_state
from sphcli.numerics.lanes import (
    BLOCK,
    LANES,
    ROW_VX,
    ROW_VY,
    ROW_X,
    ROW_Y,
    fill_lanes,
    lane_total,
)
from sphcli.numerics.sph_kernels import WENDLAND, kernel_slope_over_r, kernel_value

P_INV_H, P_H, P_SIGMA, P_SIGMA_D, P_MASS, P_RHO0, P_ALPHA, P_C = 0, 1, 2, 3, 4, 5, 6, 7
P_ETA2, P_GX, P_GY, P_CFL, P_DX, P_DT_MAX, P_DT_FIXED, P_TOL = 8, 9, 10, 11, 12, 13, 14, 15
P_TOL_V, P_MAX_IT, P_MIN_IT, P_WARM, P_DIV_ON, P_MAX_DISP = 16, 17, 18, 19, 20, 21
P_WARM_ALL, P_SIGNED, P_OMEGA = 22, 23, 24
N_PARAMS = 25

LIMIT_CFL, LIMIT_FORCE, LIMIT_VISCOUS, LIMIT_CAP, LIMIT_FIXED = 0, 1, 2, 3, 4
OK, NON_FINITE, DISPLACEMENT = 0, 1, 2
# fluid lanes: sorted x, y, vx, vy, rho, beta; wall lanes: x, y, a row of zeros, rho0
L_X, L_Y, L_VX, L_VY, L_RHO, L_B = ROW_X, ROW_Y, ROW_VX, ROW_VY, 4, 5
N_LANE_ROWS = 6
W_X, W_Y, W_ZERO, W_RHO = 0, 1, 2, 3
N_WALL_ROWS = 4
# stats: solver counters since the last frame and the last step's solver errors
S_STEPS, S_ITER_D, S_ITER_V, S_ERR_D, S_ERR_V, S_MAX_ITER_D, S_MAX_ITER_V, S_CAPPED = range(8)
N_STATS = 8
# span kinds
K_DENSITY, K_KICK, K_RATE, K_VISCOUS = 0, 1, 2, 3
# warm start: this fraction of the previous solve's pressure (SPlisHSPlasH's 0.5); the full
# pressure overshot in a tank at rest, and a solve never lowers a pressure (increments >= 0)
WARM = 0.5


@njit(cache=True, inline="always")
def _pair(kind, kid, px, py, pvx, pvy, pq, mv, j, xi, yi, vxi, vyi, qi, rho_i, inv_h, sigma,
          sigma_d, eta2, visc):
    """One pair's terms (up to 5) of a span kind; `pq` is beta (kick) or rho (viscous) of
    the j row, `mv` 1 for fluid rows and 0 for wall rows."""
    dx = xi - px[j]
    dy = yi - py[j]
    r2 = dx * dx + dy * dy
    r = np.sqrt(r2)
    f = kernel_slope_over_r(kid, r, inv_h, sigma_d)
    gx = f * dx
    gy = f * dy
    if kind == K_DENSITY:
        w = kernel_value(kid, r, inv_h, sigma)
        div = (vxi - pvx[j]) * gx + (vyi - pvy[j]) * gy
        return w, gx, gy, mv * (gx * gx + gy * gy), div
    if kind == K_KICK:
        c = qi + pq[j] + (1.0 - mv) * qi  # a wall mirrors the fluid's beta: beta_i + beta_i
        return c * gx, c * gy, 0.0, 0.0, 0.0
    if kind == K_RATE:
        return (vxi - pvx[j]) * gx + (vyi - pvy[j]) * gy, 0.0, 0.0, 0.0, 0.0
    vdotr = (vxi - pvx[j]) * dx + (vyi - pvy[j]) * dy
    c = -visc * min(vdotr, 0.0) / ((r2 + eta2) * (rho_i + pq[j]))
    return c * gx, c * gy, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _span_of(kind, kid, px, py, pvx, pvy, pq, mv, j_first, j_last, xi, yi, vxi, vyi, qi,
             rho_i, inv_h, sigma, sigma_d, eta2, visc, a0, a1, a2, a3, a4):
    """a0..a4[k] += the pair terms of the lane-k candidates of one span (lanes.py)."""
    for j0 in range(j_first, j_last, LANES):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(LANES):
            t0, t1, t2, t3, t4 = _pair(kind, kid, px, py, pvx, pvy, pq, mv, ju + np.uint64(k),
                                       xi, yi, vxi, vyi, qi, rho_i, inv_h, sigma, sigma_d,
                                       eta2, visc)
            a0[k] += t0 if k < m else 0.0
            if kind == K_DENSITY or kind == K_KICK or kind == K_VISCOUS:
                a1[k] += t1 if k < m else 0.0
            if kind == K_DENSITY:
                a2[k] += t2 if k < m else 0.0
                a3[k] += t3 if k < m else 0.0
                a4[k] += t4 if k < m else 0.0


@njit(cache=True, inline="always")
def _span(kind, kid, px, py, pvx, pvy, pq, mv, j_first, j_last, xi, yi, vxi, vyi, qi, rho_i,
          inv_h, sigma, sigma_d, eta2, visc, a0, a1, a2, a3, a4):
    """_span_of with Wendland C2 (the default kernel) as a compile-time constant; the other
    kernels share one loop with the id tested inside (correct, not vectorised: wcsph
    measured such loops up to 4.6x slower; one copy per kernel would double the compile
    time, which is minutes on a loaded machine)."""
    if kid == WENDLAND:
        _span_of(kind, WENDLAND, px, py, pvx, pvy, pq, mv, j_first, j_last, xi, yi, vxi, vyi,
                 qi, rho_i, inv_h, sigma, sigma_d, eta2, visc, a0, a1, a2, a3, a4)
    else:
        _span_of(kind, kid, px, py, pvx, pvy, pq, mv, j_first, j_last, xi, yi, vxi, vyi,
                 qi, rho_i, inv_h, sigma, sigma_d, eta2, visc, a0, a1, a2, a3, a4)


@njit(cache=True, inline="always")
def _gather(kind, kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start,
            i, qrow, a0, a1, a2, a3, a4, a5, a6):
    """Zero the accumulators and sum one particle's fluid and wall spans (the density
    kind sums the walls' gradient into a5, a6 instead of a1, a2)."""
    inv_h = prm[P_INV_H]
    sigma = prm[P_SIGMA]
    sigma_d = prm[P_SIGMA_D]
    eta2 = prm[P_ETA2]
    visc = 2.0 * prm[P_ALPHA] * prm[P_C] * prm[P_H]
    px = lanes[L_X]
    py = lanes[L_Y]
    pvx = lanes[L_VX]
    pvy = lanes[L_VY]
    pq = lanes[qrow]
    wx = wlanes[W_X]
    wy = wlanes[W_Y]
    wz = wlanes[W_ZERO]
    wq = wlanes[W_RHO] if kind == K_VISCOUS else wz
    xi = px[i]
    yi = py[i]
    vxi = pvx[i]
    vyi = pvy[i]
    qi = pq[i]
    rho_i = lanes[L_RHO, i]
    for k in range(LANES):
        a0[k] = 0.0
        a1[k] = 0.0
        a2[k] = 0.0
        a3[k] = 0.0
        a4[k] = 0.0
        a5[k] = 0.0
        a6[k] = 0.0
    cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
    for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
        j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
        _span(kind, kid, px, py, pvx, pvy, pq, 1.0, j0, j1, xi, yi, vxi, vyi, qi, rho_i,
              inv_h, sigma, sigma_d, eta2, visc, a0, a1, a2, a3, a4)
        j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
        # walls: zero velocity; kick: beta_i + 0 (mirrored pressure counted once)
        if kind == K_DENSITY:
            _span(kind, kid, wx, wy, wz, wz, wq, 0.0, j0, j1, xi, yi, vxi, vyi, qi, rho_i,
                  inv_h, sigma, sigma_d, eta2, visc, a0, a5, a6, a3, a4)
        else:
            _span(kind, kid, wx, wy, wz, wz, wq, 0.0, j0, j1, xi, yi, vxi, vyi, qi, rho_i,
                  inv_h, sigma, sigma_d, eta2, visc, a0, a1, a2, a3, a4)


@njit(cache=True, parallel=True)
def density_factor(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                   wall_start, rho, afac, drho):
    """rho_i = m sum_j W_ij (fluid and walls, self included), the solver factor A_i and the
    density rate Drho_i/Dt at the current velocities; rho also goes to the lanes."""
    mass = prm[P_MASS]
    n = rho.shape[0]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        a0 = np.empty(LANES)
        a1 = np.empty(LANES)
        a2 = np.empty(LANES)
        a3 = np.empty(LANES)
        a4 = np.empty(LANES)
        a5 = np.empty(LANES)
        a6 = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            _gather(K_DENSITY, kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                    wall_start, i, L_B, a0, a1, a2, a3, a4, a5, a6)
            r = mass * lane_total(a0)
            fx = lane_total(a1)
            fy = lane_total(a2)
            wgx = lane_total(a5)
            wgy = lane_total(a6)
            # (G_f + 2 G_w) . (G_f + G_w) + sum_f |grad W|^2: the walls mirror beta_i
            den = mass * mass * ((fx + 2.0 * wgx) * (fx + wgx) + (fy + 2.0 * wgy) * (fy + wgy)
                                 + lane_total(a3))
            rho[i] = r
            lanes[L_RHO, i] = r
            afac[i] = 1.0 / den if den > 0.0 else 0.0
            drho[i] = mass * lane_total(a4)


@njit(cache=True, parallel=True)
def density_rate(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start,
                 drho):
    """Drho_i/Dt = m sum_j (v_i - v_j) . grad W_ij at the lanes' velocities (walls v = 0)."""
    mass = prm[P_MASS]
    n = drho.shape[0]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        a0 = np.empty(LANES)
        a1 = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            _gather(K_RATE, kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                    wall_start, i, L_B, a0, a1, a1, a1, a1, a1, a1)
            drho[i] = mass * lane_total(a0)


@njit(cache=True, parallel=True)
def pressure_kick(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                  wall_start, dt, v):
    """v_i -= dt m [sum_f (beta_i + beta_j) grad W_ij + beta_i sum_w grad W_iw], beta from
    the lanes; the new v also goes to the lanes (no pass reads a neighbour's lane v here)."""
    mass = prm[P_MASS]
    n = v.shape[0]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        a0 = np.empty(LANES)
        a1 = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            _gather(K_KICK, kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                    wall_start, i, L_B, a0, a1, a0, a0, a0, a0, a0)
            vx = v[i, 0] - dt * mass * lane_total(a0)
            vy = v[i, 1] - dt * mass * lane_total(a1)
            v[i, 0] = vx
            v[i, 1] = vy
            lanes[L_VX, i] = vx
            lanes[L_VY, i] = vy


@njit(cache=True, parallel=True)
def viscous_accelerations(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                          wall_start, a):
    """a_i = g - m sum_j Pi_ij grad_i W_ij, Pi_ij = -alpha c h min(v_ij.x_ij, 0) /
    ((r^2 + 0.01 h^2) rho_ij), rho_ij = (rho_i + rho_j) / 2 (Monaghan 1992 eq. 4.1; walls
    at rest with rho0)."""
    mass = prm[P_MASS]
    gx = prm[P_GX]
    gy = prm[P_GY]
    n = a.shape[0]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        a0 = np.empty(LANES)
        a1 = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            _gather(K_VISCOUS, kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                    wall_start, i, L_RHO, a0, a1, a0, a0, a0, a0, a0)
            a[i, 0] = gx - mass * lane_total(a0)
            a[i, 1] = gy - mass * lane_total(a1)


@njit(cache=True, parallel=True)
def _residual_chunks(rho, drho, beta, dt, rho0, density_mode, signed, res, chunk_out):
    """res_i = e_i (signed, or clamped at 0: compression only) and the per-chunk sums
    (fixed chunks) of the residual: max(e_i, 0), and with signed residuals |e_i| where
    beta_i > 0 (there the constraint holds with equality)."""
    n = rho.shape[0]
    n_chunks = chunk_out.shape[0]
    size = (n + n_chunks - 1) // n_chunks
    inv = 1.0 / rho0
    for c in prange(n_chunks):
        s = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            if density_mode:
                e = (rho[i] + dt * drho[i] - rho0) * inv
            else:
                e = dt * drho[i] * inv
            if signed:
                s += abs(e) if beta[i] > 0.0 else max(e, 0.0)
            else:
                e = max(e, 0.0)
                s += e
            res[i] = e
        chunk_out[c] = s


@njit(cache=True)
def _mean(rho, drho, beta, dt, rho0, density_mode, signed, res, chunk_out):
    """The mean residual: chunk sums (in parallel), then the chunks in order."""
    _residual_chunks(rho, drho, beta, dt, rho0, density_mode, signed, res, chunk_out)
    total = 0.0
    for c in range(chunk_out.shape[0]):
        total += chunk_out[c]
    return total / max(1, rho.shape[0])


@njit(cache=True, parallel=True)
def _stiffness(res, afac, scale, omega, lanes, beta):
    """beta_i <- max(beta_i + omega e_i rho0 / dt^2 A_i, 0) (with clamped e_i the pressure
    only grows within a solve; with signed e_i it is projected Jacobi); the change goes to
    the lanes for the kick."""
    for i in prange(res.shape[0]):
        b = max(beta[i] + omega * res[i] * scale * afac[i], 0.0)
        lanes[L_B, i] = b - beta[i]
        beta[i] = b


@njit(cache=True, parallel=True)
def _warm(beta, res, frac, everywhere, lanes):
    """beta_i = frac x the previous solve's beta_i, everywhere or only where the state
    before any pressure is compressed (res_i > 0; SPlisHSPlasH: frac 0.5 there)."""
    for i in prange(beta.shape[0]):
        b = frac * beta[i] if (everywhere or res[i] > 0.0) else 0.0
        beta[i] = b
        lanes[L_B, i] = b


@njit(cache=True)
def solve(kid, density_mode, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
          wall_start, dt, v, rho, afac, drho, beta, res, chunk_out, rate_known):
    """One solve (density_mode: constant density, else divergence-free) on v in place.
    `beta` holds the previous solve's total (warm start) and returns this one's; drho is
    current on entry when `rate_known`. Returns (iterations, the mean residual left)."""
    rho0 = prm[P_RHO0]
    tol = prm[P_TOL] if density_mode else prm[P_TOL_V]
    min_it = int(prm[P_MIN_IT]) if density_mode else 1
    max_it = int(prm[P_MAX_IT])
    if not rate_known:
        density_rate(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                     wall_start, drho)
    signed = prm[P_SIGNED] > 0.0
    omega = prm[P_OMEGA]
    err = _mean(rho, drho, beta, dt, rho0, density_mode, signed, res, chunk_out)
    if prm[P_WARM] > 0.0:
        _warm(beta, res, prm[P_WARM], prm[P_WARM_ALL] > 0.0, lanes)
        pressure_kick(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                      wall_start, dt, v)
        density_rate(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                     wall_start, drho)
        err = _mean(rho, drho, beta, dt, rho0, density_mode, signed, res, chunk_out)
    else:
        beta[:] = 0.0
    scale = rho0 / (dt * dt)
    it = 0
    while not ((err <= tol and it >= min_it) or it >= max_it):
        _stiffness(res, afac, scale, omega, lanes, beta)
        pressure_kick(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                      wall_start, dt, v)
        density_rate(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                     wall_start, drho)
        err = _mean(rho, drho, beta, dt, rho0, density_mode, signed, res, chunk_out)
        it += 1
    return it, err


@njit(cache=True, parallel=True)
def _chunk_max(v, a, chunk_max):
    """Per-chunk max |v|^2 and |a|^2 (max is exact: thread-independent)."""
    n = v.shape[0]
    n_chunks = chunk_max.shape[0]
    size = (n + n_chunks - 1) // n_chunks
    for c in prange(n_chunks):
        mv = 0.0
        ma = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            mv = max(mv, v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
            ma = max(ma, a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1])
        chunk_max[c, 0] = mv
        chunk_max[c, 1] = ma


@njit(cache=True)
def next_dt(v, a, prm, chunk_max):
    """(dt, limiter): the smallest of the speed CFL, the force condition, the viscous
    condition and the cap, or the fixed dt."""
    if prm[P_DT_FIXED] > 0.0:
        return prm[P_DT_FIXED], LIMIT_FIXED
    _chunk_max(v, a, chunk_max)
    vmax2 = 0.0
    amax2 = 0.0
    for c in range(chunk_max.shape[0]):
        vmax2 = max(vmax2, chunk_max[c, 0])
        amax2 = max(amax2, chunk_max[c, 1])
    cfl = prm[P_CFL]
    dx = prm[P_DX]
    dt = prm[P_DT_MAX]
    limiter = LIMIT_CAP
    if vmax2 > 0.0 and cfl * dx / np.sqrt(vmax2) < dt:
        dt = cfl * dx / np.sqrt(vmax2)
        limiter = LIMIT_CFL
    if amax2 > 0.0 and cfl * np.sqrt(dx / np.sqrt(amax2)) < dt:
        dt = cfl * np.sqrt(dx / np.sqrt(amax2))
        limiter = LIMIT_FORCE
    if prm[P_ALPHA] > 0.0 and prm[P_H] / (prm[P_ALPHA] * prm[P_C]) < dt:
        dt = prm[P_H] / (prm[P_ALPHA] * prm[P_C])
        limiter = LIMIT_VISCOUS
    return dt, limiter


@njit(cache=True, parallel=True)
def predict(v, a, dt, lanes):
    """v* = v + dt a (into the lanes too)."""
    for i in prange(v.shape[0]):
        vx = v[i, 0] + dt * a[i, 0]
        vy = v[i, 1] + dt * a[i, 1]
        v[i, 0] = vx
        v[i, 1] = vy
        lanes[L_VX, i] = vx
        lanes[L_VY, i] = vy


@njit(cache=True, parallel=True)
def drift(x, v, dt, max_disp, flag):
    """x += dt v; flags (and counts) moves that are non-finite or longer than max_disp."""
    lim2 = max_disp * max_disp
    n_bad = 0
    for i in prange(x.shape[0]):
        dx = dt * v[i, 0]
        dy = dt * v[i, 1]
        d2 = dx * dx + dy * dy
        code = OK
        if not np.isfinite(d2):
            code = NON_FINITE
        elif d2 > lim2:
            code = DISPLACEMENT
        flag[i] = code
        n_bad += 1 if code != OK else 0
        x[i, 0] += dx
        x[i, 1] += dy
    return n_bad


@njit(cache=True, parallel=True)
def _permute_pair(order, a, b, a_tmp, b_tmp):
    for k in prange(order.shape[0]):
        a_tmp[k] = a[order[k]]
        b_tmp[k] = b[order[k]]
    for k in prange(order.shape[0]):
        a[k] = a_tmp[k]
        b[k] = b_tmp[k]


@njit(cache=True)
def neighbourhood(kid, x, v, ids, beta_d, beta_v, prm, grid_i, inv_cell, cell_start,
                  wall_start, x_tmp, v_tmp, ids_tmp, s_tmp, s_tmp2, keys, order, lanes, wlanes,
                  rho, afac, drho):
    """Sort the fluid (and its warm-start pressures) into the grid; rho, A, Drho/Dt."""
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    sort_state(x, v, ids, inv_cell, ncx, ncy, keys, order, cell_start, x_tmp, v_tmp, ids_tmp)
    _permute_pair(order, beta_d, beta_v, s_tmp, s_tmp2)
    fill_lanes(x, v, lanes)
    density_factor(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start,
                   rho, afac, drho)


@njit(cache=True)
def advance(kid, x, v, a, ids, beta_d, beta_v, prm, grid_i, inv_cell, cell_start, wall_start,
            x_tmp, v_tmp, ids_tmp, s_tmp, s_tmp2, keys, order, lanes, wlanes, rho, afac, drho,
            res, viscous, clock, stats, max_steps, t_stop, flag, chunk_out, chunk_max):
    """Up to `max_steps` DFSPH steps, the last one shortened to land on t_stop exactly.

    On entry the state is sorted and rho, A, Drho/Dt, the lanes are current. clock =
    [t, dt_last, limiter]; stats (S_*) accumulate. Returns (steps done, landed, number of
    flagged particles); on a non-zero count the state is left as it diverged."""
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    t = clock[0]
    max_it = prm[P_MAX_IT]
    for s in range(max_steps):
        if viscous is not None:
            viscous_accelerations(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach,
                                  cell_start, wall_start, a)
        else:
            a[:, 0] = prm[P_GX]
            a[:, 1] = prm[P_GY]
        dt, limiter = next_dt(v, a, prm, chunk_max)
        # land on t_stop in steps of at least half the adaptive dt: a tiny landing step
        # would correct the density error left within the tolerance at a rate 1 / dt
        # (a tank at dx 0.02 diverged one step after a 1e-17 s landing step)
        landed = False
        remaining = t_stop - t
        if dt >= remaining:
            dt = remaining
            landed = True
        elif 2.0 * dt > remaining:
            dt = 0.5 * remaining
        predict(v, a, dt, lanes)
        it_d, err_d = solve(kid, True, lanes, wlanes, prm, inv_cell, ncx, ncy, reach,
                            cell_start, wall_start, dt, v, rho, afac, drho, beta_d, res,
                            chunk_out, False)
        n_bad = drift(x, v, dt, prm[P_MAX_DISP], flag)
        if n_bad > 0:
            return s, False, n_bad
        t = t_stop if landed else t + dt
        neighbourhood(kid, x, v, ids, beta_d, beta_v, prm, grid_i, inv_cell, cell_start,
                      wall_start, x_tmp, v_tmp, ids_tmp, s_tmp, s_tmp2, keys, order, lanes,
                      wlanes, rho, afac, drho)
        if prm[P_DIV_ON] > 0.0:
            it_v, err_v = solve(kid, False, lanes, wlanes, prm, inv_cell, ncx, ncy, reach,
                                cell_start, wall_start, dt, v, rho, afac, drho, beta_v, res,
                                chunk_out, True)
        else:
            it_v = 0
            err_v = _mean(rho, drho, beta_v, dt, prm[P_RHO0], False, prm[P_SIGNED] > 0.0, res,
                          chunk_out)
        clock[0] = t
        clock[1] = dt
        clock[2] = limiter
        stats[S_STEPS] += 1
        stats[S_ITER_D] += it_d
        stats[S_ITER_V] += it_v
        stats[S_ERR_D] = err_d
        stats[S_ERR_V] = err_v
        stats[S_MAX_ITER_D] = max(stats[S_MAX_ITER_D], it_d)
        stats[S_MAX_ITER_V] = max(stats[S_MAX_ITER_V], it_v)
        if it_d >= max_it or it_v >= max_it:
            stats[S_CAPPED] += 1
        if landed:
            return s + 1, True, 0
    return max_steps, False, 0
