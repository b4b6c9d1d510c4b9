"""Bench-only copies of the thesis-model kernels with one term REMOVED FROM THE SOURCE.

They exist only so `bench_terms.py` can show that a scene which does not declare a term
runs as fast as code that never had it ("pay only for what you declare"). Not used by
sphcli itself; keep them in step with sphcli/physics/ddr_kernels.py.
"""

import numpy as np
from numba import njit, prange

from sphcli.physics import ddr_kernels as K
from sphcli.physics.grid import cell_of, counting_sort, permute


@njit(cache=True, fastmath=K._SPAN_MATH, inline="always")
def _density_span(x, xi, yi, j_first, j_last, inv_r, one, zero):
    s2 = zero
    for j in range(j_first, j_last):
        dx = x[j, 0] - xi
        dy = x[j, 1] - yi
        q = max(zero, one - np.sqrt(dx * dx + dy * dy) * inv_r)
        s2 += q * q
    return s2


@njit(cache=True, fastmath=K._SPAN_MATH, inline="always")
def _pressure_span(x, press, xi, yi, pi, j_first, j_last, inv_r, one, zero, eps2):
    sx = zero
    sy = zero
    n_close = 0
    for j in range(j_first, j_last):
        dx = x[j, 0] - xi
        dy = x[j, 1] - yi
        d2 = dx * dx + dy * dy
        d = np.sqrt(d2)
        close = d2 <= eps2
        inv_d = zero if close else one / d
        n_close += 1 if close else 0
        q = max(zero, one - d * inv_r)
        c = q * (pi + press[j]) * inv_d
        sx += c * dx
        sy += c * dy
    return sx, sy, n_close


@njit(cache=True, parallel=True)
def densities_no_near(x, prm, inv_cell, ncx, ncy, reach, cell_start, rho, press):
    inv_r = prm[K.P_INV_RADIUS]
    one = prm[K.P_ONE]
    zero = prm[K.P_ZERO]
    for i in prange(x.shape[0]):
        xi = x[i, 0]
        yi = x[i, 1]
        cx, cy = cell_of(xi, yi, inv_cell, ncx, ncy)
        s2 = zero
        for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
            row = gy * ncx
            s2 += _density_span(x, xi, yi, cell_start[row + max(cx - reach, 0)],
                                cell_start[row + min(cx + reach, ncx - 1) + 1], inv_r, one, zero)
        s2 -= one
        rho[i] = s2
        press[i] = prm[K.P_K] * (s2 - prm[K.P_REST])


@njit(cache=True, parallel=True)
def displacements_no_near_no_viscosity(x, ids, prm, inv_cell, ncx, ncy, reach, cell_start,
                                       press, coincident_dirs, D):
    inv_r = prm[K.P_INV_RADIUS]
    one = prm[K.P_ONE]
    zero = prm[K.P_ZERO]
    dt2 = prm[K.P_DT2]
    wall_dt2 = prm[K.P_WALL_DT2]
    w = prm[K.P_WIDTH]
    h = prm[K.P_HEIGHT]
    eps2 = prm[K.P_COINCIDENT2]
    n_dirs = coincident_dirs.shape[0]
    for i in prange(x.shape[0]):
        xi = x[i, 0]
        yi = x[i, 1]
        pi = press[i]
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
        sx = zero
        sy = zero
        for gy in range(max(cy - reach, 0), min(cy + reach + 1, ncy)):
            row = gy * ncx
            j_first = cell_start[row + max(cx - reach, 0)]
            j_last = cell_start[row + min(cx + reach, ncx - 1) + 1]
            a, b, n_close = _pressure_span(x, press, xi, yi, pi, j_first, j_last, inv_r, one,
                                           zero, eps2)
            sx += a
            sy += b
            if j_first <= i < j_last:
                n_close -= 1
            if n_close > 0:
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
                        mag = (one - np.sqrt(dx * dx + dy * dy) * inv_r) * (pi + press[j])
                        sx += mag * ux
                        sy += mag * uy
        D[i, 0] = ddx - dt2 * sx
        D[i, 1] = ddy - dt2 * sy


@njit(cache=True)
def advance_minimal(x, v, D, ids, prm, grid_i, inv_cell, state_scratch, int_scratch,
                    cell_start, fields, coincident_dirs, n_steps, substeps, flag):
    """The advance loop with no near pressure, no viscosity, no obstacle/pointer pass."""
    ncx = grid_i[0]
    ncy = grid_i[1]
    reach = grid_i[2]
    for s in range(n_steps):
        for sub in range(substeps):
            n_bad = K.integrate(x, v, D, prm, flag)
            if n_bad > 0:
                return s
            counting_sort(x, inv_cell, ncx, ncy, int_scratch[0], int_scratch[1], cell_start)
            permute(int_scratch[1], x, v, ids, state_scratch[0], state_scratch[1],
                      int_scratch[2])
            x[:, :] = state_scratch[0]
            v[:, :] = state_scratch[1]
            ids[:] = int_scratch[2]
            densities_no_near(x, prm, inv_cell, ncx, ncy, reach, cell_start, fields[0],
                              fields[2])
            displacements_no_near_no_viscosity(x, ids, prm, inv_cell, ncx, ncy, reach,
                                               cell_start, fields[2], coincident_dirs, D)
    return n_steps


def advance_model_minimal(m, n_steps: int) -> int:
    return advance_minimal(m.x, m.v, m.D, m.ids, m.prm, m.grid_i, m.inv_cell, m.state_scratch,
                           m.int_scratch, m.cell_start, m.fields, m.coincident_dirs, n_steps,
                           m.substeps, m.flag)
