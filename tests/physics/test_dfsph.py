"""The DFSPH solver (issue 18): the solver factor against the response it predicts, reduced
dam break and tank (the full sizes run in tests/validation/test_validate_dfsph.py), files
bit-identical with 1 and 2 threads, the keys it shares with wcsph and the ones it refuses."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

from sphcli.models import load_scenario, validate_document
from sphcli.models.dfsph import kernels as K
from sphcli.models.dfsph.model import DFSPHModel
from sphcli.run.driver import run, set_threads

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
TANK = ROOT / "scenarios" / "validation" / "dfsph_tank.toml"
# h = 1.3 dx as validated (dfsph's own default since 2026-12-18, given here explicitly); at
# wcsph's Wendland default h = 2 dx the dam break leaks (docs/models/dfsph.md)
DFSPH = [("simulation.model", "dfsph"), ("sph.h_factor", 1.3)]


def run_model(m: DFSPHModel):
    frames = []

    class Keep:
        def on_frame(self, fr):
            frames.append(fr)

        def on_progress(self, *a):
            pass

    set_threads(1)
    try:
        result = run(m.scenario, [Keep()], model=m)
    finally:
        set_threads(None)
    return result, frames


def _kick_and_rate(m, db, dt):
    """The velocity a pressure increment db gives from rest, and the density rate of it."""
    v = np.zeros_like(m.v)
    beta = np.zeros(m.n)
    K.pressure_kick(dt, m.prm, m.nbr, m.gxs, m.gys, m.n_fluid, m.gw, db, beta, v)
    drho = np.zeros(m.n)
    K._update(v, m.prm, m.nbr, m.gxs, m.gys, m.n_fluid, m.gw, True, m.rho, drho, m.afac,
              beta, dt, True, False, 1.0, 0.0, np.zeros(m.n), m.block_err)
    return v, drho


def test_solver_factor_is_the_exact_self_response():
    """A_i = 1 / (m^2 D_i) is the inverse of how much a unit beta at particle i alone
    changes its own predicted density over dt (kick, then rate): the diagonal the Jacobi
    iteration divides by, for an interior particle, one at a side wall and one at the floor;
    in the interior the responses sum to zero (mass is conserved)."""
    sc = load_scenario(TANK, [("simulation.spacing", 0.05)]).scenario
    m = DFSPHModel(sc)
    x = m.x - m.offset
    dt = 1e-3
    for target in [(0.5, 0.5), (0.025, 0.5), (0.5, 0.025)]:
        i = int(np.argmin(np.hypot(x[:, 0] - target[0], x[:, 1] - target[1])))
        db = np.zeros(m.n)
        db[i] = 1.0
        _, drho = _kick_and_rate(m, db, dt)
        assert drho[i] * dt == pytest.approx(-dt * dt / m.afac[i], rel=1e-9)
        if target == (0.5, 0.5):  # far from walls, a pressure only moves density around
            assert abs(drho.sum()) < 1e-9 * abs(drho[i])


def test_pair_list_matches_brute_force_density():
    """rho_i = m sum_j W_ij from the pair list equals the O(N^2) sum over every fluid and
    wall particle (tests/naive.py style), after the fluid has moved off the lattice."""
    from sphcli.numerics.sph_kernels import W

    sc = load_scenario(DAM, DFSPH + [("simulation.spacing", 0.1),
                                     ("simulation.t_end", 0.2)]).scenario
    m = DFSPHModel(sc)
    while m.time < 0.2 - 1e-12:
        assert m.advance(1000) is None
    pts = np.concatenate([m.x, m.xw])
    r = np.hypot(*(m.x[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    rho = m.mass * W(m.kid, r.ravel(), m.h).reshape(r.shape).sum(axis=1)
    assert np.allclose(m.rho, rho, rtol=1e-12, atol=0)
    assert m.count.max() <= m.nbr.shape[1]


def test_uniform_pressure_exerts_no_force_on_the_initial_lattice():
    """With one beta everywhere, the walls mirroring it, the kick is zero to rounding on the
    initial lattice (interior, side walls and floor alike): walls continue the lattice."""
    sc = load_scenario(TANK, [("simulation.spacing", 0.05)]).scenario
    m = DFSPHModel(sc)
    x = m.x - m.offset
    below = x[:, 1] < 0.8  # away from the free surface (missing neighbours there)
    v, _ = _kick_and_rate(m, np.full(m.n, 0.01), 1e-3)
    assert np.abs(v[below]).max() < 1e-12


def test_hydrostatic_pressure_holds_the_lattice_at_the_walls():
    """The hydrostatic field beta_i = rho0 |g| (H - y_i) / rho0^2 on the initial lattice,
    with the walls' hydrostatic term (Adami et al. 2012), balances gravity at the side walls
    and the floor as in the interior: without the term the wall columns lacked the wall
    half of the vertical gradient (they slid down at about dt g / 7 per step)."""
    sc = load_scenario(TANK, [("simulation.spacing", 0.05)]).scenario
    m = DFSPHModel(sc)
    x = m.x - m.offset
    g = 9.81
    beta = g * (1.0 - x[:, 1]) / 1000.0  # p / rho0^2, p = rho0 g (H - y)
    m.beta_d[:] = beta
    K.accelerations(m.x, m.xw, m.v, m.rho, m.beta_d, m.beta_v, m.prm, m.nbr, m.gxs, m.gys,
                    m.count, m.n_fluid, m.a, m.viscous)
    dt = 1e-3
    v, _ = _kick_and_rate(m, beta, dt)
    net = m.a + v / dt  # gravity + walls' term + the pressure's acceleration
    deep = x[:, 1] < 0.7
    wall = deep & ((x[:, 0] < 0.15) | (x[:, 0] > 0.85) | (x[:, 1] < 0.15))
    inner = deep & ~wall
    # the interior sets the scale: Wendland at h = 1.3 dx has a gradient moment of 0.964
    # (docs/validation.md), so the lattice's own residual is a few % of g
    assert np.abs(net[inner, 1]).max() < 0.06 * g
    assert np.abs(net[wall, 1]).max() < 0.06 * g, np.abs(net[wall, 1]).max() / g
    assert np.abs(net[wall, 0]).max() < 0.06 * g


def reduced(path, t_end, extra=()):
    sc = load_scenario(path, DFSPH + [("simulation.spacing", 0.05),
                                      ("simulation.t_end", t_end),
                                      ("output.interval", 0.05)] + list(extra)).scenario
    return run_model(DFSPHModel(sc))


def test_reduced_dam_break_incompressible_no_leaks_bounded_front():
    """dx = 0.05 (800 particles) to t = 1 s: mean compression <= 0.1 % in every frame, no
    centre into a wall, the front under the shallow-water bound and at the far wall by
    t = 1 s, and time steps far above wcsph's sound-speed step (1.1e-4 s at dx 0.02)."""
    result, frames = reduced(DAM, 1.0)
    assert result.status == "completed"
    ob = {k: np.array([f.observables[k] for f in frames]) for k in frames[0].observables}
    assert ob["density_error_mean"].max() <= 1e-3, ob["density_error_mean"].max()
    assert ob["leaks"].max() == 0
    assert np.all(ob["front_excess"] <= 0), ob["front_excess"].max()
    assert ob["surge_front"][-1] > 3.8
    assert np.median(ob["dt"][1:]) > 1e-3
    assert ob["density_iterations"][1:].min() >= 2  # min_iterations
    assert ob["capped_steps"].sum() == 0


def test_reduced_tank_holds_density_and_stays_in_the_box():
    """The tank at dx = 0.05 for 1 s: mean compression <= 0.1 %, no leaks, and kinetic
    energy below 1e-2 of the column's potential energy rho0 g H^2 W / 2 = 4905 J/m. Not a
    tank at rest: measured up to 5.9 J/m (rms speed 0.11 m/s; docs/models/dfsph.md); the
    bound catches the instability of alpha = 0 (1e4 J/m by t = 1 s)."""
    result, frames = reduced(TANK, 1.0)
    assert result.status == "completed"
    ob = {k: np.array([f.observables[k] for f in frames]) for k in frames[0].observables}
    assert ob["density_error_mean"].max() <= 1e-3
    assert ob["leaks"].max() == 0
    assert ob["kinetic_energy"].max() < 1e-2 * 1000 * 9.81 * 1.0 * 1.0 / 2


@pytest.mark.parametrize("extra", [
    [], pytest.param([("dfsph.warm_start", False)], marks=pytest.mark.validate)],
    ids=["warm", "cold"])
def test_files_are_bit_identical_with_one_and_two_threads(tmp_path, extra):
    """The same run in two processes, NUMBA_NUM_THREADS = 1 and 2 (--threads 1 and 2): the
    stored positions and every observable (the solver's mean density error, which decides
    when it stops, included) are the same bytes. 0.12 s of the dam break: 5 frames, about
    45 steps (the solver variant without warm start runs in make validate: the same
    kernels, so a second process pair only costs time)."""
    sets = ["--set", "simulation.model=dfsph", "--set", "simulation.spacing=0.05",
            "--set", "simulation.t_end=0.12", "--set", "output.interval=0.03",
            "--set", "output.precision=float64"]
    for k, v in extra:
        sets += ["--set", f"{k}={str(v).lower()}"]
    out = {}
    for threads in (1, 2):
        path = tmp_path / f"t{threads}.h5"
        env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": str(threads)}
        r = subprocess.run([sys.executable, "-m", "sphcli", "run", str(DAM), "-o", str(path),
                            "--threads", str(threads), "-q", *sets], env=env, cwd=ROOT,
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        with h5py.File(path, "r") as f:
            pos = f["particles/fluid/position/value"][...]
            obs = {k: f[f"observables/{k}/value"][...] for k in f["observables"]
                   if isinstance(f[f"observables/{k}"], h5py.Group)}
        out[threads] = (pos, obs)
    (p1, o1), (p2, o2) = out[1], out[2]
    assert p1.shape[0] == 5 and p1.tobytes() == p2.tobytes()
    assert o1.keys() == o2.keys() and "density_error_mean" in o1
    for k in o1:
        assert o1[k].tobytes() == o2[k].tobytes(), k


def test_shares_wcsph_keys_that_mean_the_same_and_refuses_the_rest():
    doc = tomllib.loads(DAM.read_text())
    sc = validate_document(doc, "dam", [("simulation.model", "dfsph")]).scenario
    assert sc.sph.kernel == "wendland" and sc.sph.walls == ["left", "right", "bottom"]
    doc["sph"]["gamma"] = 7.0
    with pytest.raises(Exception) as e:
        validate_document(doc, "dam", [("simulation.model", "dfsph")])
    assert "sph.gamma" in str(e.value) and "belongs to model \"wcsph\"" in str(e.value)
    doc["sph"].pop("gamma")
    doc["dfsph"] = {"tolerance": 1e-3}
    with pytest.raises(Exception) as e:
        validate_document(doc, "dam", [])  # model = wcsph
    assert "[dfsph]" in str(e.value)


def test_benchmark_scene_validates_and_steps():
    from sphcli.models.dfsph.spec import SPEC

    doc = SPEC.benchmark_document(400)
    sc = validate_document(doc, "bench").scenario
    m = DFSPHModel(sc)
    assert 300 <= m.n <= 500
    assert m.advance(20) is None and m.step == 20
    assert m.frame(["density"]).observables["density_error_mean"] <= 1e-3


def test_checkpoint_restore_continues_bit_for_bit():
    """20 steps, checkpoint, a fresh model restored from it, 20 more: the same state as 40
    steps in one go (warm-start pressures and solver counters included)."""
    sc = load_scenario(DAM, DFSPH + [("simulation.spacing", 0.05),
                                     ("simulation.t_end", 1.0)]).scenario

    def steps(m, n):  # advance stops at each output time; go on to step n
        while m.step < n:
            assert m.advance(n - m.step) is None
        return m

    a = steps(DFSPHModel(sc), 40)
    state = steps(DFSPHModel(sc), 20).checkpoint_state()
    c = DFSPHModel(sc)
    c.restore_state(state)
    steps(c, 40)
    for name in ("x", "v", "ids", "beta_d", "beta_v", "rho", "afac", "clock", "stats"):
        assert getattr(a, name).tobytes() == getattr(c, name).tobytes(), name


@pytest.mark.parametrize("h_factor", [1.3, 2.0])
def test_jacobi_bound_matches_the_lattice_operator(h_factor):
    """jacobi_spectral_radius (the Fourier symbol) against the largest eigenvalue of D^-1 L
    built pair by pair on a periodic 16 x 16 lattice (L: beta -> the kick -> the rate, D its
    diagonal), and the divergence solve's relaxation within omega lambda_max < 2 (plain
    Jacobi at omega = 1 and h = 2 dx, lambda_max = 5.7, blew up the tank in 7 steps)."""
    from sphcli.models.dfsph.model import jacobi_spectral_radius, parameter_vector
    from sphcli.numerics.sph_kernels import (
        KERNEL_IDS,
        SUPPORT_FACTOR,
        kernel_slope_over_r,
        normalisation,
    )

    kid, n = KERNEL_IDS["wendland"], 16
    h = h_factor
    _, sigma_d = normalisation(kid, h)
    k = int(np.ceil(SUPPORT_FACTOR[kid] * h))
    offs = [(a, b) for a in range(-k, k + 1) for b in range(-k, k + 1)
            if 0 < np.hypot(a, b) < SUPPORT_FACTOR[kid] * h]
    g = {o: kernel_slope_over_r(kid, float(np.hypot(*o)), 1.0 / h, sigma_d) * np.array(o)
         for o in offs}  # grad_i W_ij for x_i - x_j = o

    def idx(i, j):
        return (i % n) * n + (j % n)

    kick = np.zeros((2 * n * n, n * n))  # v = kick @ beta (per unit dt m)
    rate = np.zeros((n * n, 2 * n * n))  # Drho/Dt = rate @ v (per unit m)
    for i in range(n):
        for j in range(n):
            p = idx(i, j)
            for o in offs:
                q = idx(i - o[0], j - o[1])
                for c in range(2):
                    kick[2 * p + c, p] -= g[o][c]
                    kick[2 * p + c, q] -= g[o][c]
                    rate[p, 2 * p + c] += g[o][c]
                    rate[p, 2 * q + c] -= g[o][c]
    lop = -rate @ kick
    diag = sum(float(v @ v) for v in g.values())
    lam = np.max(np.linalg.eigvalsh(0.5 * (lop + lop.T))) / diag
    assert np.allclose(lop, lop.T)
    assert jacobi_spectral_radius(kid, h, 1.0) == pytest.approx(lam, rel=0.03)
    sc = load_scenario(TANK, DFSPH[:1] + [("sph.h_factor", h_factor)]).scenario
    prm = parameter_vector(sc, kid, h_factor * 0.02, 1.0)
    assert prm[K.P_OMEGA_V] * jacobi_spectral_radius(kid, h_factor * 0.02, 0.02) < 2.0
