"""The thesis model ("ddr"): state, set-up from a scenario, stepping, frames.

See kernels.py for the equations (docs/models/ddr.md). Time unit: one thesis step (dt = 1 per step);
velocity is written as position change per step (v / dt with sub-steps).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from sphcli.core import Divergence, Frame
from sphcli.models.base import Model
from sphcli.models.ddr import kernels as K
from sphcli.models.state import check_state
from sphcli.numerics.grid import grid_shape
from sphcli.numerics.lanes import padded_rows
from sphcli.scenario.geometry import lattice_shape
from sphcli.scenario.limits import frame_value_problem
from sphcli.scenario.schema import Scenario

CELLS_PER_RADIUS = 3  # grid cell = radius / 3: 1.7 candidates per neighbour instead of 2.9
N_COINCIDENT_DIRS = 4096  # power of two (bit-masked hash)
COINCIDENT_FRACTION = 1e-6  # pairs closer than this fraction of r count as coincident

CRITERIA = {K.NON_FINITE: "non-finite position", K.DISPLACEMENT: "displacement",
            K.OUTSIDE: "outside the box"}
KNOBS = {K.NON_FINITE: "lower ddr.stiffness or raise simulation.substeps",
         K.DISPLACEMENT: "lower ddr.stiffness or raise simulation.substeps",
         K.OUTSIDE: "raise ddr.wall_response or simulation.substeps"}

DEFAULT_STEPS = 1000  # simulation.steps when not given
DEFAULT_JITTER = 0.5  # the thesis's initial velocity jitter
OBSERVABLES = ("kinetic_energy", "mean_density", "max_density", "outside_box", "energy")
ENERGY = "energy"  # the conserved observable (docs/models/ddr.md "Energy")


def pair_potential(p, rho: np.ndarray, rho_near: np.ndarray) -> np.ndarray:
    """Per-particle share of the pair potential whose negative gradient is the pressure
    displacement over dt^2 (docs/models/ddr.md "Energy"):

        U = (r/4) k sum_i (rho_i - rho0)^2 + (r/6) kn sum_i rho_near_i^2

    since d(q^2)/dx_i = 2 q e_ij / r and d(q^3)/dx_i = 3 q^2 e_ij / r (q = 1 - d/r)."""
    r = p.radius
    return (0.25 * r * p.stiffness) * (rho - p.rest_density) ** 2 \
        + (r / 6.0) * p.near_stiffness * rho_near ** 2


def spring_energy(sc: Scenario, x: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Per-particle energy of the box-wall and obstacle springs, (c/2) depth^2, for the
    spring each particle feels now: a rectangle pushes through the side the particle
    entered by, judged from `previous` (x - v), exactly as kernels.external_displacements."""
    p = sc.ddr
    w, h = sc.domain.size
    cw = 0.5 * p.wall_response
    e = cw * (np.minimum(x[:, 0], 0.0) ** 2 + np.maximum(x[:, 0] - w, 0.0) ** 2
              + np.minimum(x[:, 1], 0.0) ** 2 + np.maximum(x[:, 1] - h, 0.0) ** 2)
    co = 0.5 * p.obstacle_response
    for o in sc.obstacles:
        if o.shape == "circle":
            d = np.hypot(x[:, 0] - o.center[0], x[:, 1] - o.center[1])
            e += co * np.where(d < o.radius, o.radius - d, 0.0) ** 2
            continue
        x0, y0, x1, y1 = o.region
        xi, yi = x[:, 0], x[:, 1]
        inside = (xi > x0) & (xi < x1) & (yi > y0) & (yi < y1)
        if not inside.any():
            continue
        px, py = previous[:, 0], previous[:, 1]
        top, bottom, left, right = y1 - yi, yi - y0, xi - x0, x1 - xi
        nearest = np.minimum(np.minimum(left, right), np.minimum(bottom, top))
        depth = np.select(
            [py >= y1, py <= y0, px <= x0, px >= x1],
            [top, bottom, left, right], nearest)
        e += co * np.where(inside, depth, 0.0) ** 2
    return e


def energy_terms(sc: Scenario, x: np.ndarray, v_sub: np.ndarray, D: np.ndarray,
                 rho: np.ndarray, rho_near: np.ndarray, dt: float) -> dict[str, float]:
    """The energy per particle (unit mass; length^2 / step^2) of a state, by term.

    Kinetic: the centred (velocity-Verlet) velocity (x_{n+1} - x_{n-1}) / (2 dt) =
    (v + D/2) / dt, with v = x_n - x_{n-1} and D the pending displacement, so
    x_{n+1} = x_n + v + D. Gravity G y (zero at the floor), the pair potential and the
    springs (zero when no particle is past a wall or inside an obstacle): every term >= 0
    for a particle in the box. Pointers are external driving and are not counted."""
    p = sc.ddr
    # an absurd (validated) state may overflow: inf, which the run reports as a divergence
    with np.errstate(over="ignore", invalid="ignore"):
        vc = (v_sub + 0.5 * D) / dt
        kinetic = 0.5 * np.sum(vc * vc, axis=1)
        gravity = p.gravity * x[:, 1]
        pair = pair_potential(p, rho, rho_near)
        springs = spring_energy(sc, x, x - v_sub)
        terms = {"kinetic": kinetic, "gravity": gravity, "pair": pair, "springs": springs}
        return {k: float(np.mean(t)) for k, t in terms.items()}


def rest_spacing(radius: float, rest_density: float, stiffness: float,
                 near_stiffness: float) -> float:
    """Square-lattice spacing s at which the lattice's pressure vanishes.

    The virial of the pair displacements, sum_j |D_ij| d_ij with
    |D_ij| = 2 q P + 2 q^2 Pn (q = 1 - d/r), is zero when
    k (rho - rho0) sum q d + kn rho_near sum q^2 d = 0 (solved by bisection).
    Gives 1.552 for r = 6, rho0 = 10, kn = 2k (SEED_MODEL.md measured 1.55).
    """
    def virial(s):
        m = int(radius / s) + 1
        a, b = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1))
        d = np.hypot(a, b).ravel() * s
        d = d[(d > 0) & (d < radius)]
        q = 1.0 - d / radius
        rho, rho_near = np.sum(q * q), np.sum(q ** 3)
        return (stiffness * (rho - rest_density) * np.sum(q * d)
                + near_stiffness * rho_near * np.sum(q * q * d))

    lo, hi = radius / 64, radius * 0.999
    # repulsive at small spacing (virial > 0), attractive at large spacing (< 0); extreme
    # (validated but absurd) parameters may overflow: the bisection still ends, silently
    with np.errstate(all="ignore"):
        if virial(hi) >= 0:  # repulsive at any spacing (e.g. rho0 = 0): start at r/2
            return radius / 2
        if virial(lo) <= 0:  # attractive at any spacing (e.g. no near pressure, huge rho0)
            return lo
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if virial(mid) > 0:
                lo = mid
            else:
                hi = mid
    return float(0.5 * (lo + hi))


def block_spacing(sc: Scenario, block) -> float | None:
    """The numeric lattice spacing of a block (None when it is chosen from count);
    spacing = "rest" is the zero-pressure spacing of the scene's [ddr] parameters."""
    if block.spacing == "rest":
        p = sc.ddr
        return rest_spacing(p.radius, p.rest_density, p.stiffness, p.near_stiffness)
    return block.spacing


MAX_SHRINK = 10_000  # spacing reductions by 0.1 % in count_lattice (~700 suffice)
MIN_SPACING = sys.float_info.min  # a normal float64: subnormal spacings lose their digits


def count_lattice(region: list[float], count: int) -> tuple[float, int, int]:
    """(spacing, columns, rows) of `count` particles filling `region` row by row: the
    spacing starts at sqrt(area / count) and shrinks by 0.1 % until the columns and rows
    hold them. ValueError when no normal spacing does (a region too small or too large for
    float64: the check of a scenario asks this same function, so a validated block builds).
    Bounded: at most MAX_SHRINK reductions."""
    x0, y0, x1, y1 = region
    w, h = x1 - x0, y1 - y0
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0 and count >= 1):
        raise ValueError(f"expected a region of finite positive width and height, got "
                         f"{w:g} x {h:g}")
    s = float(np.sqrt((x1 - x0) * (y1 - y0) / count))
    if not (math.isfinite(s) and s >= MIN_SPACING):  # the area over- or underflowed
        s = math.sqrt(w) * math.sqrt(h) / math.sqrt(count)
    if not (math.isfinite(s) and s >= MIN_SPACING):
        raise ValueError(f"expected a region that holds {count} particles at a spacing "
                         f">= {MIN_SPACING:.3g}, got {w:.3g} x {h:.3g}")

    def columns(s: float) -> int:
        return max(1, int(min(np.floor(w / s), 2.0**53)))

    nx = columns(s)
    for _ in range(MAX_SHRINK):
        if nx * max(1, int(min(np.floor(h / s), 2.0**53))) >= count:
            break
        s *= 0.999
        nx = columns(s)
    else:
        raise ValueError(f"expected a region that holds {count} particles on a square "
                         f"lattice, got {w:.3g} x {h:.3g}")
    if s < MIN_SPACING:
        raise ValueError(f"expected a region that holds {count} particles at a spacing "
                         f">= {MIN_SPACING:.3g}, got {w:.3g} x {h:.3g}")
    return s, nx, int(np.ceil(count / nx))


def initial_positions(sc: Scenario, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Lattice blocks and their initial velocities (per step), in id order.

    Thesis step 9: x_old = x + jitter U[-1, 1]^2, i.e. a random initial velocity."""
    pos, vel = [], []
    for b in sc.fluid:
        x0, y0, x1, y1 = b.region
        spacing = block_spacing(sc, b)
        if spacing is not None:
            nx, ny = lattice_shape(b.region, spacing)
            s = spacing
            count = nx * ny if b.count is None else b.count
        else:
            count = b.count
            s, nx, ny = count_lattice(b.region, count)
        ox = x0 + 0.5 * ((x1 - x0) - (nx - 1) * s)
        oy = y0 + 0.5 * s
        k = np.arange(count)
        p = np.stack([ox + (k % nx) * s, oy + (k // nx) * s], axis=1)
        jitter = DEFAULT_JITTER if b.jitter is None else b.jitter
        v = rng.uniform(-1.0, 1.0, size=(count, 2)) * jitter + np.asarray(b.velocity)
        pos.append(p)
        vel.append(v)
    return np.concatenate(pos), np.concatenate(vel)


def parameter_vector(sc: Scenario, dtype) -> np.ndarray:
    """Every number the kernels take (kernels.P_*), in the compute precision `dtype`
    (the spec's check_values asks for it in float64 too: each entry must be finite)."""
    p = sc.ddr
    w, h = sc.domain.size
    dt = 1.0 / sc.simulation.substeps
    prm = np.zeros(K.N_PARAMS, np.float64)
    prm[K.P_RADIUS] = p.radius
    prm[K.P_INV_RADIUS] = 1.0 / p.radius
    prm[K.P_REST] = p.rest_density
    prm[K.P_K] = p.stiffness
    prm[K.P_KNEAR] = p.near_stiffness
    prm[K.P_GRAV_DT2] = p.gravity * dt * dt
    prm[K.P_WALL_DT2] = p.wall_response * dt * dt
    prm[K.P_OBST_DT2] = p.obstacle_response * dt * dt
    prm[K.P_SIGMA] = p.viscosity_linear
    prm[K.P_BETA] = p.viscosity_quadratic
    prm[K.P_DT] = dt
    prm[K.P_DT2] = dt * dt
    prm[K.P_INV_DT] = 1.0 / dt
    prm[K.P_HALF] = 0.5
    prm[K.P_ZERO] = 0.0
    prm[K.P_ONE] = 1.0
    prm[K.P_WIDTH] = w
    prm[K.P_HEIGHT] = h
    prm[K.P_MAX_DISP] = 0.5 * p.radius
    prm[K.P_OUT_LIMIT] = p.radius
    prm[K.P_COINCIDENT2] = (COINCIDENT_FRACTION * p.radius) ** 2
    return prm.astype(dtype)


class DDRModel(Model):
    """Owns the particle state of one run and advances it with the compiled kernels."""

    name = "ddr"
    can_checkpoint = True
    can_start_from_frame = True

    def __init__(self, sc: Scenario, cells_per_radius: int = CELLS_PER_RADIUS):
        self.scenario = sc
        p = sc.ddr
        self.dtype = np.dtype(sc.simulation.precision)
        self.substeps = sc.simulation.substeps
        self.dt = 1.0 / self.substeps
        rng = np.random.default_rng(sc.simulation.seed)
        pos, vel = initial_positions(sc, rng)
        n = self.n = pos.shape[0]
        self.x = pos.astype(self.dtype)
        self.v = (vel * self.dt).astype(self.dtype)  # position change per sub-step
        self.D = np.zeros((n, 2), self.dtype)
        self.ids = np.arange(n, dtype=np.int64)
        w, h = sc.domain.size
        cell, ncx, ncy, reach = grid_shape(w, h, p.radius, n, cells_per_radius)
        self.inv_cell = 1.0 / cell
        self.grid_i = np.array([ncx, ncy, reach], np.int64)
        self.cell_start = np.zeros(ncx * ncy + 1, np.int64)
        self.state_scratch = np.empty((2, n, 2), self.dtype)
        self.int_scratch = np.empty((3, n), np.int64)
        self.fields = np.zeros((4, n), self.dtype)  # rho, rho_near, P, P_near
        self.lanes = padded_rows(K.N_LANE_ROWS, n, self.dtype)  # pair-pass scratch (SoA)
        self.flag = np.zeros(n, np.int8)
        ang = 2.0 * np.pi * (np.arange(N_COINCIDENT_DIRS) + 0.5) / N_COINCIDENT_DIRS
        self.coincident_dirs = np.stack([np.cos(ang), np.sin(ang)], 1).astype(self.dtype)
        # Terms the scene does not declare are passed as None: compiled out of the loop.
        viscous = p.viscosity_linear > 0 or p.viscosity_quadratic > 0
        self.viscosity = np.zeros(1, self.dtype) if viscous else None
        wants_near = {"near_density", "near_pressure"} & set(sc.output.fields)
        self.near = np.zeros(1, self.dtype) if (p.near_stiffness > 0 or wants_near) else None
        self.rects = np.array([o.region for o in sc.obstacles if o.shape == "rectangle"],
                              dtype=self.dtype).reshape(-1, 4)
        self.circles = np.array([[*o.center, o.radius] for o in sc.obstacles
                                 if o.shape == "circle"], dtype=self.dtype).reshape(-1, 3)
        never = float(2**62)
        self.pointer_spec = np.array(
            [[1.0 if it.kind == "repel" else -1.0, *it.center, it.radius, it.strength,
              float(it.start), float(it.stop) if it.stop is not None else never, *it.velocity]
             for it in sc.interactions], dtype=np.float64).reshape(-1, 9)
        self.pointer_rows = np.zeros((max(1, len(sc.interactions)), 4), self.dtype)
        self.has_external = bool(len(sc.obstacles) or len(sc.interactions))
        self.prm = self.parameter_vector()
        self.step = 0
        steps = sc.simulation.steps
        self.total_steps = DEFAULT_STEPS if steps is None else steps
        self.every = sc.simulation.output_every
        self.update_displacements()

    def parameter_vector(self) -> np.ndarray:
        return parameter_vector(self.scenario, self.dtype)

    def update_displacements(self) -> None:
        """Recompute D (and densities) for the current state, as a sub-step ends with."""
        K.update(self.x, self.v, self.D, self.ids, self.prm, self.grid_i, self.inv_cell,
                 self.state_scratch, self.int_scratch, self.cell_start, self.lanes,
                 self.fields, self.coincident_dirs, self.viscosity, self.near, self.rects, self.circles,
                 self.pointer_spec, self.pointer_rows, self.has_external, self.step, 0, self.dt)

    @property
    def time(self) -> float:
        return float(self.step)

    # --- the driver's interface: done / steps_to_next_frame / advance / frame_due / frame --
    def done(self) -> bool:
        return self.step >= self.total_steps

    def steps_to_next_frame(self) -> int:
        return min(self.total_steps, (self.step // self.every + 1) * self.every) - self.step

    def frame_due(self) -> bool:
        return self.step % self.every == 0 or self.step == self.total_steps

    def progress(self) -> tuple[float, float, str]:
        return float(self.step), float(self.total_steps), "step"

    def frames_remaining(self) -> int:
        return max(0, self.total_steps - self.step) // self.every + 2

    def advance(self, n_steps: int) -> Divergence | None:
        """Advance up to n_steps; on divergence the state is not valid any more."""
        done, sub, n_bad = K.advance(
            self.x, self.v, self.D, self.ids, self.prm, self.grid_i, self.inv_cell,
            self.state_scratch, self.int_scratch, self.cell_start, self.lanes,
            self.fields, self.coincident_dirs, self.viscosity, self.near, self.rects, self.circles, self.pointer_spec,
            self.pointer_rows, self.has_external, self.step, n_steps, self.substeps, self.flag)
        self.step += int(done)
        if n_bad == 0:
            return None
        return self._divergence(self.step + 1)

    # --- checkpoints (the runner stores the dict as is: sphcli/io/checkpoint.py) ------------
    def checkpoint_state(self) -> dict[str, np.ndarray]:
        """Everything that evolves, as copies; `restore_state` of it continues the run bit
        for bit. x, v (position change per sub-step), D and fields (rho, rho_near, P,
        P_near: frames write them) in internal cell order, ids (slot -> particle id: the
        order fixes every summation order), pointer_rows (the last resolved pointer
        centres) and step. No random numbers are drawn after the start: no RNG state.
        The grid and sort scratch arrays are rewritten before they are read in every
        sub-step, so they are not state. Shapes are fixed for a run."""
        return {"x": self.x.copy(), "v": self.v.copy(), "D": self.D.copy(),
                "ids": self.ids.copy(), "fields": self.fields.copy(),
                "pointer_rows": self.pointer_rows.copy(),
                "step": np.array(self.step, dtype=np.int64)}

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a `checkpoint_state()` dict of a model of the same scenario
        shape (particle count, precision, pointer count); ValueError if it does not fit."""
        check_state(self.checkpoint_state(), state, self.n)
        for name in ("x", "v", "D", "ids", "fields", "pointer_rows"):
            getattr(self, name)[...] = state[name]
        self.step = int(state["step"])

    def start_from_frame(self, position: np.ndarray, velocity: np.ndarray, step: int,
                         time: float) -> None:
        """Start from a stored frame (particles in id order; velocity per step) at `step`
        (time = step in this model),
        when no checkpoint state exists for it: positions and velocities as stored (the
        file's precision), particles in id order, D and densities recomputed for them.
        Not bitwise the run that wrote the frame (its internal order and last bits differ)."""
        if position.shape != (self.n, 2) or velocity.shape != (self.n, 2):
            raise ValueError(f"expected {self.n} particles, the frame has {position.shape[0]}")
        problem = frame_value_problem(position, velocity, self.dtype)
        if problem is not None:
            raise ValueError(problem)
        self.ids[:] = np.arange(self.n)
        self.x[...] = position
        self.v[...] = velocity * self.dt
        self.step = int(step)
        self.update_displacements()

    def _divergence(self, step: int) -> Divergence:
        flagged = np.nonzero(self.flag)[0]
        code = int(self.flag[flagged].min())
        slots = flagged[self.flag[flagged] == code]
        ids = np.sort(self.ids[slots]).tolist()
        p = self.scenario.ddr
        if code == K.DISPLACEMENT:
            disp = np.hypot(*self.v[slots].astype(np.float64).T)  # no overflow warning
            value, limit = float(disp.max()), 0.5 * p.radius
            what = f"displacement {value:.3g} > {limit:.3g} in one sub-step"
        elif code == K.OUTSIDE:
            w, h = self.scenario.domain.size
            xs = self.x[slots].astype(np.float64)
            out = np.maximum.reduce([-xs[:, 0], -xs[:, 1], xs[:, 0] - w, xs[:, 1] - h])
            value, limit = float(out.max()), p.radius
            what = f"particle {ids[0]} is {value:.3g} outside the box (> {limit:.3g})"
        else:
            value, limit = float("nan"), 0.0
            what = f"non-finite position of particle {ids[0]}"
        knob = KNOBS[code]
        if code == K.DISPLACEMENT and step == 1:
            fast = self._fast_blocks(limit)
            if fast:
                knob = f"lower {' or '.join(fast)} or raise simulation.substeps"
        msg = f"diverged at step {step}: {what} - {knob}"
        return Divergence(step, CRITERIA[code], value, limit, ids[:1000], msg)

    def _fast_blocks(self, limit: float) -> list[str]:
        """The keys of the fluid blocks whose initial speed alone moves a particle more
        than `limit` in one sub-step (then the first step's divergence is theirs)."""
        keys = []
        for i, b in enumerate(self.scenario.fluid):
            jitter = DEFAULT_JITTER if b.jitter is None else b.jitter
            if (math.sqrt(2.0) * jitter + math.hypot(*b.velocity)) * self.dt > limit:
                keys.append(f"fluid.{i}.jitter" if math.sqrt(2.0) * jitter
                            >= math.hypot(*b.velocity) else f"fluid.{i}.velocity")
        return keys

    def energy_terms(self) -> dict[str, float]:
        """The current state's energy per particle by term (energy_terms), summed in
        particle-id order (independent of the internal order and the thread count)."""
        inv = np.empty(self.n, np.int64)
        inv[self.ids] = np.arange(self.n)
        f64 = np.float64
        return energy_terms(self.scenario, self.x[inv].astype(f64), self.v[inv].astype(f64),
                            self.D[inv].astype(f64), self.fields[0][inv].astype(f64),
                            self.fields[1][inv].astype(f64), self.dt)

    def energy(self) -> float:
        """The conserved quantity: kinetic + gravity + pair potential + springs, per
        particle (docs/models/ddr.md "Energy")."""
        t = self.energy_terms()
        with np.errstate(over="ignore", invalid="ignore"):
            e = float(np.float64(t["kinetic"]) + t["gravity"] + t["pair"] + t["springs"])
        # NaN when absurd (validated) parameters put it beyond float64 while the state is
        # finite: the frame stays writable and the heating criterion skips it
        return e if np.isfinite(e) else float("nan")

    def frame(self, fields: list[str]) -> Frame:
        """Current state in id order, as float64 copies."""
        inv = np.empty(self.n, np.int64)
        inv[self.ids] = np.arange(self.n)
        x = self.x[inv].astype(np.float64)
        v = self.v[inv].astype(np.float64) / self.dt
        rho = self.fields[0][inv].astype(np.float64)
        # only the fields asked for are gathered (a gather of 1e5 values is ~1 ms a frame)
        sources = {"velocity": lambda: v, "density": lambda: rho,
                   "near_density": lambda: self.fields[1][inv].astype(np.float64),
                   "pressure": lambda: self.fields[2][inv].astype(np.float64),
                   "near_pressure": lambda: self.fields[3][inv].astype(np.float64),
                   "displacement": lambda: self.D[inv].astype(np.float64)}
        w, h = self.scenario.domain.size
        outside = int(np.count_nonzero((x[:, 0] < 0) | (x[:, 1] < 0) | (x[:, 0] > w)
                                       | (x[:, 1] > h)))
        obs = {"kinetic_energy": float(0.5 * np.mean(np.sum(v * v, axis=1))),
               "mean_density": float(np.mean(rho)), "max_density": float(np.max(rho)),
               "outside_box": float(outside), ENERGY: self.energy()}
        return Frame(self.step, self.time, x, {k: sources[k]() for k in fields}, obs)
