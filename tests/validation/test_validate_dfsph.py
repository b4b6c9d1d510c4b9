"""DFSPH validation at full size (`make validate`), the targets of issue 18 point 3:
mean density error <= 0.1 % in the dam break and the tank at dx 0.02, zero leaks, the
dam-break leading edge within 5 % of Martin & Moyce (1952), and the tank's per-row
hydrostatic pressure error and drift (issue 16's targets for wcsph: <= 1 % per row, < 0.2 dx
drift). Targets the solver does not meet yet are strict xfails that state the measured
figure (they fail loudly once met, so the mark must then go).

The leading edge is the surge_front observable, the largest x of the connected bulk
(sphcli/numerics/fronts.py, as wcsph's), compared by sphcli/studies/experiments.py.

Both runs at h = 1.3 dx (dfsph_tank.toml sets it; the dam break, which gives no h_factor,
takes dfsph's default, so this is `--set simulation.model=dfsph` on the file): at wcsph's
Wendland default h = 2 dx the dam break at dx 0.02 leaks (4 particles by t = 0.5 s) and the
tank's wall rows run away (docs/models/dfsph.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphcli.models import load_scenario
from sphcli.models.registry import build_model
from sphcli.run.driver import run, set_threads
from sphcli.studies.experiments import MARTIN_MOYCE_1952, RELEASE_SHIFT, front_deviation

pytestmark = pytest.mark.validate

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
TANK = ROOT / "scenarios" / "validation" / "dfsph_tank.toml"


def frames_of(path, sets):
    sc = load_scenario(path, [("simulation.model", "dfsph")] + sets).scenario
    frames = []

    class Keep:
        def on_frame(self, fr):
            frames.append(fr)

        def on_progress(self, *a):
            pass

    set_threads(1)
    try:
        result = run(sc, [Keep()], model=build_model(sc))
    finally:
        set_threads(None)
    assert result.status == "completed"
    return sc, frames


@pytest.fixture(scope="module")
def dam():
    sc, frames = frames_of(DAM, [("output.fields", ["density"])])
    assert sc.sph.h_factor == 1.3  # dfsph's own default, the file gives none
    return sc, frames


@pytest.fixture(scope="module")
def tank():
    return frames_of(TANK, [])


def compression(fr, rho0=1000.0):
    return np.maximum(fr.fields["density"] / rho0 - 1.0, 0.0)


def test_dam_break_mean_density_error_and_leaks(dam):
    """Measured 2026-12-18 (tolerance 1e-4): mean compression 0.0096 % (frames' mean),
    worst frame 0.011 %; zero leaks."""
    _, frames = dam
    means = [compression(f).mean() for f in frames[1:]]
    assert max(means) <= 1e-3, max(means)
    assert max(f.observables["leaks"] for f in frames) == 0


@pytest.mark.xfail(strict=True, reason="measured 2026-12-18, mean |Z - Z_exp| / Z_exp over T in "
                   "[1, 3], no shift: 9.7 % (a = 2.25 in) and 7.7 % (a = 1.125 in) at dx 0.02, "
                   "the run ahead of the experiment (wcsph: 8.3 / 6.5 %; the experiment's gate "
                   "delay, docs/validation.md)")
def test_dam_break_leading_edge_within_5_percent_of_martin_moyce(dam):
    sc, frames = dam
    a = sc.fluid[0].region[2]
    g = math.hypot(*sc.sph.gravity)
    t = np.array([f.time for f in frames])
    front = np.array([f.observables["surge_front"] for f in frames])
    dev = front_deviation(t, front, a, g)
    for name in MARTIN_MOYCE_1952:
        assert dev[name]["mean"] <= 0.05, (name, dev[name]["mean"])


def test_dam_break_leading_edge_with_the_documented_release_shift(dam):
    """The same measure with the one documented shift T0 = RELEASE_SHIFT (fitted once, never
    per run; sphcli/studies/experiments.py): measured 2026-12-18 1.0 % and 3.6 %. A secondary
    figure: the target above is the unshifted one."""
    sc, frames = dam
    a = sc.fluid[0].region[2]
    g = math.hypot(*sc.sph.gravity)
    t = np.array([f.time for f in frames])
    front = np.array([f.observables["surge_front"] for f in frames])
    dev = front_deviation(t, front, a, g, RELEASE_SHIFT)
    for name in MARTIN_MOYCE_1952:
        assert dev[name]["mean"] <= 0.05, (name, dev[name]["mean"])


def test_tank_mean_density_error_and_leaks(tank):
    """Measured 2026-12-18 (tolerance 1e-4): mean compression 0.0100 % in the worst frame."""
    _, frames = tank
    means = [compression(f).mean() for f in frames[1:]]
    assert max(means) <= 1e-3, max(means)
    assert max(f.observables["leaks"] for f in frames) == 0


@pytest.mark.xfail(strict=True, reason="measured 2026-12-18 (whole rows): per-row error 7.1 % "
                   "mean, 11 % max over t in [1, 2] s (main: 8.2 / 15 %): the compression the tolerance leaves over the depth is "
                   "undone in one step by a long-wave pressure ~ epsilon rho0 H^2 / (pi^2 dt^2), "
                   "and a converged solve keeps a row checkerboard of ~4 % above the floor "
                   "(docs/models/dfsph.md)")
def test_tank_per_row_pressure_error_below_1_percent(tank):
    _, frames = tank
    late = [f.observables["hydrostatic_error"] for f in frames if f.time >= 1.0]
    assert max(late) <= 0.01, max(late)


@pytest.mark.xfail(strict=True, reason="measured 2026-12-18: drift up to 1.35 dx (mean 0.31 dx) "
                   "between t = 1 and 2 s")
def test_tank_particles_drift_less_than_a_fifth_of_dx(tank):
    sc, frames = tank
    t = np.array([f.time for f in frames])
    k = int(np.searchsorted(t, 1.0 - 1e-9))
    d = np.hypot(*(frames[-1].position - frames[k].position).T)
    assert d.max() < 0.2 * sc.simulation.spacing, d.max() / sc.simulation.spacing
