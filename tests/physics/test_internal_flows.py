"""Internal flows (issue 17): the transport velocity, the Taylor-Green initial field, noisy
relaxed initial positions, the reference measures, and a reduced Taylor-Green vortex. One
compiled variant (periodic, laminar viscosity, transport velocity) serves every run here."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sphcli.models import validate_document
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.models.wcsph.reference import (
    body_force_profile,
    reverse_poiseuille_error,
    taylor_green_amplitude_error,
    taylor_green_error,
    taylor_green_field,
    taylor_green_l2,
)
from sphcli.run.driver import set_threads

ROOT = Path(__file__).resolve().parents[2]
TGV = ROOT / "scenarios" / "validation" / "taylor_green.toml"
RPF = ROOT / "scenarios" / "validation" / "reverse_poiseuille.toml"


def tgv_doc(**sph) -> dict:
    doc = tomllib.loads(TGV.read_text())
    doc["sph"].update(sph)
    return doc


def model(doc) -> WCSPHModel:
    return WCSPHModel(validate_document(doc, "test").scenario)


def in_id_order(m: WCSPHModel, arr: np.ndarray) -> np.ndarray:
    inv = np.empty(m.n, np.int64)
    inv[m.ids] = np.arange(m.n)
    return arr[inv]


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_transport_velocity_pushes_a_displaced_particle_back():
    """On the lattice a_b = 0 (symmetry); a particle moved 0.3 dx towards its right
    neighbour gets a_b and a pointing back (-x), none along y."""
    # summation density (the displaced particle's density pushes it back too) and no
    # laid-on pressure (its density field would make a_b nonzero on the lattice)
    doc = tgv_doc(taylor_green=1.0, position_noise=0.0, relax_steps=0, density="summation",
                  taylor_green_pressure=False)
    m = model(doc)
    on_lattice = np.abs(m.transport).max()
    pos = m.frame([]).position.copy()
    k = 25 * 50 + 25
    pos[k, 0] += 0.3 * m.dx
    m.start_from_frame(pos, np.zeros_like(pos), 0, 0.0)
    ab = in_id_order(m, m.transport)[k]
    a = in_id_order(m, m.a)[k]
    assert ab[0] < 0 and a[0] < 0
    assert on_lattice < 1e-9 * abs(ab[0])
    assert abs(ab[1]) < 1e-9 * abs(ab[0]) and abs(a[1]) < 1e-9 * abs(a[0])


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_taylor_green_field_is_laid_on_the_particles():
    m = model(tgv_doc(position_noise=0.0, relax_steps=0))
    fr = m.frame(["velocity"])
    x = fr.position
    expected = np.stack([-np.cos(2 * np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1]),
                         np.sin(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])], 1)
    np.testing.assert_allclose(fr.fields["velocity"], expected, atol=1e-15)
    # the reference measures are 0 for the analytic field at t = 0
    sc = m.scenario
    # (the lattice samples the field's maximum 1 only to 0.2 %: max-speed error -0.002)
    lattice_max = np.hypot(expected[:, 0], expected[:, 1]).max()
    assert taylor_green_error(sc, expected, 0.0) == pytest.approx(lattice_max - 1, abs=1e-12)
    assert -0.003 < lattice_max - 1 < 0
    assert taylor_green_amplitude_error(sc, x, expected, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert taylor_green_l2(sc, x, expected, 0.0) == pytest.approx(0.0, abs=1e-12)
    # and see a field decayed 10 % too fast
    slow = 0.9 * taylor_green_field(sc, x, 0.5)
    assert taylor_green_amplitude_error(sc, x, slow, 0.5) == pytest.approx(-0.1, abs=1e-12)
    assert taylor_green_error(sc, slow, 0.5) == pytest.approx(0.9 * lattice_max - 1, abs=1e-9)


def nearest(x: np.ndarray) -> np.ndarray:
    return cKDTree(np.mod(x, 1.0), boxsize=1.0).query(np.mod(x, 1.0), k=2)[0][:, 1]


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_noisy_positions_relax_towards_uniform_and_differ_per_seed():
    """25 x 25 particles, noise of 0.25 dx: the closest pair is far closer than dx; 100 relaxation steps
    (transport velocity) spread them (the smallest neighbour distance grows, its spread
    shrinks), leave v = 0 before the field, t = 0, and the same seed gives the same
    positions, another seed others."""
    base = dict(taylor_green=1.0, position_noise=0.25)

    def small(**sph):  # 25 x 25 particles
        doc = tgv_doc(**sph)
        doc["simulation"]["spacing"] = 0.04
        return doc

    tgv_doc_ = small
    noisy = model(tgv_doc_(relax_steps=0, **base)).frame([]).position
    m = model(tgv_doc_(relax_steps=100, **base))
    relaxed = m.frame([]).position
    assert m.time == 0.0 and m.step == 0
    d0, d1 = nearest(noisy), nearest(relaxed)
    assert d1.min() > 1.5 * d0.min() and d1.std() < 0.7 * d0.std(), (d0.min(), d1.min(),
                                                                      d0.std(), d1.std())
    again = model(tgv_doc_(relax_steps=100, **base)).frame([]).position
    np.testing.assert_array_equal(relaxed, again)
    doc = tgv_doc_(relax_steps=0, **base)
    doc["simulation"]["seed"] = 1
    assert np.abs(model(doc).frame([]).position - noisy).max() > 0.1 * m.dx


def test_reverse_poiseuille_profile_is_the_piecewise_parabola():
    """The spectral steady profile of the two body-force regions equals
    F y (1 - y) / (2 nu) below y = 1 and -F (y - 1)(2 - y) / (2 nu) above; rpf_error is 0 for
    particles moving with it and sees a 10 % slower flow."""
    sc = validate_document(tomllib.loads(RPF.read_text()), "rpf").scenario
    y = np.linspace(0.0, 2.0, 801)
    exact = np.where(y < 1.0, y * (1 - y), -(y - 1) * (2 - y)) / (2 * 0.1)
    np.testing.assert_allclose(body_force_profile(sc, y), exact, atol=2e-6 * 1.25)
    dx = 0.025
    gx, gy = np.meshgrid((np.arange(40) + 0.5) * dx, (np.arange(80) + 0.5) * dx)
    x = np.stack([gx.ravel(), gy.ravel()], 1)
    v = np.stack([body_force_profile(sc, x[:, 1]), np.zeros(len(x))], 1)
    assert reverse_poiseuille_error(sc, x, v, dx) < 1e-12
    assert reverse_poiseuille_error(sc, x, 0.9 * v, dx) == pytest.approx(0.1, rel=1e-3)


@pytest.mark.validate  # compiles the periodic force pass (cold: minutes; issue-17 note)
def test_reduced_taylor_green_decays_at_the_viscous_rate():
    """20 x 20 particles (dx = 0.05), the validation case's set-up otherwise, to t = 0.3:
    the amplitude of the vortex mode within 3 % of U exp(-8 pi^2 nu t) (the full case:
    `make validate`), the field's rms error within 8 %; identical with 1 and 2 threads."""
    doc = tgv_doc(relax_steps=200)
    doc["simulation"].update(spacing=0.05, t_end=0.3)
    doc["output"]["interval"] = 0.1
    results = []
    for threads in (1, 2):
        set_threads(threads)
        m = model(doc)
        while not m.done():
            m.advance(10**9)
        fr = m.frame(["velocity"])
        results.append(fr)
    set_threads(1)
    a, b = results
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.fields["velocity"], b.fields["velocity"])
    assert a.time == pytest.approx(0.3)
    amp = a.observables["tgv_amplitude_error"]
    l2 = a.observables["tgv_l2"]
    assert abs(amp) < 0.03, amp
    assert l2 < 0.08, l2
    assert math.isfinite(a.observables["tgv_error"])


@pytest.mark.validate  # compiles the periodic force pass with body forces (cold: minutes)
@pytest.mark.parametrize("mean", ["kept", "removed"])
def test_the_body_force_mean_decides_the_mean_flow(mean):
    """The reverse Poiseuille set-up at dx = 0.05 (20 x 40 particles) with the regions split
    at y = 0.9 instead of 1: 22 rows feel -F, 18 feel +F, a net -0.1 m/s^2 per particle.
    Kept, the mean x velocity after 0.5 s is that net force times t, -0.05 m/s (the pair
    forces conserve momentum); removed, it stays at rounding level."""
    doc = tomllib.loads(RPF.read_text())
    doc["simulation"].update(spacing=0.05, t_end=0.5)
    doc["sph"]["body_force"] = [{"region": [0.0, 0.9, 1.0, 2.0], "acceleration": [-1.0, 0.0]},
                                {"region": [0.0, 0.0, 1.0, 0.9], "acceleration": [1.0, 0.0]}]
    doc["sph"]["body_force_mean"] = mean
    m = model(doc)
    while not m.done():
        m.advance(10**9)
    u_mean = m.frame(["velocity"]).fields["velocity"].mean(0)
    assert m.frame([]).time == pytest.approx(0.5)
    if mean == "kept":
        assert u_mean[0] == pytest.approx(-0.05, rel=0.05), u_mean
    else:
        assert abs(u_mean[0]) < 1e-12, u_mean
    assert abs(u_mean[1]) < 1e-12, u_mean
