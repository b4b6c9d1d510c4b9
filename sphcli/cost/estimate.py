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
import tomllib
from dataclasses import dataclass

import numpy as np
import tomli_w

from sphcli.errors import InputError
from sphcli.models import build_model, scenario_type, spec_of
from sphcli.models.base import Lattice
from sphcli.scenario.schema import Scenario

# --- the guard's limits ---------------------------------------------------------------------
MEMORY_FRACTION = 0.8       # of physical RAM (model arrays alone)
TIME_LIMIT_S = 24 * 3600.0  # estimated wall time at the threads the run uses

# --- rates: each model's spec holds its rate table (ModelSpec.cost: t0, t1, factor) ------
THREAD_EFFICIENCY = 0.9     # 2 threads measured 1.74-1.85x at 1e5 (bench_ddr, bench_wcsph; 2026-12-13)
# Compressed / uncompressed size of the 1e5 pool's trajectory (docs/benchmarks.md):
# gzip level 1 7.0 MB, lzf 9.1 MB, none 12.1 MB.
COMPRESSION_RATIO = {"gzip": 0.58, "lzf": 0.75, "none": 1.0}

GRID_ARRAYS = ("cell_start", "wall_start", "chunk_out")  # sized by the scene (CostFacts)
PAD_LIMIT = 64  # an axis of n < size <= n + PAD_LIMIT is a padded particle axis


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
    dt: float | None = None      # an adaptive model's estimated time step
    reach_name: str = "radius"   # what `reach` is, for the report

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
            f"{self.spacing:.4g}, {self.reach_name} "
            f"{self.reach:.4g})",
            f"memory: {human_bytes(self.memory_bytes)} ({self.bytes_per_particle:.0f} bytes per "
            f"particle, model arrays besides output)",
            f"time: {human_seconds(self.seconds)} at {self.threads} thread"
            f"{'s' if self.threads != 1 else ''} ("
            + (f"{human_seconds(self.seconds_1)} at 1; " if self.threads != 1 else "")
            + f"{self.particle_steps:.3g} particle-steps, rate table in the model's spec)",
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


def available_cores() -> int:
    """Cores this process may run on (the CPU affinity mask: a Slurm allocation, taskset),
    else os.cpu_count()."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def physical_memory() -> float:
    """Bytes of physical RAM (8 GB when the system does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8e9


# --- particles and lattices -----------------------------------------------------------------

def block_lattices(sc: Scenario) -> list[Lattice]:
    """Every fluid block as the model builds it (count, spacing, columns, rows)."""
    return spec_of(sc).lattices(sc)


def wall_count(sc: Scenario) -> int:
    return spec_of(sc).wall_count(sc)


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


# --- memory: a calibration model of the same kind --------------------------------------------

@functools.lru_cache(maxsize=32)
def _count_axis(shape: tuple, count: int) -> int:
    """The size of the axis that holds `count` particles (exactly, or padded by at most
    PAD_LIMIT slots), 0 if none does."""
    if count == 0:
        return 0
    if count in shape:
        return count
    return next((d for d in shape if count < d <= count + PAD_LIMIT), 0)


@functools.lru_cache(maxsize=32)
def _measured_layout(key: tuple, doc_text: str) -> tuple[float, float, float]:
    """(bytes per particle, bytes per wall particle, fixed bytes) of the calibration model,
    attributing each array by its shape; grid arrays are left out (recomputed per scene).
    An array padded past the particle (or wall) count (the lanes scratch: n + LANES
    columns) is per-particle for n of its columns and fixed for the padding."""
    doc = tomllib.loads(doc_text)
    model = build_model(scenario_type().model_validate(doc))
    n = model.n
    nw = sum(len(v) for v in model.static_groups().values())
    per_p = per_w = fixed = 0.0
    for name, v in vars(model).items():
        if not isinstance(v, np.ndarray) or name in GRID_ARRAYS:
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


def model_memory(sc: Scenario, n: int, n_walls: int) -> float:
    """Bytes of the model arrays of `sc` (measured layout, scaled to n and n_walls)."""
    facts = spec_of(sc).cost(sc, n, n_walls)
    per_p, per_w, fixed = _measured_layout(facts.calibration_key,
                                           tomli_w.dumps(facts.calibration))
    return per_p * n + per_w * n_walls + fixed + facts.grid_bytes + facts.extra_bytes


# --- time ---------------------------------------------------------------------------------

def _output_values(sc: Scenario) -> int:
    vectors = {"velocity", "displacement"}
    return 3 + sum(3 if f in vectors else 1 for f in sc.output.fields)


def estimate(sc: Scenario, threads: int | None = None) -> Estimate:
    """The cost of running `sc` (see the module docstring)."""
    spec = spec_of(sc)
    blocks = spec.lattices(sc)
    n = sum(b.count for b in blocks)
    n_walls = spec.wall_count(sc)
    reach = spec.reach(sc)
    facts = spec.cost(sc, n, n_walls)
    if n and facts.open_lattice:  # wall particles continue the lattice at walled sides
        nbr = sum(b.count * lattice_neighbours(b.spacing, reach) for b in blocks) / n
    elif n:
        nbr = sum(b.count * lattice_neighbours(b.spacing, reach, b.columns, b.rows)
                  for b in blocks) / n
    else:
        nbr = 0.0
    nbr = float(min(nbr, max(0, n - 1)))
    per_step = (facts.t0 + facts.t1 * nbr) * facts.factor
    seconds_1 = float(n) * facts.steps * facts.substeps * per_step
    values = _output_values(sc)
    item = np.dtype(sc.output.precision).itemsize
    disk = float(facts.frames) * n * values * item + n_walls * 3 * item
    comp = disk * COMPRESSION_RATIO[sc.output.compression]
    if threads is None:
        threads = available_cores()
    return Estimate(model=sc.simulation.model, n=n, n_walls=n_walls, neighbours=nbr,
                    spacing=blocks[0].spacing, reach=reach,
                    memory_bytes=model_memory(sc, n, n_walls), steps=facts.steps,
                    substeps=facts.substeps, seconds_1=seconds_1, threads=threads,
                    frames=facts.frames, values_per_particle=values, disk_bytes=disk,
                    disk_bytes_compressed=comp, dt=facts.dt, reach_name=facts.reach_name)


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
