"""Unit tests of the SPH smoothing kernels, the Tait equation of state and the WCSPH
integrator: properties, not magic numbers."""

import math

import numpy as np
import pytest

from sphcli.models.wcsph.kernels import tait
from sphcli.numerics import sph_kernels as SK
from tests.naive import spiky_value

KERNELS = sorted(SK.KERNEL_IDS.items())
H = 0.013


def fine_lattice(kid, h=H, per_h=40):
    """Offsets of a square lattice covering the support, spacing h / per_h."""
    d = h / per_h
    reach = int(math.ceil(SK.SUPPORT_FACTOR[kid] * h / d)) + 2
    k = (np.arange(-reach, reach + 1)) * d
    gx, gy = np.meshgrid(k, k)
    return gx.ravel(), gy.ravel(), d


@pytest.mark.parametrize("name,kid", KERNELS)
def test_kernel_integrates_to_one(name, kid):
    gx, gy, d = fine_lattice(kid)
    total = SK.W(kid, np.hypot(gx, gy), H).sum() * d * d
    assert abs(total - 1.0) < 1e-3, total


@pytest.mark.parametrize("name,kid", KERNELS)
def test_first_moment_vanishes_and_gradient_moment_is_minus_identity(name, kid):
    """sum (x_j) W dA = 0 about an off-lattice point, and sum x_j (x) grad W(x - x_j) dA = -I
    (the gradient normalisation: the 2D spiky constant must be -30 / (pi R^5))."""
    gx, gy, d = fine_lattice(kid)
    cx, cy = 0.37 * d, 0.21 * d  # an off-lattice centre
    rx, ry = gx - cx, gy - cy
    r = np.hypot(rx, ry)
    w = SK.W(kid, r, H)
    assert abs((rx * w).sum() * d * d) < 1e-3 * H
    assert abs((ry * w).sum() * d * d) < 1e-3 * H
    f = np.where(r > 0, SK.dW(kid, r, H) / np.where(r > 0, r, 1.0), 0.0)
    m = np.array([[(rx * rx * f).sum(), (rx * ry * f).sum()],
                  [(ry * rx * f).sum(), (ry * ry * f).sum()]]) * d * d
    assert np.allclose(m, -np.eye(2), atol=2e-3), m


@pytest.mark.parametrize("name,kid", KERNELS)
def test_gradient_is_the_derivative(name, kid):
    """dW/dr equals the central finite difference of the kernel it belongs to (for
    poly6_spiky: of the spiky kernel)."""
    r = np.linspace(0.02, SK.SUPPORT_FACTOR[kid] - 0.02, 97) * H
    eps = 1e-7 * H

    def value(rr):
        return spiky_value(rr, H) if kid == SK.POLY6_SPIKY else SK.W(kid, rr, H)

    fd = (value(r + eps) - value(r - eps)) / (2 * eps)
    slope = SK.dW(kid, r, H)
    scale = np.abs(slope).max()
    assert np.abs(fd - slope).max() < 1e-5 * scale


@pytest.mark.parametrize("name,kid", KERNELS)
def test_compact_support_positive_and_decreasing(name, kid):
    support = SK.SUPPORT_FACTOR[kid] * H
    inside = np.linspace(0.0, support * 0.999, 400)
    outside = np.linspace(support * (1 + 1e-12), 3 * support, 50)
    w = SK.W(kid, inside, H)
    assert np.all(w > 0)
    assert np.all(np.diff(w) <= 0)
    assert np.all(SK.W(kid, outside, H) == 0)
    assert np.all(SK.dW(kid, outside, H) == 0)
    assert np.all(SK.dW(kid, inside[1:], H) < 0)


@pytest.mark.parametrize("name,kid", KERNELS)
def test_lattice_sum_matches_brute_force(name, kid):
    dx = H / 1.3
    pts = np.arange(-10, 11) * dx
    gx, gy = np.meshgrid(pts, pts)
    brute = SK.W(kid, np.hypot(gx, gy), H).sum()
    assert SK.lattice_sum(kid, H, dx) == pytest.approx(brute, rel=1e-12)


def test_tait_equation_of_state():
    rho0, c0, gamma = 1000.0, 40.0, 7.0
    b = rho0 * c0 * c0 / gamma
    assert tait(rho0, rho0, b, gamma, False) == 0.0
    assert tait(1.01 * rho0, rho0, b, gamma, False) == pytest.approx(b * (1.01**7 - 1))
    # small compressions: p ~ c0^2 (rho - rho0), the sound speed's definition
    assert tait(1.0001 * rho0, rho0, b, gamma, False) == pytest.approx(c0 * c0 * 0.1, rel=1e-3)
    assert tait(0.99 * rho0, rho0, b, gamma, False) < 0
    assert tait(0.99 * rho0, rho0, b, gamma, True) == 0.0


def test_laminar_mode_factor():
    """The Morris term on a lattice Fourier mode: its long-wave limit is the u = y^2 factor,
    and for the Taylor-Green mode of the 50 x 50 validation scene (Wendland, h = 2 dx) the
    viscous decay rate is 2.5 % slow (the +2.0 % amplitude at t = 1, docs/validation.md);
    refining dx at fixed h / dx brings it to the long-wave factor (0.984), not to 1."""
    w = SK.WENDLAND
    dx = 0.02
    h = 2.0 * dx
    eta2 = 0.01 * h * h
    k = 2.0 * math.pi
    assert SK.laminar_mode_factor(w, h, dx, eta2, 1e-3, 0.0) == pytest.approx(
        SK.laminar_lattice_factor(w, h, dx, eta2), rel=1e-6)
    tgv = SK.laminar_mode_factor(w, h, dx, eta2, k, k)
    assert 0.974 < tgv < 0.976
    fine = SK.laminar_mode_factor(w, h / 16, dx / 16, eta2 / 256, k, k)
    assert fine == pytest.approx(SK.laminar_lattice_factor(w, h, dx, eta2), abs=1e-4)


def test_quintic_laminar_factors_at_adami_h():
    """The quintic spline at Adami 2013's h = dx: its lattice laminar factor and the
    Taylor-Green mode's (docs/validation.md, the quintic spline) are within 1 % of exact,
    closer than Wendland's at h = 2 dx (0.9837, 0.9751), and the mass normalisation's
    lattice sum is 1 / dx^2 within 1e-4."""
    q = SK.QUINTIC
    dx = 0.02
    eta2 = 0.01 * dx * dx
    k = 2.0 * math.pi
    assert SK.lattice_sum(q, dx, dx) * dx * dx == pytest.approx(1.0, abs=1e-4)
    lam = SK.laminar_lattice_factor(q, dx, dx, eta2)
    mode = SK.laminar_mode_factor(q, dx, dx, eta2, k, k)
    assert 0.993 < lam < 0.995
    assert 0.989 < mode < 0.991
    assert mode > SK.laminar_mode_factor(SK.WENDLAND, 2 * dx, dx, 4 * eta2, k, k)
