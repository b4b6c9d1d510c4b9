"""One run, scenario to file: the library entry point behind `sphcli run` (and each sweep
member). Composes the driver with the H5MD writer, the XDMF sidecar and an optional renderer."""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

from sphcli.errors import InputError, OutputError
from sphcli.io.h5md import H5MDWriter, OutputInUse, RunInfo, claim_output
from sphcli.io.reader import Trajectory
from sphcli.io.xdmf import write_xdmf
from sphcli.models import spec_of, validate_document
from sphcli.run import driver
from sphcli.scenario.loader import LoadedScenario
from sphcli.scenario.reading import parse_toml_text


class _WriterObserver:
    def __init__(self, writer: H5MDWriter):
        self.writer = writer

    def on_frame(self, frame):
        self.writer.write(frame)

    def on_progress(self, step, total):
        pass


class _RenderObserver:
    def __init__(self, renderer, groups: dict | None = None):
        self.renderer = renderer
        self.groups = groups or None  # static particle groups (walls), drawn every frame

    def on_frame(self, frame):
        self.renderer.add(frame.step, frame.time, frame.position, frame.fields, self.groups)

    def on_progress(self, step, total):
        pass


def _extent(domain_size, groups: dict) -> tuple[float, float, float, float]:
    """The box grown to hold every static particle (wall layers outside the box)."""
    x0, y0, x1, y1 = 0.0, 0.0, float(domain_size[0]), float(domain_size[1])
    for pts in groups.values():
        if len(pts):
            x0, y0 = min(x0, float(pts[:, 0].min())), min(y0, float(pts[:, 1].min()))
            x1, y1 = max(x1, float(pts[:, 0].max())), max(y1, float(pts[:, 1].max()))
    return x0, y0, x1, y1


def parse_range(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--range {text}: expected LO,HI (two numbers)") from None
    if not hi > lo:
        raise InputError(f"--range {text}: expected LO < HI")
    return lo, hi


def run_info(loaded: LoadedScenario, threads: int) -> RunInfo:
    sc = loaded.scenario
    rects = [o.region for o in sc.obstacles if o.shape == "rectangle"]
    circles = [[*o.center, o.radius] for o in sc.obstacles if o.shape == "circle"]
    spec = spec_of(sc)
    spacing = spec.spacing(sc)
    extra = spec.run_facts(sc)
    return RunInfo(model=sc.simulation.model, scenario_toml=loaded.toml, seed=sc.simulation.seed,
                   threads=threads, domain_size=tuple(sc.domain.size),
                   particle_radius=0.5 * spacing,
                   rectangles=np.array(rects, float).reshape(-1, 4),
                   circles=np.array(circles, float).reshape(-1, 3),
                   extra={**extra, "precision": sc.simulation.precision,
                          "source": loaded.source})


def partial_name(out: Path) -> Path:
    """Where a --force run over an existing file writes until it has finished."""
    return out.with_name(out.name + ".partial")


def final_name(path: Path) -> Path:
    """The file a run's file becomes when it finishes (a .partial file replaces its target)."""
    return path.with_name(path.name[: -len(".partial")]) if path.name.endswith(".partial") else path


def run_to_file(loaded: LoadedScenario, out: str | Path, *, threads: int | None = None,
                force: bool = False, should_stop: Callable[[], bool] = lambda: False,
                progress_factory=None, xdmf: bool = True, render: str | None = None,
                render_range: str | None = None, render_color_by: str | None = None,
                checkpoint_every: int = 0, start_from: str | Path | None = None,
                start_frame: int = -1):
    """Run `loaded` and write `out`; returns driver.RunResult (extra["path"]: the file).

    The name `out` is claimed first (io/h5md.py `claim_output`, held until the run has
    settled): another process that holds it is refused ("in use", OutputInUse), with or
    without `force`, before anything is built. Existing output is refused unless `force`;
    with `force` the run writes `<out>.partial` and replaces `out` when it ends by itself or
    on request (completed, diverged, interrupted), so a killed run or a failed write (a full
    disk) leaves `out` as it was.
    checkpoint_every: save the model state every this many steps and at the end (0: only
    when interrupted). start_from/start_frame: begin at a frame of an existing file
    (`start_state`); the model's state there is saved as a checkpoint with the first frame,
    before the file appears under its name, so `resume` continues from it."""
    out = Path(out)
    if out.suffix.lower() not in (".h5", ".hdf5", ".h5md"):
        raise InputError(f"{out}: expected an output file ending in .h5 (or .hdf5, .h5md)")
    if out.is_dir():
        raise InputError(f"{out}: is a directory, expected an output file")
    claim = _claim(out, force)
    try:
        return _run_claimed(loaded, out, threads=threads, force=force,
                            should_stop=should_stop, progress_factory=progress_factory,
                            xdmf=xdmf, render=render, render_range=render_range,
                            render_color_by=render_color_by,
                            checkpoint_every=checkpoint_every, start_from=start_from,
                            start_frame=start_frame)
    finally:
        claim.release()


def _claim(out: Path, force: bool):
    """Claim `out` for this run; an existing `out` without `force` is refused (after the
    claim, so a name another run holds is reported as in use, whatever the timing)."""
    exists = f"{out}: output exists; pass --force to overwrite it"
    try:
        claim = claim_output(out)
    except OutputInUse:
        raise
    except OutputError:
        if out.exists() and not force:
            raise InputError(exists) from None
        raise
    if out.exists() and not force:
        claim.release()
        raise InputError(exists)
    return claim


def _run_claimed(loaded: LoadedScenario, out: Path, *, threads, force, should_stop,
                 progress_factory, xdmf, render, render_range, render_color_by,
                 checkpoint_every, start_from, start_frame):
    sc = loaded.scenario
    rng = parse_range(render_range)
    used_threads = driver.set_threads(threads)
    model = driver.build_model(sc)
    if checkpoint_every and not model.can_checkpoint:
        raise InputError(f"--checkpoint-every: the {sc.simulation.model} model cannot save "
                         "its state (no checkpoint_state/restore_state)")
    origin = start_state(model, sc, start_from, start_frame) if start_from is not None else ""
    info = run_info(loaded, used_threads)
    renderer = None
    if render is not None:
        from sphcli.render.api import FrameRenderer

        color = render_color_by or ("speed" if "velocity" in sc.output.fields else "uniform")
        if rng is None:
            rng = spec_of(sc).field_range(sc, color)
        renderer = FrameRenderer(render, domain_size=info.domain_size, rectangles=info.rectangles,
                                 circles=info.circles, particle_radius=info.particle_radius,
                                 color_by=color, value_range=rng, force=force,
                                 fields=list(sc.output.fields),
                                 expected_frames=model.frames_remaining(),
                                 units=dict(spec_of(sc).units),
                                 extent=_extent(info.domain_size, model.static_groups()))
    static = model.static_groups()
    # --from: the file appears under its name with its first frame and a checkpoint of the
    # start state (see _StartSaved), so a killed run resumes from there, never from step 0
    at_start = bool(origin) and model.can_checkpoint

    def writer_for(path: Path) -> H5MDWriter:
        return H5MDWriter(path, info, model.n, list(sc.output.fields),
                          driver.observable_names(sc), precision=sc.output.precision,
                          compression=sc.output.compression,
                          compression_level=sc.output.compression_level, force=path != out,
                          units=dict(spec_of(sc).units), static_groups=static,
                          expected_frames=model.frames_remaining(),
                          checkpoint_template=model.checkpoint_state()
                          if model.can_checkpoint else None,
                          checkpoint_every=checkpoint_every, publish=not at_start)

    path = partial_name(out) if force and out.exists() else out
    writer = None
    try:
        try:
            writer = writer_for(path)
        except InputError:
            if not (force and path == out and out.exists()):
                raise
            path = partial_name(out)  # out appeared meanwhile (not an sphcli run: the claim)
            writer = writer_for(path)
        if origin:
            writer.set_attrs(started_from=origin)
    except BaseException:
        if writer is not None:
            writer.close()
            writer.discard()
        if renderer is not None:
            renderer.abort()
        raise
    observers = [_WriterObserver(writer)]
    if renderer is not None:
        observers.append(_RenderObserver(renderer, static))
    if progress_factory is not None:
        observers.append(progress_factory(model))
    try:
        result = _drive(sc, model, writer, observers, should_stop, checkpoint_every, None,
                        save_start=at_start)
    except OutputError as exc:
        if not writer.published:
            raise
        if path != out:
            path.unlink(missing_ok=True)
            raise OutputError(f"{str(exc).splitlines()[0]}; {out} is unchanged (the new "
                              f"run's {path.name} was removed)") from None
        raise _with_hint(exc, path) from None
    finally:
        if renderer is not None:
            renderer.close()
    return _settle(result, path, xdmf)


def _with_hint(exc: OutputError, path: Path) -> OutputError:
    """The writer's message and what to do next."""
    line = str(exc).splitlines()[0]
    if exc.disk_full:
        return OutputError(f"{line}; `sphcli resume {path}` continues the run once there "
                           "is space")
    return OutputError(f"{line}; `sphcli repair {path}`, then `sphcli resume {path}`")


class _Checkpointer:
    """Saves the model state every `every` steps (on_step) and when the run stops."""

    def __init__(self, writer: H5MDWriter, every: int, step: int):
        self.writer = writer
        self.every = every
        self.last = step
        self.count = 0
        self.seconds = 0.0

    def on_step(self, model, frames: int) -> None:
        if self.every and model.step // self.every > self.last // self.every:
            self.save(model)

    def save(self, model) -> None:
        if (model.step == self.last and self.count) or not self.writer.has_checkpoints:
            return
        t0 = time.perf_counter()
        try:
            self.writer.checkpoint(model.checkpoint_state(), model.step, model.time)
        except ValueError as exc:  # the model broke its own protocol (fixed shapes)
            raise RuntimeError(f"model {model.name}: {exc}") from None
        self.seconds += time.perf_counter() - t0
        self.count += 1
        self.last = model.step


class _StartSaved:
    """After the first frame of a run that starts from another file's frame: save the
    model's state there as a checkpoint, then put the file under its name (H5MDWriter
    publish). Placed right after the writer's observer."""

    def __init__(self, ckpt: _Checkpointer, model, writer: H5MDWriter):
        self.ckpt, self.model, self.writer = ckpt, model, writer

    def on_frame(self, frame):
        if not self.writer.published:
            self.ckpt.save(self.model)
            self.writer.publish()

    def on_progress(self, step, total):
        pass


def _drive(sc, model, writer: H5MDWriter, observers, should_stop, every: int,
           frames_done: int | None, save_start: bool = False, history=()):
    """driver.run with checkpoints, then record the outcome in the file. A final checkpoint
    is saved when the run stops on request (always) or completes (with --checkpoint-every):
    never for a diverged state. save_start: a checkpoint with the first frame (--from).
    A file that never got under its name (publish=False) is removed on any failure."""
    ckpt = _Checkpointer(writer, every, model.step)
    if save_start:
        observers = [observers[0], _StartSaved(ckpt, model, writer), *observers[1:]]
    result = None
    try:
        result = driver.run(sc, observers, should_stop=should_stop, model=model,
                            frames_done=frames_done, on_step=ckpt.on_step, history=history)
        if result.status == "interrupted" or (result.status == "completed" and every):
            ckpt.save(model)
    except OutputError:
        writer.close()
        writer.discard()
        raise
    except BaseException:
        if writer.published:
            with contextlib.suppress(OutputError):
                writer.finish("interrupted")
        else:
            writer.discard()
        raise
    result.extra.update(checkpoints=ckpt.count, checkpoint_time=ckpt.seconds, scenario=sc)
    writer.finish(result.status, divergence=result.divergence.as_dict()
                  if result.divergence else None, summary=result.summary())
    return result


def _settle(result, path: Path, xdmf: bool):
    """A .partial file replaces its target at the end of a run (any outcome recorded in
    it); the XDMF sidecar names the final file."""
    final = final_name(path)
    if final != path:
        try:
            os.replace(path, final)
        except OSError as exc:
            raise OutputError(f"{final}: cannot replace it with {path} "
                              f"({exc.strerror or exc})") from None
        path = final
    result.extra["path"] = str(path)
    if xdmf:
        write_xdmf(path)
    return result


def start_state(model, sc, source: str | Path, frame: int) -> str:
    """Put `model` in the state of frame `frame` of the file `source`; returns a one-line
    description for /parameters started_from.

    A frame whose step has a checkpoint in the file (the last frame of a run with
    --checkpoint-every, or of an interrupted one) continues exactly: the whole model state
    is restored. Any other frame gives positions and velocities only (in the file's stored
    precision; the model recomputes the rest: `model.start_from_frame`)."""
    with Trajectory(source) as tr:
        if tr.model != sc.simulation.model:
            raise InputError(f"{source}: holds a {tr.model} run, the scenario is "
                             f"{sc.simulation.model}")
        k = tr.frame_index(frame)
        step = int(tr.steps()[k])
        time_k = float(tr.times()[k])
        last = spec_of(sc).last_step(sc)
        if last is not None and step >= last:
            raise InputError(f"{source}: frame {k} is at step {step}; simulation.steps "
                             f"({last}) is the last step and must be after it")
        exact = [c for c in tr.checkpoints() if c.step == step] if model.can_checkpoint else []
        where = f"{source} frame {k} (step {step})"
        if exact:
            try:
                model.restore_state(exact[0].state)
            except ValueError as exc:
                raise InputError(f"{source}: the checkpoint at step {step} does not fit "
                                 f"this scenario ({exc})") from None
            return f"{where}: full checkpoint state (exact continuation)"
        if not model.can_start_from_frame:
            raise InputError(f"{source}: frame {k} has no checkpoint and the {model.name} "
                             "model cannot start from positions alone")
        if "velocity" not in tr.fields():
            raise InputError(f"{source}: frame {k} has no checkpoint and the file has no "
                             "velocity field to start from")
        try:
            model.start_from_frame(tr.positions(k), tr.read("velocity", k), step, time_k)
        except ValueError as exc:
            raise InputError(f"{source}: frame {k} does not fit this scenario ({exc})") from None
    if model.done():
        raise InputError(f"{source}: frame {k} (step {step}, t = {time_k:g}) is at or after "
                         f"the scenario's end (simulation.steps / t_end)")
    return f"{where}: positions and velocities only (not bitwise)"


def resume_file(path: str | Path, *, threads: int | None = None,
                should_stop: Callable[[], bool] = lambda: False, progress_factory=None,
                xdmf: bool = True):
    """Continue a killed or stopped run in its file from its newest valid checkpoint (or
    from the start when there is none), dropping the frames written after it; the
    result is identical to an uninterrupted run (any thread count). Returns RunResult, or
    None when the run is already complete. The name the file ends under (a .partial
    file's target) is claimed first: a file another process writes is refused (in use).
    A run started from another file's frame (`run --from`) continues from a checkpoint at
    or after its start, never from step 0 of its scenario."""
    path = Path(path)
    claim = claim_output(final_name(path), mkdir=False) if path.exists() else None
    try:
        return _resume_claimed(path, threads=threads, should_stop=should_stop,
                               progress_factory=progress_factory, xdmf=xdmf)
    finally:
        if claim is not None:
            claim.release()


def _resume_candidates(tr: Trajectory) -> list:
    """The file's checkpoints a resume may start from, newest first: valid, and not older
    than the last frame they keep."""
    steps = tr.steps()
    return [c for c in tr.checkpoints() if c.frames == 0 or int(steps[c.frames - 1]) <= c.step]


def resume_point(path: str | Path, toml: str | None = None) -> int | None:
    """The step `resume_file(path)` would continue from, or None when it would not
    continue from a checkpoint: no such file, not a readable trajectory, already complete
    or diverged, no valid checkpoint, or (with `toml`) a stored scenario other than `toml`.
    Reads only; the file may be another process's."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        with Trajectory(path) as tr:
            if tr.status in ("completed", "diverged"):
                return None
            if toml is not None and tr.scenario_toml != toml:
                return None
            candidates = _resume_candidates(tr)
    except (InputError, OSError):  # OSError: HDF5's lock (a live writer holds the file)
        return None
    return candidates[0].step if candidates else None


def _resume_claimed(path: Path, *, threads, should_stop, progress_factory, xdmf):
    with Trajectory(path) as tr:
        status = tr.status
        toml_text = tr.scenario_toml
        steps = tr.steps()
        resumes = int(tr.attrs.get("resumes", 0))
        started_from = str(tr.attrs.get("started_from", "") or "")
        every = tr.checkpoint_every
        candidates = _resume_candidates(tr)
        divergence = tr.divergence
        n_file = tr.n_particles("fluid")
        fields_file = [f for f in tr.fields("fluid") if f != "position"]
        observed = {name: tr.observable(name)[1] for name in tr.observables()}
    if status == "completed":
        return None
    if status == "diverged":
        msg = divergence["message"] if divergence else "diverged"
        if divergence and divergence.get("criterion") == "heating":  # stopped on purpose
            raise InputError(f"{path}: the run stopped heating ({msg}); resuming would heat "
                             f"again")
        raise InputError(f"{path}: the run diverged ({msg}); resuming would diverge again")
    if not toml_text:
        raise InputError(f"{path}: no stored scenario (parameters/scenario): cannot resume")
    doc = parse_toml_text(toml_text, f"{path} parameters/scenario")
    loaded = validate_document(doc, str(path))
    sc = loaded.scenario
    driver.set_threads(threads)
    model = driver.build_model(sc)
    if model.n != n_file or sorted(fields_file) != sorted(sc.output.fields):
        raise InputError(f"{path}: the stored scenario builds {model.n} particles with fields "
                         f"{sorted(sc.output.fields)}, the file holds {n_file} with "
                         f"{sorted(fields_file)}: not this file's scenario; cannot resume")
    if started_from and not (candidates and model.can_checkpoint):
        source = started_from.rsplit(": ", 1)[0]
        raise InputError(f"{path}: the run started from {source} and the file holds no "
                         "valid checkpoint to continue from (resuming would restart its "
                         "scenario from step 0); run it again with `sphcli run --from`")
    frames_done, start = None, 0
    if candidates and model.can_checkpoint:
        cp = candidates[0]
        start = cp.step
        try:
            model.restore_state(cp.state)
        except ValueError as exc:
            raise InputError(f"{path}: the checkpoint at step {cp.step} does not fit the "
                             f"stored scenario ({exc})") from None
        frames_done = cp.frames
    # the kept frames' observables: the heating criterion's reference and drift so far
    conserved = spec_of(sc).conserved(sc)
    history = []
    if conserved is not None and frames_done and conserved.observable in observed:
        values = observed[conserved.observable]
        history = [(int(steps[k]), {conserved.observable: float(values[k])})
                   for k in range(min(frames_done, len(values), len(steps)))]
    writer = H5MDWriter.append(path)
    writer.truncate(frames_done or 0)
    writer.set_attrs(status="running", completed=False, resumes=np.int64(resumes + 1))
    observers = [_WriterObserver(writer)]
    if progress_factory is not None:
        observers.append(progress_factory(model))
    try:
        result = _drive(sc, model, writer, observers, should_stop, every, frames_done,
                        history=history)
    except OutputError as exc:
        raise _with_hint(exc, path) from None
    result.extra["resumed_from_step"] = start
    return _settle(result, path, xdmf)
