"""sph.body_force_mean = "removed": the kernel that takes the mean of the region body force
off every particle (against a naive sum), and the check that the key has regions to act on."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphcli.errors import ScenarioError
from sphcli.models import validate_document
from sphcli.models.wcsph.kernels import remove_body_mean

RPF = Path(__file__).resolve().parents[2] / "scenarios" / "validation" / "reverse_poiseuille.toml"
# rows x0, y0, x1, y1, ax, ay: the reverse Poiseuille regions of a 1 x 2 box
REGIONS = np.array([[0.0, 1.0, 1.0, 2.0, -1.0, 0.0],
                    [0.0, 0.0, 1.0, 1.0, 1.0, 0.0]])


def naive_region_force(x: np.ndarray) -> np.ndarray:
    """The regions' acceleration of each particle, written out for this pair of halves."""
    return np.stack([np.where(x[:, 1] >= 1.0, -1.0, 1.0), np.zeros(len(x))], 1)


def test_the_mean_of_the_body_force_is_taken_off_every_particle():
    """7 particles above y = 1 and 3 below: the body force's mean is (3 - 7) / 10 = -0.4 m/s^2
    along x, so every particle's acceleration rises by 0.4 and the sum of the body-force part
    over the particles becomes 0; y is untouched."""
    rng = np.random.default_rng(3)
    x = np.concatenate([np.stack([rng.random(7), 1.0 + rng.random(7)], 1),
                        np.stack([rng.random(3), rng.random(3)], 1)])
    other = rng.normal(size=(10, 2))  # pair forces already in a
    a = other + naive_region_force(x)
    remove_body_mean(REGIONS, x[:, 0].copy(), x[:, 1].copy(), a)
    np.testing.assert_allclose(a - other, naive_region_force(x) + [0.4, 0.0], atol=1e-15)
    assert abs((a - other)[:, 0].sum()) < 1e-13
    np.testing.assert_array_equal(a[:, 1], other[:, 1])


def test_balanced_halves_are_left_as_they_are():
    x = np.array([[0.5, 0.5], [0.5, 1.5]])
    a = np.array([[1.0, 0.0], [-1.0, 0.0]])
    remove_body_mean(REGIONS, x[:, 0].copy(), x[:, 1].copy(), a)
    np.testing.assert_array_equal(a, [[1.0, 0.0], [-1.0, 0.0]])


def test_removing_the_mean_without_regions_is_refused():
    doc = tomllib.loads(RPF.read_text())
    del doc["sph"]["body_force"]
    doc.pop("reference")
    with pytest.raises(ScenarioError) as err:
        validate_document(doc, "rpf.toml")
    assert "sph.body_force_mean" in str(err.value)
    assert 'expected [[sph.body_force]] regions with sph.body_force_mean = "removed"' in str(
        err.value)


def test_the_shipped_reverse_poiseuille_removes_it_and_the_dataset_keeps_it():
    """The validation scene removes the net part (its analytic profile assumes none); the
    LagrangeBench generator keeps JAX-SPH's forcing as published."""
    sc = validate_document(tomllib.loads(RPF.read_text()), "rpf").scenario
    assert sc.sph.body_force_mean == "removed"
    lb = RPF.parents[1] / "datasets" / "lagrangebench" / "rpf.toml"
    assert validate_document(tomllib.loads(lb.read_text()), "lb").scenario.sph.body_force_mean \
        == "kept"
