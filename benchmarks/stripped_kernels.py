"""Bench-only copies of the thesis-model kernels with one term REMOVED FROM THE SOURCE.

They exist only so `bench_terms.py` can show that a scene which does not declare a term
runs as fast as code that never had it ("pay only for what you declare"). Not used by
sphcli itself; keep them in step with sphcli/models/ddr/kernels.py.
"""

import numpy as np
from numba import njit, prange

from sphcli.models.ddr import kernels as K
from sphcli.numerics.grid import cell_of, row_span, sort_state


@njit(cache=True, parallel=True)
def densities_no_near(lanes, prm, inv_cell, ncx, ncy, reach, cell_start, rho, press):
    inv_r = prm[K.P_INV_RADIUS]
    one = prm[K.P_ONE]
    zero = prm[K.P_ZERO]
    n = rho.shape[0]
    px = lanes[K.L_X]
    py = lanes[K.L_Y]
    for b in prange((n + K.BLOCK - 1) // K.BLOCK):
        acc2 = np.empty(K.LANES, lanes.dtype)
        for i in range(b * K.BLOCK, min(n, (b + 1) * K.BLOCK)):
            xi = px[i]
            yi = py[i]
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            for k in range(K.LANES):
                acc2[k] = zero
            for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                j_first, j_last = row_span(cell_start, gy, cx, reach, ncx)
                for j0 in range(j_first, j_last, K.LANES):
                    m = j_last - j0
                    ju = np.uint64(j0)
                    for k in range(K.LANES):
                        jk = ju + np.uint64(k)
                        dx = px[jk] - xi
                        dy = py[jk] - yi
                        q = max(zero, one - np.sqrt(dx * dx + dy * dy) * inv_r)
                        q = q if k < m else zero
                        acc2[k] += q * q
            s2 = K.lane_total(acc2) - one
            rho[i] = s2
            press[i] = prm[K.P_K] * (s2 - prm[K.P_REST])
            lanes[K.L_P, i] = press[i]


@njit(cache=True, parallel=True)
def displacements_no_near_no_viscosity(x, ids, lanes, prm, inv_cell, ncx, ncy, reach,
                                       cell_start, coincident_dirs, D):
    inv_r = prm[K.P_INV_RADIUS]
    one = prm[K.P_ONE]
    zero = prm[K.P_ZERO]
    dt2 = prm[K.P_DT2]
    wall_dt2 = prm[K.P_WALL_DT2]
    w = prm[K.P_WIDTH]
    h = prm[K.P_HEIGHT]
    eps2 = prm[K.P_COINCIDENT2]
    n_dirs = coincident_dirs.shape[0]
    n = x.shape[0]
    px = lanes[K.L_X]
    py = lanes[K.L_Y]
    pp = lanes[K.L_P]
    for b in prange((n + K.BLOCK - 1) // K.BLOCK):
        acc_x = np.empty(K.LANES, lanes.dtype)
        acc_y = np.empty(K.LANES, lanes.dtype)
        acc_close = np.empty(K.LANES, lanes.dtype)
        for i in range(b * K.BLOCK, min(n, (b + 1) * K.BLOCK)):
            xi = px[i]
            yi = py[i]
            pi = pp[i]
            ddx = zero
            ddy = zero - prm[K.P_GRAV_DT2]
            if xi < zero:
                ddx += (zero - xi) * wall_dt2
            elif xi > w:
                ddx += (w - xi) * wall_dt2
            if yi < zero:
                ddy += (zero - yi) * wall_dt2
            elif yi > h:
                ddy += (h - yi) * wall_dt2
            cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
            for k in range(K.LANES):
                acc_x[k] = zero
                acc_y[k] = zero
                acc_close[k] = zero
            for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
                j_first, j_last = row_span(cell_start, gy, cx, reach, ncx)
                for j0 in range(j_first, j_last, K.LANES):
                    m = j_last - j0
                    ju = np.uint64(j0)
                    for k in range(K.LANES):
                        jk = ju + np.uint64(k)
                        dx = px[jk] - xi
                        dy = py[jk] - yi
                        d2 = dx * dx + dy * dy
                        d = np.sqrt(d2)
                        close = d2 <= eps2
                        inv_d = zero if close else one / d
                        acc_close[k] += one if (close and k < m) else zero
                        q = max(zero, one - d * inv_r)
                        c = q * (pi + pp[jk]) * inv_d if k < m else zero
                        acc_x[k] += c * dx
                        acc_y[k] += c * dy
            sx_close = zero
            sy_close = zero
            if K.lane_total(acc_close) > one:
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
                            mag = (one - np.sqrt(dx * dx + dy * dy) * inv_r) * (pi + pp[j])
                            sx_close += mag * ux
                            sy_close += mag * uy
            sx = K.lane_total(acc_x) + sx_close
            sy = K.lane_total(acc_y) + sy_close
            D[i, 0] = ddx - dt2 * sx
            D[i, 1] = ddy - dt2 * sy


@njit(cache=True)
def advance_minimal(x, v, D, ids, prm, grid_i, inv_cell, state_scratch, int_scratch,
                    cell_start, lanes, fields, coincident_dirs, n_steps, substeps, flag):
    """The advance loop with no near pressure, no viscosity, no obstacle/pointer pass."""
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    for s in range(n_steps):
        for sub in range(substeps):
            n_bad = K.integrate(x, v, D, prm, flag)
            if n_bad > 0:
                return s
            sort_state(x, v, ids, inv_cell, ncx, ncy, int_scratch[0], int_scratch[1],
                       cell_start, state_scratch[0], state_scratch[1], int_scratch[2])
            K.fill_lanes(x, v, lanes)
            densities_no_near(lanes, prm, inv_cell, ncx, ncy, reach, cell_start, fields[0],
                              fields[2])
            displacements_no_near_no_viscosity(x, ids, lanes, prm, inv_cell, ncx, ncy, reach,
                                               cell_start, coincident_dirs, D)
    return n_steps


def advance_model_minimal(m, n_steps: int) -> int:
    return advance_minimal(m.x, m.v, m.D, m.ids, m.prm, m.grid_i, m.inv_cell, m.state_scratch,
                           m.int_scratch, m.cell_start, m.lanes, m.fields, m.coincident_dirs,
                           n_steps, m.substeps, m.flag)
