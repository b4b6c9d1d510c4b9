"""Numba kernels of the divergence-free SPH solver (model "dfsph"), SI units, float64.

Bender & Koschier 2015 (SCA) / 2017 (IEEE TVCG 23(3)) "Divergence-free SPH", Algorithm 1;
one step (`advance`):
    a_i = g - sum_j m Pi_ij grad_i W_ij                  non-pressure (Monaghan 1992 viscosity)
    dt = min(cfl dx / |v|max, cfl sqrt(dx / |a|max), h / (alpha c), dt_max)     (2017 eq. 14)
    v* = v + dt a
    constant-density solve on v*  (rho*_i = rho_i + dt Drho_i/Dt -> rho0)     (2017 alg. 3)
    x += dt v*;  sort into the cell grid;  pair list, rho_i, A_i, Drho_i/Dt at the new x
    divergence-free solve on v    (Drho_i/Dt -> 0)                             (2017 alg. 2)

Both solves apply a pressure through beta_i = kappa_i / rho_i (= p_i / rho_i^2):
    v_i -= dt m [ sum_f (beta_i + beta_j) grad W_ij + 2 beta_i G_w,i ]              (kick)
with the walls w mirroring the fluid's pressure (Akinci et al. 2012, SIGGRAPH: p_w = p_i,
rho_w = rho_i, so a wall pair enters the symmetric form as beta_i + beta_i) and carrying
the fluid particle mass m (they sit on the fluid lattice, models/walls.py);
G_w,i = sum_w grad W_iw, G_f,i = sum_f grad W_ij. The rest of the wall's pressure, Adami
et al.'s (2012) hydrostatic term p_w - p_i = rho_i g . (x_w - x_i), is constant within a
step and goes into the non-pressure acceleration (`accelerations`).
    Drho_i/Dt = m [ sum_f (v_i - v_j) . grad W_ij + v_i . G_w,i ]                  (rate)
An iteration (Jacobi: every particle from the previous iterate, so any order and thread
count give the same numbers) updates, for the residual e_i,
    beta_i <- max(beta_i + omega e_i rho0 / (dt^2 A_i'), 0)
    1 / A_i' = m^2 ((G_f + 2 G_w) . (G_f + G_w) + sum_f |grad W_ij|^2)
(Bender & Koschier 2017 eq. 9/11, alpha_i / rho_i there, with the mirrored walls: A_i is
the exact inverse of particle i's own response), with
    density:     e_i = (gamma (rho_i - rho0) + dt Drho_i/Dt) / rho0
    divergence:  e_i = dt Drho_i/Dt / rho0
(gamma = dfsph.density_correction: 1 is Bender & Koschier's rho*_i = rho0, evaluated as
rho_i + dt Drho_i/Dt - rho0; gamma < 1 removes that fraction of the density error per step,
Asai et al. 2012's relaxed density invariance),
clamped at 0 (pressure only grows within a solve; the default) or signed (projected Jacobi
for the complementarity p_i >= 0, e_i <= 0, p_i e_i = 0; measured, not the default).
omega is the relaxation (`dfsph.relaxation`; Ihmsen et al. 2014 use 0.5 for the same
Jacobi) and the density solve adds heavy-ball momentum (Polyak 1964), mu times the previous
increment (`dfsph.momentum`), which carries pressure through a deep column in fewer
iterations. Warm start: each solve first applies half its previous total beta
(SPlisHSPlasH's 0.5; Bender & Koschier 2017 sec. 4.4). A solve stops when its
error, mean_i max(e_i, 0) (+ |e_i| where beta_i > 0 with signed residuals), is at most its
tolerance after min_iterations. The mean is summed per fixed block, then the blocks in
order: thread-independent.

The pairs are listed once per step, at the positions every pass of the step uses (after
the drift; the next step's viscosity and constant-density solve still see them): per
fluid particle its fluid neighbours, then its wall neighbours (index n + wall slot), with
grad W. A kick or rate is then a gather over ~20 stored gradients, no kernel evaluation.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from sphcli.numerics.grid import cell_of, row_span, sort_state
from sphcli.numerics.sph_kernels import kernel_slope_over_r, kernel_value

P_INV_H, P_H, P_SIGMA, P_SIGMA_D, P_MASS, P_RHO0, P_ALPHA, P_C = 0, 1, 2, 3, 4, 5, 6, 7
P_ETA2, P_GX, P_GY, P_CFL, P_DX, P_DT_MAX, P_DT_FIXED, P_TOL = 8, 9, 10, 11, 12, 13, 14, 15
P_TOL_V, P_MAX_IT, P_MIN_IT, P_WARM, P_DIV_ON, P_MAX_DISP = 16, 17, 18, 19, 20, 21
P_WARM_V, P_SIGNED, P_OMEGA, P_SIGNED_V, P_OMEGA_V, P_SUPPORT = 22, 23, 24, 25, 26, 27
P_MU, P_MIN_PAIRS, P_GAMMA, P_DT_MIN = 28, 29, 30, 31
N_PARAMS = 32

LIMIT_CFL, LIMIT_FORCE, LIMIT_VISCOUS, LIMIT_CAP, LIMIT_FIXED = 0, 1, 2, 3, 4
OK, NON_FINITE, DISPLACEMENT, DT_COLLAPSE = 0, 1, 2, 3
# stats: solver counters since the last frame and the last step's solver errors
S_STEPS, S_ITER_D, S_ITER_V, S_ERR_D, S_ERR_V, S_MAX_ITER_D, S_MAX_ITER_V, S_CAPPED = range(8)
N_STATS = 8
BLOCK = 64  # particles per parallel work item; the error sums are per block, then in order
PAIR_MARGIN = 8  # slots added when a particle has more pairs than the list holds


@njit(cache=True, inline="always")
def _list_one(kid, i, x, xw, n, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start, v,
              nbr, gxs, gys):
    """Particle i's pairs (fluid, then walls, each in cell order) into row i of the list
    (as far as it holds them); returns (count, fluid count, sum W, G_f, G_w, sum_f |g|^2,
    the rate sum)."""
    inv_h = prm[P_INV_H]
    sigma = prm[P_SIGMA]
    sigma_d = prm[P_SIGMA_D]
    s2 = prm[P_SUPPORT] * prm[P_SUPPORT]
    cap = nbr.shape[1]
    xi = x[i, 0]
    yi = x[i, 1]
    vxi = v[i, 0]
    vyi = v[i, 1]
    w_sum = kernel_value(kid, 0.0, inv_h, sigma)
    fx = fy = wx = wy = g2 = div = 0.0
    m = 0
    cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
    for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
        j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
        for j in range(j0, j1):
            dx = xi - x[j, 0]
            dy = yi - x[j, 1]
            r2 = dx * dx + dy * dy
            if r2 < s2 and j != i:
                r = np.sqrt(r2)
                w_sum += kernel_value(kid, r, inv_h, sigma)
                f = kernel_slope_over_r(kid, r, inv_h, sigma_d)
                gx = f * dx
                gy_ = f * dy
                fx += gx
                fy += gy_
                g2 += gx * gx + gy_ * gy_
                div += (vxi - v[j, 0]) * gx + (vyi - v[j, 1]) * gy_
                if m < cap:
                    nbr[i, m] = j
                    gxs[i, m] = gx
                    gys[i, m] = gy_
                m += 1
    nf = m
    for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
        j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
        for j in range(j0, j1):
            dx = xi - xw[j, 0]
            dy = yi - xw[j, 1]
            r2 = dx * dx + dy * dy
            if r2 < s2:
                r = np.sqrt(r2)
                w_sum += kernel_value(kid, r, inv_h, sigma)
                f = kernel_slope_over_r(kid, r, inv_h, sigma_d)
                gx = f * dx
                gy_ = f * dy
                wx += gx
                wy += gy_
                div += vxi * gx + vyi * gy_
                if m < cap:
                    nbr[i, m] = n + j
                    gxs[i, m] = gx
                    gys[i, m] = gy_
                m += 1
    return m, nf, w_sum, fx, fy, wx, wy, g2, div


@njit(cache=True, parallel=True)
def pair_list(kid, x, xw, v, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start, nbr,
              gxs, gys, count, n_fluid, gw, rho, afac, drho):
    """The pair list at the current (sorted) positions, and per particle: rho_i = m sum_j
    W_ij (self and walls included), G_w,i, the factor A_i and Drho_i/Dt at the current
    velocities. Returns the largest pair count (more than the list holds: call again with
    a longer list)."""
    mass = prm[P_MASS]
    n = x.shape[0]
    top = np.zeros((n + BLOCK - 1) // BLOCK, np.int64)
    for blk in prange((n + BLOCK - 1) // BLOCK):
        most = 0
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            m, nf, w_sum, fx, fy, wx, wy, g2, div = _list_one(
                kid, i, x, xw, n, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start, v,
                nbr, gxs, gys)
            count[i] = m
            n_fluid[i] = nf
            gw[i, 0] = wx
            gw[i, 1] = wy
            rho[i] = mass * w_sum
            # (G_f + 2 G_w) . (G_f + G_w) + sum_f |grad W|^2: the walls mirror beta_i
            den = mass * mass * ((fx + 2.0 * wx) * (fx + wx) + (fy + 2.0 * wy) * (fy + wy) + g2)
            # a particle with fewer than P_MIN_PAIRS pairs (spray) takes no pressure of its
            # own: its factor is huge and its rate a single encounter (SPlisHSPlasH skips
            # such particles' divergence residual, fewer than 7 neighbours in 2D)
            afac[i] = 1.0 / den if den > 0.0 and m >= prm[P_MIN_PAIRS] else 0.0
            drho[i] = mass * div
            most = max(most, m)
        top[blk] = most
    return top.max() if n else 0


@njit(cache=True, parallel=True)
def pressure_kick(dt, prm, nbr, gxs, gys, n_fluid, gw, db, beta, v):
    """v_i -= dt m [sum_f (db_i + db_j) grad W_ij + 2 db_i G_w,i] and beta_i += db_i: the
    increment db of the solve's beta applied (no pass reads a neighbour's beta here)."""
    c = dt * prm[P_MASS]
    for i in prange(v.shape[0]):
        bi = db[i]
        sx = 2.0 * bi * gw[i, 0]
        sy = 2.0 * bi * gw[i, 1]
        for k in range(n_fluid[i]):
            b = bi + db[nbr[i, k]]
            sx += b * gxs[i, k]
            sy += b * gys[i, k]
        v[i, 0] -= c * sx
        v[i, 1] -= c * sy
        beta[i] += bi


@njit(cache=True, parallel=True)
def accelerations(x, xw, v, rho, beta_d, beta_v, prm, nbr, gxs, gys, count, n_fluid, a,
                  viscous):
    """The non-pressure acceleration and the walls' hydrostatic pressure, over the list:

        a_i = g - m sum_j Pi_ij grad_i W_ij - m sum_w c_iw grad_i W_iw

    Pi_ij = -alpha c h min(v_ij.x_ij, 0) / ((r^2 + 0.01 h^2) rho_ij), rho_ij = (rho_i +
    rho_j) / 2 (Monaghan 1992 eq. 4.1; walls at rest with rho0), compiled out when
    `viscous` is None. c_iw: a wall particle w mirrors p_i plus Adami et al.'s (2012, eq.
    27) hydrostatic term, p_w = p_i + rho_i g . (x_w - x_i), so a hydrostatic field
    continues into the wall; the solves apply the p_i part (beta_i + beta_i), this pass
    the rest, c_iw = max(g . (x_w - x_i) / rho_i, -beta_i) (p_w >= 0, with beta_i the
    previous step's total; constant within a step)."""
    mass = prm[P_MASS]
    visc = 2.0 * prm[P_ALPHA] * prm[P_C] * prm[P_H]
    eta2 = prm[P_ETA2]
    rho0 = prm[P_RHO0]
    g_x = prm[P_GX]
    g_y = prm[P_GY]
    n = x.shape[0]
    for i in prange(n):
        xi = x[i, 0]
        yi = x[i, 1]
        vxi = v[i, 0]
        vyi = v[i, 1]
        ri = rho[i]
        b_prev = beta_d[i] + beta_v[i]
        sx = 0.0
        sy = 0.0
        if viscous is not None:
            for k in range(n_fluid[i]):
                j = nbr[i, k]
                dx = xi - x[j, 0]
                dy = yi - x[j, 1]
                vr = (vxi - v[j, 0]) * dx + (vyi - v[j, 1]) * dy
                c = -visc * min(vr, 0.0) / ((dx * dx + dy * dy + eta2) * (ri + rho[j]))
                sx += c * gxs[i, k]
                sy += c * gys[i, k]
        for k in range(n_fluid[i], count[i]):
            j = nbr[i, k] - n
            dx = xi - xw[j, 0]
            dy = yi - xw[j, 1]
            c = max(-(g_x * dx + g_y * dy) / ri, -b_prev)
            if viscous is not None:
                vr = vxi * dx + vyi * dy
                c += -visc * min(vr, 0.0) / ((dx * dx + dy * dy + eta2) * (ri + rho0))
            sx += c * gxs[i, k]
            sy += c * gys[i, k]
        a[i, 0] = g_x - mass * sx
        a[i, 1] = g_y - mass * sy


@njit(cache=True, parallel=True)
def _update(v, prm, nbr, gxs, gys, n_fluid, gw, with_rate, rho, drho, afac, beta, dt,
            density_mode, signed, omega, mu, db, block_err):
    """Drho_i/Dt over the pair list (when `with_rate`; else drho is current), e_i, the
    solve's error per block (max(e_i, 0), and |e_i| where beta_i > 0 with signed
    residuals), and the next increment db_i = max(beta_i + omega e_i rho0 / (dt^2 A_i) +
    mu db_i, 0) - beta_i (e_i clamped at 0 unless signed; db_i on entry is the increment
    just applied, the momentum term's). One pass: the rate of i needs only v, fixed here."""
    n = rho.shape[0]
    mass = prm[P_MASS]
    rho0 = prm[P_RHO0]
    inv = 1.0 / rho0
    scale = omega * rho0 / (dt * dt)
    gamma = prm[P_GAMMA]
    for blk in prange(block_err.shape[0]):
        s = 0.0
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            if with_rate:
                vxi = v[i, 0]
                vyi = v[i, 1]
                r = vxi * gw[i, 0] + vyi * gw[i, 1]
                for k in range(n_fluid[i]):
                    j = nbr[i, k]
                    r += (vxi - v[j, 0]) * gxs[i, k] + (vyi - v[j, 1]) * gys[i, k]
                drho[i] = mass * r
            if density_mode:
                e = (rho[i] + dt * drho[i] - rho0) * inv if gamma == 1.0 else \
                    (gamma * (rho[i] - rho0) + dt * drho[i]) * inv
            else:
                e = dt * drho[i] * inv
            b = beta[i]
            if signed:
                s += abs(e) if b > 0.0 else max(e, 0.0)
            else:
                e = max(e, 0.0)
                s += e
            db[i] = max(b + scale * e * afac[i] + mu * db[i], 0.0) - b
        block_err[blk] = s


@njit(cache=True)
def _error(v, prm, nbr, gxs, gys, n_fluid, gw, with_rate, rho, drho, afac, beta, dt,
           density_mode, signed, omega, mu, db, block_err):
    """The solve's mean error (blocks in parallel, then summed in order); as _update."""
    _update(v, prm, nbr, gxs, gys, n_fluid, gw, with_rate, rho, drho, afac, beta, dt,
            density_mode, signed, omega, mu, db, block_err)
    total = 0.0
    for c in range(block_err.shape[0]):
        total += block_err[c]
    return total / max(1, rho.shape[0])


@njit(cache=True)
def solve(density_mode, prm, dt, v, rho, afac, drho, beta, db, block_err, nbr, gxs, gys,
          n_fluid, gw, rate_known):
    """One solve (density_mode: constant density, else divergence-free) on v in place.
    `beta` holds the previous solve's total (warm start) and returns this one's; drho is
    current on entry when `rate_known`. Returns (iterations, the error left)."""
    tol = prm[P_TOL] if density_mode else prm[P_TOL_V]
    min_it = int(prm[P_MIN_IT]) if density_mode else 1
    max_it = int(prm[P_MAX_IT])
    warm = prm[P_WARM] if density_mode else prm[P_WARM_V]
    signed = (prm[P_SIGNED] if density_mode else prm[P_SIGNED_V]) > 0.0
    omega = prm[P_OMEGA] if density_mode else prm[P_OMEGA_V]
    if warm > 0.0:
        for i in range(beta.shape[0]):
            db[i] = warm * beta[i]
            beta[i] = 0.0
        pressure_kick(dt, prm, nbr, gxs, gys, n_fluid, gw, db, beta, v)
        rate_known = False
    else:
        beta[:] = 0.0
    mu = prm[P_MU] if density_mode else 0.0
    err = _error(v, prm, nbr, gxs, gys, n_fluid, gw, not rate_known, rho, drho, afac, beta,
                 dt, density_mode, signed, omega, 0.0, db, block_err)
    it = 0
    while not ((err <= tol and it >= min_it) or it >= max_it):
        pressure_kick(dt, prm, nbr, gxs, gys, n_fluid, gw, db, beta, v)
        err = _error(v, prm, nbr, gxs, gys, n_fluid, gw, True, rho, drho, afac, beta, dt,
                     density_mode, signed, omega, mu, db, block_err)
        it += 1
    return it, err


@njit(cache=True)
def clamped_error(rho, drho, dt, rho0, density_mode):
    """mean_i max(e_i, 0), in index order (for the observables when a solve is off)."""
    total = 0.0
    for i in range(rho.shape[0]):
        e = (rho[i] + dt * drho[i] - rho0) / rho0 if density_mode else dt * drho[i] / rho0
        total += max(e, 0.0)
    return total / max(1, rho.shape[0])


@njit(cache=True, parallel=True)
def _block_max(v, a, block_max):
    """Per-block max |v|^2 and |a|^2 (max is exact: thread-independent)."""
    n = v.shape[0]
    for c in prange(block_max.shape[0]):
        mv = 0.0
        ma = 0.0
        for i in range(c * BLOCK, min(n, (c + 1) * BLOCK)):
            mv = max(mv, v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
            ma = max(ma, a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1])
        block_max[c, 0] = mv
        block_max[c, 1] = ma


@njit(cache=True)
def next_dt(v, a, prm, block_max):
    """(dt, limiter): the smallest of the speed CFL, the force condition, the viscous
    condition and the cap, or the fixed dt."""
    if prm[P_DT_FIXED] > 0.0:
        return prm[P_DT_FIXED], LIMIT_FIXED
    _block_max(v, a, block_max)
    vmax2 = 0.0
    amax2 = 0.0
    for c in range(block_max.shape[0]):
        vmax2 = max(vmax2, block_max[c, 0])
        amax2 = max(amax2, block_max[c, 1])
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
def predict(v, a, dt):
    """v* = v + dt a."""
    for i in prange(v.shape[0]):
        v[i, 0] += dt * a[i, 0]
        v[i, 1] += dt * a[i, 1]


@njit(cache=True)
def flag_fastest(v, flag):
    """flag = DT_COLLAPSE at the fastest particle (the first of equals), OK elsewhere."""
    best = 0
    best2 = -1.0
    for i in range(v.shape[0]):
        flag[i] = OK
        s2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
        if s2 > best2:
            best2 = s2
            best = i
    if v.shape[0] > 0:
        flag[best] = DT_COLLAPSE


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
def _permute2(order, a, b, tmp):
    """a, b = a[order], b[order] (tmp: an (n, 2) scratch)."""
    for k in prange(order.shape[0]):
        j = order[k]
        tmp[k, 0] = a[j]
        tmp[k, 1] = b[j]
    for k in prange(order.shape[0]):
        a[k] = tmp[k, 0]
        b[k] = tmp[k, 1]


@njit(cache=True)
def neighbourhood(kid, x, v, ids, beta_d, beta_v, prm, grid_i, inv_cell, cell_start,
                  wall_start, xw, x_tmp, v_tmp, ids_tmp, s_tmp, keys, order, nbr,
                  gxs, gys, count, n_fluid, gw, rho, afac, drho):
    """Sort the fluid (and its warm-start pressures) into the grid; the pair list, rho,
    A, Drho/Dt. Returns the list arrays (longer ones when a particle had more pairs)."""
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    sort_state(x, v, ids, inv_cell, ncx, ncy, keys, order, cell_start, x_tmp, v_tmp, ids_tmp)
    _permute2(order, beta_d, beta_v, s_tmp)
    most = pair_list(kid, x, xw, v, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start,
                     nbr, gxs, gys, count, n_fluid, gw, rho, afac, drho)
    if most > nbr.shape[1]:
        cap = most + PAIR_MARGIN
        nbr = np.zeros((x.shape[0], cap), np.int32)
        gxs = np.zeros((x.shape[0], cap))
        gys = np.zeros((x.shape[0], cap))
        pair_list(kid, x, xw, v, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start,
                  nbr, gxs, gys, count, n_fluid, gw, rho, afac, drho)
    return nbr, gxs, gys


@njit(cache=True)
def advance(kid, x, v, a, ids, beta_d, beta_v, prm, grid_i, inv_cell, cell_start,
            wall_start, xw, x_tmp, v_tmp, ids_tmp, s_tmp, keys, order, nbr, gxs, gys, count,
            n_fluid, gw, rho, afac, drho, db, viscous, clock, stats, max_steps, t_stop, flag,
            block_err, block_max):
    """Up to `max_steps` DFSPH steps, the last one shortened to land on t_stop exactly.

    On entry the state is sorted and the pair list, rho, A, Drho/Dt are current. clock =
    [t, dt_last, limiter]; stats (S_*) accumulate. Returns (steps done, landed, number of
    flagged particles, the pair list arrays); on a non-zero count the state is left as it
    diverged."""
    t = clock[0]
    max_it = prm[P_MAX_IT]
    for s in range(max_steps):
        accelerations(x, xw, v, rho, beta_d, beta_v, prm, nbr, gxs, gys, count, n_fluid, a,
                      viscous)
        dt, limiter = next_dt(v, a, prm, block_max)
        if dt < prm[P_DT_MIN]:  # a blowing-up solve shrinks dt, the run would crawl on
            flag_fastest(v, flag)
            clock[1] = dt  # the step not taken, for the report (the run stops here)
            clock[2] = limiter
            return s, False, 1, nbr, gxs, gys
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
        predict(v, a, dt)
        it_d, err_d = solve(True, prm, dt, v, rho, afac, drho, beta_d, db, block_err, nbr,
                            gxs, gys, n_fluid, gw, False)
        n_bad = drift(x, v, dt, prm[P_MAX_DISP], flag)
        if n_bad > 0:
            return s, False, n_bad, nbr, gxs, gys
        t = t_stop if landed else t + dt
        nbr, gxs, gys = neighbourhood(kid, x, v, ids, beta_d, beta_v, prm, grid_i,
                                      inv_cell, cell_start, wall_start, xw, x_tmp, v_tmp,
                                      ids_tmp, s_tmp, keys, order, nbr, gxs, gys, count,
                                      n_fluid, gw, rho, afac, drho)
        if prm[P_DIV_ON] > 0.0:
            it_v, err_v = solve(False, prm, dt, v, rho, afac, drho, beta_v, db, block_err,
                                nbr, gxs, gys, n_fluid, gw, True)
        else:
            it_v = 0
            err_v = clamped_error(rho, drho, dt, prm[P_RHO0], False)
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
            return s + 1, True, 0, nbr, gxs, gys
    return max_steps, False, 0, nbr, gxs, gys
