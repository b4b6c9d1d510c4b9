"""`sphcli run` and the heating criterion (ddr.heating_limit, ddr.on_heating): the drift
line, the one-line warning (exit 0) and the heating stop (exit 3), each message checked
against the energy series stored in the run's own file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sphcli.io.reader import Trajectory
from sphcli.sweep.summary import member_metrics
from tests.helpers import THESIS, invoke

# The thesis scene at its old 4 sub-steps heats: +2.1 % energy by step 1000 (measured); a
# limit of 0.5 % is crossed within 600 steps (a few seconds).
HOT = ["--steps", 600, "--threads", 1, "--set", "simulation.substeps=4",
       "--set", "ddr.heating_limit=0.005"]


def growth_series(path):
    with Trajectory(path) as tr:
        steps = tr.steps()
        e = np.asarray(tr.observable("energy")[1], np.float64)
    return steps, (e - e[0]) / abs(e[0]), e[0]


def pct(g):
    return f"{100 * g:+.3g} %"


def test_warn_prints_one_line_and_exits_0(tmp_path):
    out = tmp_path / "w.h5"
    r = invoke("run", THESIS, "-o", out, *HOT)
    assert r.exit_code == 0, r.output
    steps, g, e0 = growth_series(out)
    first = int(np.argmax(g > 0.005))
    assert g[first] > 0.005 and first > 0  # it did heat, after the start
    assert r.stderr == (
        f"warning: heating from step {steps[first]}: energy grew {pct(g[first])} above its "
        f"value at step 0 (> ddr.heating_limit = 0.005); at the end {pct(g[-1])} (max "
        f"{pct(g.max())}) - raise simulation.substeps; ddr.on_heating = \"stop\" stops such "
        f"a run\n")
    lines = r.stdout.splitlines()
    assert lines[0].startswith(f"wrote {len(steps)} frames of 500 particles (600 steps)")
    assert lines[1] == (f"energy drift (relative to step 0, energy = {e0:.6g}): {pct(g[-1])} "
                        f"at the last frame, max |drift| {100 * np.abs(g).max():.3g} %")
    with Trajectory(out) as tr:
        summary = json.loads(tr.attrs["summary"]) if "summary" in tr.attrs else None
    if summary is not None:
        assert summary["conserved"]["heating_step"] == steps[first]
    # a sweep's summary.csv carries the same drift (sweep/summary.py)
    metrics = member_metrics(out)
    assert metrics["energy_growth"] == pytest.approx(g[-1], rel=1e-9)
    assert metrics["energy_growth_max"] == pytest.approx(g.max(), rel=1e-9)


def test_warn_is_printed_even_when_quiet(tmp_path):
    r = invoke("run", THESIS, "-o", tmp_path / "q.h5", "-q", *HOT)
    assert r.exit_code == 0
    assert r.stdout == ""
    assert r.stderr.startswith("warning: heating from step ")


def test_stop_exits_3_and_names_the_key(tmp_path):
    out = tmp_path / "s.h5"
    r = invoke("run", THESIS, "-o", out, *HOT, "--set", 'ddr.on_heating="stop"')
    assert r.exit_code == 3, r.output
    steps, g, e0 = growth_series(out)
    assert g[-1] > 0.005 and np.all(g[:-1] <= 0.005)  # stopped at the first frame over it
    lines = r.stderr.splitlines()
    assert lines[0] == (f"heating at step {steps[-1]}: energy grew {pct(g[-1])} above its value "
                        f"at step 0 (> ddr.heating_limit = 0.005) - raise simulation.substeps; "
                        f"ddr.on_heating = \"warn\" lets it run on")
    assert lines[1] == f"kept {len(steps)} frames in {out}"
    with Trajectory(out) as tr:
        assert tr.status == "diverged"
        assert tr.divergence["criterion"] == "heating"
        assert tr.divergence["message"] == lines[0]
    # resuming it is refused in one line that says why it stopped (not "diverged")
    r = invoke("resume", out)
    assert r.exit_code == 2
    assert r.output == (f"error: {out}: the run stopped heating ({lines[0]}); resuming "
                        f"would heat again\n")


def test_no_warning_below_the_limit(tmp_path):
    r = invoke("run", THESIS, "-o", tmp_path / "c.h5", "--steps", 100, "--threads", 1)
    assert r.exit_code == 0
    assert r.stderr == ""
    assert r.stdout.splitlines()[1].startswith("energy drift (relative to step 0, energy = ")


@pytest.mark.parametrize("key,value,message", [
    ("ddr.on_heating", '"halt"', "expected 'warn' or 'stop', got \"halt\""),
    ("ddr.heating_limit", "-0.1", "expected >= 0, got -0.1"),
])
def test_bad_heating_keys_exit_2(key, value, message):
    r = invoke("validate", THESIS, "--set", f"{key}={value}")
    assert r.exit_code == 2
    assert r.output == f"error: {THESIS}: {key}: {message} (set by --set)\n"


def test_resume_keeps_the_reference_and_the_heating_step(tmp_path):
    """A run stopped before it heats and resumed reports the same drift, reference and
    heating step as the uninterrupted run (the kept frames reseed the track)."""
    from sphcli.models import load_scenario
    from sphcli.run.runner import resume_file, run_to_file
    from tests.helpers import stop_after

    sets = [("simulation.steps", 600), ("simulation.substeps", 4),
            ("ddr.heating_limit", 0.005), ("fluid.0.count", 200)]
    whole = run_to_file(load_scenario(THESIS, sets), tmp_path / "a.h5", threads=1, xdmf=False)
    progress, stop = stop_after(150)
    part = run_to_file(load_scenario(THESIS, sets), tmp_path / "b.h5", threads=1, xdmf=False,
                       progress_factory=progress, should_stop=stop)
    assert part.status == "interrupted" and part.extra["conserved"].heating_step is None
    rest = resume_file(tmp_path / "b.h5", threads=1, xdmf=False)
    a, b = whole.extra["conserved"].summary(), rest.extra["conserved"].summary()
    assert a["heating_step"] is not None and a["heating_step"] > 150
    assert a == b
    assert whole.extra["heating_warning"] == rest.extra["heating_warning"]
