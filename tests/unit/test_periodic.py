"""Periodic boundaries (domain.periodic): minimum-image pairs in the cell grid against the
naive all-pairs oracle on tiled copies of the box, wrapped positions, the checks."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from sphcli.errors import ScenarioError
from sphcli.models import validate_document
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.numerics.grid import periodic_cells, wrap_positions
from tests import naive
from tests.unit.test_naive_oracles import TOL, assert_within, id_order, pressure_scale

BOX = """
[simulation]
model = "wcsph"
spacing = 0.02
t_end = 1.0
[domain]
size = [0.24, 0.24]
periodic = [true, true]
[[fluid]]
region = [0.0, 0.0, 0.24, 0.24]
[sph]
sound_speed = 15.0
alpha = 0.5
negative_pressure = "allow"
density = "summation"  # the oracle sums the density (the default, continuity, integrates it)
h_factor = 1.3  # as these tests were written (the Wendland default became 2.0)
walls = []
"""


def periodic_model(text: str, sets=(), seed=5, disorder=0.2):
    """A model restarted at t = 0.1 from its lattice perturbed by N(0, disorder dx) (so
    particles sit across the periodic sides) with velocities N(0, 0.5 m/s)."""
    m = WCSPHModel(validate_document(tomllib.loads(text), "periodic", sets).scenario)
    rng = np.random.default_rng(seed)
    lattice = m.frame([]).position
    m.start_from_frame(lattice + rng.normal(0.0, disorder * m.dx, lattice.shape),
                       rng.normal(0.0, 0.5, lattice.shape), 3, 0.1)
    return m


def tiled_oracle(m: WCSPHModel, tiles_x: int, tiles_y: int):
    """naive.wcsph_state of the box tiled (2 tiles_x + 1) x (2 tiles_y + 1) times (fluid
    and walls), for the centre copy: exact for the periodic system when each tile is at
    least two supports long (a centre particle's neighbours and theirs are all present)."""
    w, h = m.scenario.domain.size
    x = id_order(m, m.x) - m.offset
    v = id_order(m, m.v)
    xw = m.wall_positions()
    shifts = [(i * w, j * h) for i in range(-tiles_x, tiles_x + 1)
              for j in range(-tiles_y, tiles_y + 1)]
    centre = shifts.index((0.0, 0.0))
    xs = np.concatenate([x + s for s in shifts])
    vs = np.concatenate([v for _ in shifts])
    xws = np.concatenate([xw + s for s in shifts]) if len(xw) else xw
    p = m.scenario.sph
    ref = naive.wcsph_state(xs, vs, xws, kernel=p.kernel, h=m.h, mass=m.mass,
                            rho0=p.rest_density, c0=m.c0, gamma=p.gamma, alpha=p.alpha,
                            g=p.gravity, t=0.1, ramp=p.gravity_ramp,
                            clamp=p.negative_pressure == "clamp")
    n, nw = m.n, len(xw)
    own = slice(centre * n, (centre + 1) * n)
    walls = slice(centre * nw, (centre + 1) * nw)
    return {"rho": ref["rho"][own], "p": ref["p"][own], "a": ref["a"][own],
            "a_scale": ref["a_scale"][own], "rho_w": ref["rho_w"][walls],
            "p_w": ref["p_w"][walls]}


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_fully_periodic_box_matches_tiled_oracle():
    """Density, pressure and accelerations of a disordered, moving, fully periodic box
    (144 particles, many pairs across the sides and corners) equal the all-pairs sums of
    the 3 x 3 tiled box."""
    m = periodic_model(BOX)
    pos = m.frame([]).position
    assert pos.min() >= 0.0 and pos.max() < 0.24  # wrapped into the box
    across = (pos < m.support).any(1) | (pos > 0.24 - m.support).any(1)
    assert across.sum() > 80
    ref = tiled_oracle(m, 1, 1)
    tol = TOL["float64"]
    assert_within(id_order(m, m.rho), ref["rho"], ref["rho"], tol, "rho")
    assert_within(id_order(m, m.press), ref["p"], pressure_scale(m, ref["p"]), tol, "p")
    assert_within(id_order(m, m.a), ref["a"], ref["a_scale"], tol, "a")
    # without the images the edge particles would miss neighbours: the density varies
    # by far more than the tolerance across the box
    assert np.ptp(ref["rho"]) > 1e3 * tol * ref["rho"].max()


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_channel_periodic_in_x_with_walls_matches_tiled_oracle():
    """A channel periodic along x between bottom and top walls: the wall pressure sees the
    fluid across the periodic sides too."""
    text = (BOX.replace("periodic = [true, true]", "periodic = [true, false]")
            .replace('walls = []', 'walls = ["bottom", "top"]')
            .replace("size = [0.24, 0.24]", "size = [0.24, 0.16]")
            .replace("region = [0.0, 0.0, 0.24, 0.24]", "region = [0.0, 0.0, 0.24, 0.16]"))
    m = periodic_model(text, disorder=0.1)
    ref = tiled_oracle(m, 1, 0)
    tol = TOL["float64"]
    assert_within(id_order(m, m.rho), ref["rho"], ref["rho"], tol, "rho")
    assert_within(id_order(m, m.a), ref["a"], ref["a_scale"], tol, "a")
    assert_within(m.wall_rho, ref["rho_w"], ref["rho_w"], tol, "rho_w")
    p_w = m.wall_p_over_rho2 * m.wall_rho**2
    assert_within(p_w, ref["p_w"], pressure_scale(m, ref["p_w"]), tol, "p_w")


def test_positions_wrap_into_the_box():
    per = np.array([1.0, 0.0, 2.0, 1.0])
    x = np.array([[-0.5, -0.5], [2.0, 3.0], [4.25, 0.5], [-1e-18, 0.0], [1.999, 0.2]])
    wrap_positions(x, per)
    assert x.tolist() == [[1.5, -0.5], [0.0, 3.0], [0.25, 0.5], [0.0, 0.0], [1.999, 0.2]]


def test_periodic_cells_divide_every_periodic_length():
    assert periodic_cells((1.0, 2.0), (True, True), 0.065) == pytest.approx(1 / 15)
    assert periodic_cells((1.0, 5.3), (True, False), 0.3) == pytest.approx(1 / 3)
    assert periodic_cells((0.24, 0.26), (True, True), 0.052) is None


@pytest.mark.parametrize("sets, key, words", [
    ([], "sph.walls", "no wall on the sides of periodic axis x"),
    ([("sph.walls", ["left", "bottom", "top"])], "sph.walls", "got left"),
    ([("sph.walls", ["bottom", "top"]), ("domain.size", [0.25, 0.24])], "domain.size",
     "whole number of simulation.spacing"),
    ([("sph.walls", ["bottom", "top"]), ("domain.size", [0.06, 0.24])], "domain.size",
     "periodic width of at least 3 grid cells"),
    ([("sph.walls", []), ("domain.periodic", [True, True]),
      ("domain.size", [0.24, 0.26])], "domain.size", "common cell size"),
    ([("sph.walls", ["bottom", "top"]), ("obstacles", [{"shape": "circle",
      "center": [0.01, 0.1], "radius": 0.03}])], "obstacles.0", "inside the box along"),
    ([("simulation.model", "dfsph")], "domain.periodic", "it has no periodic boundaries"),
])
def test_periodic_scene_errors_name_the_key(sets, key, words):
    text = (BOX.replace("periodic = [true, true]", "periodic = [true, false]")
            .replace('walls = []\n', "").replace("alpha = 0.5\n", "")
            .replace('negative_pressure = "allow"\n', "")
            .replace("region = [0.0, 0.0, 0.24, 0.24]", "region = [0.0, 0.0, 0.04, 0.04]"))
    with pytest.raises(ScenarioError) as err:
        validate_document(tomllib.loads(text), "bad.toml", sets)
    msg = str(err.value)
    assert key in msg and words in msg, msg


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_export_statistics_and_bounds_use_the_period():
    """A particle that crosses a periodic side between frames moved by the minimum image
    (its velocity statistics are those of the unwrapped track); a periodic axis's bounds are
    the box, without wall margin, and are not raised to a cell-grid-safe value."""
    from types import SimpleNamespace

    from sphcli.export.api import _bounds, _shifted
    from sphcli.export.stats import Statistics, minimum_image

    track = np.array([0.9, 0.95, 0.0, 0.05, 0.1])  # x of one particle, wrapped at 1
    wrapped = np.stack([track, np.full(5, 0.5)], 1)[:, None, :]
    unwrapped = np.stack([np.array([0.9, 0.95, 1.0, 1.05, 1.1]), np.full(5, 0.5)], 1)[:, None, :]
    a, b = Statistics(), Statistics()
    a.add(wrapped, [1.0, 0.0])
    b.add(unwrapped)
    for key, value in a.result().items():
        np.testing.assert_allclose(value, b.result()[key], atol=1e-12)
    np.testing.assert_allclose(minimum_image(np.array([[0.96, -0.97]]), [1.0, 2.0]),
                               [[-0.04, -0.97]], atol=1e-15)
    facts = SimpleNamespace(wall_margin=0.0, periodic=(True, False))
    member = SimpleNamespace(facts=facts, domain_size=(1.0, 2.0),
                             walls_lo=np.array([0.01, -0.05]), walls_hi=np.array([0.99, 2.05]))
    bounds = _bounds([member], 0.02)
    assert bounds[0] == [0.0, 1.0] and bounds[1] == pytest.approx([-0.06, 2.06])
    offset, shifted = _shifted(bounds, 0.029, (True, False))
    assert offset[0] == 0.0 and shifted[0] == [0.0, 1.0]
