"""DFSPH validation at full size (`make validate`), the targets of issue 18 point 3:
mean density error <= 0.1 % in the dam break and the tank at dx 0.02, zero leaks, the
dam-break leading edge within 5 % of Martin & Moyce (1952), and the tank's per-row
hydrostatic pressure error. Targets the solver does not meet yet are strict xfails that
state the measured figure (they fail loudly once met, so the mark must then go).

The leading edge here is a stand-in until sphcli/numerics/fronts.py lands (issue 16): the
largest x of the connected bulk (particles linked at distances < 1.5 dx) that holds the
particle nearest the back-wall corner."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from sphcli.models import load_scenario
from sphcli.models.registry import build_model
from sphcli.run.driver import run, set_threads
from sphcli.studies.experiments import MARTIN_MOYCE_1952

pytestmark = pytest.mark.validate

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
TANK = ROOT / "scenarios" / "validation" / "dfsph_tank.toml"


def leading_edge(x: np.ndarray, dx: float) -> float:
    link = 1.5 * dx
    cells = defaultdict(list)
    keys = np.floor(x / link).astype(np.int64)
    for i, (a, b) in enumerate(keys):
        cells[(a, b)].append(i)
    start = int(np.argmin(x[:, 0] + x[:, 1]))
    seen = np.zeros(len(x), bool)
    seen[start] = True
    stack = [start]
    while stack:
        i = stack.pop()
        a, b = keys[i]
        for da in (-1, 0, 1):
            for db in (-1, 0, 1):
                for j in cells.get((a + da, b + db), ()):
                    if not seen[j] and np.hypot(*(x[j] - x[i])) < link:
                        seen[j] = True
                        stack.append(j)
    return float(x[seen, 0].max())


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
    return frames_of(DAM, [("output.fields", ["density"])])


@pytest.fixture(scope="module")
def tank():
    return frames_of(TANK, [])


def compression(fr, rho0=1000.0):
    return np.maximum(fr.fields["density"] / rho0 - 1.0, 0.0)


def test_dam_break_mean_density_error_and_leaks(dam):
    """Measured 2026-12-17: mean compression 0.043 % (frames' mean), worst frame 0.051 %."""
    _, frames = dam
    means = [compression(f).mean() for f in frames[1:]]
    assert max(means) <= 1e-3, max(means)
    assert max(f.observables["leaks"] for f in frames) == 0


@pytest.mark.xfail(strict=True, reason="measured mean |Z - Z_exp| / Z_exp over T in [1, 3]: "
                   "9.2 % (a = 2.25 in) and 7.3 % (a = 1.125 in) at dx 0.02 (front ahead)")
def test_dam_break_leading_edge_within_5_percent_of_martin_moyce(dam):
    sc, frames = dam
    a = sc.fluid[0].region[2]
    g = math.hypot(*sc.sph.gravity)
    t = np.array([f.time for f in frames])
    z = np.array([leading_edge(f.position, sc.simulation.spacing) for f in frames]) / a
    big_t = t * math.sqrt(2 * g / a)
    for name, pts in MARTIN_MOYCE_1952.items():
        sel = (pts[:, 0] >= 1.0) & (pts[:, 0] <= 3.0)
        dev = np.abs(np.interp(pts[sel, 0], big_t, z) - pts[sel, 1]) / pts[sel, 1]
        assert dev.mean() <= 0.05, (name, dev)


def test_tank_mean_density_error_and_leaks(tank):
    _, frames = tank
    means = [compression(f).mean() for f in frames[1:]]
    assert max(means) <= 1e-3, max(means)
    assert max(f.observables["leaks"] for f in frames) == 0


@pytest.mark.xfail(strict=True, reason="measured: per-row error 65 % mean, 175 % max over "
                   "t in [1, 2] s; pressure "
                   "builds only where a step compresses, and the Jacobi iteration carries it "
                   "about one support per iteration, so the upper column carries none")
def test_tank_per_row_pressure_error_below_1_percent(tank):
    _, frames = tank
    late = [f.observables["hydrostatic_error"] for f in frames if f.time >= 1.0]
    assert max(late) <= 0.01, max(late)


@pytest.mark.xfail(strict=True, reason="measured: drift up to 4.9 dx between t = 1 and 2 s")
def test_tank_particles_drift_less_than_a_fifth_of_dx(tank):
    sc, frames = tank
    t = np.array([f.time for f in frames])
    k = int(np.searchsorted(t, 1.0 - 1e-9))
    d = np.hypot(*(frames[-1].position - frames[k].position).T)
    assert d.max() < 0.2 * sc.simulation.spacing, d.max() / sc.simulation.spacing
