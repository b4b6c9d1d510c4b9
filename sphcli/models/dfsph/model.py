"""Divergence-free SPH ("dfsph") in SI units: set-up from a scenario, stepping, frames.

Equations in kernels.py (docs/models/dfsph.md). The geometry is wcsph's, from the keys
they share: dx = simulation.spacing, h = sph.h_factor dx, wall layers filling the kernel
support (models/walls.py), the particle mass m = rho0 / sum_j W_ij on the initial lattice
(the interior starts at rest density); wall particles carry the same mass.
"""

from __future__ import annotations

import math

import numpy as np

from sphcli.core import Divergence, Frame
from sphcli.models.base import ClockedModel
from sphcli.models.dfsph import kernels as K
from sphcli.models.state import check_state
from sphcli.models.walls import wall_layers, wall_particles
from sphcli.numerics.fronts import leading_edge
from sphcli.numerics.grid import counting_sort, grid_shape
from sphcli.numerics.sph_kernels import (
    KERNEL_IDS,
    SUPPORT_FACTOR,
    kernel_slope_over_r,
    lattice_sum,
    normalisation,
)
from sphcli.scenario.geometry import inside_obstacles, obstacle_depth
from sphcli.scenario.limits import frame_value_problem
from sphcli.scenario.schema import Scenario

# cells one support wide (3 x 3 cells searched when the pairs are listed)
CELLS_PER_SUPPORT = 1
CELLS_PER_PARTICLE = 16
# the solves' variant (kernels.solve; the ones measured: docs/models/dfsph.md): the
# warm-start fraction of the previous pressure (SPlisHSPlasH's 0.5; the full pressure made
# the tank oscillate), residuals clamped at 0 (1: signed, projected Jacobi; 2: signed where
# rho >= 0.99 rho0), the divergence solve's relaxation (its momentum is 0)
WARM_D, SIGNED_D, WARM_V, SIGNED_V, OMEGA_V, OMEGA_V_BOUND = 0.5, 0, 0.5, 0, 1.0, 1.9
# pair-list slots per particle to start with: the lattice's pairs within the support
# (fluid and walls) times this; a longer list is made when a particle has more
PAIR_SLACK = 1.5
# fewest pairs (fluid and wall) a particle needs to take a pressure of its own (kernels.P_
# MIN_PAIRS; SPlisHSPlasH's 2D threshold for the divergence solve)
MIN_PAIRS = 7
# the default floor of the adaptive step, as a fraction of dfsph.dt_max: below it the solve
# is blowing up (measured: the quintic tank's dt fell to 3e-7 s at kinetic energy 4.6e11 J/m
# and the run never ended, docs/models/dfsph.md); a sound step in the shipped scenes is
# 0.3-1 of dt_max
DT_MIN_FRACTION = 1e-3
LIMITERS = {K.LIMIT_CFL: "cfl", K.LIMIT_FORCE: "force", K.LIMIT_VISCOUS: "viscous",
            K.LIMIT_CAP: "dt_max", K.LIMIT_FIXED: "fixed"}
BASE_OBSERVABLES = ("kinetic_energy", "density_error_mean", "density_error_max",
                    "divergence_error", "solver_density_error", "density_iterations",
                    "divergence_iterations", "capped_steps", "surge_front", "dt", "dt_limit",
                    "leaks", "wall_penetration")
UNITS = {"time": "s", "position": "m", "velocity": "m s-1", "density": "kg m-3",
         "pressure": "Pa"}


def observables_for(sc: Scenario) -> tuple[str, ...]:
    extra = ()
    if sc.reference is not None:
        extra = {"hydrostatic": ("hydrostatic_error",), "dam_break": ("front_excess",)}[
            sc.reference.case]
    return BASE_OBSERVABLES + extra


def velocity_scale(sc: Scenario) -> tuple[float, float]:
    """(c, v_max): the viscosity's speed c = 10 v_max, v_max = dfsph.max_velocity or
    sqrt(2 |g| H) (H the highest fluid top) or the fastest block, as wcsph's c0."""
    v_max = sc.dfsph.max_velocity
    if v_max is None:
        g = math.hypot(*sc.sph.gravity)
        top = max(b.region[3] for b in sc.fluid)
        v_max = max(math.sqrt(2.0 * g * top), *(math.hypot(*b.velocity) for b in sc.fluid))
    return 10.0 * v_max, v_max


def geometry(sc: Scenario) -> tuple[float, float, float, int]:
    """(h, support, pad, wall layers)."""
    dx = sc.simulation.spacing
    h = sc.sph.h_factor * dx
    support = SUPPORT_FACTOR[KERNEL_IDS[sc.sph.kernel]] * h
    layers = wall_layers(sc)
    return h, support, (layers + 1) * dx, layers


def fluid_particles(sc: Scenario, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Square lattices of spacing dx from each block's lower-left corner, minus the sites
    within dx/2 of an obstacle; velocities = the block's (+ jitter)."""
    dx = sc.simulation.spacing
    pos, vel = [], []
    for b in sc.fluid:
        x0, y0, x1, y1 = b.region
        nx = int(math.floor((x1 - x0) / dx + 1e-9))
        ny = int(math.floor((y1 - y0) / dx + 1e-9))
        gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * dx, y0 + (np.arange(ny) + 0.5) * dx)
        p = np.stack([gx.ravel(), gy.ravel()], 1)
        v = np.tile(np.asarray(b.velocity, float), (len(p), 1))
        if (b.jitter or 0.0) > 0:
            v = v + rng.uniform(-1.0, 1.0, size=p.shape) * b.jitter
        pos.append(p)
        vel.append(v)
    x, v = np.concatenate(pos), np.concatenate(vel)
    keep = ~inside_obstacles(sc, x, 0.5 * dx)
    return x[keep], v[keep]


def lattice_pairs(support: float, dx: float) -> int:
    """Sites of a square lattice of spacing dx within `support` of a site (itself
    excluded): a particle's pairs in the interior at rest."""
    k = int(math.ceil(support / dx))
    i = np.arange(-k, k + 1)
    r2 = (i[:, None] ** 2 + i[None, :] ** 2) * dx * dx
    return int(np.count_nonzero(r2 < support * support)) - 1


def jacobi_spectral_radius(kid: int, h: float, dx: float, samples: int = 41) -> float:
    """lambda_max of D^-1 L on the infinite square lattice: the largest amplification of
    the solves' operator (beta -> kick -> rate) over its own diagonal. In Fourier space
    L(k) = m^2 |s(k)|^2, s(k) = sum_j grad W_ij sin(k . x_ij), D = m^2 sum_j |grad W_ij|^2;
    Jacobi with relaxation omega is stable for omega lambda_max < 2 (2 (1 + mu) with
    heavy-ball momentum mu). Wendland C2: 2.6 at h = 1.3 dx, 5.7 at h = 2 dx."""
    _, sigma_d = normalisation(kid, h)
    support = SUPPORT_FACTOR[kid] * h
    k = int(math.ceil(support / dx))
    i = np.arange(-k, k + 1) * dx
    ox, oy = (a.ravel() for a in np.meshgrid(i, i))
    r = np.hypot(ox, oy)
    keep = (r > 0) & (r < support)
    ox, oy, r = ox[keep], oy[keep], r[keep]
    f = np.array([kernel_slope_over_r(kid, float(q), 1.0 / h, sigma_d) for q in r])
    gx, gy = f * ox, f * oy
    diag = float(np.sum(gx * gx + gy * gy))
    ks = np.linspace(0.0, math.pi / dx, samples)
    kx, ky = (a.ravel() for a in np.meshgrid(ks, ks))
    sn = np.sin(np.outer(kx, ox) + np.outer(ky, oy))
    return float(np.max((sn @ gx) ** 2 + (sn @ gy) ** 2) / diag)


def parameter_vector(sc: Scenario, kid: int, h: float, mass: float) -> np.ndarray:
    """Every number the kernels take (kernels.P_*)."""
    p, d = sc.sph, sc.dfsph
    sigma, sigma_d = normalisation(kid, h)
    c, _ = velocity_scale(sc)
    prm = np.zeros(K.N_PARAMS)
    prm[K.P_INV_H] = 1.0 / h
    prm[K.P_H] = h
    prm[K.P_SIGMA] = sigma
    prm[K.P_SIGMA_D] = sigma_d
    prm[K.P_MASS] = mass
    prm[K.P_RHO0] = p.rest_density
    prm[K.P_ALPHA] = p.alpha
    prm[K.P_C] = c
    prm[K.P_ETA2] = 0.01 * h * h
    prm[K.P_GX], prm[K.P_GY] = p.gravity
    prm[K.P_CFL] = d.cfl
    prm[K.P_DX] = sc.simulation.spacing
    prm[K.P_DT_MAX] = d.dt_max
    prm[K.P_DT_FIXED] = d.dt or 0.0
    # a fixed dt is never below the floor (0); else dfsph.dt_min, by default dt_max / 1000
    prm[K.P_DT_MIN] = 0.0 if d.dt else (d.dt_min if d.dt_min is not None
                                        else DT_MIN_FRACTION * d.dt_max)
    prm[K.P_TOL] = d.tolerance
    prm[K.P_TOL_V] = d.divergence_tolerance
    prm[K.P_MAX_IT] = d.max_iterations
    prm[K.P_MIN_IT] = d.min_iterations
    prm[K.P_WARM] = WARM_D if d.warm_start else 0.0
    prm[K.P_WARM_V] = WARM_V if d.warm_start else 0.0
    prm[K.P_GAMMA] = d.density_correction
    prm[K.P_SIGNED] = SIGNED_D
    prm[K.P_SIGNED_V] = SIGNED_V
    prm[K.P_OMEGA] = d.relaxation
    # the divergence solve (plain Jacobi, no momentum) within its stability bound
    # omega lambda_max < 2 (jacobi_spectral_radius; 1.9: a margin for the disordered fluid)
    prm[K.P_OMEGA_V] = min(OMEGA_V, OMEGA_V_BOUND / jacobi_spectral_radius(
        kid, h, sc.simulation.spacing))
    prm[K.P_MU] = d.momentum
    prm[K.P_MIN_PAIRS] = MIN_PAIRS
    prm[K.P_SUPPORT] = SUPPORT_FACTOR[kid] * h
    prm[K.P_DIV_ON] = 1.0 if d.divergence_solve else 0.0
    prm[K.P_MAX_DISP] = h
    return prm


def row_pressure_error(sc: Scenario, x: np.ndarray, press: np.ndarray, margin: float) -> float:
    """max over rows of height dx of |mean_row (p_i - rho0 |g| (H - y_i))| / (rho0 |g| H),
    over the rows [k dx, (k + 1) dx) that lie wholly more than `margin` (one support) from
    the floor and the surface H (the first block's top), for the particles more than
    `margin` from the side walls. Rows, not thick layers: a checkerboard between
    neighbouring rows is not averaged away (issue 16). Whole rows: a cut at y = margin
    inside a row (h = 1.3 dx: support 2.6 dx) kept a bin of the 1-3 particles that had
    drifted across it, whose mean was the measure's largest (11.6 % in a tank whose whole
    rows were within 4.4 %); when margin is a whole number of dx (h = 2 dx) the rows are
    those of the cut y > margin."""
    p = sc.sph
    dx = sc.simulation.spacing
    w, _ = sc.domain.size
    top = sc.fluid[0].region[3]
    g = math.hypot(*p.gravity)
    scale = p.rest_density * g * top
    row = np.floor(x[:, 1] / dx).astype(np.int64)
    first = math.ceil(margin / dx - 1e-9)
    last = math.floor((top - margin) / dx + 1e-9) - 1
    inner = (x[:, 0] > margin) & (x[:, 0] < w - margin) & (row >= first) & (row <= last)
    if not np.any(inner) or scale == 0:
        return float("nan")
    y = x[inner, 1]
    err = press[inner] - p.rest_density * g * (top - y)
    row = row[inner] - first
    counts = np.bincount(row)
    sums = np.bincount(row, weights=err)
    means = sums[counts > 0] / counts[counts > 0]
    return float(np.max(np.abs(means)) / scale)


class DFSPHModel(ClockedModel):
    """Owns the particle state of one DFSPH run and advances it with the compiled kernels."""

    name = "dfsph"
    substeps = 1
    can_checkpoint = True
    can_start_from_frame = True

    def __init__(self, sc: Scenario):
        self.scenario = sc
        p = sc.sph
        dx = self.dx = sc.simulation.spacing
        self.kid = KERNEL_IDS[p.kernel]
        self.h, self.support, pad, _ = geometry(sc)
        rng = np.random.default_rng(sc.simulation.seed)
        x, v = fluid_particles(sc, rng)
        xw = wall_particles(sc)
        self.n = x.shape[0]
        self.n_walls = xw.shape[0]
        self.mass = p.rest_density / lattice_sum(self.kid, self.h, dx)
        w, hgt = sc.domain.size
        self.offset = np.array([pad, pad])  # internal coordinates: the padded box from 0
        cell, ncx, ncy, reach = grid_shape(w + 2 * pad, hgt + 2 * pad, self.support,
                                           self.n + self.n_walls, CELLS_PER_SUPPORT,
                                           CELLS_PER_PARTICLE)
        self.inv_cell = 1.0 / cell
        self.grid_i = np.array([ncx, ncy, reach], np.int64)
        self.x = np.ascontiguousarray(x + self.offset)
        self.v = np.ascontiguousarray(v, dtype=np.float64)
        self.a = np.zeros_like(self.x)
        self.ids = np.arange(self.n, dtype=np.int64)
        self.cell_start = np.zeros(ncx * ncy + 1, np.int64)
        self.xw, self.wall_start = self._sorted_walls(xw + self.offset, ncx, ncy)
        cap = int(PAIR_SLACK * lattice_pairs(self.support, dx)) + K.PAIR_MARGIN
        self.nbr = np.zeros((self.n, cap), np.int32)  # the pair list (kernels.pair_list)
        self.gxs = np.zeros((self.n, cap))
        self.gys = np.zeros((self.n, cap))
        self.count = np.zeros(self.n, np.int64)
        self.n_fluid = np.zeros(self.n, np.int64)
        self.gw = np.zeros((self.n, 2))
        self.x_tmp = np.empty_like(self.x)
        self.v_tmp = np.empty_like(self.v)
        self.ids_tmp = np.empty_like(self.ids)
        self.s_tmp = np.empty((self.n, 2))
        self.keys = np.empty(self.n, np.int64)
        self.order = np.empty(self.n, np.int64)
        self.rho = np.zeros(self.n)
        self.afac = np.zeros(self.n)
        self.drho = np.zeros(self.n)
        self.db = np.zeros(self.n)
        self.beta_d = np.zeros(self.n)  # the last solves' total beta = p / rho^2
        self.beta_v = np.zeros(self.n)
        self.flag = np.zeros(self.n, np.int8)
        n_blocks = (self.n + K.BLOCK - 1) // K.BLOCK
        self.block_err = np.zeros(n_blocks)
        self.block_max = np.zeros((n_blocks, 2))
        # a term the scene does not declare is passed as None: compiled out
        self.viscous = np.zeros(1) if p.alpha > 0 else None
        self.prm = parameter_vector(sc, self.kid, self.h, self.mass)
        self.clock = np.zeros(3)  # t, dt of the last step, its limiter
        self.stats = np.zeros(K.N_STATS)
        self.step = 0
        self.max_steps = sc.simulation.steps
        self.t_end = sc.simulation.t_end
        self.interval = sc.output.interval
        self.every = sc.simulation.output_every
        self._frame_due = False
        self._neighbourhood()
        self._initial_errors()

    # --- set-up ----------------------------------------------------------------------------
    def _sorted_walls(self, xw, ncx, ncy):
        n = xw.shape[0]
        keys = np.empty(n, np.int64)
        order = np.empty(n, np.int64)
        start = np.zeros(ncx * ncy + 1, np.int64)
        if n:
            counting_sort(np.ascontiguousarray(xw), self.inv_cell, ncx, ncy, keys, order, start)
        return np.ascontiguousarray(xw[order] if n else xw.reshape(0, 2)), start

    def _neighbourhood(self) -> None:
        self.nbr, self.gxs, self.gys = K.neighbourhood(
            self.kid, self.x, self.v, self.ids, self.beta_d, self.beta_v, self.prm,
            self.grid_i, self.inv_cell, self.cell_start, self.wall_start, self.xw, self.x_tmp,
            self.v_tmp, self.ids_tmp, self.s_tmp, self.keys, self.order, self.nbr, self.gxs,
            self.gys, self.count, self.n_fluid, self.gw, self.rho, self.afac, self.drho)

    def _initial_errors(self) -> None:
        """The divergence error of the initial state over the step the run would take."""
        dt = self.prm[K.P_DT_FIXED] or self.prm[K.P_DT_MAX]
        self.stats[K.S_ERR_V] = float(np.sum(np.maximum(self.drho, 0.0)) * dt
                                      / self.prm[K.P_RHO0] / max(1, self.n))

    # --- the driver's interface ------------------------------------------------------------
    def _next_output_time(self) -> float:
        t = self.time
        stops = []
        if self.t_end is not None:
            stops.append(self.t_end)
        if self.interval is not None:
            k = math.floor(t / self.interval) + 1
            if k * self.interval <= t * (1.0 + 1e-12):  # t landed just below a multiple
                k += 1
            stops.append(k * self.interval)
        return min(stops) if stops else math.inf

    def fallback_dt(self) -> float:
        return float(self.prm[K.P_DT_MAX])

    def advance(self, n_steps: int) -> Divergence | None:
        done, landed, n_bad, self.nbr, self.gxs, self.gys = K.advance(
            self.kid, self.x, self.v, self.a, self.ids, self.beta_d, self.beta_v,
            self.prm, self.grid_i, self.inv_cell, self.cell_start, self.wall_start, self.xw,
            self.x_tmp, self.v_tmp, self.ids_tmp, self.s_tmp, self.keys, self.order,
            self.nbr, self.gxs, self.gys, self.count, self.n_fluid, self.gw, self.rho,
            self.afac, self.drho, self.db, self.viscous, self.clock, self.stats, n_steps,
            self._next_output_time(), self.flag, self.block_err, self.block_max)
        self.step += int(done)
        self._frame_due = bool(landed)
        if n_bad == 0:
            return None
        return self._divergence(self.step + 1)

    def _divergence(self, step: int) -> Divergence:
        slots = np.nonzero(self.flag)[0]
        code = int(self.flag[slots].min())
        slots = slots[self.flag[slots] == code]
        ids = np.sort(self.ids[slots]).tolist()
        advice = "lower dfsph.cfl or dfsph.dt_max, or raise dfsph.max_iterations"
        if code == K.DT_COLLAPSE:
            speed = np.hypot(self.v[slots, 0], self.v[slots, 1])
            value = float(speed.max())
            floor = float(self.prm[K.P_DT_MIN])
            limiter = LIMITERS.get(int(self.clock[2]), "?")
            what = (f"the time step fell to {self.clock[1]:.3g} s ({limiter} limit; fastest "
                    f"particle {ids[0]} at {value:.3g} m/s), below dfsph.dt_min = {floor:.3g} s")
            criterion = "time step collapse"
            advice = ("a solve that blows up shrinks the step: lower dfsph.dt_max or raise "
                      "dfsph.max_iterations, or lower dfsph.dt_min for a flow this fast")
        elif code == K.DISPLACEMENT:
            speed = np.hypot(self.v[slots, 0], self.v[slots, 1])
            what = f"particle {ids[0]} moved more than h = {self.h:.3g} m in one step"
            value = float(speed.max())
            criterion = "displacement"
        else:
            what, value, criterion = f"non-finite position of particle {ids[0]}", math.nan, \
                "non-finite position"
        msg = f"diverged at step {step} (t = {self.time:.6g} s): {what} - {advice}"
        return Divergence(step, criterion, value, self.h, ids[:1000], msg)

    # --- checkpoints ---------------------------------------------------------------------------
    _STATE = ("x", "v", "ids", "beta_d", "beta_v", "clock", "stats")

    def checkpoint_state(self) -> dict[str, np.ndarray]:
        """Everything that evolves, as copies: x, v, ids in internal cell order, the
        warm-start pressures, rho / A / Drho/Dt of the current positions, the clock and the
        solver counters; `restore_state` continues bit for bit (the lanes are refilled)."""
        out = {name: getattr(self, name).copy() for name in self._STATE}
        out["step"] = np.array(self.step, dtype=np.int64)
        return out

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        check_state(self.checkpoint_state(), state, self.n)
        for name in self._STATE:
            getattr(self, name)[...] = state[name]
        self.step = int(state["step"])
        self._frame_due = False
        # the grid and lanes of the restored (already sorted) state: sorting sorted data is
        # the identity, and rho / A / Drho/Dt come out the same
        self._neighbourhood()

    def start_from_frame(self, position: np.ndarray, velocity: np.ndarray, step: int,
                         time: float) -> None:
        """Start from a stored frame (fluid in id order, SI velocity): densities afresh, no
        warm start. Not bitwise the run that wrote the frame."""
        if position.shape != (self.n, 2) or velocity.shape != (self.n, 2):
            raise ValueError(f"expected {self.n} particles, the frame has {position.shape[0]}")
        problem = frame_value_problem(position, velocity, np.float64)
        if problem is not None:
            raise ValueError(problem)
        self.x[...] = np.asarray(position, np.float64) + self.offset
        self.v[...] = velocity
        self.ids[...] = np.arange(self.n)
        self.beta_d[...] = 0.0
        self.beta_v[...] = 0.0
        self.step = int(step)
        self.clock[:] = (float(time), 0.0, 0.0)
        self._neighbourhood()
        self._initial_errors()

    # --- output ------------------------------------------------------------------------------
    def wall_positions(self) -> np.ndarray:
        return self.xw - self.offset

    def static_groups(self) -> dict[str, np.ndarray]:
        return {"walls": self.wall_positions()}

    def wall_depth(self, x: np.ndarray) -> np.ndarray:
        """Depth past a lined side of the box (only when every side it is past is lined: a
        splash over an open top is outside the box, not in a wall) or inside an obstacle."""
        w, h = self.scenario.domain.size
        sides = set(self.scenario.sph.walls)
        past = {"left": -x[:, 0], "right": x[:, 0] - w, "bottom": -x[:, 1], "top": x[:, 1] - h}
        depth = np.zeros(len(x))
        through_open = np.zeros(len(x), bool)
        for side, d in past.items():
            if side in sides:
                depth = np.maximum(depth, d)
            else:
                through_open |= d > 0
        depth[through_open] = 0.0
        return np.maximum(depth, obstacle_depth(self.scenario, x))

    def pressure(self) -> np.ndarray:
        """p_i = (beta_density + beta_divergence)_i rho_i^2: the pressure of the
        p / rho^2 form the two solves applied in the last step (internal order)."""
        return (self.beta_d + self.beta_v) * self.rho * self.rho

    def frame(self, fields: list[str]) -> Frame:
        inv = np.empty(self.n, np.int64)
        inv[self.ids] = np.arange(self.n)
        x = self.x[inv] - self.offset
        v = self.v[inv]
        rho = self.rho[inv]
        press = self.pressure()[inv]
        available = {"velocity": v, "density": rho, "pressure": press}
        rho0 = self.scenario.sph.rest_density
        # compression only: summation density is deficient at a free surface by
        # construction (missing neighbours), which is no error of the solver
        comp = np.maximum(rho / rho0 - 1.0, 0.0)
        depth = self.wall_depth(x)
        st = self.stats
        steps = max(1.0, st[K.S_STEPS])
        obs = {"kinetic_energy": float(0.5 * self.mass * np.sum(v * v)),
               "density_error_mean": float(np.mean(comp)),
               "density_error_max": float(np.max(comp)),
               "divergence_error": float(st[K.S_ERR_V]),
               "solver_density_error": float(st[K.S_ERR_D]),
               "density_iterations": float(st[K.S_ITER_D] / steps),
               "divergence_iterations": float(st[K.S_ITER_V] / steps),
               "capped_steps": float(st[K.S_CAPPED]),
               # the leading edge of the connected bulk (sphcli/numerics/fronts.py, as wcsph)
               "surge_front": leading_edge(x, self.dx),
               "dt": float(self.clock[1]),
               "dt_limit": float(self.clock[2]),
               "leaks": float(np.count_nonzero(depth > 0.5 * self.dx)),
               "wall_penetration": float(np.max(depth, initial=0.0))}
        st[K.S_STEPS] = st[K.S_ITER_D] = st[K.S_ITER_V] = st[K.S_CAPPED] = 0.0
        ref = self.scenario.reference
        if ref is not None and ref.case == "hydrostatic":
            obs["hydrostatic_error"] = row_pressure_error(self.scenario, x, press, self.support)
        elif ref is not None and ref.case == "dam_break":
            x0, y0, a, top = self.scenario.fluid[0].region
            g = math.hypot(*self.scenario.sph.gravity)
            obs["front_excess"] = float((obs["surge_front"] - a)
                                        - 2.0 * math.sqrt(g * (top - y0)) * self.time)
        return Frame(self.step, self.time, x, {k: available[k] for k in fields}, obs)
