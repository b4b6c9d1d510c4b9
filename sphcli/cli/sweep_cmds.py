"""`sphcli sweep`: expand a scenario into members, run them, summarise."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from sphcli.cli import StopFlag
from sphcli.cli.core_cmds import set_option
from sphcli.cli.options import (
    member_threads_option,
    no_guard_option,
    sweep_jobs_option,
    vary_option,
)
from sphcli.errors import EXIT_FAILED, EXIT_INTERRUPTED, OutputError


class _SweepProgress:
    """One tqdm bar over members on stderr with done/failed counts."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bar = None
        self.done = 0
        self.failed = 0

    def start(self, total: int, already: int):
        self.done = already
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=already, unit="member", file=sys.stderr,
                            dynamic_ncols=True, leave=False)
            self._postfix()

    def _postfix(self):
        if self.bar is not None:
            self.bar.set_postfix_str(f"done {self.done}, failed {self.failed}")

    def result(self, row: dict):
        if row["status"] == "completed":
            self.done += 1
        else:
            self.failed += 1
        if self.bar is not None:
            self.bar.update(1)
            self._postfix()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def sampled_costs(spec, threads, jobs) -> list:
    """(estimate, members it stands for) of the first member of each series, each through
    the member guard (CostError naming it); [] when one of them is invalid (expand then
    reports every problem of every member)."""
    from sphcli.cost.estimate import check_cost
    from sphcli.errors import ScenarioError
    from sphcli.sweep import default_threads
    from sphcli.sweep.expand import member_scenario, sample_members

    try:
        samples = sample_members(spec)
    except ScenarioError:
        return []
    return [(check_cost(member_scenario(m).scenario, f"{m.source} ({m.label})",
                        threads or default_threads(jobs)), count) for m, count in samples]


def held_bytes(out: Path, members) -> float:
    """Bytes of the member files already in the sweep folder (reused, or replaced)."""
    from sphcli.sweep.manifest import run_path

    total = 0.0
    for m in members:
        try:
            total += run_path(out, m.run_id).stat().st_size
        except OSError:
            pass
    return total


def guard_sweep(source: str, costs: list, jobs: int, out: Path, held: float = 0.0) -> None:
    """The cost guard of a sweep as a whole (its total time at `jobs` members at once, 0:
    not checked; its output against the folder's free space): CostError, one line."""
    from sphcli.cost.estimate import CostError, sweep_problem

    problem = sweep_problem(costs, jobs, out, held)
    if problem:
        raise CostError(f"{source}: {problem}")


@click.command("sweep")
@click.argument("source", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(file_okay=False), default=None,
              help="Sweep folder (default: out/<source name>). Re-running with the same "
                   "folder resumes: completed members are skipped.")
@set_option
@vary_option
@click.option("--zip", "zip_", is_flag=True,
              help="Pair the --vary axes value by value instead of taking their product.")
@click.option("--seeds", type=click.IntRange(min=1), default=None,
              help="Replicate every point N times with simulation.seed = base seed + k, "
                   "k = 0..N-1.")
@sweep_jobs_option
@member_threads_option
@click.option("--dask", "dask", default=None, metavar="ADDRESS",
              help="Run on Dask: 'local' starts a LocalCluster of --jobs worker processes; "
                   "tcp://host:8786 uses an existing cluster (shared file system).")
@click.option("--dry-run", is_flag=True, help="Validate and list the members; write nothing.")
@click.option("--prepare", is_flag=True,
              help="Write the folder (manifest, scenarios/<run id>.toml) and run nothing, e.g. "
                   "for a Slurm job array of `sphcli run`; a later sweep picks up their files.")
@click.option("--no-contact-sheet", is_flag=True, help="Do not render contact_sheet.png.")
@click.option("--checkpoint-every", type=click.IntRange(min=1), default=None, metavar="K",
              help="Each member saves its full state every K steps, so a member killed "
                   "mid-run continues from there (exactly) when the sweep is run again; a "
                   "stopped member always does.")
@no_guard_option
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no summary line.")
def sweep_command(source, output, sets, varies, zip_, seeds, jobs, threads, dask, dry_run,
                  prepare, no_contact_sheet, checkpoint_every, no_guard, quiet):
    """Run a parameter sweep: one scenario, N resolved members, one folder.

    SOURCE is a scenario (axes from --vary) or a sweep file (a TOML file with
    base = "scenario.toml" and [[series]]; see docs/sweeps.md, "Sweep files"). Every member is validated
    before anything runs. The folder gets manifest.json/.csv, runs/<run id>.h5 (ordinary
    `sphcli run` files), summary.csv and contact_sheet.png. Exit 0 if every member
    completed, 1 if any failed or diverged, 2 on bad input, 130 if interrupted.

    \b
    Example:
      sphcli sweep scenarios/thesis.toml --vary ddr.rest_density=5,10,25 \\
          --vary ddr.stiffness=0.05,0.5 -o out/study
      sphcli sweep scenarios/thesis.toml --vary ddr.rest_density=5,10,25 --seeds 8 \\
          --jobs 2 --set simulation.steps=400 -o out/rho
      sphcli sweep scenarios/sweeps/thesis_figures.toml -o out/figs
      sphcli sweep scenarios/thesis.toml --vary ddr.stiffness=0.05,0.5 --dask local --jobs 2
    """
    from sphcli.scenario.overrides import parse_set, parse_vary
    from sphcli.sweep import expand, load_spec, run_sweep
    from sphcli.sweep.expand import check_size

    parsed_sets = [parse_set(s) for s in sets]
    parsed_varies = [parse_vary(v) for v in varies]
    spec = load_spec(source, parsed_sets, parsed_varies, zip_=zip_, seeds=seeds)
    out = Path(output) if output else Path("out") / Path(source).stem
    check_size(spec)  # the member limit, before any member is validated
    at_once = 0 if prepare else jobs  # --prepare: the members run elsewhere, later
    if not no_guard:  # the whole sweep from the first member of each series, first
        guard_sweep(spec.source, sampled_costs(spec, threads, jobs), at_once, out)
    members = expand(spec)
    if not no_guard:
        from sphcli.cost.estimate import check_cost
        from sphcli.sweep import default_threads
        from sphcli.sweep.expand import member_scenario

        costs = [(check_cost(member_scenario(m).scenario, f"{m.source} ({m.label})",
                             threads or default_threads(jobs)), 1) for m in members]
        guard_sweep(spec.source, costs, at_once, out, held=held_bytes(out, members))
    if dry_run:
        for m in members:
            click.echo(m.run_id)
        click.echo(f"{len(members)} members; nothing run (--dry-run)")
        return
    if prepare:
        try:
            outcome = run_sweep(members, out, source=spec.source,
                                description=spec.description, run=False)
        except OSError as exc:  # the folder checks passed, then a write failed (a full disk)
            raise OutputError(f"{out}: cannot write ({exc.strerror or exc})") from None
        if not quiet:
            click.echo(f"{len(members)} members prepared in {out} ({outcome.reused} already "
                       f"complete); run each with: sphcli run {out}/scenarios/<run id>.toml "
                       f"-o {out}/runs/<run id>.h5 --force")
        return
    progress = _SweepProgress(enabled=not quiet and sys.stderr.isatty())

    def note(msg: str):
        if not quiet:
            click.echo(msg, err=True)

    try:
        with StopFlag() as stop:
            outcome = run_sweep(members, out, source=spec.source, description=spec.description,
                                jobs=jobs, threads=threads, dask=dask, should_stop=stop,
                                on_start=progress.start, on_result=progress.result, note=note,
                                contact_sheet=not no_contact_sheet,
                                checkpoint_every=checkpoint_every or 0)
    except OSError as exc:  # the folder checks passed, then a write failed (a full disk)
        raise OutputError(f"{out}: cannot write ({exc.strerror or exc})") from None
    finally:
        progress.close()
    n = len(members)
    rows = list(outcome.manifest.rows.values())
    if outcome.interrupted:
        complete = sum(r["status"] == "completed" for r in rows)
        click.echo(f"interrupted: {complete} of {n} members complete in {out}; run the same "
                   f"command again to resume", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if outcome.failed:
        for r in outcome.failed:
            reason = r["error"] or r["status"]
            if not reason.startswith(r["status"]):
                reason = f"{r['status']}: {reason}"
            click.echo(f"{r['run_id']}: {reason}", err=True)
        ids = ", ".join(f"{r['run_id']} ({r['status']})" for r in outcome.failed)
        click.echo(f"{len(outcome.failed)} of {n} members failed: {ids}", err=True)
        sys.exit(EXIT_FAILED)
    if not quiet:
        tail = f"; contact sheet {outcome.contact_sheet}" if outcome.contact_sheet else ""
        click.echo(f"{n} members completed in {out} ({outcome.ran} run, {outcome.reused} "
                   f"already complete); summary {out / 'summary.csv'}{tail}")
