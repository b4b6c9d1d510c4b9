"""Numba kernels of the thesis model: double density relaxation (Clavet, Beaudoin, Poulin
2005, "Particle-based viscoelastic fluid simulation"), in the accumulated (Jacobi) form of the
thesis (Nekic 2011, sec. 8), as specified by seed/SEED_MODEL.md "The step sphcli implements".

All state lives in internal (cell-sorted) order; `ids` maps slots to particle ids.
Scalar parameters arrive in `prm`, an array of the compute dtype, so float32 runs stay
float32 end to end (a Python float literal would promote to float64). Index names below.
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

# Layout of the parameter vector `prm` (built by ddr.DDRModel.parameter_vector).
P_RADIUS, P_INV_RADIUS, P_REST, P_K, P_KNEAR = 0, 1, 2, 3, 4
P_GRAV_DT2, P_WALL_DT2, P_OBST_DT2, P_SIGMA, P_BETA = 5, 6, 7, 8, 9
P_DT, P_DT2, P_INV_DT, P_HALF, P_ZERO, P_ONE = 10, 11, 12, 13, 14, 15
P_WIDTH, P_HEIGHT, P_MAX_DISP, P_OUT_LIMIT, P_COINCIDENT2 = 16, 17, 18, 19, 20
N_PARAMS = 21

# Divergence criteria codes (see ddr.CRITERIA)
OK, NON_FINITE, DISPLACEMENT, OUTSIDE = 0, 1, 2, 3


@njit(cache=True, parallel=True)
def integrate(x, v, D, prm, flag):
    """Step 1: x_old = x; x = x + v + D; v = x - x_old. Flags divergent particles:
    non-finite position, |x - x_old| > r/2 in one sub-step, or more than r outside the box.
    Returns the number of flagged particles (an integer sum: order-independent)."""
    max_disp2 = prm[P_MAX_DISP] * prm[P_MAX_DISP]
    lim = prm[P_OUT_LIMIT]
    w = prm[P_WIDTH]
    h = prm[P_HEIGHT]
    n = x.shape[0]
    n_bad = 0
    for i in prange(n):
        x0 = x[i, 0]
        y0 = x[i, 1]
        x1 = x0 + v[i, 0] + D[i, 0]
        y1 = y0 + v[i, 1] + D[i, 1]
        x[i, 0] = x1
        x[i, 1] = y1
        vx = x1 - x0
        vy = y1 - y0
        v[i, 0] = vx
        v[i, 1] = vy
        f = OK
        if not (np.isfinite(x1) and np.isfinite(y1)):
            f = NON_FINITE
        elif vx * vx + vy * vy > max_disp2:
            f = DISPLACEMENT
        elif x1 < -lim or y1 < -lim or x1 > w + lim or y1 > h + lim:
            f = OUTSIDE
        flag[i] = f
        if f != OK:
            n_bad += 1
    return n_bad


# Strict IEEE arithmetic in the pair sums, on purpose (no fastmath). With fastmath
# reassociation LLVM vectorised them (+9 % throughput), but the summation order then depended
# on inlining decisions that differ between a fresh compile and a cache load: two processes
# gave different last bits for the same scenario (caught by the sweep tests on a cold cache).

# Pair sums are lane-structured (sphcli/numerics/lanes.py). Measured on the 1e5 viscous pool
# (1 thread): a step 62 -> 35 ms in float64 and 24 ms in float32; the per-span loop before
# ran spans of ~11 candidates mostly in its scalar remainder.

# Rows of the padded structure-of-arrays scratch `lanes` (shape (6, n + LANES)): sorted
# positions, velocities and pressures; the LANES padding columns stay 0 and are read only
# by lanes past the array's end, whose terms are masked to 0.
L_X, L_Y, L_VX, L_VY, L_P, L_PN = ROW_X, ROW_Y, ROW_VX, ROW_VY, 4, 5
N_LANE_ROWS = 6


@njit(cache=True, parallel=True)
def densities(lanes, prm, inv_cell, ncx, ncy, reach, cell_start, rho, rho_near, press,
              press_near, near):
    """Step 5: q = 1 - d/r over neighbours j != i within r;
    rho_i = sum q^2, rho_near_i = sum q^3, P_i = k (rho_i - rho0), Pn_i = kn rho_near_i.
    Pressures are also written to the lanes scratch for the displacement pass.

    `near` is None when the scene has no near pressure (kn = 0 and no near field written):
    numba prunes the branch at compile time, so the term is not in the compiled loop."""
    inv_r = prm[P_INV_RADIUS]
    one = prm[P_ONE]
    zero = prm[P_ZERO]
    k_stiff = prm[P_K]
    k_near = prm[P_KNEAR]
    rest = prm[P_REST]
    n = rho.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    for b in prange((n + BLOCK - 1) // BLOCK):
        acc2 = np.empty(LANES, lanes.dtype)
        acc3 = np.empty(LANES, lanes.dtype)
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            xi = px[i]
            yi = py[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            for k in range(LANES):
                acc2[k] = zero
                if near is not None:
                    acc3[k] = zero
            for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                j_first, j_last = row_span(cell_start, gy, cx, reach, ncx)
                for j0 in range(j_first, j_last, LANES):
                    m = j_last - j0
                    ju = np.uint64(j0)
                    for k in range(LANES):
                        jk = ju + np.uint64(k)
                        dx = px[jk] - xi
                        dy = py[jk] - yi
                        q = max(zero, one - np.sqrt(dx * dx + dy * dy) * inv_r)
                        q = q if k < m else zero
                        q2 = q * q
                        acc2[k] += q2
                        if near is not None:
                            acc3[k] += q2 * q
            s2 = lane_total(acc2) - one  # the self term (q = 1)
            rho[i] = s2
            press[i] = k_stiff * (s2 - rest)
            lanes[L_P, i] = press[i]
            if near is not None:
                s3 = lane_total(acc3) - one
                rho_near[i] = s3
                press_near[i] = k_near * s3
            else:
                rho_near[i] = zero
                press_near[i] = zero
            lanes[L_PN, i] = press_near[i]


@njit(cache=True, parallel=True)
def displacements(x, ids, lanes, prm, inv_cell, ncx, ncy, reach, cell_start,
                  coincident_dirs, viscosity, near, D):
    """Steps 2, 3 (box walls), 6 and 7, gathered per particle:

    D_i = (0, -G dt^2) + walls - dt^2 sum_j [q (P_i + P_j) + q^2 (Pn_i + Pn_j)] u_ij
          - dt^2 sum_j [q (sigma u + beta u^2) / 2] u_ij   (approaching pairs, u > 0)

    u_ij = (x_j - x_i)/d. Coincident pairs (d^2 below prm[P_COINCIDENT2]) take a
    deterministic antisymmetric direction from the two ids, so a pile separates.
    The viscosity impulse is Clavet 2005 eq. (sec. 4.2), I = dt (1-d/r)(sigma u + beta u^2),
    split half per particle; u is the inward radial velocity (per unit time).
    `viscosity` / `near` are None for a scene without that term (pruned at compile time).
    Positions, velocities and pressures are read from the lanes scratch (see LANES).
    """
    inv_r = prm[P_INV_RADIUS]
    one = prm[P_ONE]
    zero = prm[P_ZERO]
    half = prm[P_HALF]
    dt2 = prm[P_DT2]
    inv_dt = prm[P_INV_DT]
    g_dt2 = prm[P_GRAV_DT2]
    wall_dt2 = prm[P_WALL_DT2]
    sigma = prm[P_SIGMA]
    beta = prm[P_BETA]
    w = prm[P_WIDTH]
    h = prm[P_HEIGHT]
    eps2 = prm[P_COINCIDENT2]
    n_dirs = coincident_dirs.shape[0]  # a power of two
    n = x.shape[0]
    px = lanes[L_X]
    py = lanes[L_Y]
    pvx = lanes[L_VX]
    pvy = lanes[L_VY]
    pp = lanes[L_P]
    ppn = lanes[L_PN]
    for b in prange((n + BLOCK - 1) // BLOCK):
        acc_x = np.empty(LANES, lanes.dtype)
        acc_y = np.empty(LANES, lanes.dtype)
        acc_close = np.empty(LANES, lanes.dtype)
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            xi = px[i]
            yi = py[i]
            vxi = pvx[i]
            vyi = pvy[i]
            pi = pp[i]
            pni = ppn[i]
            ddx = zero
            ddy = zero - g_dt2
            # box walls: D += (surface - x) * response dt^2 for a particle past a wall
            if xi < zero:
                ddx += (zero - xi) * wall_dt2
            elif xi > w:
                ddx += (w - xi) * wall_dt2
            if yi < zero:
                ddy += (zero - yi) * wall_dt2
            elif yi > h:
                ddy += (h - yi) * wall_dt2
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            for k in range(LANES):
                acc_x[k] = zero
                acc_y[k] = zero
                acc_close[k] = zero
            for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                j_first, j_last = row_span(cell_start, gy, cx, reach, ncx)
                for j0 in range(j_first, j_last, LANES):
                    m = j_last - j0
                    ju = np.uint64(j0)
                    for k in range(LANES):
                        jk = ju + np.uint64(k)
                        dx = px[jk] - xi
                        dy = py[jk] - yi
                        d2 = dx * dx + dy * dy
                        d = np.sqrt(d2)
                        close = d2 <= eps2
                        inv_d = zero if close else one / d
                        # counted in the compute dtype: an int64 counter halves the
                        # float32 vector width
                        acc_close[k] += one if (close and k < m) else zero
                        q = max(zero, one - d * inv_r)
                        mag = q * (pi + pp[jk])
                        if near is not None:
                            mag += q * q * (pni + ppn[jk])
                        if viscosity is not None:
                            u = ((vxi - pvx[jk]) * dx + (vyi - pvy[jk]) * dy) * inv_d * inv_dt
                            u = max(u, zero)
                            mag += half * q * (sigma * u + beta * u * u)
                        c = mag * inv_d if k < m else zero
                        acc_x[k] += c * dx
                        acc_y[k] += c * dy
            n_close = lane_total(acc_close)
            sx_close = zero  # coincident pairs (rare), added after the lanes
            sy_close = zero
            if n_close > one:  # more close pairs than the particle itself
                for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                    j_first, j_last = row_span(cell_start, gy, cx, reach, ncx)
                    for j in range(j_first, j_last):
                        dx = x[j, 0] - xi
                        dy = x[j, 1] - yi
                        if j != i and dx * dx + dy * dy <= eps2:
                            p_a = min(ids[i], ids[j])
                            p_b = max(ids[i], ids[j])
                            slot = ((p_a * 73856093) ^ (p_b * 19349663)) & (n_dirs - 1)
                            ux = coincident_dirs[slot, 0]
                            uy = coincident_dirs[slot, 1]
                            if ids[i] > ids[j]:
                                ux = -ux
                                uy = -uy
                            q = one - np.sqrt(dx * dx + dy * dy) * inv_r
                            mag = q * (pi + pp[j])
                            if near is not None:
                                mag += q * q * (pni + ppn[j])
                            sx_close += mag * ux
                            sy_close += mag * uy
            sx = lane_total(acc_x) + sx_close
            sy = lane_total(acc_y) + sy_close
            D[i, 0] = ddx - dt2 * sx
            D[i, 1] = ddy - dt2 * sy


@njit(cache=True, parallel=True)
def external_displacements(x, v, prm, rects, circles, pointers, D):
    """Steps 3 (obstacles) and 4 (pointer events); called only when the scene declares them.

    Obstacles: a particle inside is pushed back to the surface it came through,
    D += (surface - x) * response dt^2 (thesis: response 1/30 on the obstacle top).
    Pointers (rows: ax, ay, radius^2, signed strength dt^2; already time-resolved):
    within the radius, D += sign (x - a) s dt^2 (repel +, attract -).
    """
    zero = prm[P_ZERO]
    k_dt2 = prm[P_OBST_DT2]
    n = x.shape[0]
    for i in prange(n):
        xi = x[i, 0]
        yi = x[i, 1]
        ddx = zero
        ddy = zero
        for m in range(rects.shape[0]):
            x0 = rects[m, 0]
            y0 = rects[m, 1]
            x1 = rects[m, 2]
            y1 = rects[m, 3]
            if xi > x0 and xi < x1 and yi > y0 and yi < y1:
                # push back through the side the particle entered by (its position one
                # sub-step ago, x - v); deep inside already, through the nearest side.
                # (Nearest-side alone lets a fast particle through a thin obstacle.)
                px = xi - v[i, 0]
                py = yi - v[i, 1]
                if py >= y1:
                    ddy += (y1 - yi) * k_dt2
                elif py <= y0:
                    ddy += (y0 - yi) * k_dt2
                elif px <= x0:
                    ddx += (x0 - xi) * k_dt2
                elif px >= x1:
                    ddx += (x1 - xi) * k_dt2
                else:
                    left = xi - x0
                    right = x1 - xi
                    bottom = yi - y0
                    top = y1 - yi
                    best = min(min(left, right), min(bottom, top))
                    if best == top:
                        ddy += (y1 - yi) * k_dt2
                    elif best == bottom:
                        ddy += (y0 - yi) * k_dt2
                    elif best == left:
                        ddx += (x0 - xi) * k_dt2
                    else:
                        ddx += (x1 - xi) * k_dt2
        for m in range(circles.shape[0]):
            dx = xi - circles[m, 0]
            dy = yi - circles[m, 1]
            rad = circles[m, 2]
            d2 = dx * dx + dy * dy
            if d2 < rad * rad:
                if d2 > zero:
                    d = np.sqrt(d2)
                    ddx += (dx / d * rad - dx) * k_dt2
                    ddy += (dy / d * rad - dy) * k_dt2
                else:
                    ddy += rad * k_dt2
        for m in range(pointers.shape[0]):
            dx = xi - pointers[m, 0]
            dy = yi - pointers[m, 1]
            if dx * dx + dy * dy < pointers[m, 2]:
                ddx += dx * pointers[m, 3]
                ddy += dy * pointers[m, 3]
        D[i, 0] += ddx
        D[i, 1] += ddy


@njit(cache=True)
def resolve_pointers(pointer_spec, step, sub, dt, out):
    """Active pointers at (step, sub-step) -> rows (ax, ay, r^2, signed s dt^2) in `out`
    (compute dtype). pointer_spec rows (float64): sign, cx, cy, radius, strength, start,
    stop, vx, vy. Returns the number of active rows."""
    m = 0
    for p in range(pointer_spec.shape[0]):
        start = pointer_spec[p, 5]
        stop = pointer_spec[p, 6]
        if step >= start and step < stop:
            t = (step - start) + sub * dt
            out[m, 0] = pointer_spec[p, 1] + pointer_spec[p, 7] * t
            out[m, 1] = pointer_spec[p, 2] + pointer_spec[p, 8] * t
            out[m, 2] = pointer_spec[p, 3] * pointer_spec[p, 3]
            out[m, 3] = pointer_spec[p, 0] * pointer_spec[p, 4] * dt * dt
            m += 1
    return m


@njit(cache=True)
def refresh(x, v, ids, prm, grid_i, inv_cell, state_scratch, int_scratch, cell_start,
            lanes, fields, coincident_dirs, viscosity, near, D):
    """Sort into the grid, then densities and displacements (steps 2, 3, 5-7)."""
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    keys = int_scratch[0]
    order = int_scratch[1]
    ids_tmp = int_scratch[2]
    x_tmp = state_scratch[0]
    v_tmp = state_scratch[1]
    sort_state(x, v, ids, inv_cell, ncx, ncy, keys, order, cell_start, x_tmp, v_tmp, ids_tmp)
    fill_lanes(x, v, lanes)
    densities(lanes, prm, inv_cell, ncx, ncy, reach, cell_start, fields[0], fields[1], fields[2],
              fields[3], near)
    displacements(x, ids, lanes, prm, inv_cell, ncx, ncy, reach, cell_start, coincident_dirs,
                  viscosity, near, D)


@njit(cache=True)
def update(x, v, D, ids, prm, grid_i, inv_cell, state_scratch, int_scratch, cell_start, lanes,
           fields, coincident_dirs, viscosity, near, rects, circles, pointer_spec, pointer_rows,
           has_external, step, sub, dt):
    """D for the current positions (steps 2-7): grid, densities, pair displacements, then
    obstacles and pointers active at (step, sub-step) when the scene has any."""
    refresh(x, v, ids, prm, grid_i, inv_cell, state_scratch, int_scratch, cell_start, lanes,
            fields, coincident_dirs, viscosity, near, D)
    if has_external:
        m = resolve_pointers(pointer_spec, step, sub, dt, pointer_rows)
        external_displacements(x, v, prm, rects, circles, pointer_rows[:m], D)


@njit(cache=True)
def advance(x, v, D, ids, prm, grid_i, inv_cell, state_scratch, int_scratch, cell_start,
            lanes, fields, coincident_dirs, viscosity, near, rects, circles, pointer_spec, pointer_rows,
            has_external, step0, n_steps, substeps, flag):
    """Advance `n_steps` steps of `substeps` sub-steps each, entirely in compiled code.

    Returns (steps completed, sub-step index, number of flagged particles). A non-zero
    flag count means the run diverged in the sub-step after the completed steps; `flag`
    then marks the offending particles (slots) and the state is left as it diverged.
    """
    dt = 1.0 / substeps
    for s in range(n_steps):
        step = step0 + s
        for sub in range(substeps):
            n_bad = integrate(x, v, D, prm, flag)
            if n_bad > 0:
                return s, sub, n_bad
            update(x, v, D, ids, prm, grid_i, inv_cell, state_scratch, int_scratch, cell_start,
                   lanes, fields, coincident_dirs, viscosity, near, rects, circles, pointer_spec,
                   pointer_rows, has_external, step, sub + 1, dt)
    return n_steps, 0, 0
