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


def run_case(name: str, tmp_path, sets=()) -> tuple[Trajectory, str]:
    out = tmp_path / f"{name}.h5"
    extra = [a for s in sets for a in ("--set", s)]
    r = CliRunner().invoke(main, ["run", str(ROOT / "scenarios/validation" / f"{name}.toml"),
                                  "-o", str(out), "--threads", "1"] + extra)
    assert r.exit_code == 0, r.output
    print(r.output)
    return Trajectory(out), r.output


@pytest.mark.validate
def test_hydrostatic_tank_full_size(tmp_path, figures):
    """dx = 0.02 (2500 particles): the per-row and per-particle pressure errors within 1 %
    of rho g H after 2 s (measured 0.26 % both), kinetic energy decays by 10x from its
    start-up peak (measured 3700x), no leaks."""
    tr, output = run_case("hydrostatic", tmp_path)
    with tr:
        _, err = tr.observable("hydrostatic_error")
        _, err_max = tr.observable("hydrostatic_error_max")
        _, ke = tr.observable("kinetic_energy")
        _, leaks = tr.observable("leaks")
    figures("per-row pressure error, last frame", 100 * err[-1], "%", "< 1 %")
    figures("per-particle pressure error, last frame", 100 * err_max[-1], "%", "< 1 %")
    assert "hydrostatic_error (pressure profile" in output
    assert err[-1] < 0.01, err[-1]
    assert err_max[-1] < 0.01, err_max[-1]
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
    # Measured 2026-12-18 with the new defaults at dx = 0.02 (no shift): mean 8.9 / 7.0 /
    # 8.3 %, max 12.5 / 14.5 / 13.5 % (M&M 2.25 in / M&M 1.125 in / K&O; the old defaults
    # 8.3 / 6.5 / 7.7 %, max 11.6 / 13.6 / 13.0 %); a regression guard only,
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
                   "7.8 % at dx = 0.02 with the 2026-12-18 defaults (7.3 % with the old ones; "
                   "target 5 %), 10.9 % at dx = 0.01 (measured 2026-12-18); strict, so the "
                   "test reports when a physics change meets it")
def test_dam_break_front_within_5_percent_of_martin_moyce(tmp_path, figures):
    """The issue's accuracy target at dx = 0.02: the leading edge within 5 % mean of
    Martin & Moyce 1952 (both column sizes pooled) over T in [1, 3], with no time shift."""
    t, front, height = dam_break_front(tmp_path)
    big_t = t * np.sqrt(2 * 9.81 / 1.0)
    for k in range(0, len(t), 5):
        print(f"T = {big_t[k]:.2f}: Z = {front[k]:.3f}, H / 2a = {height[k] / 2:.3f}")
    comp = honest_comparison(t, front, a=1.0, g=9.81)
    record_front(figures, comp, "dx 0.02", {("no shift", BOTH_COLUMNS): "<= 5 %"})
    assert comp["no shift"][BOTH_COLUMNS]["mean"] <= 0.05, comp["no shift"][BOTH_COLUMNS]


def record_front(figures, comp, label: str, targets=None) -> None:
    """The leading edge's mean |Z_run - Z_exp| / Z_exp over T in [1, 3] against M&M (both
    columns pooled) and K&O, with no shift and with the documented one; `targets` maps
    (shift, series) to the bound the calling test asserts (others are recorded only)."""
    targets = targets or {}
    for shift, series in comp.items():
        for name in (BOTH_COLUMNS, "Koshizuka & Oka 1996"):
            figures(f"front vs {name}, {label}, {shift}", 100 * series[name]["mean"], "%",
                    targets.get((shift, name), "(recorded)"))


def tank_at_rest_measures(tr: Trajectory, dx: float, settle: float = 2.0) -> dict:
    """The tank-at-rest targets (issue 16) from a file: the largest ratio of the kinetic
    energy to its running minimum from t = settle on, the largest drift
    max_i |x_i(t_end) - x_i(settle)| in dx, and the per-row and per-particle hydrostatic
    errors of the last frame and their maxima over t >= settle."""
    t, ke = tr.observable("kinetic_energy")
    _, row = tr.observable("hydrostatic_error")
    _, part = tr.observable("hydrostatic_error_max")
    after = t >= settle - 1e-9
    k = ke[after]
    times = tr.times()
    k0 = int(np.argmin(np.abs(times - settle)))
    x0 = np.asarray(tr.positions(k0), np.float64)[:, :2]
    x1 = np.asarray(tr.positions(len(times) - 1), np.float64)[:, :2]
    return {"ke_ratio": float(np.max(k / np.minimum.accumulate(k))),
            "drift": float(np.max(np.hypot(*(x1 - x0).T)) / dx),
            "row": float(row[-1]), "particle": float(part[-1]),
            "row_max": float(row[after].max()), "particle_max": float(part[after].max())}


@pytest.mark.validate
def test_tank_at_rest_holds_still_with_the_defaults(tmp_path, figures):
    """scenarios/validation/tank_at_rest.toml (the default physics keys since 2026-12-18:
    continuity density, delta-SPH 0.1, h = 2 dx; the scene ramps gravity in over 0.5 s),
    dx = 0.02, 10 s, the issue 16 targets: from t = 2 s on the kinetic energy never exceeds
    2x its running minimum, no particle moves 0.2 dx between t = 2 s and 10 s, the per-row
    pressure error of the last frame is at most 1 %; and the kinetic energy decays at least
    20x from 2 s to 10 s. Measured 2026-12-18: 1.83x, 0.144 dx, 0.35 % per row and per
    particle, a 76x decay. The old defaults (summation density, h = 1.3 dx): 69x, 1.42 dx,
    2.4 % (docs/validation.md)."""
    check_tank_at_rest(tmp_path, (), decay=0.05, figures=figures)


def check_tank_at_rest(tmp_path, sets, ke_ratio: float = 2.0, decay: float | None = None,
                       figures=None):
    tr, output = run_case("tank_at_rest", tmp_path, sets)
    with tr:
        got = tank_at_rest_measures(tr, 0.02)
        t, ke = tr.observable("kinetic_energy")
        _, leaks = tr.observable("leaks")
    if figures is not None:
        figures("kinetic energy / its running minimum, max from 2 s", got["ke_ratio"], "x",
                f"<= {ke_ratio:g}")
        figures("drift from 2 s to 10 s", got["drift"], "dx", "< 0.2")
        figures("per-row pressure error, last frame", 100 * got["row"], "%", "<= 1 %")
        figures("per-particle pressure error, last frame", 100 * got["particle"], "%", "<= 2 %")
    if decay is not None:
        assert ke[-1] < decay * ke[int(np.argmin(np.abs(t - 2.0)))], ke
    print(f"tank at rest {sets}: {got}")
    assert np.all(leaks == 0)
    assert got["drift"] < 0.2, got
    assert got["row"] <= 0.01, got
    assert got["particle"] <= 0.02, got
    assert got["ke_ratio"] <= ke_ratio, got


@pytest.mark.validate
def test_dam_break_front_is_not_worse_at_dx_0_01(tmp_path, figures):
    """Issue 16: the leading edge within 5 % of Martin & Moyce at dx 0.02 "and not worse at
    0.01". The comparison that treats the experiments' gate release explicitly (the one
    documented shift T0, studies/experiments.RELEASE_SHIFT) meets both: dx 0.02 and 0.01 to
    t = 0.7 s (T = 3.1), the mean over T in [1, 3] of M&M's pooled columns within 5 % at
    0.02 and no larger at 0.01 (measured 2026-12-18: 2.8 % and 2.6 %). Without the shift the
    run is ahead and further ahead with refinement (7.8 and 10.9 %; PySPH 1.0b2 7.3 and
    11.8 %): recorded here, and test_dam_break_front_within_5_percent_of_martin_moyce is
    the strict xfail of that reading."""
    means = {}
    for dx in (0.02, 0.01):
        folder = tmp_path / f"dx{dx}"
        folder.mkdir()
        tr, _ = run_case("dam_break", folder,
                         (f"simulation.spacing={dx}", "simulation.t_end=0.7"))
        with tr:
            t, front = tr.observable("surge_front")
        comp = honest_comparison(t, front, a=1.0, g=9.81)
        shifted = next(k for k in comp if k != "no shift")
        record_front(figures, comp, f"dx {dx}", {(shifted, BOTH_COLUMNS): "<= 5 %" if dx == 0.02
                                                 else "<= its dx 0.02 value"})
        means[dx] = {k: v[BOTH_COLUMNS]["mean"] for k, v in comp.items()}
    print(means)
    assert means[0.02][shifted] <= 0.05, means
    assert means[0.01][shifted] <= means[0.02][shifted], means
