"""What a run will cost, before it runs: particles, neighbours, memory, time and disk
(`sphcli run --dry-run`), and the cost guard that refuses absurd scenarios.

Nothing here steps a simulation of the scenario itself:

- particles: the lattice count of every fluid block and the wall particles (what the
  model will build);
- neighbours per particle: lattice sites within the interaction radius (ddr) or the kernel
  support (wcsph) of a site of the block's lattice, capped by N - 1: the count at the start,
  before the liquid compresses or spreads;
- memory: the model's arrays (numpy, besides output), measured as `sphcli bench` measures
  them (`bench.model_bytes`) on a small calibration model of the same model, precision and
  declared terms: each array is attributed per particle, per wall particle, per grid cell
  or fixed by its shape, and scaled to the scenario (the grid from `grid_shape` of the
  scenario's box); and the peak resident memory of the whole run: the model arrays plus
  what a run holds besides them (the interpreter with numpy, numba and its compiled
  kernels, h5py: RSS_BASELINE; a frame's float64 copies and the writer's output-precision,
  shuffled and compressed copies of it; wall particles while they are built), measured as
  the peak RSS of real runs (docs/cost.md);
- time: particle-steps x the cost of one particle-step, t0 + t1 x neighbours, plus the
  work of a step besides the fluid (wall particles, grid cells), from the rate table of
  the model's spec (measured on this project's machine, 1 thread), divided by the thread
  speed-up, plus the frames' writing (FRAME_S, FRAME_VALUE_S); wcsph steps = t_end / dt
  with the CFL, force and viscous limits at the expected speed, and at least one step per
  output interval (the step is shortened to land on it);
- disk: frames x (position + fields) x N x bytes of output.precision, uncompressed (an upper
  bound), the compressed size with the ratio measured on the 1e5 pool, and the two
  checkpoint slots (the model state, uncompressed; written on a stop or with
  --checkpoint-every).

The guard refuses (exit 2, one line) a scenario whose estimated peak memory exceeds
`MEMORY_FRACTION` of the physical memory, whose estimated time exceeds `TIME_LIMIT_S` at
the threads it would use, or whose output (`Estimate.disk_needed`: the compressed estimate
with a margin, the checkpoints) exceeds the free space of the file system it writes to;
`--no-guard` runs it anyway. `resume` is guarded on the rest of its run
(`resume_estimate`), a sweep also as a whole (`sweep_problem`). docs/cost.md has the
measurements behind every constant.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import shutil
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from sphcli.errors import InputError
from sphcli.models import build_model, scenario_type, spec_of
from sphcli.models.base import Lattice
from sphcli.scenario.reading import parse_toml_text
from sphcli.scenario.schema import Scenario

# --- the guard's limits ---------------------------------------------------------------------
MEMORY_FRACTION = 0.8       # of physical RAM: the run's estimated peak resident memory
TIME_LIMIT_S = 24 * 3600.0  # estimated wall time at the threads the run uses (a sweep: all
                            # its members at its jobs)
# Disk: min(DISK_MARGIN x compressed, DISK_CAP x uncompressed) + checkpoints + DISK_FIXED
# must fit the free space of the output's file system. The compression ratio is one scene's;
# measured files of 13 scenes were 1.00-1.41 x the compressed estimate (small frames and
# float64 compress worse) and 0.61-1.04 x the uncompressed one (docs/cost.md)
DISK_MARGIN = 1.5
DISK_CAP = 1.1
DISK_FIXED = 1e6            # HDF5 metadata, observables, the stored scenario

# --- what a run holds besides the model arrays (peak RSS of real runs, docs/cost.md) -------
RSS_BASELINE = 215e6        # the interpreter, numpy, numba and the compiled kernels, h5py,
                            # pydantic, click (measured 207-212 MB with 100-800 particles)
FRAME_FIXED = 64            # bytes per particle in a frame besides its float64 values
                            # (the id-order gather index, the model's temporaries)
WRITER_COPIES = 1.7         # x the output bytes of a particle: the output-precision copy,
                            # its shuffled copy and the compressed payload
WALL_TRANSIENT = 48         # bytes per wall particle while they are built and written
MAX_COUNT = 2**62           # a step or frame count beyond anything that can be run

# --- writing a frame (model.frame, the H5MD writer, its flush), s: FRAME_S + FRAME_VALUE_S x
# particles x values. Extra frames of the thesis scene (500 particles, every step: 3.3 ms
# each), the 1e5 pool (every step: 23 ms) and the dam break at dx 0.04 (2,500 frames: 3.4 ms)
FRAME_S = 3.2e-3
FRAME_VALUE_S = 3.3e-8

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
    peak_bytes: float            # the run's peak resident memory (model arrays and the rest)
    steps: int
    substeps: int
    seconds_1: float             # estimated stepping time at 1 thread
    threads: int
    frames: int
    values_per_particle: int     # per frame: position (3) + fields
    disk_bytes: float            # uncompressed upper bound
    disk_bytes_compressed: float
    dt: float | None = None      # an adaptive model's estimated time step
    reach_name: str = "radius"   # what `reach` is, for the report
    checkpoint_bytes: float = 0.0  # the file's two checkpoint slots (uncompressed)
    step_seconds: float = 0.0    # of a sub-step besides the fluid's, at 1 thread
    output_seconds: float = 0.0  # writing the frames (any thread count)
    start_step: int = 0          # a resumed run's first step (remaining(): the rest)

    @property
    def bytes_per_particle(self) -> float:
        """Model arrays per particle built (fluid and wall particles)."""
        return self.memory_bytes / max(1, self.n + self.n_walls)

    @property
    def particle_steps(self) -> float:
        return float(self.n) * self.steps * self.substeps

    @property
    def seconds(self) -> float:
        """Estimated wall time at `threads` threads: stepping and writing the frames."""
        return self.seconds_1 / speedup(self.threads) + self.output_seconds

    @property
    def disk_needed(self) -> float:
        """What the guard asks of the output's file system (see DISK_MARGIN)."""
        frames = min(DISK_MARGIN * self.disk_bytes_compressed, DISK_CAP * self.disk_bytes)
        return frames + self.checkpoint_bytes + DISK_FIXED

    def remaining(self, fraction: float, start_step: int) -> "Estimate":
        """The part of the run after `start_step` (a resume): `fraction` of its steps,
        frames, time and output; the memory is the whole run's."""
        f = min(1.0, max(0.0, fraction))
        return dataclasses.replace(
            self, steps=min(MAX_COUNT, math.ceil(self.steps * f)),
            frames=min(MAX_COUNT, math.ceil(self.frames * f)), seconds_1=self.seconds_1 * f,
            output_seconds=self.output_seconds * f,
            disk_bytes=self.disk_bytes * f, disk_bytes_compressed=self.disk_bytes_compressed * f,
            start_step=int(start_step))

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
            f"particle, model arrays besides output); peak about "
            f"{human_bytes(self.peak_bytes)} resident (with the interpreter and libraries, "
            f"frame and writer copies)",
            f"time: {human_seconds(self.seconds)} at {self.threads} thread"
            f"{'s' if self.threads != 1 else ''} ("
            + (f"{human_seconds(self.seconds_1 + self.output_seconds)} at 1; "
               if self.threads != 1 else "")
            + f"{self.particle_steps:.3g} particle-steps"
            + (" and the wall particles' and grid's work" if self.step_seconds else "")
            + f", rate table in the model's spec; {human_seconds(self.output_seconds)} of it "
              f"writing {_count(self.frames)} frames)",
            f"disk: {_count(self.frames)} frames x {self.n} particles x "
            f"{self.values_per_particle} values"
            + (f" + {self.n_walls} wall positions" if self.n_walls else "")
            + f" = {human_bytes(self.disk_bytes)} uncompressed, "
            f"about {human_bytes(self.disk_bytes_compressed)} compressed"
            + (f", and up to {human_bytes(self.checkpoint_bytes)} of checkpoints"
               if self.checkpoint_bytes else ""),
        ]
        if self.start_step:
            out.insert(0, f"the rest of the run, from step {self.start_step}:")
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


def _layout(arrays, n: int, nw: int, skip=()) -> tuple[float, float, float]:
    """(bytes per particle, bytes per wall particle, fixed bytes) of named arrays,
    attributing each by its shape. An array padded past the particle (or wall) count (the
    lanes scratch: n + LANES columns) is per-particle for n of its columns and fixed for
    the padding."""
    per_p = per_w = fixed = 0.0
    for name, v in arrays:
        if not isinstance(v, np.ndarray) or name in skip:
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


@functools.lru_cache(maxsize=32)
def _measured_layout(key: tuple, doc_text: str) -> tuple[tuple, tuple]:
    """The calibration model's array layout (per particle, per wall particle, fixed; grid
    arrays left out, recomputed per scene) and its checkpoint state's layout."""
    doc = tomllib.loads(doc_text)
    model = build_model(scenario_type().model_validate(doc))
    n = model.n
    nw = sum(len(v) for v in model.static_groups().values())
    arrays = _layout(vars(model).items(), n, nw, GRID_ARRAYS)
    state = model.checkpoint_state().items() if model.can_checkpoint else ()
    return arrays, _layout(state, n, nw)


def _calibration(sc: Scenario, facts) -> tuple[tuple, tuple]:
    return _measured_layout(facts.calibration_key, tomli_w.dumps(facts.calibration))


def model_memory(sc: Scenario, n: int, n_walls: int) -> float:
    """Bytes of the model arrays of `sc` (measured layout, scaled to n and n_walls)."""
    facts = spec_of(sc).cost(sc, n, n_walls)
    (per_p, per_w, fixed), _ = _calibration(sc, facts)
    return per_p * n + per_w * n_walls + fixed + facts.grid_bytes + facts.extra_bytes


def checkpoint_bytes(sc: Scenario, n: int, n_walls: int) -> float:
    """Bytes of the file's two checkpoint slots (each the model state, uncompressed)."""
    facts = spec_of(sc).cost(sc, n, n_walls)
    _, (per_p, per_w, fixed) = _calibration(sc, facts)
    return 2.0 * (per_p * n + per_w * n_walls + fixed)


def peak_memory(sc: Scenario, n: int, n_walls: int, model_bytes: float,
                frame_bytes: float = 0.0) -> float:
    """The run's peak resident memory: the model arrays, RSS_BASELINE, a frame's float64
    copies with their fixed share and the writer's copies of the frame, and the wall
    particles while they are built (the constants' measurements: docs/cost.md); frame_bytes
    per particle: what the model's frame holds besides (CostFacts.frame_bytes)."""
    vectors = {"velocity", "displacement"}
    frame_values = 2 + sum(2 if f in vectors else 1 for f in sc.output.fields)
    out_bytes = _output_values(sc) * np.dtype(sc.output.precision).itemsize
    per_particle = FRAME_FIXED + 8 * frame_values + WRITER_COPIES * out_bytes + frame_bytes
    return RSS_BASELINE + model_bytes + n * per_particle + n_walls * WALL_TRANSIENT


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
    sub_steps = float(facts.steps) * facts.substeps
    seconds_1 = sub_steps * (float(n) * per_step + facts.step_seconds)
    values = _output_values(sc)
    item = np.dtype(sc.output.precision).itemsize
    walls = n_walls * 3 * item  # written once, uncompressed
    disk = float(facts.frames) * n * values * item + walls
    comp = (disk - walls) * COMPRESSION_RATIO[sc.output.compression] + walls
    if threads is None:
        threads = available_cores()
    memory = model_memory(sc, n, n_walls)
    return Estimate(model=sc.simulation.model, n=n, n_walls=n_walls, neighbours=nbr,
                    spacing=blocks[0].spacing, reach=reach, memory_bytes=memory,
                    peak_bytes=peak_memory(sc, n, n_walls, memory, facts.frame_bytes), steps=facts.steps,
                    substeps=facts.substeps, seconds_1=seconds_1, threads=threads,
                    frames=facts.frames, values_per_particle=values, disk_bytes=disk,
                    disk_bytes_compressed=comp, dt=facts.dt, reach_name=facts.reach_name,
                    checkpoint_bytes=checkpoint_bytes(sc, n, n_walls),
                    step_seconds=facts.step_seconds,
                    output_seconds=float(facts.frames) * (FRAME_S + FRAME_VALUE_S * n * values))


# --- the guard ----------------------------------------------------------------------------

class CostError(InputError):
    """A scenario refused by the cost guard (exit 2)."""


def free_space(path: str | Path) -> tuple[float, Path] | None:
    """(free bytes, folder measured) of the file system that `path` (a file or folder to
    be written, maybe not there yet) would be written on: its nearest existing ancestor's;
    None when that cannot be found out (the write itself then reports)."""
    p = Path(os.path.abspath(path))
    for q in (p, *p.parents):
        try:
            if q.exists():
                return float(shutil.disk_usage(q).free), q
        except OSError:
            return None
    return None


def _threads(n: int) -> str:
    return f"{n} thread{'s' if n != 1 else ''}"


def _disk_over(need: float, free: tuple[float, Path] | None) -> str | None:
    if free is None or need <= free[0]:
        return None
    return (f"disk {human_bytes(need)} (output with margin, checkpoints) > "
            f"{human_bytes(free[0])} free at {free[1]}")


def guard_problem(est: Estimate, ram: float | None = None,
                  free: tuple[float, Path] | None = None) -> str | None:
    """Why `est` is refused (one line), or None. `free`: the output file system's free
    space (`free_space`); None: disk not checked."""
    ram = physical_memory() if ram is None else ram
    over = []
    if est.peak_bytes > MEMORY_FRACTION * ram:
        over.append(f"peak memory {human_bytes(est.peak_bytes)} > {MEMORY_FRACTION:.0%} of "
                    f"{human_bytes(ram)} RAM")
    if est.seconds > TIME_LIMIT_S:
        over.append(f"time {human_seconds(est.seconds)} > {human_seconds(TIME_LIMIT_S)} at "
                    f"{_threads(est.threads)}")
    disk = _disk_over(est.disk_needed, free)
    if disk:
        over.append(disk)
    if not over:
        return None
    walls = f" + {_count(est.n_walls)} wall particles" if est.n_walls else ""
    return (f"estimated cost too high ({est.n} particles{walls} x {est.neighbours:.3g} "
            f"neighbours x {_count(est.steps)} steps x {est.substeps} sub-steps: "
            f"{', '.join(over)}); pass --no-guard to run it anyway")


def check_cost(sc: Scenario, source: str, threads: int | None = None,
               out: str | Path | None = None) -> Estimate:
    """Raise CostError (one line naming the source) when `sc` is refused; else its estimate.
    `out`: the file it will write (its file system's free space is checked)."""
    est = estimate(sc, threads)
    problem = guard_problem(est, free=free_space(out) if out is not None else None)
    if problem:
        raise CostError(f"{source}: {problem}")
    return est


# --- resume and sweeps ----------------------------------------------------------------------

def resume_estimate(path: str | Path, threads: int | None = None) -> Estimate | None:
    """The rest of the run `sphcli resume PATH` would do: from the file's newest usable
    checkpoint (as the runner picks it; from step 0 without one) to the stored scenario's
    end. None when there is nothing to estimate: a complete or diverged run, or a file
    resume cannot continue (resume itself then says why)."""
    from sphcli.io.reader import Trajectory
    from sphcli.models import validate_document

    try:
        with Trajectory(path) as tr:
            if tr.status in ("completed", "diverged"):
                return None
            toml_text = tr.scenario_toml
            steps = tr.steps()
            usable = [c for c in tr.checkpoints()
                      if c.frames == 0 or int(steps[c.frames - 1]) <= c.step]
        sc = validate_document(parse_toml_text(toml_text, str(path)), str(path)).scenario
    except (InputError, tomllib.TOMLDecodeError, ValueError, TypeError, KeyError, IndexError,
            OSError):
        return None
    est = estimate(sc, threads)
    if not usable:
        return est
    start, t = usable[0].step, usable[0].time
    t_end = getattr(sc.simulation, "t_end", None)
    cap = getattr(sc.simulation, "steps", None)
    fractions = []
    if t_end:  # simulated time left (adaptive steps: their count is the estimate's)
        fractions.append((t_end - t) / t_end)
    if cap is not None or not t_end:  # steps left of the estimate's steps
        fractions.append((est.steps - start) / est.steps if est.steps else 0.0)
    return est.remaining(min(fractions), start)


def check_resume(path: str | Path, threads: int | None = None) -> Estimate | None:
    """The guard before `sphcli resume`: CostError (one line) when the rest of the run is
    refused (peak memory, time, disk at the file's file system)."""
    est = resume_estimate(path, threads)
    if est is None:
        return None
    problem = guard_problem(est, free=free_space(path))
    if problem:
        raise CostError(f"{path}: resuming at step {est.start_step}: {problem}")
    return est


def sweep_problem(costs: list[tuple[Estimate, int]], jobs: int, out: str | Path | None,
                  held: float = 0.0) -> str | None:
    """Why a sweep is refused as a whole (one line), or None. `costs`: (estimate, members
    it stands for) - every member once, or the first member of each series standing for
    the series (`sweep.expand.sample_members`). Refused: the total time at `jobs` members
    at once over TIME_LIMIT_S (jobs 0: not checked), or the output over the free space at
    `out` plus `held` (bytes of member files already there, reused or replaced)."""
    if not costs:
        return None
    n = sum(k for _, k in costs)
    over = []
    if jobs:
        seconds = sum(e.seconds * k for e, k in costs) / jobs
        if seconds > TIME_LIMIT_S:
            over.append(f"time {human_seconds(seconds)} > {human_seconds(TIME_LIMIT_S)} at "
                        f"{jobs} member{'s' if jobs != 1 else ''} at once")
    free = free_space(out) if out is not None else None
    if free is not None:
        free = (free[0] + held, free[1])
    disk = _disk_over(sum(e.disk_needed * k for e, k in costs), free)
    if disk:
        over.append(disk)
    if not over:
        return None
    return (f"estimated cost of the sweep too high ({n} members: {', '.join(over)}); "
            f"pass --no-guard to run it anyway")
