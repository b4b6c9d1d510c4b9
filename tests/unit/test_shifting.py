"""Unit: WCSPH particle shifting (sphcli/models/wcsph/shifting.py, sph.shifting) against the
naive all-pairs oracle tests/naive.wcsph_shift, on a disordered tank with a free surface,
side walls and one stray particle, for every kernel."""

import tomllib

import numpy as np
import pytest

from sphcli.models import validate_document
from sphcli.models.wcsph import kernels as K
from sphcli.models.wcsph import shifting as S
from sphcli.models.wcsph.model import WCSPHModel
from tests import naive

TANK = """
[simulation]
model = "wcsph"
spacing = 0.01
t_end = 1.0
[domain]
size = [0.2, 0.16]
[[fluid]]
region = [0.0, 0.0, 0.12, 0.1]
[sph]
sound_speed = 15.0
gravity_ramp = 0.1
shifting = "fickian"
shifting_tensile = 0.2
"""
KERNELS = ["wendland", "cubic", "gaussian", "poly6_spiky"]
# make test checks the default kernel; every other kernel compiles a shifting variant of its
# own (25 s each, cold), so they run in make validate (the shifting pass is kernel-agnostic
# apart from dW, which tests/unit/test_naive_oracles.py checks per kernel in make test)
ORACLE_KERNELS = [k if k == "wendland" else pytest.param(k, marks=pytest.mark.validate)
                  for k in KERNELS]
TOL = 1e-12  # x the largest value (float64 rounding)


@pytest.mark.parametrize("kernel", ORACLE_KERNELS)
def test_shift_matches_the_naive_oracle(kernel):
    doc = tomllib.loads(TANK)
    doc["sph"]["kernel"] = kernel
    m = WCSPHModel(validate_document(doc, "shift").scenario)
    rng = np.random.default_rng(3)
    x = m.frame([]).position
    x = x + rng.normal(0.0, 0.15 * m.dx, x.shape)
    x[0] = (0.155, 0.115)  # a stray particle: lambda < 0.4, not shifted
    m.start_from_frame(x, np.zeros_like(x), 3, 0.04)
    ncx, ncy, reach = (int(v) for v in m.grid_i)
    shift, grad_rho, lam, walls = (np.zeros((m.n, 2)), np.zeros((m.n, 2)), np.zeros(m.n),
                                   np.zeros(m.n))
    dt = 1e-4
    S.shift_vectors(m.kid, m.lanes, m.wlanes, m.prm, m.sprm, dt, m.inv_cell, ncx, ncy, reach,
                    m.cell_start, m.wall_start, None, shift, grad_rho, lam, walls)
    raw = shift.copy()
    S.surface_treatment(m.kid, m.lanes, m.prm, m.sprm, m.inv_cell, ncx, ncy, reach,
                        m.cell_start, None, shift, lam, walls)
    xs = m.lanes[K.L_X:K.L_Y + 1, :m.n].T
    rho = m.lanes[K.L_RHO, :m.n]
    xw = m.wlanes[K.W_X:K.W_Y + 1, :m.n_walls].T
    rho_w = m.wlanes[K.W_RHO, :m.n_walls]
    d_coef = m.sprm[S.S_D_PER_DT] * dt
    ref, ref_raw, ref_grad, ref_lam = naive.wcsph_shift(
        xs, rho, xw, rho_w, kernel=kernel, h=m.h, mass=m.mass, dx=m.dx, d_coef=d_coef,
        tensile=0.2, cap=S.MAX_SHIFT * m.dx)
    # against the largest value (measured errors <= 4e-15 of it)
    scale = np.abs(ref_raw).max()
    np.testing.assert_allclose(lam, ref_lam, rtol=0, atol=TOL)
    np.testing.assert_allclose(raw, ref_raw, rtol=0, atol=TOL * scale)
    np.testing.assert_allclose(shift, ref, rtol=0, atol=TOL * scale)
    np.testing.assert_allclose(grad_rho, ref_grad, rtol=0, atol=TOL * np.abs(ref_grad).max())
    # every branch of the free-surface rule is taken
    stray = int(np.nonzero(m.ids == 0)[0][0])
    assert lam[stray] < S.LAMBDA_SURFACE and not shift[stray].any()
    assert (lam > S.LAMBDA_INTERIOR).sum() > 20 and (np.hypot(*shift.T) > 0).sum() > 20
    band = (lam >= S.LAMBDA_SURFACE) & (lam <= S.LAMBDA_INTERIOR) & (walls == 0)
    assert band.sum() > 3
    assert np.abs(shift[band] - raw[band]).max() > 1e-3 * np.abs(raw[band]).max()  # projected
    assert np.hypot(*raw.T).max() > 0 and np.abs(shift - raw).max() > 0  # the rule acts
