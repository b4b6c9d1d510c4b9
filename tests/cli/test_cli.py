"""CLI: exact messages and exit codes (click's CliRunner), every scenario runs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sphcli import __version__
from sphcli.cli import main
from tests.helpers import invoke

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))




def test_version():
    r = invoke("--version")
    assert r.exit_code == 0 and r.output.strip() == f"sphcli, version {__version__}"


@pytest.mark.parametrize("name", sorted(main.commands))
def test_every_command_has_help_with_an_example(name):
    r = invoke(name, "--help")
    assert r.exit_code == 0
    assert "Example" in r.output and f"sphcli {name}" in r.output


def test_python_dash_m():
    r = subprocess.run([sys.executable, "-m", "sphcli", "--version"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "sphcli, version" in r.stdout


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_a_few_steps(path, tmp_path):
    out = tmp_path / "o.h5"
    r = invoke("run", path, "-o", out, "--steps", 3, "-q")
    assert r.exit_code == 0, r.output
    r = invoke("inspect", out, "--json")
    info = json.loads(r.output)
    assert info["completed"] and info["frames"] == 2 and info["steps"] == [0, 3]


def test_run_summary_and_inspect(tmp_path):
    out = tmp_path / "t.h5"
    r = invoke("run", THESIS, "-o", out, "--steps", 20, "--set", "ddr.rest_density=25",
               "--threads", 1)
    assert r.exit_code == 0
    assert r.output.startswith(f"wrote 3 frames of 500 particles (20 steps) to {out} in ")
    first, drift = r.output.splitlines()
    assert first.endswith("particle-steps/s)")
    assert drift.startswith("energy drift (relative to step 0, energy = ")
    r = invoke("inspect", out)
    assert r.exit_code == 0
    lines = r.output.splitlines()
    assert lines[0] == f"{out}: model ddr, status completed (completed: yes)"
    assert lines[1] == "particles: fluid 500"
    assert lines[2] == "frames: 3 (steps 0..20, time 0..20)"
    info = json.loads(invoke("inspect", out, "--json").output)
    assert info["threads"] == 1 and "rest_density = 25" in _scenario_text(out)


def _scenario_text(path):
    from sphcli.io.reader import Trajectory

    with Trajectory(path) as tr:
        return tr.scenario_toml


def test_existing_output_needs_force(tmp_path):
    out = tmp_path / "t.h5"
    assert invoke("run", THESIS, "-o", out, "--steps", 2, "-q").exit_code == 0
    before = out.read_bytes()
    r = invoke("run", THESIS, "-o", out, "--steps", 2, "-q")
    assert r.exit_code == 2
    assert r.output == f"error: {out}: output exists; pass --force to overwrite it\n"
    assert out.read_bytes() == before
    assert invoke("run", THESIS, "-o", out, "--steps", 2, "-q", "--force").exit_code == 0


def test_bad_scenario_exit_2_all_errors(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[simulation]\nsteps = -1\nfoo = 1\n[[fluid]]\nregion = [0.0, 0.0, 1.0, 1.0]\ncount = 4\n')
    r = invoke("validate", p)
    assert r.exit_code == 2
    assert r.output == (f"error: {p}: simulation.steps: expected >= 0, got -1\n"
                        f"error: {p}: simulation.foo: unknown key\n")
    r = invoke("run", p, "-o", tmp_path / "x.h5")
    assert r.exit_code == 2 and not (tmp_path / "x.h5").exists()


def test_bad_set_exit_2():
    r = invoke("run", THESIS, "--set", "ddr.stiffness")
    assert r.exit_code == 2
    assert r.output == "error: --set ddr.stiffness: expected KEY=VALUE\n"
    r = invoke("validate", THESIS, "--set", "ddr.k=1")
    assert r.output == f"error: {THESIS}: ddr.k: unknown key (set by --set)\n"


def test_validate_prints_resolved_scenario():
    r = invoke("validate", THESIS, "--set", "ddr.stiffness=0.02")
    assert r.exit_code == 0
    import tomllib

    doc = tomllib.loads(r.output)
    assert doc["ddr"]["stiffness"] == 0.02 and doc["simulation"]["substeps"] == 32
    assert doc["output"]["compression"] == "gzip"  # defaults are filled in


def test_missing_and_foreign_files_exit_2(tmp_path):
    r = invoke("inspect", tmp_path / "nope.h5")
    assert r.exit_code == 2 and r.output == f"error: {tmp_path / 'nope.h5'}: no such file\n"
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    r = invoke("inspect", junk)
    assert r.exit_code == 2
    assert r.output == f"error: {junk}: not an HDF5 file (or truncated/corrupt)\n"
    import h5py

    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    r = invoke("compare", other, other)
    assert r.exit_code == 2 and r.output == f"error: {other}: not an H5MD file (no /h5md group)\n"


def test_compare_tolerances_and_exit_codes(tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    invoke("run", THESIS, "-o", a, "--steps", 10, "-q")
    invoke("run", THESIS, "-o", b, "--steps", 10, "-q", "--set", "ddr.stiffness=0.0500001")
    r = invoke("compare", a, a, "--exact")
    assert r.exit_code == 0 and r.output.splitlines()[-1] == "11 fields compared (exact): 0 differ"
    r = invoke("compare", a, b, "--exact")
    assert r.exit_code == 1 and "DIFF particles/fluid/position/value" in r.output
    r = invoke("compare", a, b, "--rtol", "0", "--atol", "1.0")
    assert r.exit_code == 0, r.output


def test_diverging_scenario_exits_3_and_keeps_frames(tmp_path):
    out = tmp_path / "d.h5"
    r = invoke("run", THESIS, "-o", out, "--set", "simulation.substeps=1", "--steps", 500,
               "--set", "simulation.output_every=1", "-q")
    assert r.exit_code == 3
    first = r.output.splitlines()[0]
    assert first.startswith("diverged at step ") and " - " in first
    assert "simulation.substeps" in first
    info = json.loads(invoke("inspect", out, "--json").output)
    assert info["status"] == "diverged" and not info["completed"]
    assert info["frames"] >= 2 and info["divergence"] == first
    import numpy as np

    from sphcli.io.reader import Trajectory

    with Trajectory(out) as tr:
        assert all(np.all(np.isfinite(tr.positions(k))) for k in range(tr.n_frames))
        assert tr.divergence["particle_ids"]


def test_unwritable_output(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "file").write_text("x")
    r = invoke("run", THESIS, "-o", ro / "file" / "t.h5", "--steps", 1, "-q")
    assert r.exit_code == 2 and r.output.startswith(f"error: {ro / 'file' / 't.h5'}: cannot write output")
