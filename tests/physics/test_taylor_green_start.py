"""The Taylor-Green keys of issue 17's target: the vortex's pressure laid on at t = 0
(sph.taylor_green_pressure) and the laminar term's lattice normalisation
(sph.laminar_correction). The first three need no new compiled kernel (`make test`); the
model-level check builds the periodic solver (`make validate`)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphcli.errors import ScenarioError
from sphcli.models import validate_document
from sphcli.models.wcsph import kernels as K
from sphcli.models.wcsph.model import (
    WCSPHModel,
    parameter_vector,
    taylor_green_displacement,
    taylor_green_pressure,
)
from sphcli.numerics.sph_kernels import KERNEL_IDS, W, laminar_lattice_factor, lattice_sum

ROOT = Path(__file__).resolve().parents[2]
TGV = ROOT / "scenarios" / "validation" / "taylor_green.toml"


def tgv_scenario(sets=()):
    return validate_document(tomllib.loads(TGV.read_text()), "tgv.toml", list(sets)).scenario


def lattice(n: int, dx: float) -> np.ndarray:
    g = (np.arange(n) + 0.5) * dx
    gx, gy = np.meshgrid(g, g)
    return np.stack([gx.ravel(), gy.ravel()], 1)


def test_displacement_compresses_as_the_vortex_pressure():
    """-div xi = p / (rho0 c0^2) (central differences), and the naive summation density of
    the displaced 50 x 50 lattice (all pairs, minimum image) carries p: the least-squares
    amplitude of p in c0^2 (rho - rho0) is 0.963 (the kernel's smoothing of the mode
    cos(4 pi x) at h = 2 dx), the rest 0.25 % of p's rms."""
    sc = tgv_scenario()
    c0, rho0 = 10.0, 1.0
    rng = np.random.default_rng(0)
    pts = rng.uniform(0.0, 1.0, (200, 2))
    eps = 1e-6
    div = np.zeros(len(pts))
    for axis in (0, 1):
        e = np.zeros(2)
        e[axis] = eps
        div += (taylor_green_displacement(sc, pts + e, c0)[:, axis]
                - taylor_green_displacement(sc, pts - e, c0)[:, axis]) / (2 * eps)
    p = taylor_green_pressure(sc, pts)
    np.testing.assert_allclose(-div, p / (rho0 * c0**2), atol=1e-9)

    dx, h, kid = 0.02, 0.04, KERNEL_IDS["wendland"]
    x = lattice(50, dx)
    x = x + taylor_green_displacement(sc, x, c0)
    d = x[:, None, :] - x[None, :, :]
    d -= np.round(d)  # minimum image in the unit box
    r = np.hypot(d[..., 0], d[..., 1])
    rho = rho0 / lattice_sum(kid, h, dx) * W(kid, r, h).reshape(r.shape).sum(1)
    p_sph = c0**2 * (rho - rho0)
    pe = taylor_green_pressure(sc, x)
    amp = np.sum(p_sph * pe) / np.sum(pe * pe)
    rest = np.sqrt(np.mean((p_sph - amp * pe) ** 2) / np.mean(pe**2))
    assert amp == pytest.approx(0.963, abs=0.005)
    assert rest < 0.005


def test_laminar_correction_divides_nu_by_the_lattice_factor():
    on = tgv_scenario([("sph.laminar_correction", "lattice")])
    off = tgv_scenario([("sph.laminar_correction", "none")])
    kid, h, dx = KERNEL_IDS["wendland"], 0.04, 0.02
    args = (kid, h, 2 * h, 1.0, 10.0)
    factor = laminar_lattice_factor(kid, h, dx, 0.01 * h * h)
    assert factor == pytest.approx(0.984, abs=1e-3)
    assert parameter_vector(off, *args)[K.P_NU] == 0.01
    assert parameter_vector(on, *args)[K.P_NU] == pytest.approx(0.01 / factor, rel=1e-12)


@pytest.mark.parametrize("sets, key, words", [
    ([("sph.taylor_green", 0.0), ("reference", None)], "sph.taylor_green_pressure",
     "expected sph.taylor_green > 0"),
    ([("sph.viscosity", 0.0), ("reference", None)], "sph.laminar_correction",
     "expected sph.viscosity > 0"),
    ([("domain.size", [1.0, 2.0]), ("reference", None)], "sph.taylor_green_pressure",
     "expected a square box"),
])
def test_keys_without_their_term_name_the_key(sets, key, words):
    doc = tomllib.loads(TGV.read_text())
    doc["sph"].update(taylor_green_pressure=True, laminar_correction="lattice")
    for k, v in sets:
        if v is None:
            doc.pop(k)
        else:
            table, name = k.split(".")
            doc[table][name] = v
    with pytest.raises(ScenarioError) as err:
        validate_document(doc, "bad.toml")
    msg = str(err.value)
    assert key in msg and words in msg, msg


@pytest.mark.validate  # builds the periodic solver (cold compile: minutes; issue-17 note)
@pytest.mark.parametrize("density", ["continuity", "summation"])
def test_the_start_carries_the_vortex_pressure(density):
    """The model's pressure at t = 0 from the regular lattice: continuity density sets rho,
    so p is the vortex's pressure to rounding; summation density through the displacement,
    within the kernel's smoothing (amplitude 0.963, the test above). Without the key the
    start has no pressure field."""
    sets = [("sph.position_noise", 0.0), ("sph.relax_steps", 0), ("sph.density", density)]
    for on in (True, False):
        sc = tgv_scenario(sets + [("sph.taylor_green_pressure", on)])
        m = WCSPHModel(sc)
        fr = m.frame(["pressure"])
        p = fr.fields["pressure"]
        pe = taylor_green_pressure(sc, fr.position)
        amp = np.sum(p * pe) / np.sum(pe * pe)
        if not on:
            assert abs(amp) < 1e-6
        elif density == "continuity":
            np.testing.assert_allclose(p, pe, atol=1e-12)
        else:
            assert amp == pytest.approx(0.963, abs=0.005)
