"""Physics: WCSPH particle shifting (sph.shifting = "fickian") keeps the reduced tank at
rest, and its runs are the same bits with 1 and 2 threads."""

import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.models import load_scenario
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.run.driver import set_threads
from tests.physics.test_wcsph import TANK_AT_REST, assert_tank_holds_still, run_model


@pytest.mark.validate  # 3 s of a step-at-a-time run: 170 s in a cold CI run (make validate)
def test_reduced_tank_at_rest_holds_still_with_shifting():
    """tank_at_rest.toml with sph.shifting = "fickian" at dx = 0.05 (400 particles) for 3 s:
    the same bounds as without shifting (kinetic energy at most 2x its running minimum from
    2 s, drift below 0.2 dx from 2 s to 3 s, per-row pressure error below 1 %). Measured
    2026-12-18: 1.50x, 0.038 dx, 0.19 % (without shifting 1.23x, 0.033 dx, 0.27 %; with the
    tensile weight R = 0.2 of Lind / Sun: 1.24x, 0.30 dx, 1.02 %, so this test can fail)."""
    dx = 0.05
    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", dx), ("simulation.t_end", 3.0),
                                      ("sph.shifting", "fickian")]).scenario
    set_threads(1)  # a step at a time: with 2 threads on a loaded machine each pass waits
    try:
        result, frames = run_model(WCSPHModel(sc))
    finally:
        set_threads(None)
    assert result.status == "completed"
    assert_tank_holds_still(frames, dx)


def shifted_tank(threads: int):
    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", 0.05), ("simulation.t_end", 0.1),
                                      ("output.interval", 0.05), ("sph.gravity_ramp", 0.0),
                                      ("sph.shifting", "fickian")]).scenario
    set_threads(threads)
    try:
        return run_model(WCSPHModel(sc))
    finally:
        set_threads(None)


def test_shifted_tank_is_bit_identical_with_one_and_two_threads():
    """The reduced tank with shifting for 0.1 s (150 steps; no gravity ramp: the start-up
    moves every particle) with 1 and 2 threads: the same positions and kinetic energies,
    bit for bit."""
    (r1, f1), (r2, f2) = shifted_tank(1), shifted_tank(2)
    assert r1.status == r2.status == "completed" and len(f1) == len(f2) == 3
    for a, b in zip(f1, f2):
        assert a.position.tobytes() == b.position.tobytes()
        assert a.observables["kinetic_energy"] == b.observables["kinetic_energy"]
    assert f1[-1].observables["kinetic_energy"] > 0


def test_shifting_coefficients_need_shifting():
    r = CliRunner().invoke(main, ["validate", str(TANK_AT_REST), "--set",
                                  "sph.shifting_coefficient=2"])
    assert r.exit_code == 2, r.output
    assert r.output == (f"error: {TANK_AT_REST}: sph.shifting_coefficient: expected "
                        "sph.shifting = \"fickian\" with sph.shifting_coefficient set, got "
                        "shifting = \"none\" (set by --set)\n")
