"""Unit: thesis-model kernels against naive pairwise sums and conservation laws."""

import numpy as np
import pytest

from sphcli.models import validate_document
from sphcli.models.ddr.model import DDRModel
from tests.naive import densities_pairwise


def model(n_side=12, spacing=1.3, **ddr):
    doc = {"domain": {"size": [60.0, 60.0]},
           "fluid": [{"region": [10.0, 10.0, 10.0 + n_side * spacing, 10.0 + n_side * spacing],
                      "spacing": spacing, "jitter": 0.4}],
           "ddr": {"gravity": 0.0, **ddr}, "simulation": {"seed": 5}}
    return DDRModel(validate_document(doc, "test").scenario)


@pytest.mark.parametrize("cells_per_radius", [1, 2, 3])
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_densities_equal_naive_pairwise_sum(precision, cells_per_radius):
    doc = {"domain": {"size": [60.0, 60.0]}, "simulation": {"precision": precision},
           "fluid": [{"region": [10.0, 10.0, 25.6, 25.6], "spacing": 1.3, "jitter": 0.4}]}
    m = DDRModel(validate_document(doc, "t").scenario, cells_per_radius=cells_per_radius)
    assert m.grid_i[2] == cells_per_radius
    m.advance(3)  # a disordered state
    fr = m.frame(["density", "near_density", "pressure", "near_pressure"])
    p = m.scenario.ddr
    rho, rhon, P, Pn = densities_pairwise(fr.position, p.radius, p.rest_density, p.stiffness,
                                          p.near_stiffness)
    tol = 1e-10 if precision == "float64" else 1e-4
    np.testing.assert_allclose(fr.fields["density"], rho, rtol=tol, atol=tol)
    np.testing.assert_allclose(fr.fields["near_density"], rhon, rtol=tol, atol=tol)
    np.testing.assert_allclose(fr.fields["pressure"], P, rtol=tol, atol=tol)
    np.testing.assert_allclose(fr.fields["near_pressure"], Pn, rtol=tol, atol=tol)
    assert m.x.dtype == np.dtype(precision)


def test_pair_displacements_conserve_momentum():
    """Without gravity and walls, the pair (and viscosity) displacements sum to zero."""
    m = model(viscosity_linear=0.3, viscosity_quadratic=0.1)
    m.advance(2)
    assert np.all((m.x > 0) & (m.x < 60))  # no wall term involved
    total = m.D.sum(axis=0)
    scale = np.abs(m.D).sum(axis=0)
    assert np.all(np.abs(total) <= 1e-12 * np.maximum(scale, 1e-300) + 1e-15)
    assert np.abs(m.D).max() > 1e-6  # the displacements are not trivially zero


def test_coincident_particles_separate_without_nan():
    doc = {"domain": {"size": [50.0, 50.0]},
           "fluid": [{"region": [24.0, 24.0, 26.0, 26.0], "count": 12, "jitter": 0.0}],
           "ddr": {"gravity": 0.0}, "simulation": {"substeps": 4}}
    m = DDRModel(validate_document(doc, "t").scenario)
    m.x[:] = 25.0  # everyone at one point
    m.v[:] = 0.0
    m.update_displacements()
    assert np.all(np.isfinite(m.D))
    np.testing.assert_allclose(m.D.sum(axis=0), 0.0, atol=1e-12)  # antisymmetric directions
    div = m.advance(50)
    assert div is None
    fr = m.frame([])
    assert np.all(np.isfinite(fr.position))
    spread = np.sqrt(((fr.position - fr.position.mean(0)) ** 2).sum(1))
    assert spread.max() > 1.0  # the pile came apart
    assert len(np.unique(np.round(fr.position, 6), axis=0)) == 12


def test_walls_push_back_inside():
    doc = {"domain": {"size": [50.0, 50.0]},
           "fluid": [{"region": [10.0, 10.0, 12.0, 12.0], "count": 1, "jitter": 0.0}],
           "ddr": {"gravity": 0.0, "wall_response": 0.5}}
    m = DDRModel(validate_document(doc, "t").scenario)
    m.x[0] = (-1.0, 51.0)
    m.v[:] = 0.0
    m.update_displacements()
    np.testing.assert_allclose(m.D[0], [0.5 * 1.0, 0.5 * -1.0])


def test_substep_scaling_of_gravity():
    """With n sub-steps, gravity displaces by G dt^2 per sub-step: a free particle falls
    G t^2 / 2 (+ O(dt)) whatever n is."""
    falls = []
    for n in (1, 4, 16):
        doc = {"domain": {"size": [50.0, 2000.0]}, "simulation": {"substeps": n},
               "fluid": [{"region": [10.0, 1900.0, 12.0, 1902.0], "count": 1, "jitter": 0.0}],
               "ddr": {"gravity": 0.01}}
        m = DDRModel(validate_document(doc, "t").scenario)
        y0 = m.frame([]).position[0, 1]
        m.advance(100)
        falls.append(y0 - m.frame([]).position[0, 1])
    for n, f in zip((1, 4, 16), falls):
        steps = 100 * n  # sub-steps; Verlet from rest: sum_k k G dt^2 = G dt^2 N (N + 1) / 2
        assert f == pytest.approx(0.01 / n**2 * steps * (steps + 1) / 2, rel=1e-9)
    assert falls[2] == pytest.approx(0.5 * 0.01 * 100**2, rel=2e-3)  # -> G t^2 / 2


def test_undeclared_terms_are_not_computed():
    """kn = 0 and no near field written: the near term is compiled out (rho_near stays 0);
    asking for near_density turns it back on, with the same positions."""
    base = {"domain": {"size": [60.0, 60.0]}, "ddr": {"near_stiffness": 0.0},
            "fluid": [{"region": [10.0, 10.0, 25.6, 25.6], "spacing": 1.3, "jitter": 0.4}]}
    off = DDRModel(validate_document(base, "t").scenario)
    on = DDRModel(validate_document({**base, "output": {"fields": ["near_density"]}}, "t").scenario)
    assert off.near is None and on.near is not None and off.viscosity is None
    off.advance(5)
    on.advance(5)
    assert np.all(off.fields[1] == 0) and np.all(on.fields[1] > 0)
    # same physics (kn = 0); the two compiled variants may round differently (FMA)
    np.testing.assert_allclose(off.frame([]).position, on.frame([]).position, rtol=0, atol=1e-9)
