"""Numba kernels of the weakly compressible SPH solver (model "wcsph"), SI units, float64.

One time step (kick-drift-kick leapfrog, symplectic; Monaghan 2005 sec. 9):
    v += dt/2 a;  x += dt v                         (kick_drift)
    sort fluid particles into the cell grid          (grid.sort_state)
    rho_i = m sum_j W_ij  over fluid and wall j      (density; Monaghan 1992 eq. 2.6)
      or, sph.density = "continuity", rho integrated like v (trapezoid, one evaluation):
    drho_i/dt = rho_i sum_j m/rho_j v_ij . grad_i W_ij          (Monaghan 1992 eq. 2.9)
              + delta h c0 sum_j m/rho_j psi_ij . grad_i W_ij   (delta-SPH, fluid j only)
    psi_ij = 2 (rho_j - rho_i) x_ji / r^2 (Molteni & Colagrossi 2009)
             - (<grad rho>_i + <grad rho>_j)  (Antuono et al. 2010, renormalised gradient)
    p_i = B ((rho_i / rho0)^gamma - 1), B = rho0 c0^2 / gamma      (Tait; Monaghan 1994)
    wall pressure p_w = (sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf) / sum_f W_wf
                                                     (Adami, Hu, Adams 2012 eq. 27; a_w the
                                                     tank's acceleration, 0 unless it moves)
    a_i = g - sum_j m (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij   (forces)
    Pi_ij = -alpha c0 mu_ij / rho_ij,  mu_ij = h v_ij.r_ij / (r_ij^2 + 0.01 h^2) if v_ij.r_ij < 0
                                                     (Monaghan 1992 eq. 4.1, beta = 0)
    + sum_j m nu (rho_i + rho_j) / (rho_i rho_j) x_ij . grad_i W_ij / (r^2 + 0.01 h^2) v_ij
                                     (laminar viscosity, Morris, Fox & Zhu 1997; fluid j, and
                                     with no-slip walls wall j at v_j = 2 v_w - v~ (Adami 2012))
    v += dt/2 a                                      (kick)
    dt = min(cfl h / (c0 + |v|max), cfl sqrt(h / |a|max), h / (alpha c0), h^2 / (8 nu))
                                                     (next_dt)
Terms that are keys arrive as None when off (`viscous`, `continuity`, `renorm`, `laminar`,
and for walls `wallv` (walls carry a velocity), `noslip` (no-slip laminar walls), `motion`
(a moving tank: walls placed and sorted each step)), so numba compiles them out of the loops.

Every pass gathers per particle over the neighbours in a fixed scan order, so the result
does not depend on the thread count. Wall particles are sorted once (a moving tank: every
step, place_walls).
Scalar parameters arrive in `prm` (index names below). The kernel id `kid` is a
compile-time constant: every entry point asks numba for `literally(kid)`, so each compiled
specialisation holds one kernel's arithmetic (the tests on kid are pruned), its chunk loops
vectorise, and a scene compiles only the kernel it uses. (Before, each span routine
branched to four copies of its loop: a cold compile of the default step took ~4x longer.)

The pair sums are lane-structured (lanes.py): positions, velocities, densities and
p / rho^2 are read from padded structure-of-arrays copies (`lanes`, `wlanes`).
The pair loops are branch-free on purpose. Skipping candidates beyond the support with a
branch was 1.4x faster on a resting lattice (the branch is predictable there) but
1.25-1.6x slower once the dam break is disordered (t > 0.2 s); trimming each row's span to the
support circle was slower still (2026-12-13, benchmarks/bench_wcsph.py).
"""

from __future__ import annotations

import numpy as np
from numba import literally, njit, prange

from sphcli.numerics.grid import (
    cell_of,
    counting_sort,
    row_span,
    sort_state,
    wrap_positions,
    wrapped_row,
    wrapped_spans,
)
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
from sphcli.numerics.literal_call import LiteralCall
from sphcli.numerics.sph_kernels import (
    GAUSSIAN,
    kernel_slope_over_r,
    kernel_value,
)

P_INV_H, P_H, P_SIGMA, P_SIGMA_D, P_SUPPORT2, P_MASS, P_RHO0, P_B = 0, 1, 2, 3, 4, 5, 6, 7
P_GAMMA, P_C0, P_ALPHA, P_ETA2, P_GX, P_GY, P_RAMP, P_CFL = 8, 9, 10, 11, 12, 13, 14, 15
P_DT_FIXED, P_CLAMP, P_MAX_DISP, P_DELTA, P_NU, P_PB = 16, 17, 18, 19, 20, 21
P_BODY_ZERO_MEAN, P_PRESSURE_SCALE = 22, 23
N_PARAMS = 24

# time-step limiters (observable dt_limit)
LIMIT_CFL, LIMIT_FORCE, LIMIT_VISCOUS, LIMIT_FIXED, LIMIT_LAMINAR = 0, 1, 2, 3, 4
# the renormalisation matrix of a particle with too few neighbours (det below this; 1 in
# the interior, about 1/4 at a flat free surface) is not inverted: its gradient is 0
MIN_RENORM_DET = 1e-2
# the inverse Tait equation rho = rho0 (p / B + 1)^(1/gamma) has no root for p <= -B: a
# wall pressure below that of rho = RHO_MIN_WALL rho0 is raised to it
RHO_MIN_WALL = 0.5
# divergence codes
OK, NON_FINITE, DISPLACEMENT = 0, 1, 2
# rows of the padded structure-of-arrays scratch of the fluid (`lanes`) and of the walls
# (`wlanes`; positions set once (or each step, a moving tank: place_walls), density and
# p / rho^2 by wall_pressure, the prescribed wall velocity v_w (W_VX, W_VY) by the model,
# the no-slip velocity 2 v_w - v~ (W_UX, W_UY) by wall_pressure)
L_X, L_Y, L_VX, L_VY, L_RHO, L_POR2, L_GX, L_GY = ROW_X, ROW_Y, ROW_VX, ROW_VY, 4, 5, 6, 7
# transport velocity only: 1 / rho^2 and d = v~ - v (= dt/2 a_b of the drift)
L_IR2, L_DX, L_DY = 8, 9, 10
# sph.laminar_correction = "particle" only: g_i, the laminar sum's factor (laminar_factors)
L_LAP = 11
N_LANE_ROWS = 12
# a particle whose laminar factor is below this (a splash, a free surface) is corrected as
# if it were this: at most 2x the uncorrected term
MIN_LAMINAR_FACTOR = 0.5
W_X, W_Y, W_RHO, W_POR2, W_VX, W_VY, W_UX, W_UY, W_IR2 = 0, 1, 2, 3, 4, 5, 6, 7, 8
N_WALL_ROWS = 9
# a moving tank's kinematics (motion[0], the array [A_x, A_y, omega]): d(t) = A sin(omega t)
M_AX, M_AY, M_OMEGA = 0, 1, 2


@njit(cache=True, parallel=True)
def kick_drift(x, v, a, ab, dt, max_disp, flag):
    """v += dt/2 a; x += dt v, or with the transport velocity (ab = the background-pressure
    acceleration a_b, else None) x += dt (v + dt/2 a_b) (Adami, Hu & Adams 2013 eq. 14).
    Flags (and counts) particles whose move is non-finite or longer than max_disp (one
    smoothing length: the step was far too large)."""
    n = x.shape[0]
    half = 0.5 * dt
    lim2 = max_disp * max_disp
    n_bad = 0
    for i in prange(n):
        vx = v[i, 0] + half * a[i, 0]
        vy = v[i, 1] + half * a[i, 1]
        if ab is None:
            dx = dt * vx
            dy = dt * vy
        else:
            dx = dt * (vx + half * ab[i, 0])
            dy = dt * (vy + half * ab[i, 1])
        d2 = dx * dx + dy * dy
        code = OK
        if not np.isfinite(d2):
            code = NON_FINITE
        elif d2 > lim2:
            code = DISPLACEMENT
        flag[i] = code
        n_bad += 1 if code != OK else 0
        v[i, 0] = vx
        v[i, 1] = vy
        x[i, 0] += dx
        x[i, 1] += dy
    return n_bad


@njit(cache=True, parallel=True)
def kick(v, a, dt):
    half = 0.5 * dt
    for i in prange(v.shape[0]):
        v[i, 0] += half * a[i, 0]
        v[i, 1] += half * a[i, 1]



@njit(cache=True, inline="always")
def _kernel_sum(kid, px, py, j_first, j_last, xi, yi, inv_h, sigma, acc):
    """acc[k] += W_ij for the lane-k candidates of one span (lanes.py); branch-free
    (W is 0 beyond the support). The Gaussian's exp() has no vector form here: padded lanes
    would cost an exp each, so it sums the span's candidates one by one into acc[0]."""
    if kid == GAUSSIAN:
        for j in range(j_first, j_last):
            dx = xi - px[j]
            dy = yi - py[j]
            acc[0] += kernel_value(kid, np.sqrt(dx * dx + dy * dy), inv_h, sigma)
        return
    for j0 in range(j_first, j_last, LANES):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(LANES):
            jk = ju + np.uint64(k)
            dx = xi - px[jk]
            dy = yi - py[jk]
            wv = kernel_value(kid, np.sqrt(dx * dx + dy * dy), inv_h, sigma)
            acc[k] += wv if k < m else 0.0


@njit(cache=True, inline="always")
def power(base, exponent):
    """base^exponent; an integral exponent (gamma = 7) by repeated squaring, which is ~10x
    cheaper than pow() and was 11 % of the density pass."""
    n = int(exponent)
    if n != exponent or n < 1 or n > 64:
        return base**exponent
    result = 1.0
    while n > 0:
        if n & 1:
            result *= base
        base *= base
        n >>= 1
    return result


@njit(cache=True, inline="always")
def tait(rho, rho0, b, gamma, clamp):
    """p = B ((rho/rho0)^gamma - 1), clamped at 0 when `clamp` (free surfaces)."""
    p = b * (power(rho / rho0, gamma) - 1.0)
    if clamp and p < 0.0:
        p = 0.0
    return p


@njit(cache=True, parallel=True)
def density(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start, rho,
            press, p_over_rho2, periodic):
    """Summation density over fluid and wall particles (self included), the Tait pressure
    and p / rho^2 (hoisted out of the force loop); rho and p / rho^2 also go to `lanes`.
    `periodic` (None: compiled out) = [per_x, per_y, L_x, L_y]: minimum-image pairs across
    the periodic sides (grid.wrapped_row / wrapped_spans)."""
    literally(kid)  # one kernel per specialisation (module docstring)
    inv_h = prm[P_INV_H]
    sigma = prm[P_SIGMA]
    mass = prm[P_MASS]
    rho0 = prm[P_RHO0]
    b = prm[P_B]
    gamma = prm[P_GAMMA]
    clamp = prm[P_CLAMP] > 0.0
    n = rho.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    wx = wlanes[W_X]
    wy = wlanes[W_Y]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        acc = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            xi = px[i]
            yi = py[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            for k in range(LANES):
                acc[k] = 0.0
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    _kernel_sum(kid, px, py, j0, j1, xi, yi, inv_h, sigma, acc)
                    j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
                    _kernel_sum(kid, wx, wy, j0, j1, xi, yi, inv_h, sigma, acc)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    _kernel_sum(kid, px, py, j0, j1, xi, yi + sy, inv_h, sigma, acc)
                    _kernel_sum(kid, px, py, k0, k1, xi + sx, yi + sy, inv_h, sigma, acc)
                    j0, j1, k0, k1, sx = wrapped_spans(wall_start, gy, cx, reach, ncx, periodic)
                    _kernel_sum(kid, wx, wy, j0, j1, xi, yi + sy, inv_h, sigma, acc)
                    _kernel_sum(kid, wx, wy, k0, k1, xi + sx, yi + sy, inv_h, sigma, acc)
            r = mass * lane_total(acc)
            p = tait(r, rho0, b, gamma, clamp)
            rho[i] = r
            press[i] = p
            p_over_rho2[i] = p / (r * r)
            lanes[L_RHO, i] = r
            lanes[L_POR2, i] = p / (r * r)


@njit(cache=True, inline="always")
def _wall_sums(kid, x, v, rho, press, j0, j1, xi, yi, inv_h, sigma, support2, noslip, sums):
    """(W, p W, rho dx W, rho dy W, vx W, vy W) summed onto `sums` over the fluid slots
    j0..j1 seen from (xi, yi); the velocity sums only with `noslip`."""
    sw, sp, srx, sry, svx, svy = sums
    for j in range(j0, j1):
        dx = xi - x[j, 0]
        dy = yi - x[j, 1]
        r2 = dx * dx + dy * dy
        if r2 < support2:
            wv = kernel_value(kid, np.sqrt(r2), inv_h, sigma)
            sw += wv
            sp += press[j] * wv
            srx += rho[j] * dx * wv
            sry += rho[j] * dy * wv
            if noslip is not None:
                svx += v[j, 0] * wv
                svy += v[j, 1] * wv
    return sw, sp, srx, sry, svx, svy


@njit(cache=True, parallel=True)
def wall_pressure(kid, xw, x, v, rho, press, prm, gx, gy_acc, inv_cell, ncx, ncy, reach,
                  cell_start, wall_rho, wall_p_over_rho2, wlanes, noslip, periodic):
    """Adami 2012 eq. 27: p_w extrapolated from the fluid around it with the hydrostatic
    correction, (gx, gy_acc) = g - a_w (the wall's acceleration: a moving tank);
    rho_w from the inverse Tait equation, which needs p > -B: p_w is kept at or above the
    pressure of rho = RHO_MIN_WALL rho0. Walls with no fluid in reach get p = 0,
    rho = rho0. With `noslip` (not None), in the same pass, the no-slip wall velocity
    u_w = 2 v_w - sum_f v_f W_wf / sum_f W_wf (Adami 2012 eq. 22-23; v_w prescribed, rows
    W_VX/W_VY) into rows W_UX/W_UY (u_w = v_w with no fluid in reach). Minimum image
    across the periodic sides unless `periodic` is None."""
    literally(kid)  # one kernel per specialisation (module docstring)
    inv_h = prm[P_INV_H]
    sigma = prm[P_SIGMA]
    support2 = prm[P_SUPPORT2]
    rho0 = prm[P_RHO0]
    b = prm[P_B]
    inv_gamma = 1.0 / prm[P_GAMMA]
    clamp = prm[P_CLAMP] > 0.0
    p_min = b * (power(RHO_MIN_WALL, prm[P_GAMMA]) - 1.0)
    for w in prange(xw.shape[0]):
        xi = xw[w, 0]
        yi = xw[w, 1]
        cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if periodic is None:
            for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                sums = _wall_sums(kid, x, v, rho, press, j0, j1, xi, yi, inv_h, sigma,
                                  support2, noslip, sums)
        else:
            for oy in range(-reach, reach + 1):
                gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                if not ok:
                    continue
                j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                sums = _wall_sums(kid, x, v, rho, press, j0, j1, xi, yi + sy, inv_h, sigma,
                                  support2, noslip, sums)
                sums = _wall_sums(kid, x, v, rho, press, k0, k1, xi + sx, yi + sy, inv_h,
                                  sigma, support2, noslip, sums)
        sw, sp, srx, sry, svx, svy = sums
        if noslip is not None:
            ux = wlanes[W_VX, w]
            uy = wlanes[W_VY, w]
            if sw > 0.0:
                ux = 2.0 * ux - svx / sw
                uy = 2.0 * uy - svy / sw
            wlanes[W_UX, w] = ux
            wlanes[W_UY, w] = uy
        if sw > 0.0:
            p = (sp + gx * srx + gy_acc * sry) / sw
            if clamp and p < 0.0:
                p = 0.0
            if p < p_min:  # no density for p <= -B (NaN before 2026-12-17)
                p = p_min
            r = rho0 * (p / b + 1.0) ** inv_gamma
        else:
            p = 0.0
            r = rho0
        wall_rho[w] = r
        wall_p_over_rho2[w] = p / (r * r)
        wlanes[W_RHO, w] = r
        wlanes[W_POR2, w] = p / (r * r)



@njit(cache=True, inline="always")
def _force_span(kid, pj, ptv, j_first, j_last, pi, coef, viscous, laminar, transport,
                moving, wallv, noslip, acc_x, acc_y, acc_bx, acc_by, tensile):
    """acc[k] += f_ij (_pair_force) for the lane-k candidates of one span (lanes.py),
    branch-free: the kernel factor is 0 beyond the support and the pair vector is 0 for the
    particle itself. `moving` is False for walls (v_j = 0 unless `wallv`). The Gaussian
    sums one by one into lane 0 (see _kernel_sum)."""
    if kid == GAUSSIAN:
        for j in range(j_first, j_last):
            fx, fy, bx, by = _pair_force(kid, pj, ptv, j, pi, coef, viscous, laminar,
                                         transport, moving, wallv, noslip, tensile)
            acc_x[0] += fx
            acc_y[0] += fy
            if transport is not None:
                acc_bx[0] += bx
                acc_by[0] += by
        return
    for j0 in range(j_first, j_last, LANES):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(LANES):
            fx, fy, bx, by = _pair_force(kid, pj, ptv, ju + np.uint64(k), pi, coef, viscous,
                                         laminar, transport, moving, wallv, noslip, tensile)
            acc_x[k] += fx if k < m else 0.0
            acc_y[k] += fy if k < m else 0.0
            if transport is not None:
                acc_bx[k] += bx if k < m else 0.0
                acc_by[k] += by if k < m else 0.0


@njit(cache=True, inline="always")
def _pair_force(kid, pj, ptv, j, pi, coef, viscous, laminar, transport, moving, wallv,
                noslip, tensile):
    """f_ij of one pair (a_i = g - m sum_j f_ij), F = (dW/dr) / r, x_ij = x_i - x_j,
    v_ij = v_i - v_j:
        f_ij = (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) F x_ij
               - nu (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + eta^2) (v_i - u_j)
    Pi_ij = -alpha c0 h min(v_ij.x_ij, 0) / ((r^2 + eta^2) rho_ij), rho_ij the mean density
    (visc_coef = 2 alpha c0 h; Monaghan 1992 eq. 4.1); the laminar term (Morris, Fox & Zhu
    1997 eq. 8, mu = rho nu) for fluid pairs (u_j = v_j) and, with `noslip`, wall pairs
    with u_j = 2 v_w - v~ (Adami, Hu & Adams 2012 eq. 23); without it walls are free-slip.
    Walls have v_j = 0, or the prescribed v_w with `wallv` (moving walls). With `transport`
    also b_ij = (1/rho_i^2 + 1/rho_j^2) F x_ij (a_b,i = -p_b m sum_j b_ij, Adami et al. 2013
    eq. 13), else (bx, by) = 0, and in f_ij the stress of the transport velocity,
    -(1/rho_i^2 + 1/rho_j^2) (A_i + A_j)/2 . F x_ij, A = rho v (x) (v~ - v) (eq. 8; walls
    A_j = 0). ptv = (1/rho^2, d_x, d_y) rows, d = v~ - v. With `tensile` = [eps, 1 / W(dx),
    sigma] Monaghan 2000's artificial pressure R_ij (W_ij / W(dx))^4 is added to the pressure
    term, R_ij = eps (|p_i|/rho_i^2 + |p_j|/rho_j^2) (Monaghan 2000 eq. 4.7 and sec. 5;
    Gray, Monaghan & Swift 2001 take eps 0.01 for positive pressures)."""
    px, py, pvx, pvy, pux, puy, prho, ppor2 = pj
    xi, yi, vxi, vyi, rho_i, por2_i, ir2_i, dxi, dyi, g_i = pi
    inv_h, sigma_d, eta2, visc_coef, nu, pressure_scale = coef
    dx = xi - px[j]
    dy = yi - py[j]
    r2 = dx * dx + dy * dy
    f = kernel_slope_over_r(kid, np.sqrt(r2), inv_h, sigma_d)
    term = por2_i + ppor2[j]
    if tensile is not None:
        fw = kernel_value(kid, np.sqrt(r2), inv_h, tensile[2]) * tensile[1]
        fw *= fw
        term += tensile[0] * (abs(por2_i) + abs(ppor2[j])) * fw * fw
    term *= pressure_scale  # 1, or 1 / the lattice gradient moment (pressure_lattice_scale)
    if viscous is not None:
        if moving or wallv is not None:
            vdotr = (vxi - pvx[j]) * dx + (vyi - pvy[j]) * dy
        else:
            vdotr = vxi * dx + vyi * dy
        term -= visc_coef * min(vdotr, 0.0) / ((r2 + eta2) * (rho_i + prho[j]))
    c = term * f
    fx = c * dx
    fy = c * dy
    if laminar is not None and (moving or noslip is not None):
        rho_j = prho[j]
        lv = nu * (rho_i + rho_j) / (rho_i * rho_j) * f * r2 / (r2 + eta2)
        if laminar.shape[0] > 1:  # per-particle factors: 2 / (g_i + g_j), walls 1 / g_i
            lv *= 2.0 / (g_i + laminar[j]) if moving else 1.0 / g_i
        fx -= lv * (vxi - pux[j])
        fy -= lv * (vyi - puy[j])
    bx = 0.0
    by = 0.0
    if transport is not None:
        pir2, pdx, pdy = ptv
        cb = (ir2_i + pir2[j]) * f
        bx = cb * dx
        by = cb * dy
        # (A_i + A_j)/2 . x_ij = (rho_i v_i (d_i . x_ij) + rho_j v_j (d_j . x_ij)) / 2
        si = 0.5 * rho_i * (dxi * dx + dyi * dy)
        ax_ = si * vxi
        ay_ = si * vyi
        if moving:
            sj = 0.5 * prho[j] * (pdx[j] * dx + pdy[j] * dy)
            ax_ += sj * pvx[j]
            ay_ += sj * pvy[j]
        fx -= cb * ax_
        fy -= cb * ay_
    return fx, fy, bx, by


@njit(cache=True, inline="always")
def body_at(body, xi, yi):
    """The body-force acceleration at (xi, yi): the sum over the regions [x0, y0, x1, y1)
    that hold it (rows of `body`: x0, y0, x1, y1, ax, ay)."""
    bx = 0.0
    by = 0.0
    for r in range(body.shape[0]):
        if body[r, 0] <= xi < body[r, 2] and body[r, 1] <= yi < body[r, 3]:
            bx += body[r, 4]
            by += body[r, 5]
    return bx, by


@njit(cache=True)
def remove_body_mean(body, px, py, a):
    """a_i -= (1/n) sum_j b(x_j): the body force then adds no net momentum (equal masses).
    In a fully periodic box the +F and -F regions of the reverse Poiseuille flow balance only
    while they hold equal particle counts; their imbalance would drive a mean flow that
    nothing damps. A sequential sum: the same result for any thread count."""
    n = a.shape[0]
    if n == 0:
        return
    sx = 0.0
    sy = 0.0
    for i in range(n):
        bx, by = body_at(body, px[i], py[i])
        sx += bx
        sy += by
    mx = sx / n
    my = sy / n
    for i in range(n):
        a[i, 0] -= mx
        a[i, 1] -= my


@njit(cache=True, parallel=True)
def forces(kid, lanes, wlanes, prm, gx, gy_acc, inv_cell, ncx, ncy, reach, cell_start,
           wall_start, viscous, laminar, wallv, noslip, periodic, body, transport, a,
           tensile):
    """a_i = g + b(x_i) - m sum_j f_ij (_pair_force) over fluid and wall neighbours (walls
    with the prescribed velocity with `wallv`, in the laminar term with `noslip`; minimum
    image across the periodic sides unless `periodic` is None; b the body-force regions,
    None: none); with `transport` (an (n, 2) array, else None) also the background-pressure
    acceleration transport_i = -p_b m sum_j b_ij; `tensile` (None: off) Monaghan 2000's
    artificial pressure (_pair_force)."""
    literally(kid)  # one kernel per specialisation (module docstring)
    coef = (prm[P_INV_H], prm[P_SIGMA_D], prm[P_ETA2], 2.0 * prm[P_ALPHA] * prm[P_C0] * prm[P_H],
            prm[P_NU], prm[P_PRESSURE_SCALE])
    mass = prm[P_MASS]
    pb = prm[P_PB]
    n = a.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    pvx = lanes[L_VX]
    pvy = lanes[L_VY]
    prho = lanes[L_RHO]
    ppor2 = lanes[L_POR2]
    ptv = (lanes[L_IR2], lanes[L_DX], lanes[L_DY])
    wx = wlanes[W_X]
    wy = wlanes[W_Y]
    wrho = wlanes[W_RHO]
    wpor2 = wlanes[W_POR2]
    fluid = (px, py, pvx, pvy, pvx, pvy, prho, ppor2)
    walls = (wx, wy, wlanes[W_VX], wlanes[W_VY], wlanes[W_UX], wlanes[W_UY], wrho, wpor2)
    wtv = (wlanes[W_IR2], wlanes[W_X], wlanes[W_Y])  # d of walls unused (A_j = 0)
    for blk in prange((n + BLOCK - 1) // BLOCK):
        acc_x = np.empty(LANES)
        acc_y = np.empty(LANES)
        acc_bx = np.zeros(LANES)
        acc_by = np.zeros(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            ir2_i, dx_i, dy_i = ptv[0][i], ptv[1][i], ptv[2][i]
            g_i = 1.0
            if laminar is not None and laminar.shape[0] > 1:
                g_i = laminar[i]
            pi = (px[i], py[i], pvx[i], pvy[i], prho[i], ppor2[i], ir2_i, dx_i, dy_i, g_i)
            cx, cy = cell_of(px[i], py[i], inv_cell, ncx, ncy)
            for k in range(LANES):
                acc_x[k] = 0.0
                acc_y[k] = 0.0
                if transport is not None:
                    acc_bx[k] = 0.0
                    acc_by[k] = 0.0
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    _force_span(kid, fluid, ptv, j0, j1, pi, coef, viscous, laminar, transport,
                                True, None, None, acc_x, acc_y, acc_bx, acc_by, tensile)
                    j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
                    _force_span(kid, walls, wtv, j0, j1, pi, coef, viscous, laminar, transport,
                                False, wallv, noslip, acc_x, acc_y, acc_bx, acc_by, tensile)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    pa = (px[i], py[i] + sy, pvx[i], pvy[i], prho[i], ppor2[i], ir2_i, dx_i,
                          dy_i, g_i)
                    pb_ = (px[i] + sx, py[i] + sy, pvx[i], pvy[i], prho[i], ppor2[i], ir2_i,
                           dx_i, dy_i, g_i)
                    _force_span(kid, fluid, ptv, j0, j1, pa, coef, viscous, laminar, transport,
                                True, None, None, acc_x, acc_y, acc_bx, acc_by, tensile)
                    _force_span(kid, fluid, ptv, k0, k1, pb_, coef, viscous, laminar, transport,
                                True, None, None, acc_x, acc_y, acc_bx, acc_by, tensile)
                    j0, j1, k0, k1, sx = wrapped_spans(wall_start, gy, cx, reach, ncx, periodic)
                    pb_ = (px[i] + sx, py[i] + sy, pvx[i], pvy[i], prho[i], ppor2[i], ir2_i,
                           dx_i, dy_i, g_i)
                    _force_span(kid, walls, wtv, j0, j1, pa, coef, viscous, laminar, transport,
                                False, wallv, noslip, acc_x, acc_y, acc_bx, acc_by, tensile)
                    _force_span(kid, walls, wtv, k0, k1, pb_, coef, viscous, laminar, transport,
                                False, wallv, noslip, acc_x, acc_y, acc_bx, acc_by, tensile)
            ax = gx - mass * lane_total(acc_x)
            ay = gy_acc - mass * lane_total(acc_y)
            if body is not None:
                bx, by = body_at(body, px[i], py[i])
                ax += bx
                ay += by
            a[i, 0] = ax
            a[i, 1] = ay
            if transport is not None:
                transport[i, 0] = -pb * mass * lane_total(acc_bx)
                transport[i, 1] = -pb * mass * lane_total(acc_by)


@njit(cache=True, parallel=True)
def transport_lanes(lanes, n, wlanes, n_walls, order, transport, tmp, dt):
    """The transport velocity's rows: L_IR2 and W_IR2 = 1 / rho^2 of the fluid and the
    walls, and d = v~ - v = dt/2 a_b of the drift just made (transport holds a_b in the
    order before this step's sort: it is permuted into the new cell order, slot k <- old
    index order[k])."""
    half = 0.5 * dt
    for k in prange(n):
        j = order[k]
        tmp[k, 0] = transport[j, 0]
        tmp[k, 1] = transport[j, 1]
    for i in prange(n):
        transport[i, 0] = tmp[i, 0]
        transport[i, 1] = tmp[i, 1]
        lanes[L_DX, i] = half * tmp[i, 0]
        lanes[L_DY, i] = half * tmp[i, 1]
        r = lanes[L_RHO, i]
        lanes[L_IR2, i] = 1.0 / (r * r)
    for w in prange(n_walls):
        r = wlanes[W_RHO, w]
        wlanes[W_IR2, w] = 1.0 / (r * r)


@njit(cache=True, inline="always")
def _drho_sum(kid, px, py, pvx, pvy, prho, pgx, pgy, j_first, j_last, pi, coef, diffusion,
               renorm, hydro, moving, wallv, acc):
    """acc[k] += F / rho_j (rho_i v_ij.x_ij - dcoef (2 (rho_j - rho_i)
    + (<grad rho>_i + <grad rho>_j).x_ij)) for the lane-k candidates of one span; the
    diffusion for fluid pairs only, the gradients only with `renorm` (without: Molteni &
    Colagrossi's form); with `hydro` rho_j - rho_i less its hydrostatic part
    rho0 ((1 + (rho0 / B) g.x_ji)^(1/gamma) - 1) (Fourtakas et al. 2019 eq. 13; hg = (rho0 /
    B) g in coef); walls (moving False) have v_j = 0, or the prescribed wall velocity
    with `wallv`. The Gaussian sums one by one into lane 0."""
    xi, yi, vxi, vyi, rho_i, gxi, gyi = pi
    inv_h, sigma_d, dcoef, hgx, hgy, rho0, inv_gamma = coef
    width = LANES
    if kid == GAUSSIAN:  # pruned at compile time (kid is a literal): width stays a constant
        width = 1
    for j0 in range(j_first, j_last, width):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(width):
            jk = ju + np.uint64(k)
            dx = xi - px[jk]
            dy = yi - py[jk]
            f = kernel_slope_over_r(kid, np.sqrt(dx * dx + dy * dy), inv_h, sigma_d)
            if moving or wallv is not None:
                s = rho_i * ((vxi - pvx[jk]) * dx + (vyi - pvy[jk]) * dy)
            else:
                s = rho_i * (vxi * dx + vyi * dy)
            if diffusion is not None and moving:
                dif = 2.0 * (prho[jk] - rho_i)
                if hydro is not None:  # x_ji = -(dx, dy)
                    dif -= 2.0 * rho0 * ((1.0 - hgx * dx - hgy * dy) ** inv_gamma - 1.0)
                if renorm is not None:
                    dif += (gxi + pgx[jk]) * dx + (gyi + pgy[jk]) * dy
                s -= dcoef * dif
            acc[k] += f * s / prho[jk] if k < m else 0.0



@njit(cache=True, parallel=True)
def continuity_density(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                       wall_start, diffusion, renorm, hydro, gx, gy, wallv, periodic, dt, rho,
                       drho, press, p_over_rho2):
    """drho_i/dt = m sum_j F / rho_j (rho_i v_ij.x_ij - delta h c0 psi-term) over fluid and
    wall j (_drho_sum; Monaghan 1992 eq. 2.9 with the delta-SPH diffusion), from the
    step's drifted positions and half-step velocities and the densities in lanes (rho_n);
    then rho_n+1 = rho_n + dt drho (the density drifts like the position: a leapfrog for
    the (v, rho) pair), its Tait pressure and p / rho^2, also into `lanes`. (gx, gy): the
    gravity the hydrostatic part of the diffusion (`hydro`) is taken under."""
    literally(kid)  # one kernel per specialisation (module docstring)
    kh = prm[P_RHO0] / prm[P_B]
    coef = (prm[P_INV_H], prm[P_SIGMA_D], prm[P_DELTA] * prm[P_H] * prm[P_C0], kh * gx,
            kh * gy, prm[P_RHO0], 1.0 / prm[P_GAMMA])
    mass = prm[P_MASS]
    rho0 = prm[P_RHO0]
    b = prm[P_B]
    gamma = prm[P_GAMMA]
    clamp = prm[P_CLAMP] > 0.0
    n = rho.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    pvx = lanes[L_VX]
    pvy = lanes[L_VY]
    prho = lanes[L_RHO]
    pgx = lanes[L_GX]
    pgy = lanes[L_GY]
    wx = wlanes[W_X]
    wy = wlanes[W_Y]
    wrho = wlanes[W_RHO]
    wvx = wlanes[W_VX]
    wvy = wlanes[W_VY]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        acc = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            pi = (px[i], py[i], pvx[i], pvy[i], prho[i], pgx[i], pgy[i])
            cx, cy = cell_of(px[i], py[i], inv_cell, ncx, ncy)
            for k in range(LANES):
                acc[k] = 0.0
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    _drho_sum(kid, px, py, pvx, pvy, prho, pgx, pgy, j0, j1, pi, coef,
                              diffusion, renorm, hydro, True, None, acc)
                    j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
                    _drho_sum(kid, wx, wy, wvx, wvy, wrho, wx, wy, j0, j1, pi, coef,
                              diffusion, renorm, hydro, False, wallv, acc)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    pa = (px[i], py[i] + sy, pvx[i], pvy[i], prho[i], pgx[i], pgy[i])
                    pb = (px[i] + sx, py[i] + sy, pvx[i], pvy[i], prho[i], pgx[i], pgy[i])
                    _drho_sum(kid, px, py, pvx, pvy, prho, pgx, pgy, j0, j1, pa, coef,
                              diffusion, renorm, hydro, True, None, acc)
                    _drho_sum(kid, px, py, pvx, pvy, prho, pgx, pgy, k0, k1, pb, coef,
                              diffusion, renorm, hydro, True, None, acc)
                    j0, j1, k0, k1, sx = wrapped_spans(wall_start, gy, cx, reach, ncx, periodic)
                    pb = (px[i] + sx, py[i] + sy, pvx[i], pvy[i], prho[i], pgx[i], pgy[i])
                    _drho_sum(kid, wx, wy, wvx, wvy, wrho, wx, wy, j0, j1, pa, coef,
                              diffusion, renorm, hydro, False, wallv, acc)
                    _drho_sum(kid, wx, wy, wvx, wvy, wrho, wx, wy, k0, k1, pb, coef,
                              diffusion, renorm, hydro, False, wallv, acc)
            d = mass * lane_total(acc)
            drho[i] = d
            rho[i] = prho[i] + dt * d
    for i in prange(n):  # after every particle has read rho_n from lanes
        r = rho[i]
        if clamp and r < rho0:
            # clamp: the density never falls below rho0 either (p = 0 there anyway); else a
            # splash's density drifts down (to 0.55 rho0, measured) and it meets a wall with
            # no pressure to stop it (leaks into a corner of the wcsph dataset scene)
            r = rho0
            rho[i] = r
        p = tait(r, rho0, b, gamma, clamp)
        press[i] = p
        p_over_rho2[i] = p / (r * r)
        lanes[L_RHO, i] = r
        lanes[L_POR2, i] = p / (r * r)


@njit(cache=True, inline="always")
def _renorm_sum(kid, px, py, prho, j_first, j_last, xi, yi, rho_i, inv_h, sigma_d, acc):
    """Lane sums of one span for the renormalised density gradient (renormalised_gradient):
    acc[0..4][k] += F/rho_j (dx dx, dx dy, dy dy, (rho_j - rho_i) dx, (rho_j - rho_i) dy)."""
    for j0 in range(j_first, j_last, LANES):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(LANES):
            jk = ju + np.uint64(k)
            dx = xi - px[jk]
            dy = yi - py[jk]
            f = kernel_slope_over_r(kid, np.sqrt(dx * dx + dy * dy), inv_h, sigma_d)
            w = f / prho[jk] if k < m else 0.0
            d = prho[jk] - rho_i
            acc[0, k] += w * dx * dx
            acc[1, k] += w * dx * dy
            acc[2, k] += w * dy * dy
            acc[3, k] += w * d * dx
            acc[4, k] += w * d * dy



@njit(cache=True, parallel=True)
def renormalised_gradient(kid, lanes, prm, inv_cell, ncx, ncy, reach, cell_start, periodic):
    """<grad rho>_i = L_i sum_j (rho_j - rho_i) grad_i W_ij V_j, L_i = (sum_j x_ji (x)
    grad_i W_ij V_j)^-1, V_j = m / rho_j, over fluid j (Antuono et al. 2010 eq. 9; exact
    for a linear density field), into lanes rows L_GX, L_GY; 0 where det L_i^-1 <
    MIN_RENORM_DET (too few neighbours)."""
    literally(kid)  # one kernel per specialisation (module docstring)
    inv_h = prm[P_INV_H]
    sigma_d = prm[P_SIGMA_D]
    mass = prm[P_MASS]
    n = lanes.shape[1] - LANES
    px = lanes[L_X]
    py = lanes[L_Y]
    prho = lanes[L_RHO]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        acc = np.empty((5, LANES))
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            xi = px[i]
            yi = py[i]
            rho_i = prho[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            acc[:, :] = 0.0
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    _renorm_sum(kid, px, py, prho, j0, j1, xi, yi, rho_i, inv_h, sigma_d, acc)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    _renorm_sum(kid, px, py, prho, j0, j1, xi, yi + sy, rho_i, inv_h, sigma_d,
                                acc)
                    _renorm_sum(kid, px, py, prho, k0, k1, xi + sx, yi + sy, rho_i, inv_h,
                                sigma_d, acc)
            # x_ji (x) F x_ij = -F x_ij x_ij^T
            a11 = -mass * lane_total(acc[0])
            a12 = -mass * lane_total(acc[1])
            a22 = -mass * lane_total(acc[2])
            b1 = mass * lane_total(acc[3])
            b2 = mass * lane_total(acc[4])
            det = a11 * a22 - a12 * a12
            gx = 0.0
            gy_ = 0.0
            if det > MIN_RENORM_DET:
                gx = (a22 * b1 - a12 * b2) / det
                gy_ = (a11 * b2 - a12 * b1) / det
            lanes[L_GX, i] = gx
            lanes[L_GY, i] = gy_


@njit(cache=True, inline="always")
def _laminar_factor_sum(kid, px, py, prho, j_first, j_last, xi, yi, rho_i, inv_h, sigma_d,
                        eta2, acc):
    """acc[k] += (rho_i + rho_j) / (rho_i rho_j) (-F) r^4 / (r^2 + eta2) for the lane-k
    candidates of one span (laminar_factors; 0 for the particle itself, r = 0)."""
    for j0 in range(j_first, j_last, LANES):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(LANES):
            jk = ju + np.uint64(k)
            dx = xi - px[jk]
            dy = yi - py[jk]
            r2 = dx * dx + dy * dy
            f = kernel_slope_over_r(kid, np.sqrt(r2), inv_h, sigma_d)
            rho_j = prho[jk]
            w = -(rho_i + rho_j) / (rho_i * rho_j) * f * r2 * r2 / (r2 + eta2)
            acc[k] += w if k < m else 0.0


@njit(cache=True, parallel=True)
def laminar_factors(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                    wall_start, noslip, periodic, g):
    """g_i = m sum_j (rho_i + rho_j) / (rho_i rho_j) (-F_ij) r^4 / (r^2 + eta2) / 4: the
    laminar term's sum for v = |x - x_i|^2 over its exact Laplacian 2 d = 4, over the fluid
    and (with `noslip`) the wall neighbours the term sums over; 1 where the sum is exact,
    floored at MIN_LAMINAR_FACTOR. The term then weighs a fluid pair by 2 / (g_i + g_j)
    (symmetric: momentum is kept) and a wall pair by 1 / g_i, which removes the isotropic
    part of the operator's error on any particle distribution (the idea of the consistent
    Laplacians, e.g. Fatehi & Manzari 2011, reduced to one scalar per particle)."""
    literally(kid)  # one kernel per specialisation (module docstring)
    inv_h = prm[P_INV_H]
    sigma_d = prm[P_SIGMA_D]
    eta2 = prm[P_ETA2]
    quarter_m = 0.25 * prm[P_MASS]
    n = lanes.shape[1] - LANES
    px = lanes[L_X]
    py = lanes[L_Y]
    prho = lanes[L_RHO]
    wx = wlanes[W_X]
    wy = wlanes[W_Y]
    wrho = wlanes[W_RHO]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        acc = np.empty(LANES)
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            xi = px[i]
            yi = py[i]
            rho_i = prho[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            acc[:] = 0.0
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    _laminar_factor_sum(kid, px, py, prho, j0, j1, xi, yi, rho_i, inv_h,
                                        sigma_d, eta2, acc)
                    if noslip is not None:
                        j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
                        _laminar_factor_sum(kid, wx, wy, wrho, j0, j1, xi, yi, rho_i, inv_h,
                                            sigma_d, eta2, acc)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    _laminar_factor_sum(kid, px, py, prho, j0, j1, xi, yi + sy, rho_i, inv_h,
                                        sigma_d, eta2, acc)
                    _laminar_factor_sum(kid, px, py, prho, k0, k1, xi + sx, yi + sy, rho_i,
                                        inv_h, sigma_d, eta2, acc)
                    if noslip is not None:
                        j0, j1, k0, k1, sx = wrapped_spans(wall_start, gy, cx, reach, ncx,
                                                           periodic)
                        _laminar_factor_sum(kid, wx, wy, wrho, j0, j1, xi, yi + sy, rho_i,
                                            inv_h, sigma_d, eta2, acc)
                        _laminar_factor_sum(kid, wx, wy, wrho, k0, k1, xi + sx, yi + sy,
                                            rho_i, inv_h, sigma_d, eta2, acc)
            g[i] = max(quarter_m * lane_total(acc), MIN_LAMINAR_FACTOR)


@njit(cache=True, parallel=True)
def density_lanes(order, rho, tmp, lanes):
    """rho into the cell order of sort_state (slot k <- old index order[k]) and into
    lanes row L_RHO (continuity density)."""
    n = rho.shape[0]
    for k in prange(n):
        tmp[k] = rho[order[k]]
    for k in prange(n):
        rho[k] = tmp[k]
        lanes[L_RHO, k] = tmp[k]


@njit(cache=True, parallel=True)
def _chunk_max(v, a, chunk_out):
    """Per-chunk max |v|^2 and |a|^2 (max is exact, so the result is thread-independent)."""
    n = v.shape[0]
    n_chunks = chunk_out.shape[0]
    size = (n + n_chunks - 1) // n_chunks
    for c in prange(n_chunks):
        mv = 0.0
        ma = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            mv = max(mv, v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
            ma = max(ma, a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1])
        chunk_out[c, 0] = mv
        chunk_out[c, 1] = ma


@njit(cache=True)
def next_dt(v, a, prm, chunk_out):
    """(dt, limiter): the smallest of the CFL, force, artificial-viscous and laminar
    (h^2 / (8 nu)) conditions (Monaghan 1992; Morris, Fox, Zhu 1997), or the fixed dt."""
    if prm[P_DT_FIXED] > 0.0:
        return prm[P_DT_FIXED], LIMIT_FIXED
    _chunk_max(v, a, chunk_out)
    vmax2 = 0.0
    amax2 = 0.0
    for c in range(chunk_out.shape[0]):
        vmax2 = max(vmax2, chunk_out[c, 0])
        amax2 = max(amax2, chunk_out[c, 1])
    h = prm[P_H]
    cfl = prm[P_CFL]
    c0 = prm[P_C0]
    dt = cfl * h / (c0 + np.sqrt(vmax2))
    limiter = LIMIT_CFL
    if amax2 > 0.0:
        dt_force = cfl * np.sqrt(h / np.sqrt(amax2))
        if dt_force < dt:
            dt = dt_force
            limiter = LIMIT_FORCE
    if prm[P_ALPHA] > 0.0:
        dt_visc = h / (prm[P_ALPHA] * c0)
        if dt_visc < dt:
            dt = dt_visc
            limiter = LIMIT_VISCOUS
    if prm[P_NU] > 0.0:
        dt_lam = 0.125 * h * h / prm[P_NU]
        if dt_lam < dt:
            dt = dt_lam
            limiter = LIMIT_LAMINAR
    return dt, limiter


@njit(cache=True)
def gravity_at(prm, t):
    """g(t): a smooth ramp 0.5 (1 + sin(pi (t/T - 1/2))) over T = prm[P_RAMP] (Adami 2012
    sec. 4.1 damping of the start), then g."""
    ramp = prm[P_RAMP]
    scale = 1.0
    if ramp > 0.0 and t < ramp:
        scale = 0.5 * (1.0 + np.sin(np.pi * (t / ramp - 0.5)))
    return prm[P_GX] * scale, prm[P_GY] * scale


@njit(cache=True)
def tank_kinematics(kin, t):
    """(d, v, a) of the tank at time t, each an (x, y) pair: d = A sin(omega t),
    v = A omega cos(omega t), a = -A omega^2 sin(omega t)."""
    om = kin[M_OMEGA]
    s = np.sin(om * t)
    c = np.cos(om * t)
    ax = kin[M_AX]
    ay = kin[M_AY]
    return ((ax * s, ay * s), (ax * om * c, ay * om * c),
            (-ax * om * om * s, -ay * om * om * s))


@njit(cache=True)
def place_walls(motion, t, xw, wlanes, inv_cell, ncx, ncy, wall_start):
    """A moving tank at time t: wall particles at x0 + d(t), sorted into the cell grid
    again (wall_start), their velocity v0 + v(t) (v0: a side's wall_velocity) into rows
    W_VX/W_VY, their last density (W_RHO, read by the continuity density before
    wall_pressure) carried to their new slots. motion = (kinematics [A_x, A_y, omega],
    x0 (n_w, 2) and v0 (n_w, 2) in set-up order, and scratch: keys, order, ids (slot ->
    set-up index), positions (n_w, 2), densities (n_w)). Returns a(t)."""
    kin, x0, v0, wkeys, worder, wids, wpos, wscr = motion
    d, vel, acc = tank_kinematics(kin, t)
    n = x0.shape[0]
    for k in range(n):
        wscr[wids[k]] = wlanes[W_RHO, k]
    for i in range(n):
        wpos[i, 0] = x0[i, 0] + d[0]
        wpos[i, 1] = x0[i, 1] + d[1]
    counting_sort(wpos, inv_cell, ncx, ncy, wkeys, worder, wall_start)
    for k in range(n):
        o = worder[k]
        wids[k] = o
        xw[k, 0] = wpos[o, 0]
        xw[k, 1] = wpos[o, 1]
        wlanes[W_X, k] = wpos[o, 0]
        wlanes[W_Y, k] = wpos[o, 1]
        wlanes[W_VX, k] = v0[o, 0] + vel[0]
        wlanes[W_VY, k] = v0[o, 1] + vel[1]
        wlanes[W_RHO, k] = wscr[o]
    return acc


@njit(cache=True)
def accelerations(kid, x, v, ids, xw, prm, grid_i, inv_cell, cell_start, wall_start,
                  x_tmp, v_tmp, ids_tmp, keys, order, lanes, wlanes, rho, drho, rho_tmp,
                  press, p_over_rho2, wall_rho, wall_p_over_rho2, viscous, continuity,
                  diffusion, renorm, hydro, tensile, laminar, wallv, noslip, motion, periodic,
                  body, transport, t, dt, a):
    """Sort the fluid into the grid (and, a moving tank (`motion`), place the walls at
    time t), then the density (summation; or with `continuity` rho += dt drho/dt,
    delta-SPH diffusion and the renormalised gradient as given), the wall pressure and the
    forces at time t."""
    literally(kid)  # one kernel per specialisation (module docstring)
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    awx = 0.0
    awy = 0.0
    if motion is not None:
        awx, awy = place_walls(motion, t, xw, wlanes, inv_cell, ncx, ncy, wall_start)
    sort_state(x, v, ids, inv_cell, ncx, ncy, keys, order, cell_start, x_tmp, v_tmp, ids_tmp)
    fill_lanes(x, v, lanes)
    gx, gy = gravity_at(prm, t)
    if continuity is None:
        density(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start, wall_start,
                rho, press, p_over_rho2, periodic)
    else:
        density_lanes(order, rho, rho_tmp, lanes)
        if renorm is not None:
            renormalised_gradient(kid, lanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                                  periodic)
        continuity_density(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                           wall_start, diffusion, renorm, hydro, gx - awx, gy - awy, wallv,
                           periodic, dt, rho, drho, press, p_over_rho2)
    # Adami 2012 eq. 27: the walls' pressure sees g - a_w
    wall_pressure(kid, xw, x, v, rho, press, prm, gx - awx, gy - awy, inv_cell, ncx, ncy,
                  reach, cell_start, wall_rho, wall_p_over_rho2, wlanes, noslip, periodic)
    if transport is not None:
        transport_lanes(lanes, x.shape[0], wlanes, xw.shape[0], order, transport, x_tmp, dt)
    if laminar is not None and laminar.shape[0] > 1:
        laminar_factors(kid, lanes, wlanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                        wall_start, noslip, periodic, laminar)
    forces(kid, lanes, wlanes, prm, gx, gy, inv_cell, ncx, ncy, reach, cell_start, wall_start,
           viscous, laminar, wallv, noslip, periodic, body, transport, a, tensile)
    if body is not None and prm[P_BODY_ZERO_MEAN] != 0.0:
        remove_body_mean(body, lanes[L_X], lanes[L_Y], a)


@njit(cache=True)
def advance(kid, x, v, a, ids, xw, prm, grid_i, inv_cell, cell_start, wall_start, x_tmp,
            v_tmp, ids_tmp, keys, order, lanes, wlanes, rho, drho, rho_tmp, press,
            p_over_rho2, wall_rho, wall_p_over_rho2, viscous, continuity, diffusion, renorm,
            hydro, tensile, laminar, wallv, noslip, motion, periodic, body, transport, clock,
            max_steps, t_stop, flag, chunk_out):
    """Up to `max_steps` leapfrog steps, the last one shortened to land on t_stop exactly.

    clock = [t, dt_next, limiter, dt_last] (float64) is read and updated. Returns
    (steps done, landed on t_stop, number of flagged particles); on a non-zero count the
    state is left as it diverged and `flag` marks the particles."""
    literally(kid)  # one kernel per specialisation (module docstring)
    t = clock[0]
    for s in range(max_steps):
        dt = clock[1]
        landed = False
        # land when t_stop is within rounding of a whole step: a fixed dt (sph.dt) then takes
        # the same number of steps per frame (100 steps of 4e-4 s sum to 0.04 - 7e-18; a
        # strict test took a 101st step of 7e-18 s)
        if t + dt * (1.0 + 1e-9) >= t_stop:
            dt = t_stop - t
            landed = True
        n_bad = kick_drift(x, v, a, transport, dt, prm[P_MAX_DISP], flag)
        if n_bad > 0:
            return s, False, n_bad
        if periodic is not None:
            wrap_positions(x, periodic)
        t = t_stop if landed else t + dt
        accelerations(kid, x, v, ids, xw, prm, grid_i, inv_cell, cell_start, wall_start, x_tmp,
                      v_tmp, ids_tmp, keys, order, lanes, wlanes, rho, drho, rho_tmp, press,
                      p_over_rho2, wall_rho, wall_p_over_rho2, viscous, continuity, diffusion,
                      renorm, hydro, tensile, laminar, wallv, noslip, motion, periodic, body,
                      transport, t, dt, a)
        kick(v, a, dt)
        clock[0] = t
        clock[3] = dt
        dt_next, limiter = next_dt(v, a, prm, chunk_out)
        clock[1] = dt_next
        clock[2] = limiter
        if landed:
            return s + 1, True, 0
    return max_steps, False, 0


# Entry points called from Python: the kernel id typed as a literal once per signature, not
# numba's front end on every call (sphcli/numerics/literal_call.py). Jitted callers call the
# dispatchers above.
density_call = LiteralCall(density)
wall_pressure_call = LiteralCall(wall_pressure)
forces_call = LiteralCall(forces)
accelerations_call = LiteralCall(accelerations)
advance_call = LiteralCall(advance)
