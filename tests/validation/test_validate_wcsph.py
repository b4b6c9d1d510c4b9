"""Full-size WCSPH validation (`make validate`, excluded from `make test`): the hydrostatic
tank and the 2:1 dam break of scenarios/validation/, run through the CLI as a user would."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.io.reader import Trajectory
from sphcli.studies.experiments import surge_front_vs_martin_moyce

ROOT = Path(__file__).resolve().parents[2]


def run_case(name: str, tmp_path) -> tuple[Trajectory, str]:
    out = tmp_path / f"{name}.h5"
    r = CliRunner().invoke(main, ["run", str(ROOT / "scenarios/validation" / f"{name}.toml"),
                                  "-o", str(out)])
    assert r.exit_code == 0, r.output
    print(r.output)
    return Trajectory(out), r.output


@pytest.mark.validate
def test_hydrostatic_tank_full_size(tmp_path):
    """dx = 0.02 (2500 particles): the pressure profile within 1 % of rho g H after 2 s,
    kinetic energy decays by 10x from its start-up peak, no leaks."""
    tr, output = run_case("hydrostatic", tmp_path)
    with tr:
        _, err = tr.observable("hydrostatic_error")
        _, ke = tr.observable("kinetic_energy")
        _, leaks = tr.observable("leaks")
    assert "hydrostatic_error (pressure profile" in output
    assert err[-1] < 0.01, err[-1]
    assert ke[-1] < 0.1 * ke.max()
    assert np.all(leaks == 0)


@pytest.mark.validate
def test_dam_break_full_size(tmp_path):
    """dx = 0.02 (5000 particles) to t = 1.5 s: the front stays behind the shallow-water
    bound, reaches the far wall, and no particle crosses a wall (the impact included)."""
    tr, output = run_case("dam_break", tmp_path)
    with tr:
        t, excess = tr.observable("front_excess")
        _, front = tr.observable("surge_front")
        _, leaks = tr.observable("leaks")
    assert np.all(excess <= 0), excess.max()
    assert front[t <= 1.0].max() > 3.9  # x = 4a reached before t = 1 s
    assert np.all(leaks == 0)
    # Martin & Moyce 1952 (figure 3, n^2 = 2), Z = x / a. Measured 2026-12-13 at dx = 0.02:
    # Z_run - Z_exp within -0.031 .. +0.010 against the larger column (a = 2.25 in), and
    # -0.05 .. +0.03 against the smaller one except its last point, Z 3.73 at T 2.95, which
    # the run trails by 0.23 - where the two experimental series themselves differ by 0.16
    # (the larger column's interpolated Z is 3.57: the paper's scale effect)
    diffs = surge_front_vs_martin_moyce(t, front, a=1.0, g=9.81)
    for name, d in diffs.items():
        print(f"surge front vs Martin & Moyce 1952 ({name}): Z differences {np.round(d, 3)}")
    assert len(diffs["a = 2.25 in"]) == 4 and np.abs(diffs["a = 2.25 in"]).max() < 0.1
    assert len(diffs["a = 1.125 in"]) == 5 and np.abs(diffs["a = 1.125 in"]).max() < 0.3
