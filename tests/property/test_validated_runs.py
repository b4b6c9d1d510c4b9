"""A scenario that validates runs (issue 20, "what to build" 3 and 4): extremes of every
numeric key of both models, one to three at a time, either fail validation with one line
per problem (a ScenarioError, never another exception) or build a model whose initial
frame its file can hold, whose first step returns (a clean divergence at most), and whose
cost estimate is finite - without a numpy warning (an error in this module). Hypothesis
runs derandomized and bounded; the scenes are small (a count, not a spacing, fills the
ddr block, so a region does not change the particle count)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphcli.errors import InputError
from sphcli.models import spec_of, validate_document
from sphcli.run import driver
from sphcli.scenario.reading import parse_toml_text

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

DDR = """\
[simulation]
steps = 20
output_every = 10
substeps = 2

[domain]
size = [40.0, 40.0]

[[fluid]]
region = [5.0, 0.0, 23.6, 15.5]
count = 60

[ddr]
stiffness = 0.05
near_stiffness = 0.05

[[obstacles]]
shape = "circle"
center = [30.0, 30.0]
radius = 3.0

[[interactions]]
kind = "attract"
center = [10.0, 10.0]
radius = 5.0

[output]
fields = ["velocity", "density", "pressure", "near_pressure"]
"""

WCSPH = """\
[simulation]
model = "wcsph"
spacing = 0.25
t_end = 0.05

[domain]
size = [4.0, 3.0]

[[fluid]]
region = [0.0, 0.0, 1.0, 2.0]

[[obstacles]]
shape = "rectangle"
region = [3.0, 0.0, 3.5, 0.5]

[sph]
walls = ["left", "right", "bottom"]

[output]
interval = 0.02
fields = ["velocity", "density", "pressure"]
"""

FLOATS = [0.0, -0.0, 5e-324, 1e-300, 1e-160, 1e-40, 1e-20, 1e-6, 0.5, 2.0, 1e20, 1e38,
          3.5e38, 1e154, 1e300, 1.7976931348623157e308, -1.0, -1e308]
INTS = [0, 1, 2, 7, 4096, 10**9, 2**31, 2**62, 2**63 - 1]

# (key, kind): "f" a number, "i" an integer, "v" a vector [x, y], "r" a region
DDR_KEYS = [("simulation.steps", "i"), ("simulation.output_every", "i"),
            ("simulation.substeps", "i"), ("simulation.seed", "i"), ("domain.size", "v"),
            ("fluid.0.region", "r"), ("fluid.0.count", "i"), ("fluid.0.jitter", "f"),
            ("fluid.0.velocity", "v"), ("obstacles.0.center", "v"), ("obstacles.0.radius", "f"),
            ("interactions.0.center", "v"), ("interactions.0.radius", "f"),
            ("interactions.0.strength", "f"), ("interactions.0.velocity", "v"),
            ("interactions.0.start", "i")] + [
    (f"ddr.{k}", "f") for k in ("radius", "rest_density", "stiffness", "near_stiffness",
                                "gravity", "wall_response", "obstacle_response",
                                "viscosity_linear", "viscosity_quadratic")]
WCSPH_KEYS = [("simulation.spacing", "f"), ("simulation.t_end", "f"), ("simulation.steps", "i"),
              ("simulation.output_every", "i"), ("output.interval", "f"), ("domain.size", "v"),
              ("fluid.0.region", "r"), ("fluid.0.jitter", "f"), ("fluid.0.velocity", "v"),
              ("obstacles.0.region", "r")] + [
    (f"sph.{k}", "f") for k in ("h_factor", "rest_density", "gamma", "max_velocity",
                                "sound_speed", "alpha", "gravity_ramp", "cfl", "dt")] + [
    ("sph.gravity", "v")]


def value(draw, kind: str):
    if kind == "i":
        return draw(st.sampled_from(INTS))
    f = st.sampled_from(FLOATS)
    if kind == "f":
        return draw(f)
    if kind == "v":
        return [draw(f), draw(st.sampled_from([0.0, 1.0, 40.0]) | f)]
    lo, hi = draw(f), draw(f)
    return [0.0, 0.0, abs(hi) or 1.0, abs(lo) or 1.0] if draw(st.booleans()) else \
        [min(lo, hi), 0.0, max(lo, hi), 2.0]


@st.composite
def extremes(draw):
    base, keys = draw(st.sampled_from([(DDR, DDR_KEYS), (WCSPH, WCSPH_KEYS)]))
    doc = parse_toml_text(base, "base")
    sets = []
    for key, kind in draw(st.lists(st.sampled_from(keys), min_size=1, max_size=3,
                                   unique=True)):
        sets.append((key, value(draw, kind)))
    if draw(st.booleans()):
        sets.append(("output.precision", "float64"))
    return doc, sets


@SETTINGS
@given(case=extremes())
def test_a_scenario_that_validates_builds_and_steps(case):
    doc, sets = case
    try:
        sc = validate_document(doc, "s", sets).scenario
    except InputError as exc:  # a ScenarioError: one line per problem, each a key path
        assert all(line.startswith("s: ") and "\n" not in line for line in exc.problems)
        return
    spec = spec_of(sc)
    n = sum(b.count for b in spec.lattices(sc))
    if n > 50_000:  # valid but big: only its estimate
        facts = spec.cost(sc, n, spec.wall_count(sc))
        assert 0 <= facts.steps < 2**63 and 0 <= facts.frames < 2**63
        return
    from sphcli.cost.estimate import estimate

    est = estimate(sc, 1)
    assert math.isfinite(est.seconds) and math.isfinite(est.memory_bytes)
    assert 0 <= est.steps < 2**63 and 0 <= est.frames < 2**63
    driver.set_threads(1)
    model = driver.build_model(sc)
    frame = model.frame(list(sc.output.fields))
    assert driver.frame_divergence(sc, frame, start=True) is None, sets
    assert model.frames_remaining() < 2**63
    if not model.done():
        d = model.advance(1)
        assert d is None or d.message.startswith("diverged at step ")
        if d is None:
            with np.errstate(all="ignore"):  # a blow-up after a step is the driver's to stop
                later = model.frame(list(sc.output.fields))
            div = driver.frame_divergence(sc, later)
            assert div is None or " - " in div.message
