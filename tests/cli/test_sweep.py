"""Parameter sweeps: expansion, manifest, resume, failure isolation, process pool and Dask
execution, summary metrics, the CLI, and the thesis figure trends on a small version."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.cli.sweep_cmds import sweep_command
from sphcli.io.compare import compare_files
from sphcli.io.reader import Trajectory
from sphcli.sweep import (
    expand,
    load_spec,
    member_metrics,
    occupied_area,
    read_manifest,
    read_summary,
    run_sweep,
)
from sphcli.sweep.expand import scenario_hash
from tests.helpers import write_tiny

if "sweep" not in main.commands:
    main.add_command(sweep_command)

ROOT = Path(__file__).resolve().parents[2]
FIGURES = ROOT / "scenarios" / "sweeps" / "thesis_figures.toml"

# 120 particles (12 x 10 lattice at the zero-pressure spacing), 60 steps: a few ms a member.


@pytest.fixture
def tiny(tmp_path) -> Path:
    """The shared tiny pool with a frame every 20 steps (4 frames)."""
    return write_tiny(tmp_path, output_every=20)


def sweep(*args):
    return CliRunner().invoke(main, ["sweep", *map(str, args)])


def manifest_rows(out: Path) -> list[dict]:
    return read_manifest(out)["members"]


def same_files(a: Path, b: Path) -> bool:
    return all(d.ok for d in compare_files(str(a), str(b), exact=True))


# --- expansion ------------------------------------------------------------------------------

def test_product_zip_seeds_and_stable_ids(tiny):
    members = expand(load_spec(tiny, varies=[("ddr.rest_density", [5.0, 10.0, 25.0]),
                                             ("ddr.stiffness", [0.05, 0.5])]))
    assert [(m.params["ddr.rest_density"], m.params["ddr.stiffness"]) for m in members] == [
        (5.0, 0.05), (5.0, 0.5), (10.0, 0.05), (10.0, 0.5), (25.0, 0.05), (25.0, 0.5)]
    m = members[0]
    assert m.run_id == f"rest_density=5_stiffness=0.05-{scenario_hash(m.toml)}"
    sc = tomllib.loads(m.toml)
    assert sc["ddr"]["rest_density"] == 5.0 and sc["simulation"]["substeps"] == 4
    again = expand(load_spec(tiny, varies=[("ddr.rest_density", [5.0, 10.0, 25.0]),
                                           ("ddr.stiffness", [0.05, 0.5])]))
    assert [x.run_id for x in again] == [x.run_id for x in members]  # stable ids
    assert len({x.run_id for x in members}) == 6

    zipped = expand(load_spec(tiny, varies=[("ddr.rest_density", [5.0, 25.0]),
                                            ("simulation.substeps", [4, 16])], zip_=True))
    assert [m.label for m in zipped] == ["rest_density=5_substeps=4",
                                         "rest_density=25_substeps=16"]

    seeded = expand(load_spec(tiny, sets=[("simulation.steps", 30)],
                              varies=[("ddr.rest_density", [5.0, 10.0])], seeds=3))
    # seeds are base seed + k: the tiny scenario's seed is 1
    assert [(m.params["ddr.rest_density"], m.seed) for m in seeded] == [
        (5.0, 1), (5.0, 2), (5.0, 3), (10.0, 1), (10.0, 2), (10.0, 3)]
    assert seeded[1].label == "rest_density=5_seed=2"
    assert all(tomllib.loads(m.toml)["simulation"]["steps"] == 30 for m in seeded)


def test_nested_and_indexed_keys(tiny):
    members = expand(load_spec(tiny, varies=[
        ("domain.size", [[40.0, 40.0], [80.0, 40.0]]), ("fluid.0.jitter", [0.0, 0.25])],
        zip_=True))
    assert [m.label for m in members] == ["size=40x40_jitter=0", "size=80x40_jitter=0.25"]
    sc = tomllib.loads(members[1].toml)
    assert sc["domain"]["size"] == [80.0, 40.0] and sc["fluid"][0]["jitter"] == 0.25


def test_sweep_file_series_sets_and_precedence(tmp_path, tiny):
    spec_file = tmp_path / "sweeps" / "s.toml"
    spec_file.parent.mkdir()
    spec_file.write_text("""\
base = "../tiny.toml"          # relative to this file
set = { "simulation.steps" = 30, ddr = { viscosity_linear = 0.1 } }
seeds = 2
[[series]]
name = "rho"
vary = { "ddr.rest_density" = [5.0, 25.0] }
set = { "simulation.substeps" = 16 }
[[series]]
name = "k"
mode = "zip"
vary = { "ddr.stiffness" = [0.05, 0.5], "simulation.output_every" = [10, 15] }
label = ["ddr.stiffness"]      # name members by these varied keys only
""")
    members = expand(load_spec(spec_file))
    assert [(m.series, m.label) for m in members] == [
        ("rho", "rest_density=5_seed=1"), ("rho", "rest_density=5_seed=2"),
        ("rho", "rest_density=25_seed=1"), ("rho", "rest_density=25_seed=2"),
        ("k", "stiffness=0.05_seed=1"), ("k", "stiffness=0.05_seed=2"),
        ("k", "stiffness=0.5_seed=1"), ("k", "stiffness=0.5_seed=2")]
    assert members[6].params == {"ddr.stiffness": 0.5, "simulation.output_every": 15}
    sc = [tomllib.loads(m.toml) for m in members]
    assert [s["simulation"]["substeps"] for s in sc] == [16, 16, 16, 16, 4, 4, 4, 4]
    assert all(s["simulation"]["steps"] == 30 and s["ddr"]["viscosity_linear"] == 0.1 for s in sc)
    # --set applies to every member and wins over the file's settings; --seeds over its seeds
    members = expand(load_spec(spec_file, sets=[("simulation.substeps", 2)], seeds=1))
    assert len(members) == 4
    assert {tomllib.loads(m.toml)["simulation"]["substeps"] for m in members} == {2}


def test_sweep_file_errors_name_file_and_key(tmp_path, tiny):
    bad = tmp_path / "bad.toml"
    bad.write_text("""\
base = "tiny.toml"
colour = "blue"
seeds = 0
[[series]]
name = "a"
mode = "grid"
vary = { "ddr.rest_density" = 5.0 }
[[series]]
name = "a"
mode = "zip"
vary = { "ddr.stiffness" = [0.05, 0.5], "simulation.substeps" = [4] }
extra = 1
""")
    r = sweep(bad, "--dry-run")
    assert r.exit_code == 2
    b = str(bad)
    assert r.stderr.splitlines() == [
        f"error: {b}: colour: unknown key (expected base, description, set, seeds, mode, vary, "
        f"label, series)",
        f"error: {b}: seeds: expected a positive integer, got 0",
        f"error: {b}: series.0.mode: expected \"product\" or \"zip\", got \"grid\"",
        f"error: {b}: series.0.vary.ddr.rest_density: expected a non-empty array of values, "
        f"got 5.0",
        f"error: {b}: series.1.extra: unknown key (expected name, mode, vary, set, label)",
        f"error: {b}: series.1.name: duplicate series name \"a\"",
    ]
    zipbad = tmp_path / "zip.toml"
    zipbad.write_text('base = "tiny.toml"\nmode = "zip"\n'
                      'vary = { "ddr.stiffness" = [0.05, 0.5], "simulation.substeps" = [4] }\n')
    r = sweep(zipbad, "--dry-run")
    assert r.exit_code == 2
    assert r.stderr == ("error: zip.toml vary: zip needs the same number of values on every "
                        "axis, got ddr.stiffness 2, simulation.substeps 1\n")
    missing = tmp_path / "missing.toml"
    missing.write_text('base = "nope.toml"\nvary = { "ddr.stiffness" = [0.05] }\n')
    r = sweep(missing, "--dry-run")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {missing}: base: {tmp_path / 'nope.toml'}: no such file "
                        f"(relative to the sweep file)\n")
    r = sweep(missing, "--vary", "ddr.stiffness=1,2")
    assert r.exit_code == 2
    assert "--vary cannot be combined with a sweep file" in r.stderr


def test_bad_members_exit_2_before_anything_runs(tmp_path, tiny):
    out = tmp_path / "out"
    r = sweep(tiny, "--vary", "ddr.rest_density=5,-1", "--vary", "ddr.stifness=1,2",
              "--set", "fluid.3.count=4", "--set", "simulation.steps=-3", "-o", out)
    assert r.exit_code == 2
    t = str(tiny)
    lines = r.stderr.splitlines()
    assert len(lines) == 4
    assert lines[0] == "error: --set fluid.3.count: no entry fluid.3 (fluid has 1)"
    # the middle of a validation line is the scenario loader's wording
    assert lines[1].startswith(f"error: {t}: simulation.steps: ")
    assert lines[1].endswith(", got -3 (set by --set)")
    assert lines[2] == f"error: {t}: ddr.stifness: unknown key (did you mean stiffness?) (set by --vary)"
    assert lines[3].startswith(f"error: {t}: ddr.rest_density: ")
    assert lines[3].endswith(", got -1 (set by --vary)")
    assert not out.exists()  # nothing created, nothing run
    r = sweep(tiny, "--vary", "ddr.stiffness=0.05,0.5", "--vary", "ddr.rest_density=5",
              "--zip", "-o", out)
    assert r.exit_code == 2
    assert r.stderr == ("error: --zip: zip needs the same number of values on every axis, "
                        "got ddr.stiffness 2, ddr.rest_density 1\n")
    r = sweep(tiny, "--vary", "ddr.stiffness=0.05,0.05", "-o", out)
    assert r.exit_code == 2 and "two members resolve to the same scenario" in r.stderr
    r = sweep(tiny, "--vary", "simulation.seed=1,2", "--seeds", "2", "-o", out)
    assert r.exit_code == 2
    assert r.stderr == "error: --seeds: --vary varies simulation.seed; use one of them\n"
    r = sweep(tiny, "--vary", "ddr.stiffness", "-o", out)
    assert r.exit_code == 2
    assert r.stderr == "error: --vary ddr.stiffness: expected KEY=VALUE\n"
    assert not out.exists()


def test_dry_run_lists_members(tiny):
    r = sweep(tiny, "--vary", "ddr.rest_density=5,10", "--seeds", "2", "--dry-run")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert [x.rsplit("-", 1)[0] for x in lines[:-1]] == [
        "rest_density=5_seed=1", "rest_density=5_seed=2",
        "rest_density=10_seed=1", "rest_density=10_seed=2"]
    assert lines[-1] == "4 members; nothing run (--dry-run)"


def test_thesis_figures_file_expands():
    members = expand(load_spec(FIGURES))
    by_series: dict[str, list] = {}
    for m in members:
        by_series.setdefault(m.series, []).append(m)
    assert list(by_series) == ["rest_density", "stiffness", "gravity"]
    assert [m.params["ddr.rest_density"] for m in by_series["rest_density"]] == [5.0, 10.0, 25.0]
    assert [m.params["ddr.stiffness"] for m in by_series["stiffness"]][-2:] == [0.05, 0.5]
    assert [m.params["ddr.gravity"] for m in by_series["gravity"]][0] == 0.00981
    assert [m.params["ddr.gravity"] for m in by_series["gravity"]][-1] == 0.981
    ref = tomllib.loads((ROOT / "scenarios" / "thesis.toml").read_text())
    for m in members:
        sc = tomllib.loads(m.toml)
        assert sc["simulation"]["steps"] == 3000
        for key in ("region", "count", "spacing", "jitter"):  # the reference's block
            assert sc["fluid"][0][key] == ref["fluid"][0][key]
    assert [m.label for m in members] == [
        "rest_density=5", "rest_density=10", "rest_density=25", "stiffness=0.05",
        "stiffness=0.5", "gravity=0.00981", "gravity=0.981"]


# --- running --------------------------------------------------------------------------------

def test_failure_isolation_pool_summary_and_contact_sheet(tmp_path, tiny):
    """k = 5 at one sub-step diverges at step 1; the others complete; exit 1 at the end.
    --jobs 2 runs members in spawned worker processes."""
    out = tmp_path / "study"
    r = sweep(tiny, "--vary", "ddr.stiffness=0.005,5", "--vary", "ddr.rest_density=8,10",
              "--set", "simulation.substeps=1", "--jobs", "2", "-o", out)
    assert r.exit_code == 1, r.output
    rows = {m["label"]: m for m in manifest_rows(out)}
    assert [m["status"] for m in rows.values()] == ["completed", "completed", "diverged",
                                                   "diverged"]
    bad = [rows["stiffness=5_rest_density=8"], rows["stiffness=5_rest_density=10"]]
    assert all(b["error"].startswith("diverged at step 1: displacement ") for b in bad)
    lines = r.stderr.splitlines()
    assert lines[:2] == [f"{b['run_id']}: {b['error']}" for b in bad]
    assert lines[2] == (f"2 of 4 members failed: {bad[0]['run_id']} (diverged), "
                        f"{bad[1]['run_id']} (diverged)")
    pids = {m["pid"] for m in rows.values()}
    assert os.getpid() not in pids
    # every member is an ordinary run file, readable alone
    good = rows["stiffness=0.005_rest_density=10"]
    with Trajectory(out / good["path"]) as tr:
        assert tr.status == "completed" and tr.n_frames == 4
        stored = tr.scenario_toml
    assert tomllib.loads(stored)["ddr"]["stiffness"] == 0.005
    assert (out / "scenarios" / f"{good['run_id']}.toml").read_text() == stored
    # same file as a serial run in this process
    serial = tmp_path / "serial"
    members = expand(load_spec(tiny, sets=[("simulation.substeps", 1)],
                               varies=[("ddr.stiffness", [0.005])]))
    res = run_sweep(members, serial, contact_sheet=False)
    assert not res.failed and res.manifest.rows[members[0].run_id]["pid"] == os.getpid()
    assert members[0].toml == stored
    assert same_files(serial / "runs" / f"{members[0].run_id}.h5", out / good["path"])
    # summary: one row per member with its parameters and end-state metrics
    summary = {row["run_id"]: row for row in read_summary(out / "summary.csv")}
    assert len(summary) == 4
    row = summary[good["run_id"]]
    assert row["ddr.stiffness"] == 0.005 and row["ddr.rest_density"] == 10.0
    assert row["seed"] == 1.0 and row["status"] == "completed"
    metrics = member_metrics(out / good["path"])
    for k in ("kinetic_energy", "mean_density", "max_density", "mean_nn_distance",
              "occupied_area", "height_p98", "outside_box", "ke_cv", "height_p98_mean",
              "height_p98_std", "energy_growth", "energy_growth_max"):
        assert row[k] == pytest.approx(metrics[k], rel=1e-8), k
    assert row["particle_steps_per_s"] > 0 and row["wall_time_s"] > 0
    assert summary[bad[0]["run_id"]]["status"] == "diverged"
    png = out / "contact_sheet.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # re-running retries the diverged members only
    r = sweep(tiny, "--vary", "ddr.stiffness=0.005,5", "--vary", "ddr.rest_density=8,10",
              "--set", "simulation.substeps=1", "-o", out, "--no-contact-sheet")
    assert r.exit_code == 1
    rows2 = {m["label"]: m for m in manifest_rows(out)}
    assert [m["reused"] for m in rows2.values()] == [True, True, False, False]


def test_occupied_area_counts_cells():
    import numpy as np

    x = np.array([[0.1, 0.1], [0.2, 0.9], [2.5, 0.5], [2.6, 0.6]])
    assert occupied_area(x, 1.0) == 2.0
    assert occupied_area(x, 0.5) == 3 * 0.25


def test_out_dir_must_be_a_sweep_folder(tmp_path, tiny):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    r = sweep(tiny, "-o", other)
    assert r.exit_code == 2
    assert r.stderr == (f"error: {other}: folder exists, is not empty and holds no "
                        f"manifest.json; choose another -o\n")


def _sweep_subprocess(args: list[str]) -> subprocess.Popen:
    code = ("from sphcli.cli import main\n"
            "from sphcli.cli.sweep_cmds import sweep_command\n"
            "main.add_command(sweep_command)\n"
            "main()\n")
    return subprocess.Popen([sys.executable, "-c", code, "sweep", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def _wait_first_completed(out: Path, proc: subprocess.Popen, timeout: float = 60) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            rows = manifest_rows(out)
            if rows and rows[0]["status"] == "completed":
                return
        except Exception:
            pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("first member did not complete")


def test_resume_after_kill_and_after_sigterm(tmp_path, tiny):
    """Kill -9 mid-sweep, then SIGTERM mid-sweep, then finish: completed members are never
    recomputed and the result equals an uninterrupted sweep."""
    args = ["--vary", "simulation.seed=1,2,3", "--vary", "simulation.steps=40,1500,1500",
            "--zip", "--threads", "1", "--quiet", "--no-contact-sheet"]
    out = tmp_path / "resumed"
    proc = _sweep_subprocess([str(tiny), *args, "-o", str(out)])
    _wait_first_completed(out, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    rows = manifest_rows(out)
    first = out / rows[0]["path"]
    stamp = (first.stat().st_ino, first.stat().st_mtime_ns)
    assert [r["status"] for r in rows][1:] != ["completed", "completed"], "sweep too fast to kill"
    # graceful stop: the running member flushes an "interrupted" file, exit 130
    proc = _sweep_subprocess([str(tiny), *args, "-o", str(out)])
    t0 = time.monotonic()  # the new process rewrites the manifest just before it runs
    while read_manifest(out)["sweep_process"]["pid"] != proc.pid:
        assert proc.poll() is None and time.monotonic() - t0 < 60, proc.communicate()
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.decode().splitlines()[-1] == (
        f"interrupted: 1 of 3 members complete in {out}; run the same command again to resume")
    rows = manifest_rows(out)
    assert rows[0]["status"] == "completed" and rows[2]["status"] == "pending"
    # the signal lands while the second member runs (it flushes an "interrupted" file) or
    # just before it starts (it stays pending)
    assert rows[1]["status"] in ("interrupted", "pending")
    if rows[1]["status"] == "interrupted":
        with Trajectory(out / rows[1]["path"]) as tr:
            assert tr.status == "interrupted" and tr.n_frames > 0
    assert (first.stat().st_ino, first.stat().st_mtime_ns) == stamp
    r = sweep(tiny, *args[:-2], "-o", out)
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith(f"3 members completed in {out} (")
    assert (first.stat().st_ino, first.stat().st_mtime_ns) == stamp  # not recomputed
    ref = tmp_path / "reference"
    r = sweep(tiny, *args, "-o", ref)
    assert r.exit_code == 0, r.output
    for row in manifest_rows(ref):
        assert same_files(ref / row["path"], out / row["path"]), row["run_id"]
    assert (out / "summary.csv").exists()


@pytest.mark.parametrize("how", ["stopped", "killed"])
def test_a_member_with_a_checkpoint_continues_from_it(tmp_path, tiny, how):
    """A stopped member (a stop saves a checkpoint) and a killed one (an exception in the
    middle: only the periodic checkpoints of --checkpoint-every) continue from their
    checkpoint when the sweep runs again, not from step 0, and end identical to an
    uninterrupted sweep."""
    from sphcli.run.runner import resume_point

    members = expand(load_spec(tiny, sets=[("simulation.steps", 400)],
                               varies=[("simulation.seed", [1, 2])]))
    ref = run_sweep(members, tmp_path / "ref", threads=1, contact_sheet=False)
    assert not ref.failed
    calls = {"n": 0}

    def stop_midway():  # the sweep asks once per member, the driver once per chunk
        calls["n"] += 1
        if calls["n"] < 12:
            return False
        if how == "killed":
            raise KeyboardInterrupt
        return True

    out = tmp_path / "out"
    if how == "killed":
        with pytest.raises(KeyboardInterrupt):
            run_sweep(members, out, threads=1, contact_sheet=False, should_stop=stop_midway,
                      checkpoint_every=50)
    else:
        outcome = run_sweep(members, out, threads=1, contact_sheet=False,
                            should_stop=stop_midway)
        assert outcome.interrupted
    first = out / "runs" / f"{members[0].run_id}.h5"
    with Trajectory(first) as tr:
        assert tr.status == "interrupted"  # an exception records the outcome, saves no state
        frames_then = tr.n_frames
    start = resume_point(first, members[0].toml)
    assert start is not None and 0 < start < 400
    if how == "killed":
        assert start % 50 == 0  # a periodic checkpoint
    assert resume_point(first, members[1].toml) is None  # another scenario's checkpoint
    again = run_sweep(members, out, threads=1, contact_sheet=False)
    assert not again.failed and again.ran == 2
    rows = {r["run_id"]: r for r in manifest_rows(out)}
    assert rows[members[0].run_id]["resumed_from_step"] == start
    with Trajectory(first) as tr:
        assert tr.attrs["resumes"] == 1 and tr.n_frames > frames_then
    for m in members:
        assert same_files(tmp_path / "ref" / "runs" / f"{m.run_id}.h5",
                          out / "runs" / f"{m.run_id}.h5"), m.run_id


def test_cli_checkpoint_every_reaches_the_members(tmp_path, tiny):
    out = tmp_path / "ck"
    r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "--checkpoint-every", "25",
              "--threads", "1", "-o", out, "--no-contact-sheet", "--quiet")
    assert r.exit_code == 0, r.output
    for row in manifest_rows(out):
        with Trajectory(out / row["path"]) as tr:
            assert tr.checkpoint_every == 25
            steps = [c.step for c in tr.checkpoints()]
            assert len(steps) == 2 and steps[0] == 60 and 25 <= steps[1] < 60
    r = sweep(tiny, "--checkpoint-every", "0", "-o", tmp_path / "zero")
    assert r.exit_code == 2 and "--checkpoint-every" in r.output


def test_dask_identical_to_local(tmp_path, tiny):
    """--dask local (a LocalCluster of worker processes) and --dask tcp://... (an existing
    cluster) write the same files as a local run, from other processes."""
    from distributed import LocalCluster

    members = expand(load_spec(tiny, varies=[("ddr.rest_density", [8.0, 10.0])]))
    local = run_sweep(members, tmp_path / "local", contact_sheet=False)
    assert not local.failed
    r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "--dask", "local", "--jobs", "2",
              "-o", tmp_path / "dask", "--no-contact-sheet")
    assert r.exit_code == 0, r.output
    assert r.stderr.startswith("dask: scheduler tcp://127.0.0.1:")
    assert r.stderr.endswith(", 2 workers\n")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "--dask", cluster.scheduler_address,
                  "-o", tmp_path / "tcp", "--no-contact-sheet", "--quiet")
        assert r.exit_code == 0, r.output
    for name in ("dask", "tcp"):
        rows = manifest_rows(tmp_path / name)
        assert all(row["status"] == "completed" for row in rows)
        pids = {row["pid"] for row in rows}
        assert None not in pids and os.getpid() not in pids
        for m in members:
            assert same_files(tmp_path / "local" / "runs" / f"{m.run_id}.h5",
                              tmp_path / name / "runs" / f"{m.run_id}.h5"), (name, m.run_id)


def test_cli_success_line_and_quiet(tmp_path, tiny):
    out = tmp_path / "ok"
    r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "--threads", "1", "-o", out)
    assert r.exit_code == 0, r.output
    assert r.stdout == (f"2 members completed in {out} (2 run, 0 already complete); summary "
                        f"{out / 'summary.csv'}; contact sheet {out / 'contact_sheet.png'}\n")
    assert r.stderr == ""  # no progress bar when stderr is not a terminal
    r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "-o", out, "--quiet")
    assert r.exit_code == 0 and r.output == ""
    assert [m["reused"] for m in manifest_rows(out)] == [True, True]
    data = json.loads((out / "manifest.json").read_text())
    assert data["varied"] == ["ddr.rest_density"] and data["source"] == str(tiny)


# --- the thesis figures, small ----------------------------------------------------------------

SMALL_BASE = """\
[simulation]
steps = 400
output_every = 10
seed = 1
substeps = 4

[domain]
size = [50.0, 50.0]

[[fluid]]
region = [10.0, 0.0, 30.0, 50.0]
count = 150
spacing = "rest"
jitter = 0.5

[ddr]
radius = 6.0
rest_density = 10.0
stiffness = 0.05
near_stiffness = 0.05
gravity = 0.00981
wall_response = 0.3333333333333333

[output]
fields = ["velocity", "density"]
"""

# scenarios/sweeps/thesis_figures.toml (same series and sub-steps) with 150 particles in a
# 50 x 50 box for 400 steps
SMALL_FIGURES = """\
base = "small.toml"
[[series]]
name = "rest_density"
mode = "zip"
label = ["ddr.rest_density"]
vary = { "ddr.rest_density" = [5.0, 10.0, 25.0], "simulation.substeps" = [4, 4, 8] }
[[series]]
name = "stiffness"
mode = "zip"
label = ["ddr.stiffness"]
vary = { "ddr.stiffness" = [0.05, 0.5], "simulation.substeps" = [4, 9] }
[[series]]
name = "gravity"
mode = "zip"
label = ["ddr.gravity"]
vary = { "ddr.gravity" = [0.00981, 0.981], "ddr.wall_response" = [0.3333333333333333, 10.0], "simulation.substeps" = [4, 6] }
"""


def test_thesis_figure_trends_small(tmp_path):
    """The trends the thesis reports, measured from the member files (docs/sweeps.md has the
    full-size numbers)."""
    (tmp_path / "small.toml").write_text(SMALL_BASE)
    (tmp_path / "figs.toml").write_text(SMALL_FIGURES)
    out = tmp_path / "figs"
    r = sweep(tmp_path / "figs.toml", "-o", out, "--threads", "1")
    assert r.exit_code == 0, r.output
    rows = {row["run_id"].rsplit("-", 1)[0]: row for row in read_summary(out / "summary.csv")}
    assert len(rows) == 7 and all(row["status"] == "completed" for row in rows.values())
    rho5, rho10, rho25 = (rows[f"rest_density={v}"] for v in (5, 10, 25))
    ref = rows["stiffness=0.05"]
    k = rows["stiffness=0.5"]
    g = rows["gravity=0.981"]
    # the three reference members are one scenario
    assert rows["gravity=0.00981"]["kinetic_energy"] == ref["kinetic_energy"]
    assert ref["kinetic_energy"] == rho10["kinetic_energy"]
    nn = "mean_nn_distance"
    # figures 5-7: higher rest density packs tighter
    assert rho5[nn] > 1.2 * rho10[nn] and rho10[nn] > 1.3 * rho25[nn]
    assert rho5["mean_density"] < rho10["mean_density"] < rho25["mean_density"]
    # figures 8-9: k = 0.5 (larger repulsion) makes the liquid hot, bouncing and taller. On
    # this model it does not spread it: area and neighbour distance decrease (docs/sweeps.md, "The thesis figures")
    assert k["kinetic_energy"] > 5 * ref["kinetic_energy"]
    assert k["height_p98_std"] > 2 * ref["height_p98_std"]
    # taller on average over the second half (the last frame alone catches the bouncing
    # liquid at a random phase: 0.97x after a last-bit change of the kernels, 1.18x on average)
    assert k["height_p98_mean"] > 1.1 * ref["height_p98_mean"]
    assert k[nn] < ref[nn] and k["occupied_area"] < ref["occupied_area"]
    # figures 10-11: 100x gravity loses liquid character: much hotter, dilute, spread
    assert g["kinetic_energy"] > 5 * ref["kinetic_energy"]
    assert g["mean_density"] < 0.8 * ref["mean_density"]
    assert g[nn] > 1.1 * ref[nn] and g["occupied_area"] > 1.4 * ref["occupied_area"]
    assert g["height_p98_std"] > ref["height_p98_std"]


def test_prepare_then_run_members_elsewhere(tmp_path, tiny):
    """--prepare writes the folder only; a member run by `sphcli run` from its scenario file
    (a Slurm array task, say) counts as complete for the next sweep."""
    from sphcli.models import load_scenario
    from sphcli.run.runner import run_to_file

    out = tmp_path / "prep"
    r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "-o", out, "--prepare")
    assert r.exit_code == 0, r.output
    assert r.stdout == (f"2 members prepared in {out} (0 already complete); run each with: "
                        f"sphcli run {out}/scenarios/<run id>.toml -o {out}/runs/<run id>.h5 "
                        f"--force\n")
    rows = manifest_rows(out)
    assert [row["status"] for row in rows] == ["pending", "pending"]
    assert not any((out / "runs").iterdir())
    first = rows[0]["run_id"]
    run_to_file(load_scenario(out / "scenarios" / f"{first}.toml"), out / "runs" / f"{first}.h5",
                threads=1)
    r = sweep(tiny, "--vary", "ddr.rest_density=8,10", "-o", out, "--no-contact-sheet")
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith(f"2 members completed in {out} (1 run, 1 already complete)")


def test_progress_bar_counts(monkeypatch):
    import io

    from sphcli.cli.sweep_cmds import _SweepProgress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr(sys, "stderr", err)
    bar = _SweepProgress(enabled=sys.stderr.isatty())
    bar.start(3, 1)  # one member already complete
    bar.result({"status": "completed"})
    bar.result({"status": "diverged"})
    bar.close()
    text = err.getvalue()
    assert "3/3" in text and "done 2, failed 1" in text
