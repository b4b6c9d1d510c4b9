"""`--set simulation.model=dfsph` on a wcsph scene without sph.h_factor (issue 18): dfsph
resolves its own default smoothing length (1.3 dx), not the [sph] table's Wendland 2 dx,
which leaked here (2 particles by t = 1 s at dx 0.04, wall penetration 0.027 m; 1.3 dx: none).
The resolved scenario written into the file and into a sweep member says so, and the run is
the one with h_factor = 1.3 given, bit for bit."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from sphcli.io.reader import Trajectory
from sphcli.sweep.expand import expand, spec_from_scenario
from tests.helpers import invoke_caught as invoke

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
SMALL = ["--set", "simulation.model=dfsph", "--set", "simulation.spacing=0.04", "--set",
         "simulation.t_end=1.0", "--threads", 1, "--force"]


def test_dfsph_on_the_wcsph_dam_break_takes_its_own_h_and_does_not_leak(tmp_path):
    out = tmp_path / "db.h5"
    r = invoke("run", DAM, *SMALL, "-o", out)
    assert r.exit_code == 0, r.output
    with Trajectory(out) as tr:
        doc = tomllib.loads(tr.scenario_toml)
        leaks = tr.observable("leaks")[1]
        depth = tr.observable("wall_penetration")[1]
    assert doc["sph"]["h_factor"] == 1.3
    assert float(np.max(leaks)) == 0
    assert float(np.max(depth)) == 0.0
    given = tmp_path / "given.h5"
    r = invoke("run", DAM, *SMALL, "--set", "sph.h_factor=1.3", "-o", given)
    assert r.exit_code == 0, r.output
    r = invoke("compare", out, given, "--exact")
    assert r.exit_code == 0, r.output


def test_a_sweep_member_writes_dfsph_s_h_and_wcsph_keeps_its_own():
    """The members' resolved scenarios, as `sphcli sweep` writes them (the expansion alone:
    `sweep --prepare` also estimates the cost, which compiled a wcsph calibration scene,
    150 s of a cold cache)."""
    spec = spec_from_scenario(DAM, varies=[("simulation.model", ["wcsph", "dfsph"])])
    h = {}
    for member in expand(spec):
        doc = tomllib.loads(member.toml)
        h[doc["simulation"]["model"]] = doc["sph"]["h_factor"]
    assert h == {"wcsph": 2.0, "dfsph": 1.3}


def test_a_kernel_dfsph_is_not_validated_with_is_bad_input(tmp_path):
    """The quintic spline (wcsph's) blew up or divided by zero in dfsph's tank: one line,
    exit 2, before anything runs."""
    out = tmp_path / "q.h5"
    r = invoke("run", DAM, "--set", "simulation.model=dfsph", "--set", "sph.kernel=quintic",
               "-o", out)
    assert r.exit_code == 2
    assert r.output == (f"error: {DAM}: sph.kernel: expected one of wendland, cubic, gaussian, "
                        "poly6_spiky for simulation.model = \"dfsph\", got \"quintic\" "
                        "(dfsph's solve with it is not validated: docs/models/dfsph.md) "
                        "(set by --set)\n")
    assert not out.exists()


def test_a_time_step_below_the_floor_stops_the_run_as_diverged(tmp_path):
    """A blowing-up solve shrinks the adaptive dt without bound (the quintic tank: 3e-7 s, a
    run that never ended). Below dfsph.dt_min the run stops with exit 3 and says why; here
    the floor is forced up to 0.002 s with cfl = 0.1, so the speed step 0.1 dx / |v|max falls
    below it once the column's fastest particle passes 2 m/s (at step 46, t = 0.106 s)."""
    out = tmp_path / "floor.h5"
    r = invoke("run", DAM, *SMALL, "--set", "dfsph.cfl=0.1", "--set", "dfsph.dt_min=0.002",
               "-o", out)
    assert r.exit_code == 3, r.output
    assert ("diverged at step 46 (t = 0.106155 s): the time step fell to 0.00195 s (cfl "
            "limit; fastest particle 49 at 2.05 m/s), below dfsph.dt_min = 0.002 s - a solve "
            "that blows up shrinks the step") in r.output, r.output
    assert "Traceback" not in r.output
    with Trajectory(out) as tr:
        assert tr.times()[-1] < 0.11


def test_a_floor_above_the_cap_is_bad_input(tmp_path):
    r = invoke("run", DAM, *SMALL, "--set", "dfsph.dt_min=0.003", "-o", tmp_path / "x.h5")
    assert r.exit_code == 2
    assert r.output.strip().endswith("dfsph.dt_min: expected a floor below dfsph.dt_max = "
                                     "0.0025 s, got 0.003 s (set by --set)"), r.output
