"""Extremes: every one ends as a clean validation error (exit 2, one line naming the key),
a clean run (exit 0) or a clean divergence stop (exit 3) - never a non-finite number in a
file, never a hang (each run is under an alarm), never a traceback."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from tests.helpers import alarm

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
# a hang guard, not a speed test: the first run of a solver variant compiles it (cold cache:
# up to a few minutes on a loaded machine)
TIMEOUT_S = 240

# 120 particles (12 x 10 at spacing 1.55), 40 steps: milliseconds a run.
DDR = """\
[simulation]
steps = {steps}
output_every = 10
seed = 1
substeps = {substeps}
precision = "{precision}"

[domain]
size = {size}

[[fluid]]
region = {region}
{fluid}

[ddr]
{ddr}

{extra}

[output]
fields = ["velocity", "density", "pressure"]
"""

WCSPH = """\
[simulation]
model = "wcsph"
spacing = {spacing}
t_end = 0.1

[domain]
size = [4.0, 3.0]

[[fluid]]
region = [0.0, 0.0, 1.0, 2.0]

[sph]
{sph}
walls = ["left", "right", "bottom"]

{extra}

[output]
interval = 0.02
fields = ["velocity", "density", "pressure"]
"""


def ddr(steps=40, substeps=4, precision="float64", size="[40.0, 40.0]",
        region="[5.0, 0.0, 23.6, 15.5]", fluid="spacing = 1.55",
        ddr="stiffness = 0.05\nnear_stiffness = 0.05", extra=""):
    return DDR.format(steps=steps, substeps=substeps, precision=precision, size=size,
                      region=region, fluid=fluid, ddr=ddr, extra=extra)


def wcsph(spacing=0.1, sph="alpha = 0.1", extra=""):
    return WCSPH.format(spacing=spacing, sph=sph, extra=extra)


def run(tmp_path: Path, text: str, *args):
    src = tmp_path / "s.toml"
    src.write_text(text)
    out = tmp_path / "o.h5"
    with alarm(TIMEOUT_S):
        r = CliRunner().invoke(main, ["run", str(src), "-o", str(out), "--force", "-q",
                                      "--threads", "1", *map(str, args)])
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output and "Warning" not in r.output, r.output
    return r, src, out


def assert_finite_file(out: Path) -> int:
    """Every float dataset and attribute of the file is finite; returns the frame count."""
    bad = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f":
            if not np.all(np.isfinite(obj[()])):
                bad.append(name)

    with h5py.File(out, "r") as f:
        f.visititems(visit)
        frames = int(f["parameters"].attrs["frames_committed"])
    assert not bad, f"non-finite values in {bad}"
    assert frames >= 1
    return frames


def clean_run(tmp_path, text, *args) -> Path:
    r, _, out = run(tmp_path, text, *args)
    assert r.exit_code == 0, r.output
    assert_finite_file(out)
    return out


def clean_divergence(tmp_path, text, starts: str = "diverged at step ") -> str:
    r, _, out = run(tmp_path, text)
    assert r.exit_code == 3, r.output
    first = r.output.splitlines()[0]
    assert first.startswith(starts), first
    assert r.output.splitlines()[1].startswith("kept ")
    assert_finite_file(out)
    return first


def clean_error(tmp_path, text, message: str) -> None:
    r, src, out = run(tmp_path, text)
    assert r.exit_code == 2, r.output
    assert r.output == f"error: {src}: {message}\n".replace("{src}", str(src))
    assert not out.exists()


# --- particle counts and placement -----------------------------------------------------------

@pytest.mark.parametrize("count", [1, 2])
def test_one_and_two_particles_run(tmp_path, count):
    out = clean_run(tmp_path, ddr(fluid=f"count = {count}"))
    with h5py.File(out, "r") as f:
        assert f["particles/fluid/position/value"].shape[1] == count


def test_no_particles_is_rejected(tmp_path):
    clean_error(tmp_path, ddr(fluid="count = 0"), "fluid.0.count: expected >= 1, got 0")
    text = "fluid = []\n" + ddr().replace("[[fluid]]\nregion = [5.0, 0.0, 23.6, 15.5]\n"
                                         "spacing = 1.55\n", "")
    clean_error(tmp_path, text, "fluid: expected at least 1 items, got 0")


def test_all_particles_at_one_point_stop_cleanly(tmp_path):
    # 50 particles within 1e-6 of each other: the pressure throws them apart in one step
    first = clean_divergence(tmp_path, ddr(region="[10.0, 10.0, 10.000001, 10.000001]",
                                           fluid="count = 50"))
    assert first.startswith("diverged at step 1: displacement ")


def test_exactly_coincident_particles_separate(tmp_path):
    block = "region = [10.0, 10.0, 12.0, 12.0]\ncount = 1\njitter = 0.0\n"
    text = ddr(region="[10.0, 10.0, 12.0, 12.0]", fluid="count = 1\njitter = 0.0\n"
               + ("[[fluid]]\n" + block) * 2)
    out = clean_run(tmp_path, text)
    with h5py.File(out, "r") as f:
        x = f["particles/fluid/position/value"][-1][:, :2]
    assert len({tuple(p) for p in x.tolist()}) == 3  # no longer one point


def test_particles_starting_inside_an_obstacle_are_pushed_out(tmp_path):
    from sphcli.models import load_scenario
    from sphcli.scenario.geometry import box_depth

    rect = '[[obstacles]]\nshape = "rectangle"\nregion = [0.0, 0.0, 30.0, 6.0]'
    # a viscous pool on a stiff obstacle spring (penalty walls hold weight by penetration)
    params = ("stiffness = 0.05\nnear_stiffness = 0.05\nobstacle_response = 1.0\n"
              "viscosity_linear = 0.1\nviscosity_quadratic = 0.05")
    out = clean_run(tmp_path, ddr(extra=rect, ddr=params, steps=200))
    sc = load_scenario(tmp_path / "s.toml").scenario
    with h5py.File(out, "r") as f:
        x = f["particles/fluid/position/value"]
        deep0 = np.count_nonzero(box_depth(sc, x[0][:, :2], ("left", "right", "bottom", "top")) > 1.0)
        deep1 = np.count_nonzero(box_depth(sc, x[-1][:, :2], ("left", "right", "bottom", "top")) > 1.0)
    assert deep0 == 24 and deep1 < deep0 / 2


def test_particles_outside_the_box_are_rejected(tmp_path):
    clean_error(tmp_path, ddr(region="[35.0, 0.0, 50.0, 10.0]"),
                "fluid.0.region: expected a region inside the domain [0, 0, 40, 40], "
                "got [35.0, 0.0, 50.0, 10.0]")


@pytest.mark.parametrize("obstacle", [
    'shape = "rectangle"\nregion = [-10.0, -10.0, 60.0, 60.0]',
    'shape = "circle"\ncenter = [20.0, 20.0]\nradius = 100.0',
])
def test_an_obstacle_bigger_than_the_box_is_rejected(tmp_path, obstacle):
    clean_error(tmp_path, ddr(extra="[[obstacles]]\n" + obstacle),
                "obstacles.0: expected an obstacle that leaves room in the domain "
                "[0, 0, 40, 40], but it covers all of it")


# --- stiffness, rest density, gravity: zero, negative, huge ----------------------------------

@pytest.mark.parametrize("params", [
    "stiffness = 0.0\nnear_stiffness = 0.05",
    "stiffness = 0.0\nnear_stiffness = 0.0",   # nothing repels: the pool collapses
    "stiffness = 0.05\ngravity = 0.0",
    "stiffness = 0.05\ngravity = -0.01",       # falls upwards, onto the lid
])
def test_zero_and_negative_parameters_that_run(tmp_path, params):
    clean_run(tmp_path, ddr(ddr=params))


@pytest.mark.parametrize("params,message", [
    ("stiffness = -0.05", "ddr.stiffness: expected >= 0, got -0.05"),
    ("rest_density = -1.0", "ddr.rest_density: expected >= 0, got -1.0"),
    ("near_stiffness = -1.0", "ddr.near_stiffness: expected >= 0, got -1.0"),
    ("stiffness = 1e300",
     "ddr.stiffness: expected pressures that fit output.precision = \"float32\" "
     "(k x max(rho0, N) <= 3.4e+38), got k x max(rho0, N) = 1.2e+302"),
])
def test_negative_and_absurd_parameters_are_rejected(tmp_path, params, message):
    clean_error(tmp_path, ddr(ddr=params), message)


@pytest.mark.parametrize("params", [
    "stiffness = 1e6",
    "stiffness = 0.05\nrest_density = 1e6",
    "stiffness = 0.05\ngravity = 1e6",
    "stiffness = 0.05\nrest_density = 0.0",  # everything repels: a gas through the walls
])
def test_huge_parameters_stop_cleanly(tmp_path, params):
    clean_divergence(tmp_path, ddr(ddr=params))


def test_an_energy_beyond_float64_is_nan_and_the_run_stops_cleanly(tmp_path):
    """G = 1e300: the start state's energy (its centred velocity holds D/2 = G dt^2 / 2) is
    beyond float64, so the energy observable is NaN (documented); everything else is
    finite and the run stops cleanly on the displacement at step 1, frame 0 kept."""
    r, _, out = run(tmp_path, ddr(ddr="stiffness = 0.05\ngravity = 1e300"))
    assert r.exit_code == 3, r.output
    assert r.output.splitlines()[0].startswith("diverged at step 1: ")
    with h5py.File(out, "r") as f:
        assert int(f["parameters"].attrs["frames_committed"]) == 1
        assert np.isnan(f["observables/energy/value"][()]).all()
        assert np.isfinite(f["particles/fluid/position/value"][()]).all()


@pytest.mark.parametrize("key,value", [("ddr.gravity", "1e300"), ("ddr.stiffness", "1e300"),
                                       ("domain.size", "[1e39, 1e39]")])
def test_float32_rejects_values_it_cannot_hold(tmp_path, key, value):
    text = ddr(precision="float32")
    r, src, out = run(tmp_path, text, "--set", f"{key}={value}")
    assert r.exit_code == 2
    shown = "1e+39" if key == "domain.size" else "1e+300"
    assert r.output == (f"error: {src}: {key}: expected |value| <= 3.4e+38 (simulation.precision"
                        f" = \"float32\"), got {shown} (set by --set)\n")


# --- radius ---------------------------------------------------------------------------------

def test_radius_so_small_nobody_has_neighbours_stops_on_the_displacement_limit(tmp_path):
    # the limit is r/2 per sub-step: at r = 1e-3 the initial jitter alone exceeds it
    first = clean_divergence(tmp_path, ddr(ddr="stiffness = 0.05\nradius = 1e-3"))
    assert first.startswith("diverged at step 1: displacement ")


def test_radius_so_large_everyone_is_a_neighbour(tmp_path):
    text = ddr(ddr="stiffness = 0.05\nradius = 1000.0")
    src = tmp_path / "big.toml"
    src.write_text(text)
    r = CliRunner().invoke(main, ["run", str(src), "--dry-run"])
    assert r.exit_code == 0
    assert "  neighbours per particle: 119.0 (lattice spacing 1.55, radius 1000)" in r.output
    clean_divergence(tmp_path, text)  # density ~N >> rho0: everything flies apart


def test_interaction_radius_zero(tmp_path):
    clean_error(tmp_path, ddr(ddr="radius = 0.0"), "ddr.radius: expected > 0, got 0.0")
    pointer = '[[interactions]]\nkind = "attract"\ncenter = [10.0, 10.0]\nradius = 0.0'
    clean_run(tmp_path, ddr(extra=pointer))  # a pointer that touches nobody


# --- sub-steps and precision ---------------------------------------------------------------

def test_one_substep_diverges_cleanly_and_64_run(tmp_path):
    first = clean_divergence(tmp_path, ddr(substeps=1))
    assert first.endswith("- lower ddr.stiffness or raise simulation.substeps")
    clean_run(tmp_path, ddr(substeps=64, steps=10))


def test_float32_and_float64_on_the_same_scenario(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = clean_run(tmp_path / "a", ddr(precision="float64"))
    b = clean_run(tmp_path / "b", ddr(precision="float32"))
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        xa, xb = fa["particles/fluid/position/value"], fb["particles/fluid/position/value"]
        assert xa.shape == xb.shape
        assert np.array_equal(xa[0], xb[0])  # the same initial state (stored as float32)
        da = fa["observables/mean_density/value"][-1]
        db = fb["observables/mean_density/value"][-1]
        assert abs(da - db) < 0.05 * da  # chaotic, so only statistics agree


def test_a_million_particles_within_300_bytes_each():
    """The performance issue's budget: <= 300 bytes per particle besides output, measured
    on the model's arrays (as `sphcli bench` does) and as the estimator predicts it."""
    from sphcli.cost.bench import model_bytes, pool_document
    from sphcli.cost.estimate import estimate
    from sphcli.models import validate_document
    from sphcli.run import driver

    for precision in ("float64", "float32"):
        sc = validate_document(pool_document(1_000_000, precision=precision), "t").scenario
        est = estimate(sc, 1)
        assert est.n == 1_000_000 and est.bytes_per_particle <= 300
        if precision == "float64":
            driver.set_threads(1)
            with alarm(TIMEOUT_S):
                model = driver.build_model(sc)
            assert model.n == 1_000_000
            assert model_bytes(model) == est.memory_bytes
            assert model_bytes(model) / model.n <= 300


@pytest.mark.validate
def test_a_million_particle_run_of_a_few_steps(tmp_path):
    from sphcli.cost.bench import pool_document

    doc = pool_document(1_000_000)
    import tomli_w

    doc["simulation"].update(steps=2, output_every=1)
    out = clean_run(tmp_path, tomli_w.dumps(doc))
    with h5py.File(out, "r") as f:
        assert f["particles/fluid/position/value"].shape == (3, 1_000_000, 3)


# --- wcsph ---------------------------------------------------------------------------------

def test_wcsph_spacing_much_larger_than_the_domain(tmp_path):
    clean_error(tmp_path, wcsph(spacing=10.0),
                "fluid.0.region: expected a region that holds at least one particle at "
                "simulation.spacing = 10, got [0.0, 0.0, 1.0, 2.0]")


def test_wcsph_zero_viscosity_runs(tmp_path):
    clean_run(tmp_path, wcsph(sph="alpha = 0.0"))


def test_wcsph_cfl_above_one(tmp_path):
    clean_run(tmp_path, wcsph(sph="cfl = 2.0"))   # the viscous limit still holds dt
    first = clean_divergence(tmp_path, wcsph(sph="cfl = 10.0"))
    assert first.endswith("- lower sph.cfl (or sph.dt), or raise sph.sound_speed")


@pytest.mark.parametrize("text,message", [
    (wcsph(extra='[[obstacles]]\nshape = "rectangle"\nregion = [-0.5, -0.5, 1.5, 2.5]'),
     "fluid.0.region: expected a block with lattice sites outside the obstacles, but all "
     "200 lie within simulation.spacing / 2 of an obstacle"),
    (wcsph(extra='[[obstacles]]\nshape = "rectangle"\nregion = [-1.0, -1.0, 5.0, 5.0]'),
     "obstacles.0: expected an obstacle that leaves room in the domain [0, 0, 4, 3], but it "
     "covers all of it"),
    (wcsph(sph="sound_speed = 1e200"),
     "sph.sound_speed: expected a pressure scale rho0 c0^2 / gamma within float64 range, "
     "got 1e+03 x 1e+200^2 / 7"),
    (wcsph(sph="rest_density = 1e300"),
     "sph.rest_density: expected densities that fit output.precision = \"float32\" "
     "(2 rho0 <= 3.4e+38), got rho0 = 1e+300\nerror: {src}: sph.rest_density: expected "
     "pressures that fit output.precision = \"float32\" (rho0 c0^2 / gamma <= 3.4e+38), "
     "got 5.61e+302"),
    (wcsph(sph="gravity = [0.0, -1e300]"),
     "sph.gravity: expected pressures that fit output.precision = \"float32\" "
     "(rho0 c0^2 / gamma <= 3.4e+38), got 5.71e+304"),
])
def test_wcsph_extremes_rejected(tmp_path, text, message):
    clean_error(tmp_path, text, message)
