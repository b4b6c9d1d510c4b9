"""What a run will cost, before it runs: particles, neighbours, memory, time and disk
(`sphcli run --dry-run`), and the cost guard that refuses absurd scenarios.

Nothing here steps a simulation of the scenario itself:

- particles: the lattice count of every fluid block (what the model will build);
- neighbours per particle: lattice sites within the interaction radius (ddr) or the kernel
  support (wcsph) of a site of the block's lattice, capped by N - 1: the count at the start,
  before the liquid compresses or spreads;
- memory: the model's arrays (numpy, besides output), measured as `sphcli bench` measures
  them (`bench.model_bytes`) on a small calibration model of the same model, precision and
  declared terms: each array is attributed per particle, per wall particle, per grid cell
  or fixed by its shape, and scaled to the scenario (the grid from `grid_shape` of the
  scenario's box);
- time: particle-steps x the cost of one particle-step, t0 + t1 x neighbours, from the rate
  table below (measured on this project's machine, 1 thread), divided by the thread speed-up;
  wcsph steps = t_end / dt with the CFL, force and viscous limits at the expected speed;
- disk: frames x (position + fields) x N x bytes of output.precision, uncompressed (an upper
  bound), and the compressed size with the ratio measured on the 1e5 pool.

The guard refuses (exit 2, one line) a scenario whose model arrays need more than
`MEMORY_FRACTION` of the physical memory or whose estimated time exceeds `TIME_LIMIT_S`
at the threads it would use; `--no-guard` runs it anyway.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass

import numpy as np

from sphcli.errors import InputError
from sphcli.scenario.schema import Scenario

# --- the guard's limits ---------------------------------------------------------------------
MEMORY_FRACTION = 0.8       # of physical RAM (model arrays alone)
TIME_LIMIT_S = 24 * 3600.0  # estimated wall time at the threads the run uses

# --- rate table: seconds per particle-(sub-)step = T0 + T1 x neighbours, 1 thread --------------
# Measured 2026-12-13 with benchmarks/bench_estimate.py on this project's machine (2 shared
# cores, Xeon with AVX-512), after the lane-structured pair sums (sphcli/physics/lanes.py):
# ddr pools of 2e4 particles at radius 6, 9, 12 (41, 90, 159 neighbours: 3.45e-7, 5.37e-7,
# 7.77e-7 s, fitted) without viscosity, whose cost viscosity multiplies by
# DDR_VISCOSITY_FACTOR (benchmarks/bench_terms.py: 1.134 / 1.015). wcsph: a 2e4 tank with
# Wendland (20 neighbours) 2.34e-7 s per fluid particle-step, the dam break at dx = 0.02
# 2.69e-7 (benchmarks/bench_wcsph.py); the table takes 2.5e-7 at 20 neighbours, split into
# T0 and T1 in the earlier measured ratio. The Gaussian (44 neighbours, an exp() per pair,
# summed one candidate at a time) 1.55e-6 s: KERNEL_FACTOR on top of the neighbour term.
# Good to a factor of ~1.5: enough to tell minutes from days, which is what the guard needs.
RATE_TABLE = {
    "ddr": {"t0": 2.0e-7, "t1": 3.64e-9},
    "wcsph": {"t0": 7.2e-8, "t1": 9.0e-9},
}
KERNEL_FACTOR = {"gaussian": 3.3}
DDR_VISCOSITY_FACTOR = 1.12
THREAD_EFFICIENCY = 0.9     # 2 threads measured 1.74-1.85x at 1e5 (bench_ddr, bench_wcsph; 2026-12-13)
# Compressed / uncompressed size of the 1e5 pool's trajectory (README, Benchmarks):
# gzip level 1 7.0 MB, lzf 9.1 MB, none 12.1 MB.
COMPRESSION_RATIO = {"gzip": 0.58, "lzf": 0.75, "none": 1.0}

GRID_ARRAYS = ("cell_start", "wall_start")  # recomputed for the scene (grid_bytes)
CHUNK_ARRAYS = ("chunk_out",)                # wcsph: per-chunk maxima (chunk_bytes)
PAD_LIMIT = 64  # an axis of n < size <= n + PAD_LIMIT is a padded particle axis
_CALIBRATION_N = 91  # 7 x 13: a count that no fixed array dimension of the models equals


@dataclass
class Estimate:
    """The estimated cost of one run (see the module docstring for how each is found)."""

    model: str
    n: int
    n_walls: int
    neighbours: float
    spacing: float               # lattice spacing of the (first) block
    reach: float                 # interaction radius (ddr) or kernel support (wcsph)
    memory_bytes: float          # model arrays
    steps: int
    substeps: int
    seconds_1: float             # estimated wall time at 1 thread
    threads: int
    frames: int
    values_per_particle: int     # per frame: position (3) + fields
    disk_bytes: float            # uncompressed upper bound
    disk_bytes_compressed: float
    dt: float | None = None      # wcsph: the estimated time step

    @property
    def bytes_per_particle(self) -> float:
        return self.memory_bytes / max(1, self.n)

    @property
    def particle_steps(self) -> float:
        return float(self.n) * self.steps * self.substeps

    @property
    def seconds(self) -> float:
        """Estimated wall time at `threads` threads."""
        return self.seconds_1 / speedup(self.threads)

    def lines(self) -> list[str]:
        """The dry-run report, one fact a line."""
        run = (f"{self.steps} steps (dt ~ {self.dt:.3g} s)" if self.dt is not None
               else f"{self.steps} steps x {self.substeps} sub-steps")
        walls = f" + {self.n_walls} wall particles" if self.n_walls else ""
        out = [
            f"particles: {self.n}{walls} (model {self.model}), {run}",
            f"neighbours per particle: {self.neighbours:.1f} (lattice spacing "
            f"{self.spacing:.4g}, {'radius' if self.model == 'ddr' else 'kernel support'} "
            f"{self.reach:.4g})",
            f"memory: {human_bytes(self.memory_bytes)} ({self.bytes_per_particle:.0f} bytes per "
            f"particle, model arrays besides output)",
            f"time: {human_seconds(self.seconds)} at {self.threads} thread"
            f"{'s' if self.threads != 1 else ''} ("
            + (f"{human_seconds(self.seconds_1)} at 1; " if self.threads != 1 else "")
            + f"{self.particle_steps:.3g} particle-steps, rate table in sphcli/estimate.py)",
            f"disk: {self.frames} frames x {self.n} particles x {self.values_per_particle} values"
            f" = {human_bytes(self.disk_bytes)} uncompressed, about "
            f"{human_bytes(self.disk_bytes_compressed)} compressed",
        ]
        return out


def speedup(threads: int) -> float:
    return 1.0 + (max(1, threads) - 1) * THREAD_EFFICIENCY


def _count(n: float) -> str:
    return f"{int(n)}" if n < 1e7 else f"{n:.3g}"


def human_bytes(b: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{b:.0f} B"


def human_seconds(s: float) -> str:
    if not math.isfinite(s):
        return "forever"
    if s >= 365.25 * 86400:
        return f"{s / (365.25 * 86400):.3g} years"
    if s >= 2 * 86400:
        return f"{s / 86400:.3g} days"
    if s >= 3600:
        return f"{s / 3600:.3g} h"
    if s >= 60:
        return f"{s / 60:.3g} min"
    return f"{s:.2g} s"


def physical_memory() -> float:
    """Bytes of physical RAM (8 GB when the system does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8e9


# --- particles and lattices -----------------------------------------------------------------

def block_lattices(sc: Scenario) -> list[tuple[int, float, int, int]]:
    """(particle count, lattice spacing, columns, rows) of every fluid block, as the model
    builds them (rows of a block filled from the bottom may end with a partial row)."""
    from sphcli.scenario.loader import block_spacing, lattice_shape

    out = []
    for b in sc.fluid:
        if sc.simulation.model == "wcsph":
            nx, ny = lattice_shape(b.region, sc.simulation.spacing)
            out.append((nx * ny, float(sc.simulation.spacing), nx, ny))
            continue
        x0, y0, x1, y1 = b.region
        s = block_spacing(b, sc)
        if s is None:
            s = float(math.sqrt((x1 - x0) * (y1 - y0) / b.count))
        nx, ny = lattice_shape(b.region, s)
        n = nx * ny if b.count is None else b.count
        nx = max(1, min(nx, n))
        out.append((n, float(s), nx, max(1, math.ceil(n / nx))))
    return out


def lattice_neighbours(spacing: float, reach: float, nx: int | None = None,
                       ny: int | None = None, limit: int = 4_000_000) -> float:
    """Mean number of sites closer than `reach` to a site (itself excluded) of a square
    lattice of `spacing`: infinite, or a block of nx x ny sites (edges have fewer). Beyond
    `limit` offsets the interior area estimate pi reach^2 / spacing^2, capped by the block."""
    m = reach / spacing
    cap = math.inf if nx is None else nx * ny - 1
    if nx is not None and reach > spacing * math.hypot(nx, ny):
        return float(cap)
    k = int(math.floor(m))
    if (2 * k + 1) ** 2 > limit:
        return float(min(math.pi * m * m, cap))
    i = np.arange(-k, k + 1, dtype=np.float64)
    inside = (i[:, None] ** 2 + i[None, :] ** 2) * spacing * spacing < reach * reach
    inside[k, k] = False
    if nx is None:
        return float(np.count_nonzero(inside))
    wx = np.maximum(0, nx - np.abs(i))  # pairs at column offset i
    wy = np.maximum(0, ny - np.abs(i))
    return float(np.sum(inside * wy[:, None] * wx[None, :]) / (nx * ny))


def _wcsph_geometry(sc: Scenario) -> tuple[float, float, float, int]:
    """(h, support, pad, wall layers) of a wcsph scenario."""
    from sphcli.physics.sph_kernels import KERNEL_IDS, SUPPORT_FACTOR
    from sphcli.physics.wcsph import wall_layers

    dx = sc.simulation.spacing
    h = sc.sph.h_factor * dx
    support = SUPPORT_FACTOR[KERNEL_IDS[sc.sph.kernel]] * h
    layers = wall_layers(sc)
    return h, support, (layers + 1) * dx, layers


def wall_count(sc: Scenario) -> int:
    """Wall particles of a wcsph scenario (built when few, else counted by formula)."""
    if sc.simulation.model != "wcsph":
        return 0
    dx = sc.simulation.spacing
    w, h = sc.domain.size
    _, _, _, layers = _wcsph_geometry(sc)
    if (w + h) / dx * layers < 2e6 and not any(
            o.shape == "rectangle" and (o.region[2] - o.region[0]) * (o.region[3] - o.region[1])
            / dx**2 > 4e6 for o in sc.obstacles):
        from sphcli.physics.wcsph import wall_particles

        return int(wall_particles(sc).shape[0])
    sides = set(sc.sph.walls)
    nx, ny = max(1, round(w / dx)), max(1, round(h / dx))
    row = nx + layers * (("left" in sides) + ("right" in sides))
    n = layers * row * (("bottom" in sides) + ("top" in sides))
    n += layers * ny * (("left" in sides) + ("right" in sides))
    return int(n)


# --- memory: a calibration model of the same kind --------------------------------------------

def _calibration_document(sc: Scenario) -> dict:
    """A tiny scenario of the same model, precision and declared terms (91 particles)."""
    doc = sc.model_dump(mode="python", exclude_none=True)
    doc.pop("randomize", None)
    doc["simulation"]["steps"] = 1
    if sc.simulation.model == "wcsph":  # obstacles are wall particles: counted per wall
        doc["obstacles"] = []
        dx = sc.simulation.spacing
        doc["domain"]["size"] = [30 * dx, 30 * dx]
        doc["fluid"] = [{"region": [0.0, 0.0, 7 * dx, 13 * dx], "velocity": [0.0, 0.0]}]
        doc["reference"] = None
        doc.pop("reference")
    else:
        r = sc.ddr.radius
        doc["domain"]["size"] = [10 * r, 10 * r]
        doc["fluid"] = [{"region": [r, r, 9 * r, 9 * r], "count": _CALIBRATION_N,
                         "jitter": 0.0}]
    return doc


def _calibration_key(sc: Scenario) -> tuple:
    sim = sc.simulation
    if sim.model == "wcsph":
        return ("wcsph", sc.sph.kernel, sc.sph.alpha > 0, sim.spacing, sc.sph.h_factor,
                tuple(sc.sph.walls))
    p = sc.ddr
    viscous = p.viscosity_linear > 0 or p.viscosity_quadratic > 0
    near = p.near_stiffness > 0 or bool({"near_density", "near_pressure"} & set(sc.output.fields))
    return ("ddr", sim.precision, viscous, near, p.radius,
            sum(o.shape == "rectangle" for o in sc.obstacles),
            sum(o.shape == "circle" for o in sc.obstacles), len(sc.interactions))


@functools.lru_cache(maxsize=32)
def _count_axis(shape: tuple, count: int) -> int:
    """The size of the axis that holds `count` particles (exactly, or padded by at most
    PAD_LIMIT slots), 0 if none does."""
    if count == 0:
        return 0
    if count in shape:
        return count
    return next((d for d in shape if count < d <= count + PAD_LIMIT), 0)


def _measured_layout(key: tuple, doc_text: str) -> tuple[float, float, float]:
    """(bytes per particle, bytes per wall particle, fixed bytes) of the calibration model,
    attributing each array by its shape; grid arrays are left out (recomputed per scene).
    An array padded past the particle (or wall) count (the lanes scratch: n + LANES
    columns) is per-particle for n of its columns and fixed for the padding."""
    import tomllib

    from sphcli import driver

    doc = tomllib.loads(doc_text)
    model = driver.build_model(Scenario.model_validate(doc))
    n = model.n
    nw = getattr(model, "n_walls", 0)
    per_p = per_w = fixed = 0.0
    for name, v in vars(model).items():
        if not isinstance(v, np.ndarray) or name in GRID_ARRAYS + CHUNK_ARRAYS:
            continue
        p_axis, w_axis = _count_axis(v.shape, n), _count_axis(v.shape, nw)
        if p_axis or w_axis:
            axis, count = (p_axis, n) if p_axis else (w_axis, nw)
            share = v.nbytes / axis  # bytes per slot of the axis
            if p_axis:
                per_p += share
            else:
                per_w += share
            fixed += share * (axis - count)  # the padding slots
        else:
            fixed += v.nbytes
    return per_p, per_w, fixed


def grid_bytes(sc: Scenario, n: int, n_walls: int) -> float:
    from sphcli.physics.grid import grid_shape

    w, h = sc.domain.size
    if sc.simulation.model == "wcsph":
        from sphcli.physics.wcsph import CELLS_PER_PARTICLE, cells_per_support

        _, support, pad, _ = _wcsph_geometry(sc)
        _, ncx, ncy, _ = grid_shape(w + 2 * pad, h + 2 * pad, support, n + n_walls,
                                    cells_per_support(sc.sph.kernel), CELLS_PER_PARTICLE)
        return 2.0 * 8 * (ncx * ncy + 1)
    from sphcli.physics.ddr import CELLS_PER_RADIUS

    _, ncx, ncy, _ = grid_shape(w, h, sc.ddr.radius, n, CELLS_PER_RADIUS)
    return 8.0 * (ncx * ncy + 1)


def chunk_bytes(sc: Scenario, n: int) -> float:
    if sc.simulation.model != "wcsph":
        return 0.0
    from sphcli.physics.wcsph import MAX_CHUNKS

    return 2.0 * 8 * max(1, min(MAX_CHUNKS, n // 256))


def model_memory(sc: Scenario, n: int, n_walls: int) -> float:
    """Bytes of the model arrays of `sc` (measured layout, scaled to n and n_walls)."""
    import tomli_w

    per_p, per_w, fixed = _measured_layout(_calibration_key(sc),
                                           tomli_w.dumps(_calibration_document(sc)))
    return (per_p * n + per_w * n_walls + fixed + grid_bytes(sc, n, n_walls)
            + chunk_bytes(sc, n))


# --- time ---------------------------------------------------------------------------------

def wcsph_dt(sc: Scenario) -> float:
    """The time step the adaptive wcsph scheme takes at the expected speed (or sph.dt)."""
    from sphcli.physics.wcsph import sound_speed

    p = sc.sph
    if p.dt is not None:
        return p.dt
    h, _, _, _ = _wcsph_geometry(sc)
    c0, v_max = sound_speed(sc)
    dt = p.cfl * h / (c0 + v_max)
    g = math.hypot(*p.gravity)
    if g > 0:
        dt = min(dt, p.cfl * math.sqrt(h / g))
    if p.alpha > 0:
        dt = min(dt, h / (p.alpha * c0))
    return dt


def _output_values(sc: Scenario) -> int:
    vectors = {"velocity", "displacement"}
    return 3 + sum(3 if f in vectors else 1 for f in sc.output.fields)


def estimate(sc: Scenario, threads: int | None = None) -> Estimate:
    """The cost of running `sc` (see the module docstring)."""
    from sphcli.physics.ddr import DEFAULT_STEPS

    blocks = block_lattices(sc)
    n = sum(b[0] for b in blocks)
    model = sc.simulation.model
    n_walls = wall_count(sc)
    if model == "wcsph":
        _, reach, _, _ = _wcsph_geometry(sc)
    else:
        reach = sc.ddr.radius
    spacing = blocks[0][1]
    if n and model == "wcsph":  # wall particles continue the lattice at walled sides
        nbr = sum(c * lattice_neighbours(s, reach) for c, s, _, _ in blocks) / n
    elif n:
        nbr = sum(c * lattice_neighbours(s, reach, nx, ny) for c, s, nx, ny in blocks) / n
    else:
        nbr = 0.0
    nbr = float(min(nbr, max(0, n - 1)))
    rates = RATE_TABLE[model]
    per_step = rates["t0"] + rates["t1"] * nbr
    dt = None
    substeps = 1
    if model == "wcsph":
        per_step *= KERNEL_FACTOR.get(sc.sph.kernel, 1.0)
        dt = wcsph_dt(sc)
        steps = math.inf
        if sc.simulation.t_end is not None:
            steps = math.ceil(sc.simulation.t_end / dt)
        if sc.simulation.steps is not None:
            steps = min(steps, sc.simulation.steps)
        steps = int(steps)
        if sc.output.interval is not None and sc.simulation.t_end is not None:
            frames = int(math.floor(sc.simulation.t_end / sc.output.interval + 1e-9)) + 2
        else:
            frames = steps // sc.simulation.output_every + 2
        frames = min(frames, steps + 1)
    else:
        substeps = sc.simulation.substeps
        steps = DEFAULT_STEPS if sc.simulation.steps is None else sc.simulation.steps
        every = sc.simulation.output_every
        frames = steps // every + 1 + (1 if steps % every else 0)
        if sc.ddr.viscosity_linear > 0 or sc.ddr.viscosity_quadratic > 0:
            per_step *= DDR_VISCOSITY_FACTOR
    seconds_1 = float(n) * steps * substeps * per_step
    values = _output_values(sc)
    item = np.dtype(sc.output.precision).itemsize
    disk = float(frames) * n * values * item + n_walls * 3 * item
    comp = disk * COMPRESSION_RATIO[sc.output.compression]
    if threads is None:
        from sphcli.sweep.execute import available_cores

        threads = available_cores()
    return Estimate(model=model, n=n, n_walls=n_walls, neighbours=nbr, spacing=spacing,
                    reach=reach, memory_bytes=model_memory(sc, n, n_walls), steps=steps,
                    substeps=substeps, seconds_1=seconds_1, threads=threads, frames=frames,
                    values_per_particle=values, disk_bytes=disk, disk_bytes_compressed=comp,
                    dt=dt)


# --- the guard ----------------------------------------------------------------------------

class CostError(InputError):
    """A scenario refused by the cost guard (exit 2)."""


def guard_problem(est: Estimate, ram: float | None = None) -> str | None:
    """Why `est` is refused (one line), or None."""
    ram = physical_memory() if ram is None else ram
    over = []
    if est.memory_bytes > MEMORY_FRACTION * ram:
        over.append(f"memory {human_bytes(est.memory_bytes)} > {MEMORY_FRACTION:.0%} of "
                    f"{human_bytes(ram)} RAM")
    if est.seconds > TIME_LIMIT_S:
        over.append(f"time {human_seconds(est.seconds)} > {human_seconds(TIME_LIMIT_S)} at "
                    f"{est.threads} thread{'s' if est.threads != 1 else ''}")
    if not over:
        return None
    return (f"estimated cost too high ({est.n} particles x {est.neighbours:.3g} neighbours x "
            f"{_count(est.steps)} steps x {est.substeps} sub-steps: {', '.join(over)}); "
            f"pass --no-guard to run it anyway")


def check_cost(sc: Scenario, source: str, threads: int | None = None) -> Estimate:
    """Raise CostError (one line naming the source) when `sc` is refused; else its estimate."""
    est = estimate(sc, threads)
    problem = guard_problem(est)
    if problem:
        raise CostError(f"{source}: {problem}")
    return est
