"""No-slip and moving walls of the wcsph model (sph.wall_slip, sph.wall_velocity,
sph.wall_motion): the keys' checks, what compiles out, and a moving tank's checkpoint.
The terms themselves are checked pair by pair against tests/naive.py in
tests/unit/test_naive_oracles.py (test_wcsph_moving_no_slip_walls); the full cases
(cavity against Ghia et al., sloshing) in tests/validation/test_validate_walls.py."""

import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.models import load_scenario, validate_document
from sphcli.models.wcsph.model import WCSPHModel

ROOT = Path(__file__).resolve().parents[2]
CAVITY = ROOT / "scenarios" / "validation" / "cavity.toml"
SLOSHING = ROOT / "scenarios" / "validation" / "sloshing.toml"
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
SET = " (set by --set)"  # the message names the key that was set


@pytest.mark.parametrize("path, sets, message, set_by", [
    (DAM, ["sph.wall_slip=\"no_slip\""],
     "sph.wall_slip: expected sph.viscosity > 0 with wall_slip = \"no_slip\" (it sets the "
     "walls in the laminar term), got viscosity = 0", SET),
    (DAM, ["sph.wall_velocity.top=[1.0,0.0]"],
     "sph.wall_velocity.top: expected a side in sph.walls ['left', 'right', 'bottom'] (an "
     "open side has no wall particles), got velocity [1.0, 0.0] on the open top side", SET),
    (DAM, ["sph.wall_velocity.left=[0.5,0.0]"],
     "sph.wall_velocity.left: expected a velocity along the left wall (its x component 0: "
     "the wall stays in place; a moving tank is sph.wall_motion), got [0.5, 0.0] m/s", SET),
    (DAM, ["sph.wall_motion.amplitude=[0.1,0.0]"],
     "sph.wall_motion.frequency: expected a frequency > 0 (Hz) with "
     "sph.wall_motion.amplitude = [0.1, 0.0] m, got 0", ""),
    (DAM, ["sph.wall_motion.frequency=1.0"],
     "sph.wall_motion.amplitude: expected a non-zero amplitude (m) with "
     "sph.wall_motion.frequency = 1 Hz, got [0, 0]", ""),
    (CAVITY, ["sph.viscosity=0.001"],
     "sph.viscosity: expected Re = U L / nu = 100 (Ghia et al.'s table) within 1 % for "
     "reference.case = \"cavity\", got 1e+03 (nu = 0.001 m^2/s)", SET),
    (CAVITY, ["sph.wall_velocity.top=[-1.0,0.0]"],
     "sph.wall_velocity.top: expected a lid moving along +x ([U, 0], U > 0) for "
     "reference.case = \"cavity\", got [-1.0, 0.0]", SET),
    (CAVITY, ["domain.size=[1.0,1.2]"],
     "domain.size: expected a square box for reference.case = \"cavity\", got [1, 1.2]", SET),
])
def test_cli_rejects_bad_wall_keys(path, sets, message, set_by):
    """One line naming the file and the key path, exit code 2 (a message about another
    key than the one set does not say "set by --set")."""
    args = ["validate", str(path)]
    for s in sets:
        args += ["--set", s]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2, r.output
    assert r.output == f"error: {path}: {message}{set_by}\n"


def test_shipped_wall_scenes_validate():
    for path in (CAVITY, SLOSHING):
        r = CliRunner().invoke(main, ["validate", str(path)])
        assert r.exit_code == 0, r.output


def test_static_free_slip_walls_compile_out():
    """A scene without moving walls or no-slip passes None for every wall term (the
    kernels are the ones it had before these keys); the cavity passes the wall velocity
    and no-slip, the sloshing tank its motion (and so the wall velocity)."""
    dam = WCSPHModel(load_scenario(DAM, [("simulation.spacing", 0.1)]).scenario)
    assert dam.wallv is None and dam.noslip is None and dam.motion is None
    cav = WCSPHModel(load_scenario(CAVITY, [("simulation.spacing", 0.1)]).scenario)
    assert cav.wallv is not None and cav.noslip is not None and cav.motion is None
    slosh = WCSPHModel(load_scenario(SLOSHING, [("simulation.spacing", 0.1)]).scenario)
    assert slosh.wallv is not None and slosh.noslip is None and slosh.motion is not None
    assert "tank_offset_x" in slosh.frame([]).observables


MOVING = """
[simulation]
model = "wcsph"
spacing = 0.01
t_end = 0.06
[domain]
size = [0.2, 0.16]
[[fluid]]
region = [0.0, 0.0, 0.12, 0.1]
[sph]
kernel = "wendland"
sound_speed = 15.0
gravity_ramp = 0.1
alpha = 0.2
viscosity = 2e-3
wall_slip = "no_slip"
wall_velocity = {top = [0.7, 0.0]}
wall_motion = {amplitude = [0.01, 0.004], frequency = 3.0}
[output]
interval = 0.02
"""


def test_moving_tank_checkpoint_continues_bit_for_bit():
    """A moving tank's walls are placed from the time alone: a checkpoint mid-run restored
    into a fresh model continues identically (the solver variant of the naive-oracle test,
    compiled once for both)."""
    sc = validate_document(tomllib.loads(MOVING), "moving").scenario
    a = WCSPHModel(sc)
    a.advance(10**9)
    state = a.checkpoint_state()
    b = WCSPHModel(sc)
    b.restore_state(state)
    for m in (a, b):
        while not m.done():
            m.advance(37)
    fa, fb = a.frame(["velocity", "pressure"]), b.frame(["velocity", "pressure"])
    assert fa.time == fb.time and a.step == b.step
    assert np.array_equal(fa.position, fb.position)
    assert np.array_equal(fa.fields["pressure"], fb.fields["pressure"])
    assert np.array_equal(a.xw, b.xw)
    assert fa.observables["leaks"] == 0
    # the walls moved with the tank: d(t) = A sin(2 pi f t)
    d = 0.01 * np.sin(2 * np.pi * 3.0 * fa.time)
    assert fa.observables["tank_offset_x"] == pytest.approx(d, rel=1e-12)
    assert abs(d) > 0.005


def test_poiseuille_series_starts_at_rest_and_ends_parabolic():
    """Morris 1997 eq. 21 as coded: u(y, 0) = 0 (the series cancels the parabola to
    1e-4 of u_max with 200 terms), u(y, t) -> F y (L - y) / (2 nu), and the start-up
    obeys du/dt = F + nu d2u/dy2 (finite differences at t = 0.05 s)."""
    from sphcli.models.wcsph.reference import poiseuille_series

    f, nu, gap = 1e-4, 1e-6, 1e-3
    u_max = f * gap**2 / (8 * nu)
    y = np.linspace(0.02, 0.98, 25) * gap
    assert np.abs(poiseuille_series(y, 0.0, f, nu, gap)).max() < 1e-4 * u_max
    np.testing.assert_allclose(poiseuille_series(y, 20.0, f, nu, gap),
                               f / (2 * nu) * y * (gap - y), rtol=1e-12)
    t, dt, dy = 0.05, 1e-5, 1e-6
    dudt = (poiseuille_series(y, t + dt, f, nu, gap)
            - poiseuille_series(y, t - dt, f, nu, gap)) / (2 * dt)
    d2u = (poiseuille_series(y + dy, t, f, nu, gap) - 2 * poiseuille_series(y, t, f, nu, gap)
           + poiseuille_series(y - dy, t, f, nu, gap)) / dy**2
    np.testing.assert_allclose(dudt, f + nu * d2u, rtol=0, atol=1e-3 * f)


def test_poiseuille_reference_needs_its_set_up():
    path = ROOT / "scenarios" / "validation" / "poiseuille.toml"
    r = CliRunner().invoke(main, ["validate", str(path), "--set", "sph.gravity=[0.0,-1.0]"])
    assert r.exit_code == 2, r.output
    assert r.output == (f"error: {path}: sph.gravity: expected a body force along x only "
                        f"([F, 0], F != 0) for reference.case = \"poiseuille\", got [0.0, "
                        f"-1.0] (set by --set)\n")


def test_poiseuille_scene_declares_a_kernel_whose_lattice_laplacian_is_exact():
    """The laminar term's lattice sum over the exact Laplacian (laminar_lattice_factor):
    Wendland at h = 2 dx is 0.984 (the steady Poiseuille flow ran 1.7 % fast with it), the
    cubic spline at h = 1.3 dx that poiseuille.toml declares is within 0.05 % of 1."""
    import tomllib

    from sphcli.numerics.sph_kernels import KERNEL_IDS, laminar_lattice_factor

    sph = tomllib.loads((ROOT / "scenarios" / "validation" / "poiseuille.toml").read_text())["sph"]
    h = sph["h_factor"]
    assert abs(laminar_lattice_factor(KERNEL_IDS[sph["kernel"]], h, 1.0, 0.01 * h * h) - 1) < 5e-4
    wendland = laminar_lattice_factor(KERNEL_IDS["wendland"], 2.0, 1.0, 0.04)
    assert wendland == pytest.approx(0.9837, abs=2e-4)
