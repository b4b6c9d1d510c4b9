"""Long validation runs (`make validate`, excluded from `make test`): the shipped thesis
figures sweep at full size reproduces the thesis's trends (numbers in docs/sweeps.md)."""

import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.sweep import read_summary

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.validate
def test_thesis_figures_full_size(tmp_path):
    out = tmp_path / "figs"
    jobs = str(min(2, os.cpu_count() or 1))
    r = CliRunner().invoke(main, ["sweep", str(ROOT / "scenarios/sweeps/thesis_figures.toml"),
                                  "-o", str(out), "--jobs", jobs, "--quiet"])
    assert r.exit_code == 0, r.output
    rows = {row["run_id"].rsplit("-", 1)[0]: row for row in read_summary(out / "summary.csv")}
    nn = "mean_nn_distance"
    rho5, rho10, rho25 = (rows[f"rest_density={v}"] for v in (5, 10, 25))
    ref, k, g = rows["stiffness=0.05"], rows["stiffness=0.5"], rows["gravity=0.981"]
    assert rho5[nn] > rho10[nn] > rho25[nn]  # figures 5-7: tighter packing
    assert k["kinetic_energy"] > 5 * ref["kinetic_energy"]  # figure 9: larger repulsion
    # taller, as the second-half mean of the 98 % height (27.7 vs 18.0 = 1.54x with the
    # lane-structured sums, docs/sweeps.md's table); the last frame alone is a random phase of a
    # bouncing liquid (1.79x now, 1.24x and 1.63x with earlier last bits)
    assert k["height_p98_mean"] > 1.3 * ref["height_p98_mean"]
    assert g["kinetic_energy"] > 10 * ref["kinetic_energy"]  # figure 11: gas-like
    assert g[nn] > 1.2 * ref[nn] and g["height_p98_std"] > 1.5 * ref["height_p98_std"]


@pytest.mark.validate
def test_thesis_scenario_keeps_its_energy_over_100000_steps(tmp_path, figures):
    """scenarios/thesis.toml (32 sub-steps, no viscosity) runs 100,000 steps without a
    divergence and its energy stays within 1 % of the first frame at every frame (measured
    max |drift| 0.52 % with the energy every 10 steps; docs/models/ddr.md "Energy"). The run's own heating criterion
    is set to stop at +1 %, and the whole series is checked from the file both ways."""
    import numpy as np

    from sphcli.io.reader import Trajectory

    out = tmp_path / "thesis_100k.h5"
    r = CliRunner().invoke(main, ["run", str(ROOT / "scenarios/thesis.toml"), "-o", str(out),
                                  "--steps", "100000", "--threads", "1", "--no-xdmf",
                                  "--set", "simulation.output_every=100",
                                  "--set", "ddr.heating_limit=0.01",
                                  "--set", 'ddr.on_heating="stop"'])
    assert r.exit_code == 0, r.output
    assert r.stderr == ""
    with Trajectory(out) as tr:
        assert tr.status == "completed" and int(tr.steps()[-1]) == 100_000
        e = np.asarray(tr.observable("energy")[1], np.float64)
    drift = e / e[0] - 1.0
    figures("energy drift, max over the frames", 100 * np.abs(drift).max(), "%", "< 1 %")
    figures("energy drift, last frame", 100 * drift[-1], "%", "")
    assert np.abs(drift).max() < 0.01, (drift[-1], np.abs(drift).max())
