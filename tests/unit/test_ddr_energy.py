"""Unit: the thesis model's energy (docs/models/ddr.md "Energy").

The pair potential U = (r/4) k sum (rho_i - rho0)^2 + (r/6) kn sum rho_near_i^2, gravity
G y and the wall and circle springs (c/2) depth^2 are checked against the model's
displacement by central finite differences on a random configuration (brute-force
densities from tests/naive.py, not the model's kernels): -dt^2 grad E_pot = D."""

import numpy as np
import pytest

from sphcli.models import validate_document
from sphcli.models.ddr.model import DDRModel, pair_potential, spring_energy
from tests.naive import densities_pairwise

FD_STEP = 1e-6      # central differences: truncation O(h^2), round-off ~1e-16 E / h
FD_TOL = 1e-6       # |D + dt^2 grad E| <= FD_TOL x max |D| (measured 1.9e-8)


def scene(n=40, substeps=2, obstacles=(), seed=3, **ddr):
    doc = {"domain": {"size": [20.0, 20.0]},
           "fluid": [{"region": [2.0, 2.0, 18.0, 18.0], "count": n, "jitter": 0.0}],
           "ddr": {"stiffness": 0.05, "near_stiffness": 0.08, "gravity": 0.0098, **ddr},
           "obstacles": list(obstacles),
           "simulation": {"seed": seed, "substeps": substeps}}
    return validate_document(doc, "test").scenario


def potential(sc, x: np.ndarray) -> float:
    """Total potential energy of positions x (id order), brute force."""
    p = sc.ddr
    rho, rho_near, _, _ = densities_pairwise(x, p.radius, p.rest_density, p.stiffness,
                                             p.near_stiffness)
    return float(np.sum(pair_potential(p, rho, rho_near)) + np.sum(p.gravity * x[:, 1])
                 + np.sum(spring_energy(sc, x, x)))


def model_at(sc, x: np.ndarray) -> DDRModel:
    m = DDRModel(sc)
    m.ids[:] = np.arange(m.n)
    m.x[...] = x
    m.v[...] = 0.0
    m.update_displacements()
    return m


def in_id_order(m: DDRModel, a: np.ndarray) -> np.ndarray:
    inv = np.empty(m.n, np.int64)
    inv[m.ids] = np.arange(m.n)
    return a[inv]


@pytest.mark.parametrize("substeps", [1, 3])
def test_minus_gradient_of_the_potential_is_the_displacement(substeps):
    """Random positions spread over the box and past every wall (springs engaged), a
    circle obstacle (its spring is conservative), gravity on, no viscosity."""
    sc = scene(substeps=substeps, obstacles=[{"shape": "circle", "center": [10.0, 10.0],
                                              "radius": 3.0}])
    rng = np.random.default_rng(7)
    x = rng.uniform(-1.5, 21.5, size=(40, 2))
    m = model_at(sc, x)
    D = in_id_order(m, m.D)
    assert np.count_nonzero((x < 0) | (x > 20)) >= 4  # walls are in the test
    assert np.count_nonzero(np.hypot(x[:, 0] - 10, x[:, 1] - 10) < 3) >= 1  # the circle too
    grad = np.zeros_like(x)
    for i in range(len(x)):
        for c in range(2):
            xp, xm = x.copy(), x.copy()
            xp[i, c] += FD_STEP
            xm[i, c] -= FD_STEP
            grad[i, c] = (potential(sc, xp) - potential(sc, xm)) / (2 * FD_STEP)
    dt2 = (1.0 / substeps) ** 2
    err = np.abs(D + dt2 * grad).max() / np.abs(D).max()
    assert err < FD_TOL, err
    assert np.abs(D).max() > 1e-3 * dt2  # not a trivially zero displacement


def test_energy_of_two_particles():
    """Two particles d = 3 apart (r = 6: q = 1/2, rho = 1/4, rho_near = 1/8), one 0.5 past
    the left wall, known sub-step velocities and pending displacement."""
    sc = scene(n=2, substeps=2, rest_density=10.0, stiffness=0.05, near_stiffness=0.08,
               gravity=0.01, wall_response=1 / 3)
    m = DDRModel(sc)
    m.ids[:] = [0, 1]
    m.x[...] = [[-0.5, 4.0], [2.5, 4.0]]
    m.update_displacements()
    inv = np.empty(2, np.int64)
    inv[m.ids] = [0, 1]
    m.v[inv] = [[0.1, 0.0], [0.0, -0.2]]  # x_n - x_{n-1}, per sub-step (dt = 1/2)
    D = m.D[inv].copy()
    e = m.energy_terms()
    vc = (np.array([[0.1, 0.0], [0.0, -0.2]]) + 0.5 * D) / 0.5
    assert e["kinetic"] == pytest.approx(0.25 * np.sum(vc * vc), rel=1e-14)
    pair = 6 / 4 * 0.05 * (0.25 - 10.0) ** 2 + 6 / 6 * 0.08 * 0.125 ** 2  # per particle
    assert e["pair"] == pytest.approx(pair, rel=1e-14)
    assert e["gravity"] == pytest.approx(0.01 * 4.0, rel=1e-14)
    assert e["springs"] == pytest.approx(0.5 * (1 / 3) * 0.25 / 2, rel=1e-14)
    assert m.energy() == pytest.approx(sum(e.values()), rel=1e-15)
    assert m.frame([]).observables["energy"] == m.energy()


def test_rectangle_spring_is_the_entry_sides():
    """A particle inside a rectangle is held by the spring of the side it entered by
    (where it was one sub-step earlier), as the obstacle pass pushes it."""
    sc = scene(n=1, obstacles=[{"shape": "rectangle", "region": [5.0, 5.0, 15.0, 9.0]}],
               obstacle_response=0.3)
    x = np.array([[6.0, 8.0]])  # 1 below the top, 1 right of the left side
    from_top = spring_energy(sc, x, np.array([[6.0, 9.5]]))
    from_left = spring_energy(sc, x, np.array([[4.0, 8.0]]))
    assert from_top[0] == pytest.approx(0.15 * 1.0 ** 2)
    assert from_left[0] == pytest.approx(0.15 * 1.0 ** 2)
    deep = spring_energy(sc, np.array([[7.5, 7.0]]), np.array([[4.0, 7.0]]))
    assert deep[0] == pytest.approx(0.15 * 2.5 ** 2)  # entered left: 2.5 deep from it
