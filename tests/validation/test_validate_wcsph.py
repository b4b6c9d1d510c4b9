"""Full-size WCSPH validation (`make validate`, excluded from `make test`): the hydrostatic
tank and the 2:1 dam break of scenarios/validation/, run through the CLI as a user would."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.io.reader import Trajectory
from sphcli.studies.experiments import BOTH_COLUMNS, comparison_lines, honest_comparison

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
    # the leading edge (surge_front) against Martin & Moyce 1952 (both column sizes) and
    # Koshizuka & Oka 1996, relative deviation over T in [1, 3], with no time shift and with
    # the one documented release shift (docs/validation.md, "The dam-break measures").
    # Measured 2026-12-17 on main f96ab64 at dx = 0.02 (no shift): mean 8.3 / 6.5 / 7.7 %,
    # max 11.6 / 13.6 / 13.0 % (M&M 2.25 in / M&M 1.125 in / K&O); a regression guard only,
    # the issue-16 target is test_dam_break_front_within_5_percent_of_martin_moyce
    comp = honest_comparison(t, front, a=1.0, g=9.81)
    for line in comparison_lines(comp):
        print(line)
    for series in comp["no shift"].values():
        assert len(series["d"]) >= 3
        assert series["max"] < 0.2, series


def dam_break_front(tmp_path):
    tr, _ = run_case("dam_break", tmp_path)
    with tr:
        t, front = tr.observable("surge_front")
        _, height = tr.observable("column_height")
    return t, front, height


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason="issue 16 point 2, not yet met: the leading edge's mean "
                   "deviation from Martin & Moyce (both columns, T in [1, 3], no shift) is "
                   "7.3 % at dx = 0.02 on main f96ab64 (target 5 %); strict, so the test "
                   "reports when a physics change meets it")
def test_dam_break_front_within_5_percent_of_martin_moyce(tmp_path):
    """The issue's accuracy target at dx = 0.02: the leading edge within 5 % mean of
    Martin & Moyce 1952 (both column sizes pooled) over T in [1, 3], with no time shift."""
    t, front, height = dam_break_front(tmp_path)
    big_t = t * np.sqrt(2 * 9.81 / 1.0)
    for k in range(0, len(t), 5):
        print(f"T = {big_t[k]:.2f}: Z = {front[k]:.3f}, H / 2a = {height[k] / 2:.3f}")
    comp = honest_comparison(t, front, a=1.0, g=9.81)
    assert comp["no shift"][BOTH_COLUMNS]["mean"] <= 0.05, comp["no shift"][BOTH_COLUMNS]
