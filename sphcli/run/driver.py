"""The driver: builds a model from a scenario, advances it, and hands frames to observers.

It does no I/O itself; writers, renderers and progress bars are observers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numba
import numpy as np

from sphcli.core import Divergence, Frame
from sphcli.models import Model, spec_of
from sphcli.models import build_model as _build_model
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
        track = self.extra.get("conserved")
        if track is not None and track.reference is not None:
            d["conserved"] = track.summary()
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


__all__ = ["Observer", "RunResult", "build_model", "conserved_lines", "frame_divergence",
           "heating_message", "observable_names", "run", "set_threads"]


def build_model(sc: Scenario) -> Model:
    """The scenario's model. numpy's floating-point warnings are captured: validation
    bounded what set-up computes, so stderr holds only sphcli's lines."""
    with np.errstate(all="ignore"):
        return _build_model(sc)


def observable_names(sc: Scenario) -> list[str]:
    return list(spec_of(sc).observables(sc))


FLOAT_MAX = {"float32": float(np.finfo(np.float32).max), "float64": float(np.finfo(np.float64).max)}


def knob_advice(sc: Scenario) -> str:
    """What to change when a run blows up: the model's accuracy knobs (its spec's `knobs`:
    raise a "max" knob, lower a "min" one)."""
    knobs = spec_of(sc).knobs
    lower = [k for k, v in knobs.items() if v.best == "min"]
    raise_ = [k for k, v in knobs.items() if v.best == "max"]
    other = [k for k, v in knobs.items() if v.best not in ("min", "max")]
    parts = []
    if lower:
        parts.append("lower " + " or ".join(lower))
    if raise_:
        parts.append("raise " + " or ".join(raise_))
    if other:
        parts.append("change " + " or ".join(other))
    return ", or ".join(parts) or "check the scenario's parameters"


def frame_divergence(sc: Scenario, frame: Frame, start: bool = False) -> Divergence | None:
    """A Divergence when the frame holds a value that is not finite, or that its file
    could not hold (positions and fields are stored in output.precision), or an infinite
    observable; None when it can be written. Particles are in id order. `start`: the
    run's first frame (nothing stepped yet: the advice is the scenario's values, not an
    accuracy knob)."""
    storage = sc.output.precision
    knobs = ("nothing was stepped yet: check the scenario's extreme values" if start
             else knob_advice(sc))
    limit = FLOAT_MAX.get(storage, FLOAT_MAX["float64"])
    with np.errstate(all="ignore"):
        for name, values in (("position", frame.position), *frame.fields.items()):
            a = np.asarray(values, dtype=np.float64)
            if a.size == 0 or np.abs(a).max() <= limit:  # NaN compares False
                continue
            mag = np.abs(a).reshape(a.shape[0], -1).max(axis=1)
            bad = ~(mag <= limit)  # NaN compares False
            if not bad.any():
                continue
            ids = np.nonzero(bad)[0]
            value = float(mag[ids[0]])
            if np.isfinite(mag[ids]).all():
                what = (f"{name} of particle {int(ids[0])} is {value:.3g}, beyond "
                        f"output.precision = \"{storage}\" ({limit:.3g})")
                advice = f"{knobs}; or set output.precision = \"float64\""
                criterion = f"{name} beyond output.precision"
            else:
                first = int(ids[~np.isfinite(mag[ids])][0])
                what = f"non-finite {name} of particle {first}"
                advice = knobs
                criterion = f"non-finite {name}"
                value = float(mag[first])
            return Divergence(frame.step, criterion, value, limit, ids[:1000].tolist(),
                              f"diverged at step {frame.step}: {what} - {advice}")
        for name, v in frame.observables.items():
            if np.isinf(v):
                return Divergence(frame.step, f"non-finite {name}", float(v),
                                  FLOAT_MAX["float64"], [],
                                  f"diverged at step {frame.step}: the observable {name} is "
                                  f"{v} - {knobs}")
    return None


def _pct(g: float) -> str:
    return f"{100 * g:+.3g} %"


def heating_message(sc: Scenario, track, stopped: bool) -> str:
    """The one line of a heating run (the model's Conserved criterion, see models/base.py)."""
    c = track.conserved
    what = (f"{c.meaning} grew {_pct(track.heating_growth)} above its value at step "
            f"{track.reference_step} (> {c.limit_key} = {c.limit:g})")
    if stopped:
        return (f"heating at step {track.heating_step}: {what} - {knob_advice(sc)}; "
                f"{c.action_key} = \"warn\" lets it run on")
    return (f"warning: heating from step {track.heating_step}: {what}; at the end "
            f"{_pct(track.last)} (max {_pct(track.max_growth)}) - {knob_advice(sc)}; "
            f"{c.action_key} = \"stop\" stops such a run")


def conserved_lines(result: RunResult) -> list[str]:
    """The end-of-run line on the conserved observable's drift (empty when the model
    declares none or no frame was measured)."""
    track = result.extra.get("conserved")
    if track is None or track.reference is None:
        return []
    c = track.conserved
    return [f"{c.observable} drift (relative to step {track.reference_step}, "
            f"{c.observable} = {track.reference:.6g}): {_pct(track.last)} at the last frame, "
            f"max |drift| {100 * track.max_abs:.3g} %"]


def run(sc: Scenario, observers: list = (), should_stop: Callable[[], bool] = lambda: False,
        model: Model | None = None, frames_done: int | None = None,
        on_step: Callable[[object, int], None] | None = None,
        history: list[tuple[int, dict]] = ()) -> RunResult:
    """Run a scenario to its end (or divergence, or until `should_stop()` is true).

    Frame 0 is the initial state; then a frame whenever the model says one is due (ddr:
    every `output_every` steps; wcsph: every `output.interval` seconds), and the last step
    is always written.

    Continuing a restored model (resume): `frames_done` = frames already written up to
    and including `model.step`; no initial frame is emitted; `history` = (step,
    observables) of those frames (the heating criterion's reference and drift so far).

    The model's conserved observable (spec.conserved, when it declares one) is tracked
    over the frames: its drift goes to extra["conserved"]; past the limit, a "stop" scene
    ends as diverged (criterion "heating"), a "warn" scene runs on
    (extra["heating_warning"]). `on_step(model, frames)` is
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
    conserved = spec_of(sc).conserved(sc)
    track = conserved.track() if conserved is not None else None
    if track is not None:
        for step, obs in history:
            track.add(step, obs.get(conserved.observable, np.nan))

    def emit() -> Divergence | None:
        """Hand the current frame to the observers, unless it cannot be written (then
        the run stops as diverged: a frame with non-finite values is never written)."""
        nonlocal frames
        with np.errstate(all="ignore"):  # an overflow shows as inf, checked next
            fr = model.frame(fields)
        bad = frame_divergence(sc, fr, start=model.step == start_step)
        if bad is not None:
            return bad
        for ob in observers:
            ob.on_frame(fr)
        frames += 1
        last.update(fr.observables)
        for k, v in fr.observables.items():
            peak[k] = max(peak.get(k, v), v)
        if track is not None and track.add(fr.step, fr.observables.get(conserved.observable,
                                                                        np.nan)):
            if conserved.action == "stop":
                return Divergence(fr.step, "heating", track.heating_growth, conserved.limit, [],
                                  heating_message(sc, track, stopped=True))
        return None

    status, divergence = "completed", None
    if frames_done is None:
        divergence = emit()
        if divergence is not None:
            status = "diverged"
    else:
        frames = frames_done
    chunk_cap = max(1, CHUNK_WORK // max(1, model.n * model.substeps))
    step_time = 0.0
    while divergence is None and not model.done():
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
            divergence = emit()
            if divergence is not None:
                status = "diverged"
                break
        if on_step is not None:
            on_step(model, frames)
    extra = {"step_time": step_time, "start_step": start_step, "observables_last": last,
             "observables_max": peak, "conserved": track}
    if track is not None and track.heating_step is not None and conserved.action == "warn":
        extra["heating_warning"] = heating_message(sc, track, stopped=False)
    return RunResult(status, model.step, frames, time.perf_counter() - t0, model.n,
                     model.substeps, divergence, extra)
