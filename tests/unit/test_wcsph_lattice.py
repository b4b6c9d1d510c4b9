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
from sphcli.models.walls import SIDES, wall_layers, wall_particles_labelled
from sphcli.models.wcsph.model import (
    box_walls,
    fluid_particles,
    hexagonal_lattice,
    hexagonal_lattice_sum,
    hexagonal_walls,
    hydrostatic_start,
    particle_lattice_sum,
    sound_speed,
)
from sphcli.models.wcsph.spec import WCSPHSpec, dataset_walls
from sphcli.numerics.sph_kernels import KERNEL_IDS, W, dW, lattice_sum, pressure_lattice_moment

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


@pytest.mark.parametrize("kernel", ["wendland", "poly6_spiky"])
def test_hexagonal_walls_continue_the_fluid_lattice_without_a_seam(kernel):
    """sph.lattice = "hexagonal": fluid and box walls together are one triangular lattice.
    Every fluid particle's six nearest neighbours (walls included) sit at the lattice's two
    distances a and sqrt(a^2/4 + b^2), the seventh farther (below the free surface's row); no two particles closer than
    that; the bands are as deep as the square layers (wall_layers dx) and behind the sides
    only. Swapping the right band's row parity (a lattice continued across x = w without
    the mirror) puts particles a/2 closer: the check can fail."""
    sc = tank(lattice="hexagonal", kernel=kernel)
    dx = sc.simulation.spacing
    w, hgt = sc.domain.size
    x, _ = fluid_particles(sc, np.random.default_rng(0))
    xw, side = hexagonal_walls(sc)
    _, a, b = hexagonal_lattice(sc.fluid[0].region, dx)
    near = sorted([a, math.hypot(0.5 * a, b)])
    both = np.concatenate([x, xw])
    below_surface = x[x[:, 1] < sc.fluid[0].region[3] - b]  # the top row has no one above
    d, _ = cKDTree(both).query(below_surface, k=8)
    assert np.allclose(d[:, 1:7].min(1), near[0], rtol=1e-9)
    assert np.all(d[:, 1:7].max(1) <= near[1] * (1 + 1e-9))
    assert np.all(d[:, 7] > near[1] * 1.2)
    assert cKDTree(both).query(both, k=2)[0][:, 1].min() >= near[0] * (1 - 1e-9)
    depth = wall_layers(sc) * dx
    behind = np.max(np.stack([-xw[:, 0], xw[:, 0] - w, -xw[:, 1], xw[:, 1] - hgt], 1), 1)
    assert np.all((behind > 0) & (behind < depth))
    assert behind.max() > depth - b
    for k, name in enumerate(SIDES):
        assert np.any(side == k) == (name in sc.sph.walls)
    # per unit area of the band about as many as the square layers (1 / dx^2; the band's
    # inner and outer edges cut the lattice's rows of sites)
    left = (side == SIDES.index("left"))
    assert abs(left.sum() * dx**2 / (hgt * depth) - 1.0) < 0.1


def test_hexagonal_walls_feed_the_run_and_the_export():
    """The model (box_walls) places the hexagonal walls (lifted: poly6/spiky's defaults
    level the rows) and the dataset export writes those; the spec's wall count is their
    count; without the lift they are hexagonal_walls; a square tank keeps the square
    layers."""
    hx, sq = tank(kernel="poly6_spiky"), tank()
    assert (hx.sph.lattice, hx.sph.wall_rows) == ("hexagonal", "hydrostatic")
    xw, side = box_walls(hx, sound_speed(hx)[0])
    flat, flat_side = hexagonal_walls(hx)
    assert np.array_equal(side, flat_side) and not np.array_equal(xw, flat)
    assert WCSPHSpec().wall_count(hx) == len(xw)
    exported, _ = dataset_walls(hx)
    assert np.array_equal(np.sort(exported, 0), np.sort(xw, 0))
    unlifted = tank(kernel="poly6_spiky", wall_rows="lattice")
    assert np.array_equal(box_walls(unlifted, sound_speed(unlifted)[0])[0], flat)
    assert np.array_equal(box_walls(sq, sound_speed(sq)[0])[0], wall_particles_labelled(sq)[0])


def test_hydrostatic_rows_lift_the_hexagonal_side_walls_with_the_fluid():
    """sph.wall_rows = "hydrostatic" with the hexagonal lattice: each side wall row is lifted
    exactly as the fluid row beside it (hydrostatic_lift), so the rows stay level."""
    sc = tank(lattice="hexagonal", wall_rows="hydrostatic", gravity_ramp=0.0)
    c0 = sound_speed(sc)[0]
    x, _, block = fluid_particles(sc, np.random.default_rng(0), with_blocks=True)
    x, _ = hydrostatic_start(sc, x, c0, block, tuple(sc.sph.gravity))
    xw, side = box_walls(sc, c0)
    flat, _ = hexagonal_walls(sc)
    left = side == SIDES.index("left")
    lifted = xw[left, 1]
    assert np.all(lifted <= flat[left, 1] + 1e-15) and np.any(lifted < flat[left, 1] - 1e-6)
    fluid_rows = np.unique(np.round(x[:, 1], 12))
    assert np.all(np.min(np.abs(lifted[lifted < 1.0][:, None] - fluid_rows[None, :]), 1) < 1e-12)


def test_the_hexagonal_pressure_moment_is_the_lattice_sum_of_its_definition():
    """pressure_lattice_moment(..., hexagonal=(a, b)) equals a brute-force sum over a large
    triangular block's interior site of (x^2 + y^2)/2 F V; and tends to -1 at large h."""
    dx, kid = 0.04, KERNEL_IDS["poly6_spiky"]
    x, a, b = hexagonal_lattice([0.0, 0.0, 2.0, 2.0], dx)
    h = 1.5 * dx
    c = x[np.argmin(np.hypot(x[:, 0] - 1.0, x[:, 1] - 1.0))]
    r = x - c
    q = np.hypot(*r.T)
    m = q > 0
    brute = np.sum(0.5 * (r[m] ** 2).sum(1) * dW(kid, q[m], h) / q[m]) / hexagonal_lattice_sum(kid, h, a, b)
    assert math.isclose(pressure_lattice_moment(kid, h, dx, 0.0, (a, b)), brute, rel_tol=1e-10)
    assert pressure_lattice_moment(kid, 6 * dx, dx, 0.0, (a, b)) == pytest.approx(-1.0, abs=3e-3)


def test_the_estimate_counts_the_hexagonal_lattice():
    """The spec's block lattices (what the cost estimate, the checks and the stability map
    count) give the hexagonal block's particle count (2,538 for the tank at dx 0.02, not the
    square lattice's 2,500): the fluid_particles the model is built from."""
    hx = tank(kernel="poly6_spiky")
    (block,) = WCSPHSpec().lattices(hx)
    x, _ = fluid_particles(hx, np.random.default_rng(0))
    assert block.count == len(x) == 2538
    (square,) = WCSPHSpec().lattices(tank())
    assert square.count == 2500
