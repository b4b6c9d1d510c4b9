"""sph.pressure_correction = "lattice": the momentum equation's pressure term divided by minus
its square-lattice gradient moment (sphcli.numerics.sph_kernels.pressure_lattice_moment)."""

from __future__ import annotations

import numpy as np
import pytest

from sphcli.models.wcsph import kernels as K
from sphcli.numerics.sph_kernels import KERNEL_IDS, pressure_lattice_moment
from tests.naive import ramped_gravity
from tests.unit.test_naive_oracles import disordered_tank


@pytest.mark.parametrize("kernel", sorted(KERNEL_IDS))
def test_the_moment_tends_to_minus_one_as_the_kernel_widens(kernel):
    """The lattice sum of x^2 F approximates the integral of x dW/dx = -1; at h = 4 dx
    every kernel is within 3e-3 of it (the truncated Gaussian and poly6/spiky are the
    slowest), and the artificial pressure's weight adds to it."""
    kid = KERNEL_IDS[kernel]
    assert pressure_lattice_moment(kid, 4.0, 1.0) == pytest.approx(-1.0, abs=3e-3)
    assert pressure_lattice_moment(kid, 1.3, 1.0, 0.01) < pressure_lattice_moment(kid, 1.3, 1.0)


def test_the_documented_moments():
    """docs/validation.md's lattice gradient moments (a moment -(1 - e) makes a hydrostatic
    profile e too steep), and the cubic's with Monaghan's eps = 0.01."""
    moment = {("wendland", 1.3): -0.964, ("wendland", 2.0): -0.998, ("cubic", 1.3): -1.011,
              ("gaussian", 1.3): -0.9997, ("poly6_spiky", 1.3): -0.947}
    for (kernel, h), expected in moment.items():
        assert pressure_lattice_moment(KERNEL_IDS[kernel], h, 1.0) == pytest.approx(
            expected, abs=6e-4), kernel
    # dx only sets the scale
    assert pressure_lattice_moment(KERNEL_IDS["cubic"], 0.013, 0.01) == pytest.approx(
        pressure_lattice_moment(KERNEL_IDS["cubic"], 1.3, 1.0), rel=1e-12)
    assert pressure_lattice_moment(KERNEL_IDS["cubic"], 1.3, 1.0, 0.01) == pytest.approx(
        -1.0148, abs=1e-4)


def test_the_pressure_term_alone_is_scaled_by_the_moment():
    """The disordered tank (fluid and wall pairs, clamped pressures) without viscosity: with
    the correction the pair part of every acceleration, a - g(t), is the uncorrected one times
    -1 / moment (the cubic at 1.3 dx: 0.9895), to rounding; the default scale is exactly 1."""
    plain, _ = disordered_tank("cubic", 0.0)
    assert plain.prm[K.P_PRESSURE_SCALE] == 1.0
    corrected, _ = disordered_tank("cubic", 0.0, pressure_correction="lattice")
    scale = -1.0 / pressure_lattice_moment(KERNEL_IDS["cubic"], plain.h, plain.dx)
    assert corrected.prm[K.P_PRESSURE_SCALE] == scale
    assert abs(scale - 1.0) > 0.01
    sph = plain.scenario.sph
    g = ramped_gravity(np.array(sph.gravity), 0.04, sph.gravity_ramp)
    pair_plain = plain.a[:plain.n] - g
    pair_corrected = corrected.a[:corrected.n] - g
    assert np.abs(pair_plain).max() > 100 * np.abs(g).max()
    np.testing.assert_allclose(pair_corrected, scale * pair_plain, rtol=0,
                               atol=1e-12 * np.abs(pair_plain).max())
