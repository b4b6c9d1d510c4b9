"""The driver: builds a model from a scenario, advances it, and hands frames to observers.

It does no I/O itself; writers, renderers and progress bars are observers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numba

from sphcli.core import Divergence, Frame
from sphcli.models import Model, build_model, spec_of
from sphcli.scenario.schema import Scenario

# Work per compiled call between progress/interrupt checks (particle-sub-steps):
# about 0.1 s at 2e6 particle-steps/s, and never more than one output interval.
CHUNK_WORK = 200_000


class Observer(Protocol):
    def on_frame(self, frame: Frame) -> None: ...
    def on_progress(self, step: int, total: int) -> None: ...


@dataclass
class RunResult:
    status: str  # "completed" | "diverged" | "interrupted"
    steps_done: int
    frames: int
    wall_time: float
    n_particles: int
    substeps: int
    divergence: Divergence | None = None
    extra: dict = field(default_factory=dict)

    @property
    def particle_steps_per_s(self) -> float:
        """Particle-sub-steps per second of stepping wall time."""
        t = self.extra.get("step_time", self.wall_time)
        steps = self.steps_done - self.extra.get("start_step", 0)
        return self.n_particles * steps * self.substeps / t if t > 0 else 0.0

    def summary(self) -> dict:
        d = {"status": self.status, "steps_done": self.steps_done, "frames": self.frames,
             "wall_time_s": round(self.wall_time, 4), "n_particles": self.n_particles,
             "particle_steps_per_s": round(self.particle_steps_per_s, 1)}
        if self.divergence is not None:
            d["divergence"] = self.divergence.message
        return d


def set_threads(threads: int | None) -> int:
    """Set numba's thread count (default: all cores); returns it. Results do not depend on
    it. Each sub-step launches four parallel loops, so on a machine whose cores are busy
    with other work, a small scene runs faster with --threads 1 (measured: a 500-particle
    run 20x slower with 2 threads while two other processes competed for the 2 cores)."""
    if threads is None:
        threads = numba.config.NUMBA_NUM_THREADS
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    return numba.get_num_threads()


__all__ = ["Observer", "RunResult", "build_model", "observable_names", "run", "set_threads"]


def observable_names(sc: Scenario) -> list[str]:
    return list(spec_of(sc).observables(sc))


def run(sc: Scenario, observers: list = (), should_stop: Callable[[], bool] = lambda: False,
        model: Model | None = None, frames_done: int | None = None,
        on_step: Callable[[object, int], None] | None = None) -> RunResult:
    """Run a scenario to its end (or divergence, or until `should_stop()` is true).

    Frame 0 is the initial state; then a frame whenever the model says one is due (ddr:
    every `output_every` steps; wcsph: every `output.interval` seconds), and the last step
    is always written.

    Continuing a restored model (resume): `frames_done` = frames already written up to
    and including `model.step`; no initial frame is emitted. `on_step(model, frames)` is
    called after every chunk of steps (after its frame, if one was due) while the run goes
    on: where checkpoints are taken (never after a divergence).
    """
    t0 = time.perf_counter()
    model = model if model is not None else build_model(sc)
    fields = list(sc.output.fields)
    frames = 0
    last: dict[str, float] = {}
    peak: dict[str, float] = {}
    start_step = model.step

    def emit():
        nonlocal frames
        fr = model.frame(fields)
        for ob in observers:
            ob.on_frame(fr)
        frames += 1
        last.update(fr.observables)
        for k, v in fr.observables.items():
            peak[k] = max(peak.get(k, v), v)

    if frames_done is None:
        emit()
    else:
        frames = frames_done
    chunk_cap = max(1, CHUNK_WORK // max(1, model.n * model.substeps))
    step_time = 0.0
    status, divergence = "completed", None
    while not model.done():
        if should_stop():
            status = "interrupted"
            break
        n = min(model.steps_to_next_frame(), chunk_cap)
        ts = time.perf_counter()
        divergence = model.advance(n)
        step_time += time.perf_counter() - ts
        value, total, _ = model.progress()
        for ob in observers:
            ob.on_progress(value, total)
        if divergence is not None:
            status = "diverged"
            break
        if model.frame_due():
            emit()
        if on_step is not None:
            on_step(model, frames)
    return RunResult(status, model.step, frames, time.perf_counter() - t0, model.n,
                     model.substeps, divergence,
                     {"step_time": step_time, "start_step": start_step,
                      "observables_last": last, "observables_max": peak})
