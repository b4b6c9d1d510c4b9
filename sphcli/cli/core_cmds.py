"""run, validate, inspect, compare, keys, bench."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from sphcli.cli import StopFlag as _StopFlag  # SIGINT/SIGTERM during a run
from sphcli.cli import main
from sphcli.cli.options import no_guard_option
from sphcli.errors import EXIT_DIVERGED, EXIT_FAILED, EXIT_INTERRUPTED, InputError


def parse_sets(items) -> list:
    from sphcli.scenario.overrides import parse_set

    return [parse_set(i) for i in items]


set_option = click.option(
    "--set", "sets", multiple=True, metavar="KEY=VALUE",
    help="Override one scenario key with a TOML literal, e.g. --set ddr.stiffness=0.05 "
         "or --set domain.size=[200.0,100.0]; array entries by index (fluid.0.count). Repeatable.")


def load(scenario: str, sets, steps: int | None = None):
    from sphcli.models import load_scenario

    overrides = parse_sets(sets)
    if steps is not None:
        overrides.append(("simulation.steps", steps))
    return load_scenario(scenario, overrides)


def reference_lines(sc, result) -> list[str]:
    """The validation measures of a scene with a [reference] (printed after a run)."""
    if getattr(sc, "reference", None) is None:
        return []
    last = result.extra.get("observables_last", {})
    peak = result.extra.get("observables_max", {})
    lines = []
    if "hydrostatic_error" in last:
        lines.append(f"hydrostatic_error (pressure profile vs rho0 g (H - y), / rho0 g H) at "
                     f"the last frame: {last['hydrostatic_error']:.4g}")
    if "tgv_error" in last:
        lines.append(f"tgv_error (max speed / U exp(-8 pi^2 nu t / L^2) - 1) at the last "
                     f"frame: {last['tgv_error']:.4g}")
    if "rpf_error" in last:
        lines.append(f"rpf_error (max over rows |u_x - u_exact(y)| / max u_exact) at the last "
                     f"frame: {last['rpf_error']:.4g}")
    if "front_excess" in peak:
        lines.append(f"front_excess (surge front - a - 2 sqrt(g H) t, <= 0 under the "
                     f"shallow-water bound), max over frames: {peak['front_excess']:.4g} m")
    if "leaks" in peak:
        lines.append(f"leaks, max over frames: {int(peak['leaks'])}")
    if "wall_penetration" in peak:
        lines.append(f"wall_penetration (deepest fluid centre past a wall surface; a leak "
                     f"beyond dx/2), max over frames: {peak['wall_penetration']:.3g} m")
    return lines


class _Progress:
    """tqdm bar on stderr: steps (or simulated seconds), particle-steps/s, ETA."""

    def __init__(self, model, enabled: bool):
        self.bar = None
        _, total, unit = model.progress()
        self.model = model
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True,
                            leave=False)
        self.n = model.n * model.substeps

    def on_frame(self, frame):
        pass

    def on_progress(self, value: float, total: float):
        if self.bar is not None:
            self.bar.update(value - self.bar.n)
            elapsed = self.bar.format_dict.get("elapsed") or 0
            if elapsed > 0:
                rate = self.model.step * self.n / elapsed
                self.bar.set_postfix_str(f"{rate:.3g} particle-steps/s", refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.close()


class _ProgressFactory:
    """Makes the run's progress bar when the runner has built the model; closes it."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.bar = None

    def __call__(self, model):
        self.bar = _Progress(model, enabled=not self.quiet and sys.stderr.isatty())
        return self.bar

    def close(self):
        if self.bar is not None:
            self.bar.close()


def guard_or_report(loaded, threads, dry_run: bool, no_guard: bool, out=None) -> bool:
    """The cost guard before a run, or the --dry-run report (True: nothing to run).
    `out`: the output file (the free space of its file system is checked)."""
    from sphcli.cost.estimate import CostError, estimate, free_space, guard_problem

    est = estimate(loaded.scenario, threads)
    problem = guard_problem(est, free=free_space(out) if out is not None else None)
    if dry_run:
        click.echo(f"{loaded.source}: estimate (nothing run)")
        for line in est.lines():
            click.echo(f"  {line}")
        click.echo(f"  guard: {'refused - ' + problem if problem else 'ok'}")
        return True
    if problem and not no_guard:
        raise CostError(f"{loaded.source}: {problem}")
    return False


@main.command()
@click.argument("scenario", type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Output HDF5 file (default: out/<scenario name>.h5).")
@click.option("--steps", type=click.IntRange(min=0), default=None,
              help="Override simulation.steps.")
@set_option
@click.option("--threads", type=click.IntRange(min=1), default=None,
              help="Numba threads (default: all cores). Results do not depend on it.")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no summary line.")
@click.option("--render", "render_path", type=click.Path(dir_okay=False), default=None,
              help="Also render the run to this GIF/PNG/MP4 while it runs.")
@click.option("--range", "value_range", default=None, metavar="LO,HI",
              help="Colour range for --render.")
@click.option("--color-by", default=None, help="Field to colour --render by.")
@click.option("--no-xdmf", is_flag=True, help="Do not write the ParaView .xdmf sidecar.")
@click.option("--dry-run", is_flag=True,
              help="Print the estimated particles, neighbours, memory, time and disk; run "
                   "nothing.")
@no_guard_option
@click.option("--checkpoint-every", type=click.IntRange(min=1), default=None, metavar="K",
              help="Save the full model state in the file every K steps and at the end, so "
                   "`sphcli resume` continues a killed run exactly (a stop with Ctrl-C "
                   "always saves one).")
@click.option("--from", "from_file", type=click.Path(dir_okay=False), default=None,
              help="Start from a frame of an existing trajectory (see --frame): exact when "
                   "that frame has a checkpoint, else its positions and velocities.")
@click.option("--frame", "from_frame", type=int, default=-1, show_default=True,
              help="Frame of --from to start from (negative counts from the end).")
def run(scenario, output, steps, sets, threads, force, quiet, render_path, value_range,
        color_by, no_xdmf, dry_run, no_guard, checkpoint_every, from_file, from_frame):
    """Run a scenario and write its trajectory as H5MD.

    A scenario whose estimated memory or time is absurd is refused before it runs
    (exit 2; --no-guard runs it anyway); --dry-run prints the estimate.

    \b
    Example:
      sphcli run scenarios/thesis.toml -o out/thesis.h5
      sphcli run scenarios/thesis.toml -o out/t.h5 --steps 200 --set ddr.rest_density=25 --threads 1
      sphcli run scenarios/pool_100k.toml --dry-run
      sphcli run scenarios/thesis.toml -o out/t.h5 --checkpoint-every 500
      sphcli run scenarios/thesis.toml --from out/t.h5 --steps 6000 -o out/longer.h5
    """
    from sphcli.run.runner import run_to_file

    loaded = load(scenario, sets, steps)
    out = Path(output) if output else Path("out") / (Path(scenario).stem + ".h5")
    if dry_run or not no_guard:
        if guard_or_report(loaded, threads, dry_run, no_guard, out):
            return
    progress = _ProgressFactory(quiet)

    try:
        with _StopFlag() as stop:
            result = run_to_file(loaded, out, threads=threads, force=force, should_stop=stop,
                                 progress_factory=progress, xdmf=not no_xdmf,
                                 render=render_path, render_range=value_range,
                                 render_color_by=color_by,
                                 checkpoint_every=checkpoint_every or 0,
                                 start_from=from_file, start_frame=from_frame)
    finally:
        progress.close()
    report(result, quiet)


def report(result, quiet: bool) -> None:
    """The last lines of run and resume, and their exit code."""
    from sphcli.run.driver import conserved_lines

    path = result.extra["path"]
    if result.status == "diverged":
        click.echo(result.divergence.message, err=True)
        click.echo(f"kept {result.frames} frames in {path}", err=True)
        if not quiet:
            for line in conserved_lines(result):
                click.echo(line, err=True)
        sys.exit(EXIT_DIVERGED)
    if result.status == "interrupted":
        click.echo(f"interrupted at step {result.steps_done}; {result.frames} frames flushed "
                   f"to {path}", err=True)
        click.echo(f"continue with: sphcli resume {path}", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if not quiet:
        click.echo(f"wrote {result.frames} frames of {result.n_particles} particles "
                   f"({result.steps_done} steps) to {path} in {result.wall_time:.2f} s "
                   f"({result.particle_steps_per_s:.3g} particle-steps/s)")
        for line in reference_lines(result.extra.get("scenario"), result):
            click.echo(line)
        for line in conserved_lines(result):
            click.echo(line)
    if "heating_warning" in result.extra:  # even with --quiet: the run is not trustworthy
        click.echo(result.extra["heating_warning"], err=True)


@main.command()
@click.argument("path", type=click.Path())
@click.option("--threads", type=click.IntRange(min=1), default=None,
              help="Numba threads (default: all cores). Results do not depend on it.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no summary line.")
@click.option("--no-xdmf", is_flag=True, help="Do not write the ParaView .xdmf sidecar.")
@no_guard_option
def resume(path, threads, quiet, no_xdmf, no_guard):
    """Continue a killed or stopped run to its end, in its file.

    Starts from the newest valid checkpoint in the file (from the start when there is
    none) and drops the frames written after it: the finished file is identical to an
    uninterrupted run, whatever --threads. A NAME.h5.partial file (a killed --force
    run) replaces NAME.h5 when its run ends.

    \b
    Example:
      sphcli resume out/thesis.h5
      sphcli resume out/thesis.h5 --threads 1
    """
    from sphcli.run.runner import resume_file

    if not no_guard:  # the rest of the run: peak memory, time, disk (exit 2, one line)
        from sphcli.cost.estimate import check_resume

        check_resume(path, threads)
    progress = _ProgressFactory(quiet)

    try:
        with _StopFlag() as stop:
            result = resume_file(path, threads=threads, should_stop=stop,
                                 progress_factory=progress, xdmf=not no_xdmf)
    finally:
        progress.close()
    if result is None:
        click.echo(f"{path}: the run is already complete; nothing to resume")
        return
    report(result, quiet)


@main.command()
@click.argument("scenario", type=click.Path())
@set_option
def validate(scenario, sets):
    """Check a scenario: print every error at once, or the fully resolved scenario.

    \b
    Example:
      sphcli validate scenarios/thesis.toml
      sphcli validate scenarios/thesis.toml --set ddr.stiffness=0.5
    """
    loaded = load(scenario, sets)
    click.echo(loaded.toml, nl=False)


@main.command()
@click.argument("path", type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def inspect(path, as_json):
    """Describe a trajectory file: model, particles, frames, time span, observables, status.

    \b
    Example:
      sphcli inspect out/thesis.h5
      sphcli inspect out/thesis.h5 --json
    """
    from sphcli.io.reader import Trajectory

    with Trajectory(path) as tr:
        times = tr.times()
        info = {
            "path": str(path), "model": tr.model, "status": tr.status,
            "completed": tr.completed,
            "particles": {g: tr.n_particles(g) for g in tr.groups},
            "frames": tr.n_frames,
            "steps": [int(tr.steps()[0]), int(tr.steps()[-1])] if tr.n_frames else [],
            "time": [float(times[0]), float(times[-1])] if tr.n_frames else [],
            "fields": tr.fields(),
            "observables": {n: float(tr.observable(n)[1][-1]) if tr.n_frames else None
                            for n in tr.observables()},
            "seed": tr.attrs.get("seed"), "threads": tr.attrs.get("threads"),
            "sphcli_version": tr.attrs.get("sphcli_version"),
            "checkpoint": None,
        }
        checkpoints = tr.checkpoints()
        if checkpoints:
            info["checkpoint"] = {"step": checkpoints[0].step, "every": tr.checkpoint_every}
        div = tr.divergence
        if div:
            info["divergence"] = div["message"]
    if as_json:
        click.echo(json.dumps(info, indent=2))
        return
    click.echo(f"{info['path']}: model {info['model']}, status {info['status']}"
               f" (completed: {'yes' if info['completed'] else 'no'})")
    click.echo("particles: " + ", ".join(f"{g} {n}" for g, n in info["particles"].items()))
    if info["frames"]:
        click.echo(f"frames: {info['frames']} (steps {info['steps'][0]}..{info['steps'][1]}, "
                   f"time {info['time'][0]:g}..{info['time'][1]:g})")
    else:
        click.echo("frames: 0")
    click.echo("fields: " + ", ".join(info["fields"]))
    click.echo("observables (last frame): " + ", ".join(
        f"{k} {v:.6g}" for k, v in info["observables"].items() if v is not None))
    if info["checkpoint"]:
        every = info["checkpoint"]["every"]
        click.echo(f"checkpoint: step {info['checkpoint']['step']}"
                   + (f" (every {every} steps)" if every else ""))
    if "divergence" in info:
        click.echo(info["divergence"])


@main.command()
@click.argument("a", type=click.Path())
@click.argument("b", type=click.Path())
@click.option("--rtol", type=float, default=1e-7, show_default=True,
              help="Relative tolerance: |a - b| <= atol + rtol |b|.")
@click.option("--atol", type=float, default=0.0, show_default=True, help="Absolute tolerance.")
@click.option("--exact", is_flag=True, help="Require bitwise-identical datasets.")
def compare(a, b, rtol, atol, exact):
    """Compare two trajectory files field by field; exit 0 within tolerance, 1 not.

    \b
    Example:
      sphcli compare out/a.h5 out/b.h5 --exact
      sphcli compare out/a.h5 out/b.h5 --rtol 1e-5 --atol 1e-9
    """
    from sphcli.io.compare import compare_files

    diffs = compare_files(a, b, rtol=rtol, atol=atol, exact=exact)
    for d in diffs:
        click.echo(d.line())
    bad = sum(not d.ok for d in diffs)
    mode = "exact" if exact else f"rtol {rtol:g}, atol {atol:g}"
    click.echo(f"{len(diffs)} fields compared ({mode}): {bad} differ")
    if bad:
        sys.exit(EXIT_FAILED)


@main.command()
@click.argument("path", type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Write the repaired file here and leave PATH untouched.")
@click.option("--force", is_flag=True, help="Overwrite an existing --output.")
def repair(path, output, force):
    """Make a file damaged by a kill or a full disk readable again.

    Keeps every frame that reads back (committed, increasing steps, finite values) and
    every valid checkpoint, in a fresh file that replaces PATH; the original is kept as
    PATH.bak. A healthy file is left alone. `sphcli resume` continues the repaired file.

    \b
    Example:
      sphcli repair out/thesis.h5
      sphcli repair out/thesis.h5 -o out/thesis_fixed.h5
    """
    from sphcli.io.repair import repair_file

    result = repair_file(path, output, force=force)
    click.echo(result.line())
    for note in result.notes:
        click.echo(f"note: {note}", err=True)


@main.command()
def keys():
    """Print the scenario key reference (markdown) generated from the schema.

    \b
    Example:
      sphcli keys > keys.md
    """
    from sphcli.cli.keyref import key_reference

    click.echo(key_reference())


@main.command()
@click.option("--sizes", default="1000,10000,100000,1000000", show_default=True,
              help="Comma-separated particle counts.")
@click.option("--threads", "thread_list", default="1,2", show_default=True,
              help="Comma-separated thread counts.")
@click.option("-o", "--output", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the table as JSON to this file.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the table as JSON instead of text (as inspect --json).")
@click.option("--quick", is_flag=True, help="Fewer repetitions (a smoke run).")
def bench(sizes, thread_list, json_path, as_json, quick):
    """Measure throughput (particle-steps/s) of the thesis model and compile times.

    \b
    Example:
      sphcli bench --sizes 1000,100000 --threads 1,2 -o out/bench.json
      sphcli bench --sizes 1000 --threads 1 --quick --json
    """
    from sphcli.cli.options import parse_int_list
    from sphcli.cost.bench import MAX_SIZE, MAX_THREADS, MIN_SIZE, run_bench

    ns = parse_int_list(sizes, "--sizes", "particle counts", MIN_SIZE, MAX_SIZE)
    ts = parse_int_list(thread_list, "--threads", "thread counts", 1, MAX_THREADS)
    report = run_bench(ns, ts, quick=quick, echo=(lambda *a, **k: None) if as_json
                       else click.echo)
    if as_json:
        click.echo(json.dumps(report, indent=2))
    if json_path:
        try:
            Path(json_path).parent.mkdir(parents=True, exist_ok=True)
            Path(json_path).write_text(json.dumps(report, indent=2))
        except OSError as exc:
            raise InputError(f"{json_path}: cannot write it ({exc.strerror or exc})") from None
        if not as_json:
            click.echo(f"wrote {json_path}")
