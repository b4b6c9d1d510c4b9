"""Particle shifting of the WCSPH model (sph.shifting; docs/models/wcsph.md "Particle shifting").

After each step every fluid particle is moved by a small Fickian shift down the gradient of
its particle concentration, which keeps the distribution uniform (Lind, Xu, Stansby & Rogers
2012; the constant-coefficient form of Sun, Colagrossi, Marrone & Zhang 2017, delta+-SPH):

    delta r_i = -D sum_j V_j (1 + R (W_ij / W(dx))^n) grad_i W_ij    (fluid and wall j)
    D = A h U dt      (Sun 2017: CFL Ma (2h)^2 = 4 h U dt with CFL = c0 dt / h, Ma = U / c0;
                       A = sph.shifting_coefficient, U the scene's expected maximum speed)
    R, n = 4          (the tensile-instability term of Monaghan 2000; R = sph.shifting_tensile,
                       0 by default: Lind 2012 and Sun 2017 use 0.2, which on the
                       compressed lattice of a tank at rest lifts the liquid steadily)
    V_j = m / rho_j,  |delta r_i| capped at MAX_SHIFT dx

Free surface (after Sun 2017 sec. 3.2, with Marrone et al. 2010's detection): lambda_i =
the smaller eigenvalue of B_i = sum_j V_j x_ji (x) grad_i W_ij over fluid and wall j (1
inside the fluid, about 1/2 at a flat surface):
    lambda_i < LAMBDA_SURFACE:      0 (a splash or a thin tip is not moved)
    some fluid j within the support (i included) has lambda_j <= LAMBDA_INTERIOR:
                                    (I - n_i n_i) delta r_i, tangential only; 0 if a wall
                                    particle is within the support too (the contact line:
                                    the wall particles above the surface would push i off
                                    the wall, 0.07 dx per step at dx 0.05)
    otherwise:                      delta r_i as above
with the normal n_i along <grad lambda>_i = sum_j (lambda_j - lambda_i) V_j grad_i W_ij
(fluid j; Sun 2017). Without this the shift pulls the surface apart: the rows under the
surface have lambda near 1 but a concentration gradient into the liquid (a first version
that tested lambda_i alone lifted them: 20 % hydrostatic error within 1 s at dx 0.05; one
with the normal along sum_j V_j grad_i W_ij over fluid j lifted the top corners along the
side walls: 31 % and a drift of 3.6 dx by 3 s).

Continuity density only: the density is carried with the particle by a first-order Taylor
step, rho_i += delta r_i . <grad rho>_i, <grad rho>_i = sum_j (rho_j - rho_i) V_j grad_i W_ij
over fluid j (Lind 2012 eq. 13; summation density is recomputed from the positions).

One gather pass per particle over the cell grid in a fixed scan order (lanes.py), then the
shifts are applied: the result does not depend on the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import literally, njit, prange

from sphcli.models.wcsph.kernels import (
    L_RHO,
    L_X,
    L_Y,
    P_INV_H,
    P_MASS,
    P_SIGMA,
    P_SIGMA_D,
    P_SUPPORT2,
    W_RHO,
    W_X,
    W_Y,
)
from sphcli.numerics.grid import cell_of, row_span, wrap_positions, wrapped_row, wrapped_spans
from sphcli.numerics.lanes import BLOCK, LANES, lane_total
from sphcli.numerics.literal_call import LiteralCall
from sphcli.numerics.sph_kernels import (
    kernel_slope_over_r,
    kernel_value,
)

TENSILE_N = 4  # n of 1 + R (W_ij / W(dx))^n (Monaghan 2000; Sun 2017)
LAMBDA_INTERIOR = 0.75  # lambda above this: the full shift (Sun 2017)
LAMBDA_SURFACE = 0.4  # lambda below this: no shift; between: tangential only (Sun 2017)
MAX_SHIFT = 0.1  # |delta r| per step at most this many dx

# the shifting parameter vector (prm_shift)
S_D_PER_DT, S_W_DX, S_CAP, S_R = 0, 1, 2, 3  # A h U (D = this dt), W(dx), MAX_SHIFT dx, R
N_SHIFT_PARAMS = 4
# accumulator rows of the pair pass
A_B11, A_B12, A_B22, A_GX, A_GY, A_RX, A_RY, A_WALL = 0, 1, 2, 3, 4, 5, 6, 7
N_ACC = 8


def shift_parameters(coefficient: float, h: float, speed: float, w_dx: float,
                     dx: float, tensile: float) -> np.ndarray:
    """The shifting pass's numbers: D / dt = A h U, W(dx) (the tensile term's scale), the
    cap MAX_SHIFT dx, the tensile term's R."""
    out = np.zeros(N_SHIFT_PARAMS)
    out[S_R] = tensile
    out[S_D_PER_DT] = coefficient * h * speed
    out[S_W_DX] = w_dx
    out[S_CAP] = MAX_SHIFT * dx
    return out


@njit(cache=True, inline="always")
def _shift_sum(kid, px, py, prho, j_first, j_last, xi, yi, rho_i, fluid, inv_h, sigma,
                sigma_d, inv_wdx, tensile, acc):
    """Lane sums of one span: acc[B11, B12, B22] += -V_j F x_ij x_ij^T (= V_j x_ji (x)
    grad_i W_ij), acc[GX, GY] += V_j (1 + R (W/W(dx))^n) F x_ij, and for `fluid` spans
    acc[RX, RY] += (rho_j - rho_i) V_j F x_ij (F = dW/dr / r), for wall spans acc[WALL] += 1
    per wall particle within the support; V_j = m / rho_j (m applied by the caller)."""
    for j0 in range(j_first, j_last, LANES):
        m = j_last - j0
        ju = np.uint64(j0)
        for k in range(LANES):
            jk = ju + np.uint64(k)
            dx = xi - px[jk]
            dy = yi - py[jk]
            r = np.sqrt(dx * dx + dy * dy)
            f = kernel_slope_over_r(kid, r, inv_h, sigma_d)
            vol = 1.0 / prho[jk] if k < m else 0.0
            q = kernel_value(kid, r, inv_h, sigma) * inv_wdx
            q2 = q * q
            fv = f * vol
            acc[A_B11, k] -= fv * dx * dx
            acc[A_B12, k] -= fv * dx * dy
            acc[A_B22, k] -= fv * dy * dy
            ft = fv * (1.0 + tensile * q2 * q2)
            acc[A_GX, k] += ft * dx
            acc[A_GY, k] += ft * dy
            if fluid:
                d = prho[jk] - rho_i
                acc[A_RX, k] += d * fv * dx
                acc[A_RY, k] += d * fv * dy
            else:
                acc[A_WALL, k] += 1.0 if k < m and q > 0.0 else 0.0



@njit(cache=True, inline="always")
def _smaller_eigenvalue(b11, b12, b22):
    """The smaller eigenvalue of the symmetric 2x2 [[b11, b12], [b12, b22]]."""
    half_tr = 0.5 * (b11 + b22)
    dif = 0.5 * (b11 - b22)
    return half_tr - np.sqrt(dif * dif + b12 * b12)


@njit(cache=True, parallel=True)
def shift_vectors(kid, lanes, wlanes, prm, sprm, dt, inv_cell, ncx, ncy, reach, cell_start,
                  wall_start, periodic, shift, grad_rho, lam, walls):
    """The raw delta r_i of every fluid particle (module docstring; before the surface rule
    and the cap) into `shift` (n, 2), the unrenormalised <grad rho>_i into `grad_rho`
    (n, 2), lambda_i into `lam` (n) and the number of wall particles within the support
    into `walls` (n), from the sorted state
    in `lanes` (positions, density) and the walls in `wlanes` (positions, density).
    `periodic` (None: compiled out) as kernels.density."""
    literally(kid)  # one kernel per specialisation (kernels.py's docstring)
    inv_h = prm[P_INV_H]
    sigma = prm[P_SIGMA]
    sigma_d = prm[P_SIGMA_D]
    mass = prm[P_MASS]
    d_coef = sprm[S_D_PER_DT] * dt
    inv_wdx = 1.0 / sprm[S_W_DX]
    tensile = sprm[S_R]
    n = shift.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    prho = lanes[L_RHO]
    wx = wlanes[W_X]
    wy = wlanes[W_Y]
    wrho = wlanes[W_RHO]
    for blk in prange((n + BLOCK - 1) // BLOCK):
        acc = np.empty((N_ACC, LANES))
        for i in range(blk * BLOCK, min(n, (blk + 1) * BLOCK)):
            xi = px[i]
            yi = py[i]
            rho_i = prho[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            acc[:, :] = 0.0
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    _shift_sum(kid, px, py, prho, j0, j1, xi, yi, rho_i, True, inv_h, sigma,
                               sigma_d, inv_wdx, tensile, acc)
                    j0, j1 = row_span(wall_start, gy, cx, reach, ncx)
                    _shift_sum(kid, wx, wy, wrho, j0, j1, xi, yi, rho_i, False, inv_h, sigma,
                               sigma_d, inv_wdx, tensile, acc)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    _shift_sum(kid, px, py, prho, j0, j1, xi, yi + sy, rho_i, True, inv_h,
                               sigma, sigma_d, inv_wdx, tensile, acc)
                    _shift_sum(kid, px, py, prho, k0, k1, xi + sx, yi + sy, rho_i, True, inv_h,
                               sigma, sigma_d, inv_wdx, tensile, acc)
                    j0, j1, k0, k1, sx = wrapped_spans(wall_start, gy, cx, reach, ncx, periodic)
                    _shift_sum(kid, wx, wy, wrho, j0, j1, xi, yi + sy, rho_i, False, inv_h,
                               sigma, sigma_d, inv_wdx, tensile, acc)
                    _shift_sum(kid, wx, wy, wrho, k0, k1, xi + sx, yi + sy, rho_i, False,
                               inv_h, sigma, sigma_d, inv_wdx, tensile, acc)
            lam[i] = mass * _smaller_eigenvalue(lane_total(acc[A_B11]),
                                                lane_total(acc[A_B12]), lane_total(acc[A_B22]))
            shift[i, 0] = -d_coef * mass * lane_total(acc[A_GX])
            shift[i, 1] = -d_coef * mass * lane_total(acc[A_GY])
            grad_rho[i, 0] = mass * lane_total(acc[A_RX])
            grad_rho[i, 1] = mass * lane_total(acc[A_RY])
            walls[i] = lane_total(acc[A_WALL])


@njit(cache=True, inline="always")
def _lambda_sums(kid, px, py, prho, lam, j0, j1, xi, yi, lam_i, inv_h, sigma_d, support2,
                 sums):
    """(min(low, lambda_j), gx + (lambda_j - lambda_i) F x_ij / rho_j, gy + ...) over the
    fluid slots j0..j1 closer than the support to (xi, yi); sums = (low, gx, gy)."""
    low, gx, gy = sums
    for j in range(j0, j1):
        dx = xi - px[j]
        dy = yi - py[j]
        r2 = dx * dx + dy * dy
        if r2 < support2:
            low = min(low, lam[j])
            f = kernel_slope_over_r(kid, np.sqrt(r2), inv_h, sigma_d) / prho[j]
            d = lam[j] - lam_i
            gx += d * f * dx
            gy += d * f * dy
    return low, gx, gy


@njit(cache=True, parallel=True)
def surface_treatment(kid, lanes, prm, sprm, inv_cell, ncx, ncy, reach, cell_start, periodic,
                      shift, lam, walls):
    """The free-surface rule of the module docstring on the raw shifts: 0 where lambda_i <
    LAMBDA_SURFACE; tangential only where any fluid particle within the support (i itself
    included) has lambda_j <= LAMBDA_INTERIOR (the surface's neighbourhood: the rows under
    a surface have lambda near 1 but a concentration gradient pointing into the liquid),
    the normal along <grad lambda>_i = sum_j (lambda_j - lambda_i) V_j grad_i W_ij (fluid
    j; Sun 2017); 0 in that neighbourhood when a wall particle is within the support too
    (the contact line); then the cap."""
    literally(kid)  # one kernel per specialisation (kernels.py's docstring)
    inv_h = prm[P_INV_H]
    sigma_d = prm[P_SIGMA_D]
    support2 = prm[P_SUPPORT2]
    cap = sprm[S_CAP]
    n = shift.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    prho = lanes[L_RHO]
    for i in prange(n):
        ddx = shift[i, 0]
        ddy = shift[i, 1]
        lam_i = lam[i]
        if lam_i < LAMBDA_SURFACE:
            ddx = 0.0
            ddy = 0.0
        else:
            xi = px[i]
            yi = py[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            sums = (lam_i, 0.0, 0.0)
            if periodic is None:
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j0, j1 = row_span(cell_start, gy, cx, reach, ncx)
                    sums = _lambda_sums(kid, px, py, prho, lam, j0, j1, xi, yi, lam_i, inv_h,
                                        sigma_d, support2, sums)
            else:
                for oy in range(-reach, reach + 1):
                    gy, sy, ok = wrapped_row(cy + oy, ncy, periodic)
                    if not ok:
                        continue
                    j0, j1, k0, k1, sx = wrapped_spans(cell_start, gy, cx, reach, ncx, periodic)
                    sums = _lambda_sums(kid, px, py, prho, lam, j0, j1, xi, yi + sy, lam_i,
                                        inv_h, sigma_d, support2, sums)
                    sums = _lambda_sums(kid, px, py, prho, lam, k0, k1, xi + sx, yi + sy,
                                        lam_i, inv_h, sigma_d, support2, sums)
            low, nx, ny = sums
            if low <= LAMBDA_INTERIOR and walls[i] > 0.0:
                ddx = 0.0
                ddy = 0.0
            elif low <= LAMBDA_INTERIOR:
                s2 = nx * nx + ny * ny
                if s2 > 0.0:  # remove the component along the normal
                    dot = (ddx * nx + ddy * ny) / s2
                    ddx -= dot * nx
                    ddy -= dot * ny
        d2 = ddx * ddx + ddy * ddy
        if d2 > cap * cap:
            scale = cap / np.sqrt(d2)
            ddx *= scale
            ddy *= scale
        shift[i, 0] = ddx
        shift[i, 1] = ddy


@njit(cache=True, parallel=True)
def apply_shift(x, rho, shift, grad_rho):
    """x_i += delta r_i; rho_i += delta r_i . <grad rho>_i unless `rho` is None (summation
    density: recomputed from the positions)."""
    for i in prange(x.shape[0]):
        if rho is not None:
            rho[i] += shift[i, 0] * grad_rho[i, 0] + shift[i, 1] * grad_rho[i, 1]
        x[i, 0] += shift[i, 0]
        x[i, 1] += shift[i, 1]


@njit(cache=True)
def shift_particles(kid, x, rho, lanes, wlanes, prm, sprm, dt, inv_cell, grid_i, cell_start,
                    wall_start, periodic, shift, grad_rho, lam, walls):
    """One shifting step after a time step of length dt: the state in `x` is the sorted one
    the step left in `lanes` (kernels.accelerations), so the cell grid is current."""
    literally(kid)  # one kernel per specialisation (kernels.py's docstring)
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    shift_vectors(kid, lanes, wlanes, prm, sprm, dt, inv_cell, ncx, ncy, reach, cell_start,
                  wall_start, periodic, shift, grad_rho, lam, walls)
    surface_treatment(kid, lanes, prm, sprm, inv_cell, ncx, ncy, reach, cell_start, periodic,
                      shift, lam, walls)
    apply_shift(x, rho, shift, grad_rho)
    if periodic is not None:
        wrap_positions(x, periodic)


# called from Python: the kernel id typed as a literal once per signature (literal_call.py)
shift_particles_call = LiteralCall(shift_particles)
