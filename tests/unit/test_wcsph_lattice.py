"""sph.lattice = "hexagonal": the triangular start lattice of the WCSPH fluid blocks
(sphcli/models/wcsph/model.py hexagonal_lattice), on constructed blocks; numpy only, no
compiled kernel."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sphcli.models import validate_document
from sphcli.models.wcsph.model import (
    fluid_particles,
    hexagonal_lattice,
    hexagonal_lattice_sum,
    particle_lattice_sum,
)
from sphcli.numerics.sph_kernels import KERNEL_IDS, W, lattice_sum

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "scenarios" / "validation" / "tank_at_rest.toml"


@pytest.mark.parametrize("dx", [0.04, 0.02, 0.013])
def test_hexagonal_lattice_fills_the_block_with_dx2_per_site(dx):
    """Inside the block, every site half a row spacing from the bottom and top, the area per
    site within 3 % of dx^2, rows b apart with alternate rows offset by a/2, each row
    dx/2 - a/4 from one side and dx/2 + a/4 from the other (mean gap dx/2), six nearest
    neighbours in the interior within 3 % of each other and of the equilateral
    spacing a0 = dx sqrt(2 / sqrt 3)."""
    region = [0.1, 0.2, 1.1, 1.2]
    x, a, b = hexagonal_lattice(region, dx)
    assert np.all((x[:, 0] > region[0]) & (x[:, 0] < region[2]))
    assert np.all((x[:, 1] > region[1]) & (x[:, 1] < region[3]))
    assert abs(a * b / dx**2 - 1.0) < 0.03
    assert abs(b / a - math.sqrt(3.0) / 2.0) < 0.03
    assert math.isclose(x[:, 1].min() - region[1], 0.5 * b)
    assert math.isclose(region[3] - x[:, 1].max(), 0.5 * b)
    rows = np.round((x[:, 1] - region[1]) / b - 0.5).astype(int)
    for j in (0, 1):
        xs = np.sort(x[rows == j, 0])
        assert np.allclose(np.diff(xs), a)
        gaps = sorted([xs[0] - region[0], region[2] - xs[-1]])
        assert np.allclose(gaps, [0.5 * dx - 0.25 * a, 0.5 * dx + 0.25 * a])
        assert math.isclose(xs[0] - region[0], 0.5 * dx + (0.5 * j - 0.25) * a)
    inner = ((x[:, 0] > region[0] + 3 * dx) & (x[:, 0] < region[2] - 3 * dx)
             & (x[:, 1] > region[1] + 3 * dx) & (x[:, 1] < region[3] - 3 * dx))
    d, _ = cKDTree(x).query(x[inner], k=7)
    six = d[:, 1:]
    assert np.all(six.max(1) / six.min(1) < 1.03)
    a0 = dx * math.sqrt(2.0 / math.sqrt(3.0))  # equilateral with a0 b0 = dx^2
    assert np.all(np.abs(six / a0 - 1.0) < 0.03)


@pytest.mark.parametrize("kernel,hf", [("wendland", 2.0), ("cubic", 1.3), ("gaussian", 1.3),
                                       ("poly6_spiky", 1.3)])
def test_hexagonal_lattice_sum_is_the_interior_sum(kernel, hf):
    """hexagonal_lattice_sum equals the kernel sum at an interior site of a large block
    (brute force over every site), and times the area per site is 1 to within 0.5 %."""
    dx = 0.04
    kid = KERNEL_IDS[kernel]
    h = hf * dx
    x, a, b = hexagonal_lattice([0.0, 0.0, 2.0, 2.0], dx)
    centre = x[np.argmin(np.hypot(x[:, 0] - 1.0, x[:, 1] - 1.0))]
    brute = float(W(kid, np.hypot(*(x - centre).T), h).sum())
    assert math.isclose(hexagonal_lattice_sum(kid, h, a, b), brute, rel_tol=1e-12)
    assert abs(brute * a * b - 1.0) < 0.005


def tank(**sph):
    doc = tomllib.loads(TANK.read_text())
    doc["sph"].update(sph)
    return validate_document(doc, "test").scenario


def test_the_tank_starts_on_the_lattice_its_key_names():
    """sph.lattice: square (the default) gives the dx lattice and the square lattice sum;
    hexagonal the triangular lattice of the block and its own sum (the mass rho0 / sum)."""
    sq, hx = tank(), tank(lattice="hexagonal")
    rng = np.random.default_rng(0)
    xs, _ = fluid_particles(sq, rng)
    xh, _ = fluid_particles(hx, rng)
    dx = sq.simulation.spacing
    assert sq.sph.lattice == "square" and len(xs) == 50 * 50
    assert np.allclose(np.sort(np.unique(np.round(xs[:, 1] / dx - 0.5, 9))), np.arange(50))
    ref, a, b = hexagonal_lattice(hx.fluid[0].region, dx)
    assert np.array_equal(xh, ref)
    kid = KERNEL_IDS[hx.sph.kernel]
    h = hx.sph.h_factor * dx
    assert particle_lattice_sum(sq, kid, h) == lattice_sum(kid, h, dx)
    assert particle_lattice_sum(hx, kid, h) == hexagonal_lattice_sum(kid, h, a, b)
