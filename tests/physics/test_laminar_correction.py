"""sph.laminar_correction = "particle": the per-particle factor g_i of the laminar term
against a naive all-pairs sum and equal to the lattice factor on the lattice, and the
corrected term closer to the Laplacian of a quadratic velocity field on a disordered
distribution (the periodic solver: `make validate`)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sphcli.models import validate_document
from sphcli.models.wcsph import kernels as K
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.numerics.sph_kernels import KERNEL_IDS, SUPPORT_FACTOR, dW, laminar_lattice_factor

ROOT = Path(__file__).resolve().parents[2]
RPF = ROOT / "scenarios" / "validation" / "reverse_poiseuille.toml"


def rpf_model(**sph) -> WCSPHModel:
    """The reverse Poiseuille scene at dx = 0.05 (20 x 40 particles) with the cubic spline at
    1.3 dx (the figures below were measured with it), its scenario as m.sc."""
    doc = tomllib.loads(RPF.read_text())
    doc["simulation"].update(spacing=0.05)
    doc["sph"].update(kernel="cubic", laminar_correction="none")
    doc["sph"].update(sph)
    sc = validate_document(doc, "rpf").scenario
    m = WCSPHModel(sc)
    m.sc = sc
    return m


def naive_factors(m: WCSPHModel) -> np.ndarray:
    """g_i = m sum_j (rho_i + rho_j) / (rho_i rho_j) (-F) r^4 / (r^2 + eta2) / 4 over all
    pairs by minimum image, in the lanes' order."""
    n = m.n
    x = np.stack([m.lanes[K.L_X][:n], m.lanes[K.L_Y][:n]], 1)
    rho = m.lanes[K.L_RHO][:n]
    box = np.array(m.sc.domain.size)
    kid = KERNEL_IDS[m.sc.sph.kernel]
    tree = cKDTree(np.mod(x, box), boxsize=box)
    pairs = tree.query_pairs(SUPPORT_FACTOR[kid] * m.h, output_type="ndarray")
    d = x[pairs[:, 0]] - x[pairs[:, 1]]
    d -= box * np.round(d / box)
    r2 = (d ** 2).sum(1)
    r = np.sqrt(r2)
    eta2 = 0.01 * m.h ** 2
    ri, rj = rho[pairs[:, 0]], rho[pairs[:, 1]]
    w = -(ri + rj) / (ri * rj) * dW(kid, r, m.h) / r * r2 * r2 / (r2 + eta2)
    g = np.zeros(n)
    np.add.at(g, pairs[:, 0], w)
    np.add.at(g, pairs[:, 1], w)
    return np.maximum(0.25 * m.prm[K.P_MASS] * g, K.MIN_LAMINAR_FACTOR)


@pytest.mark.validate  # the periodic force pass with the laminar term (cold: minutes)
def test_particle_factors_match_the_naive_sum_and_the_lattice_factor():
    on_lattice = rpf_model(laminar_correction="particle", position_noise=0.0, relax_steps=0)
    g = on_lattice.lanes[K.L_LAP][:on_lattice.n]
    expected = laminar_lattice_factor(KERNEL_IDS[on_lattice.sc.sph.kernel], on_lattice.h, 0.05,
                                      0.01 * on_lattice.h ** 2)
    np.testing.assert_allclose(g, expected, rtol=1e-9)
    noisy = rpf_model(laminar_correction="particle", position_noise=0.2, relax_steps=0)
    g = noisy.lanes[K.L_LAP][:noisy.n]
    np.testing.assert_allclose(g, naive_factors(noisy), rtol=1e-10)
    assert g.std() > 0.02  # the disorder moves the factors off the lattice's


def laminar_relative_errors(mode: str, every: int = 37) -> np.ndarray:
    """|a_x,i / (2 nu) - 1| for v = (y'^2, 0) about particle i (y' = y - y_i, minimum image)
    on a noisy lattice, pressure and body force off: the laminar acceleration of i is then
    nu Laplacian v = (2 nu, 0) exactly; every `every`-th particle."""
    m = rpf_model(laminar_correction=mode, position_noise=0.2, relax_steps=0,
                  transport_velocity=False)
    m.prm[K.P_B] = 0.0  # p = B ((rho / rho0)^gamma - 1) = 0
    m.body[:, 4:] = 0.0
    pos = m.frame([]).position.copy()
    height = m.sc.domain.size[1]
    out = []
    for i in range(0, m.n, every):
        dy = pos[:, 1] - pos[i, 1]
        dy -= height * np.round(dy / height)
        m.start_from_frame(pos, np.stack([dy ** 2, np.zeros(m.n)], 1), 0, 0.0)
        inv = np.empty(m.n, np.int64)
        inv[m.ids] = np.arange(m.n)
        out.append(abs(m.a[inv[i], 0] / (2.0 * m.sc.sph.viscosity) - 1.0))
    return np.array(out)


@pytest.mark.validate
def test_the_corrected_term_is_closer_to_the_laplacian_of_a_quadratic_field():
    """On the noisy lattice (0.2 dx) the plain Morris sum's error for d^2/dy^2 of y'^2
    spreads with the local disorder; the per-particle weights take the isotropic part of it
    out, not the anisotropic one. Measured 2026-12-18: median 8.4 % plain, 5.1 % corrected
    (max 26.9 / 26.7 %); the bound asks for a median at most 3/4 of the plain one."""
    plain = laminar_relative_errors("none")
    corrected = laminar_relative_errors("particle")
    print(f"plain: median {np.median(plain):.4f} max {plain.max():.4f}; corrected: median "
          f"{np.median(corrected):.4f} max {corrected.max():.4f}")
    assert np.median(corrected) < 0.75 * np.median(plain)
