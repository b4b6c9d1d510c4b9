"""`sphcli tradeoff` and `sphcli stability`: studies run through the sweep machinery."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from sphcli.cli import StopFlag
from sphcli.cli.core_cmds import parse_sets, set_option
from sphcli.cli.options import jobs_option, member_threads_option, no_guard_option, vary_option
from sphcli.errors import EXIT_INTERRUPTED


def _note(quiet: bool):
    def note(msg: str):
        if not quiet:
            click.echo(msg, err=True)
    return note


def _progress(quiet: bool):
    from sphcli.cli.sweep_cmds import _SweepProgress

    return _SweepProgress(enabled=not quiet and sys.stderr.isatty())


def _interrupted(out: Path):
    click.echo(f"interrupted; run the same command again to resume in {out}", err=True)
    sys.exit(EXIT_INTERRUPTED)


@click.command("tradeoff")
@click.argument("scenario", type=click.Path(dir_okay=False))
@vary_option
@set_option
@click.option("--observable", default=None, metavar="NAME",
              help="What the error is measured on: density_profile, centroid_path, "
                   "surge_front (the leading edge), final_positions (one particle count "
                   "only), or any observable of the files. Default: the scene's external "
                   "reference where it has one (wcsph [reference] hydrostatic: "
                   "hydrostatic_error vs the analytic profile; dam_break: surge_front vs "
                   "Martin & Moyce 1952), else density_profile (ddr) / surge_front (wcsph) "
                   "vs the most accurate configuration.")
@jobs_option
@member_threads_option
@no_guard_option
@click.option("-o", "--output", type=click.Path(file_okay=False), default=None,
              help="Folder (default: out/tradeoff_<scenario name>): a sweep folder plus "
                   "tradeoff.csv, tradeoff.json, tradeoff.png. Re-running resumes.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar; only the report.")
def tradeoff_command(scenario, varies, sets, observable, jobs, threads, no_guard, output,
                     quiet):
    """Measure speed against accuracy over a ladder of settings.

    Every configuration of the --vary grid is run (a sweep); for each, wall time,
    particle-steps/s, model memory and the error against the case's reference: its
    external reference (analytic or experimental) where the case has one, else the most
    accurate configuration of the ladder (the finest spacing, the most sub-steps, float64,
    the smallest CFL factor); the output says which. Prints each configuration's error, the
    Pareto-optimal settings and the observed convergence order from every three
    consecutive rungs (Richardson); writes tradeoff.csv, tradeoff.json and tradeoff.png
    (error vs cost, log-log, Pareto front marked).

    \b
    Example:
      sphcli tradeoff scenarios/thesis.toml --vary simulation.substeps=1,2,4,8 \\
          --vary simulation.precision=float32,float64 -o out/trade_ddr
      sphcli tradeoff scenarios/validation/dam_break.toml \\
          --vary simulation.spacing=0.04,0.02,0.01 --set simulation.t_end=0.7 -o out/trade_db
      sphcli tradeoff scenarios/validation/hydrostatic.toml \\
          --vary simulation.spacing=0.1,0.05 --set simulation.t_end=0.5 -o out/trade_hs
    """
    from sphcli.scenario.overrides import parse_vary
    from sphcli.studies import tradeoff

    p = tradeoff.plan(scenario, parse_sets(sets), [parse_vary(v) for v in varies],
                      observable)
    out = Path(output) if output else Path("out") / f"tradeoff_{Path(scenario).stem}"
    _run_study(tradeoff, p, out, threads, jobs, quiet, no_guard)


@click.command("stability")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("--x", "x_axis", required=True, metavar="KEY=LO:HI:log|lin:N",
              help="The horizontal axis: N values of KEY from LO to HI, evenly spaced on a "
                   "log or linear scale (integer keys are rounded), e.g. "
                   "ddr.stiffness=0.001:1:log:8.")
@click.option("--y", "y_axis", required=True, metavar="KEY=LO:HI:log|lin:N",
              help="The vertical axis, e.g. simulation.substeps=1:8:lin:8.")
@click.option("--steps", type=click.IntRange(min=1), default=None,
              help="Override simulation.steps of every cell.")
@set_option
@jobs_option
@member_threads_option
@no_guard_option
@click.option("-o", "--output", type=click.Path(file_okay=False), default=None,
              help="Folder (default: out/stability_<scenario name>): a sweep folder plus "
                   "stability.csv and stability.png. Re-running resumes.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar; only the report.")
def stability_command(scenario, x_axis, y_axis, steps, sets, jobs, threads, no_guard, output,
                      quiet):
    """Map where a model breaks over a plane of two parameters.

    Every cell is run (a sweep) and classified from measured criteria: stable liquid,
    oscillating / gas-like, leaked (through walls or obstacles), diverged (see docs/studies.md,
    "Stability maps", for the thresholds). Writes stability.csv (one row per cell, every
    criterion) and stability.png (the coloured map).

    \b
    Example:
      sphcli stability scenarios/thesis.toml --x ddr.stiffness=0.001:1:log:8 \\
          --y ddr.gravity=0.001:1:log:8 --steps 400 --jobs 2 -o out/stab
      sphcli stability scenarios/thesis.toml --x ddr.rest_density=2:40:log:8 \\
          --y simulation.substeps=1:8:lin:8 --steps 400 -o out/stab_rho
    """
    from sphcli.studies import stability

    p = stability.plan(scenario, x_axis, y_axis, parse_sets(sets), steps)
    out = Path(output) if output else Path("out") / f"stability_{Path(scenario).stem}"
    _run_study(stability, p, out, threads, jobs, quiet, no_guard)


def _run_study(study, plan, out: Path, threads, jobs, quiet: bool, no_guard: bool) -> None:
    """The shared tail of tradeoff and stability: cost guard (each member, and the study
    as a whole), run as a sweep with a progress bar and Ctrl-C handling, report."""
    if not no_guard:
        from sphcli.cli.sweep_cmds import guard_sweep, held_bytes
        from sphcli.cost.estimate import estimate
        from sphcli.sweep import default_threads
        from sphcli.sweep.expand import member_scenario

        study.check_costs(plan, threads, jobs)  # each configuration
        costs = [(estimate(member_scenario(m).scenario, threads or default_threads(jobs)), 1)
                 for m in plan.members]  # and all of them: total time, disk at `out`
        guard_sweep(plan.source, costs, jobs, out, held=held_bytes(out, plan.members))
    progress = _progress(quiet)
    try:
        with StopFlag() as stop:
            res = study.run(plan, out, jobs=jobs, threads=threads, should_stop=stop,
                            on_start=progress.start, on_result=progress.result,
                            note=_note(quiet))
    finally:
        progress.close()
    if res.interrupted:
        _interrupted(out)
    for line in study.report_lines(res):
        click.echo(line)
