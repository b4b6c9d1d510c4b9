"""Full-size WCSPH validation (`make validate`, excluded from `make test`): the hydrostatic
tank and the 2:1 dam break of scenarios/validation/, run through the CLI as a user would."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.io.reader import Trajectory

ROOT = Path(__file__).resolve().parents[1]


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
