"""Uniform cell grid for fixed-radius neighbour search, built by a stable counting sort.

Cells are at least the interaction radius wide, so every neighbour of a particle lies in
its own or one of the 8 surrounding cells. Positions outside the grid are clamped into the
border cells; clamping is monotone and 1-Lipschitz in cell units, so the 3x3 search stays
exact for them too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Upper bound on the number of cells per particle: a tiny radius must not allocate
# millions of empty cells (cells grow beyond the radius instead, which stays exact).
MAX_CELLS_PER_PARTICLE = 4
MIN_CELLS = 4096


def grid_shape(width: float, height: float, radius: float, n_particles: int,
               cells_per_radius: int = 1,
               cells_per_particle: int = MAX_CELLS_PER_PARTICLE) -> tuple[float, int, int, int]:
    """(cell size, cells along x, cells along y, reach) for a box and a radius.

    Cells are radius / cells_per_radius wide (finer cells: fewer candidate pairs), unless
    that would exceed the cell budget (`cells_per_particle` cells per particle, at least
    MIN_CELLS); `reach` = ceil(radius / cell) cells are searched on
    each side, so the (2 reach + 1)^2 block always covers the radius."""
    max_cells = max(MIN_CELLS, cells_per_particle * n_particles)
    cell = max(radius / cells_per_radius, math.sqrt(width * height / max_cells))
    ncx = max(1, math.ceil(width / cell))
    ncy = max(1, math.ceil(height / cell))
    reach = max(1, math.ceil(radius / cell - 1e-12))
    return cell, ncx, ncy, reach


@njit(cache=True, inline="always")
def cell_of(xv, yv, inv_cell, ncx, ncy):
    """Clamped cell coordinates of a point."""
    cx = int(math.floor(xv * inv_cell))
    cy = int(math.floor(yv * inv_cell))
    cx = min(max(cx, 0), ncx - 1)
    cy = min(max(cy, 0), ncy - 1)
    return cx, cy


@njit(cache=True, inline="always")
def row_span(cell_start, gy, cx, reach, ncx):
    """(first, last) slots of the cells cx - reach .. cx + reach of grid row gy: cells of a
    row are contiguous in sorted order, so they are one span."""
    row = gy * ncx
    return cell_start[row + max(cx - reach, 0)], cell_start[row + min(cx + reach, ncx - 1) + 1]


# Periodic axes (minimum image, no ghost copies). A periodic grid axis spans the box length
# L exactly (cells L / n wide, n >= 2 reach + 1), so a cell row reached past an edge is the
# row at the other edge and its particles are seen shifted by -+L. The passes shift
# particle i instead (x_i -+ L against the stored x_j: the same pair vector, and pairs
# inside the grid are computed exactly as without periodicity). `periodic` is
# [per_x, per_y, L_x, L_y] (per_* 1.0 or 0.0).


@njit(cache=True, inline="always")
def wrapped_row(gy, ncy, periodic):
    """(row, shift of y_i, valid) of the raw row index gy = cy + oy: outside the grid it is
    the wrapped row with y_i shifted by +L_y (below) or -L_y (above) on a periodic y axis,
    else not valid."""
    if gy < 0:
        if periodic[1] > 0.0:
            return gy + ncy, periodic[3], True
        return 0, 0.0, False
    if gy >= ncy:
        if periodic[1] > 0.0:
            return gy - ncy, -periodic[3], True
        return 0, 0.0, False
    return gy, 0.0, True


@njit(cache=True, inline="always")
def wrapped_spans(cell_start, gy, cx, reach, ncx, periodic):
    """(j0, j1, k0, k1, shift of x_i): the slots of cells cx - reach .. cx + reach of row gy
    inside the grid (j0..j1, row_span) and, on a periodic x axis, those of the cells past an
    edge wrapped to the other edge (k0..k1, seen with x_i shifted by +L_x past the left
    edge, -L_x past the right one; empty otherwise). Needs ncx >= 2 reach + 1: no cell twice."""
    row = gy * ncx
    lo = cx - reach
    hi = cx + reach
    j0 = cell_start[row + max(lo, 0)]
    j1 = cell_start[row + min(hi, ncx - 1) + 1]
    k0 = 0
    k1 = 0
    sx = 0.0
    if periodic[0] > 0.0:
        if lo < 0:
            k0 = cell_start[row + ncx + lo]
            k1 = cell_start[row + ncx]
            sx = periodic[2]
        elif hi >= ncx:
            k0 = cell_start[row]
            k1 = cell_start[row + hi - ncx + 1]
            sx = -periodic[2]
    return j0, j1, k0, k1, sx


@njit(cache=True, parallel=True)
def wrap_positions(x, periodic):
    """x = x mod L on the periodic axes, into [0, L) (a value that rounds to L goes to 0)."""
    for i in prange(x.shape[0]):
        for d in range(2):
            if periodic[d] > 0.0:
                length = periodic[2 + d]
                v = x[i, d]
                if v < 0.0 or v >= length:
                    v -= length * np.floor(v / length)
                    if v >= length:
                        v -= length
                    if v < 0.0:
                        v = 0.0
                    x[i, d] = v


def periodic_cells(lengths: tuple[float, float], periodic: tuple[bool, bool],
                   cell: float) -> float | None:
    """The smallest cell >= `cell` that divides every periodic length into whole cells
    (both axes periodic: their ratio must allow a common cell); None if there is none with
    at least one cell per axis."""
    axes = [d for d in range(2) if periodic[d]]
    if not axes:
        return cell
    first = lengths[axes[0]]
    for n in range(max(1, int(math.floor(first / cell + 1e-9))), 0, -1):
        c = first / n
        if all(abs(lengths[d] / c - round(lengths[d] / c)) < 1e-9 * max(1.0, lengths[d] / c)
               for d in axes):
            return c
    return None


def periodic_grid_shape(lengths: tuple[float, float], periodic: tuple[bool, bool],
                        radius: float, n_particles: int, cells_per_radius: int = 1,
                        cells_per_particle: int = MAX_CELLS_PER_PARTICLE):
    """grid_shape for a box whose periodic axes span exactly their length (the others keep
    their padded extent): (cell, ncx, ncy, reach), or None if the periodic lengths admit no
    common cell. The caller checks n >= 2 reach + 1 along each periodic axis."""
    cell, ncx, ncy, reach = grid_shape(lengths[0], lengths[1], radius, n_particles,
                                       cells_per_radius, cells_per_particle)
    if not any(periodic):
        return cell, ncx, ncy, reach
    c = periodic_cells(lengths, periodic, cell)
    if c is None:
        return None
    counts = [int(round(lengths[d] / c)) if periodic[d] else max(1, math.ceil(lengths[d] / c))
              for d in range(2)]
    return c, counts[0], counts[1], max(1, math.ceil(radius / c - 1e-12))


@njit(cache=True)
def counting_sort(x, inv_cell, ncx, ncy, keys, order, cell_start):
    """Stable counting sort of particles by cell.

    Writes keys[i] (cell of particle i), order[k] (old index of the particle that goes to
    sorted slot k) and cell_start[c] .. cell_start[c + 1] (slots of cell c).
    O(N + cells), serial, deterministic. A parallel version (a count per thread chunk and
    cell, slots handed out in (cell, chunk) order) measured slower: 0.66 vs 0.54 ms with
    2 threads at 1e5 particles and 2e5 cells (2026-12-13).
    """
    n = x.shape[0]
    n_cells = ncx * ncy
    for c in range(n_cells + 1):
        cell_start[c] = 0
    for i in range(n):
        cx, cy = cell_of(x[i, 0], x[i, 1], inv_cell, ncx, ncy)
        k = cy * ncx + cx
        keys[i] = k
        cell_start[k] += 1
    # inclusive prefix: cell_start[k] = end of cell k
    for c in range(1, n_cells):
        cell_start[c] += cell_start[c - 1]
    cell_start[n_cells] = n
    # fill from the back, so each cell keeps the particles' order (stable) and
    # cell_start[k] ends at the first slot of cell k (no shift pass over the cells)
    for i in range(n - 1, -1, -1):
        k = keys[i]
        slot = cell_start[k] - 1
        order[slot] = i
        cell_start[k] = slot


@njit(cache=True, parallel=True)
def permute(order, x, v, ids, x_out, v_out, ids_out):
    """Gather state into cell-sorted order: out[k] = in[order[k]]."""
    for k in prange(order.shape[0]):
        j = order[k]
        x_out[k, 0] = x[j, 0]
        x_out[k, 1] = x[j, 1]
        v_out[k, 0] = v[j, 0]
        v_out[k, 1] = v[j, 1]
        ids_out[k] = ids[j]


@njit(cache=True, parallel=True)
def copy_back(x_tmp, v_tmp, ids_tmp, x, v, ids):
    """x, v, ids = the permuted copies, in parallel (three serial copies were 5 % of a
    WCSPH step with 2 threads at 1e5 particles)."""
    for k in prange(x.shape[0]):
        x[k, 0] = x_tmp[k, 0]
        x[k, 1] = x_tmp[k, 1]
        v[k, 0] = v_tmp[k, 0]
        v[k, 1] = v_tmp[k, 1]
        ids[k] = ids_tmp[k]


@njit(cache=True)
def sort_state(x, v, ids, inv_cell, ncx, ncy, keys, order, cell_start, x_tmp, v_tmp, ids_tmp):
    """Put the particle state (x, v, ids) in cell order and fill cell_start; the tmp
    arrays are scratch. Every model starts its pair passes with this."""
    counting_sort(x, inv_cell, ncx, ncy, keys, order, cell_start)
    permute(order, x, v, ids, x_tmp, v_tmp, ids_tmp)
    copy_back(x_tmp, v_tmp, ids_tmp, x, v, ids)


@njit(cache=True)
def neighbour_lists(x, radius, inv_cell, ncx, ncy, cell_start, max_neighbours, nbr, nbr_count):
    """Neighbour indices (within `radius`, self excluded) of sorted particles, for tests
    and diagnostics. nbr[i, :nbr_count[i]] in the fixed scan order; returns overflow flag."""
    n = x.shape[0]
    r2 = radius * radius
    overflow = False
    for i in range(n):
        cx, cy = cell_of(x[i, 0], x[i, 1], inv_cell, ncx, ncy)
        m = 0
        for gy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                c = gy * ncx + gx
                for k in range(cell_start[c], cell_start[c + 1]):
                    if k == i:
                        continue
                    dx = x[k, 0] - x[i, 0]
                    dy = x[k, 1] - x[i, 1]
                    if dx * dx + dy * dy < r2:
                        if m < max_neighbours:
                            nbr[i, m] = k
                        else:
                            overflow = True
                        m += 1
        nbr_count[i] = m
    return overflow


def build_sorted(x: np.ndarray, radius: float, width: float, height: float):
    """Convenience for tests: sort positions into the grid; returns (order, cell_start, geom)."""
    n = x.shape[0]
    cell, ncx, ncy, _ = grid_shape(width, height, radius, n)
    keys = np.empty(n, np.int64)
    order = np.empty(n, np.int64)
    cell_start = np.empty(ncx * ncy + 1, np.int64)
    counting_sort(x, 1.0 / cell, ncx, ncy, keys, order, cell_start)
    return order, cell_start, (1.0 / cell, ncx, ncy)
