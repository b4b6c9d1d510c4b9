"""Unit: the fast numba kernels against naive O(N^2) oracles (tests/naive.py), written from
the documented equations (docs/models/ddr.md, docs/models/wcsph.md) with every pair visited
and no neighbour grid: DDR pair displacements, WCSPH density / pressure / forces, the Adami
wall pressure and the WCSPH time-step limit (issue 15, point 7).

Tolerances are judged against `scale`, the sum of the magnitudes of every term that enters
a particle's value (what summation rounding is proportional to), not against the value
itself, which may be a near-cancellation: float64 1e-12 x scale (rounding measured at
<= 2e-15 x scale), float32 2e-6 x scale for densities and pressures (measured <= 2.9e-7)
and 5e-7 x scale for D (measured <= 4.7e-8).
"""

import tomllib

import numpy as np
import pytest

from sphcli.models import validate_document
from sphcli.models.ddr.model import DDRModel
from sphcli.models.wcsph import kernels as WK
from sphcli.models.wcsph.model import WCSPHModel
from tests import naive

TOL = {"float64": 1e-12, "float32": 2e-6}
D_TOL = {"float64": 1e-12, "float32": 5e-7}  # float32 D measured <= 4.7e-8 x scale


def id_order(model, arr):
    """A per-slot array of a model (cell order) in particle-id order."""
    inv = np.empty(model.n, np.int64)
    inv[model.ids] = np.arange(model.n)
    return np.asarray(arr)[inv].astype(np.float64)


def assert_within(actual, expected, scale, tol, what):
    """|actual - expected| <= tol * scale per particle (and component), with a message
    giving the worst ratio."""
    err = np.abs(np.asarray(actual, np.float64) - expected)
    if err.ndim == 2:
        err = err.max(1)
    ratio = err / scale
    worst = int(np.argmax(ratio))
    assert ratio[worst] <= tol, (f"{what}: particle {worst} off by {err[worst]:.3g} = "
                                 f"{ratio[worst]:.3g} x its scale {scale[worst]:.3g} (tol {tol})")


# --- DDR: pair displacements ------------------------------------------------------------

VISCOSITY = {"viscosity_linear": 0.3, "viscosity_quadratic": 0.2}


def ddr_model(precision="float64", viscous=False, substeps=1, size=(30.0, 30.0),
              velocity=(0.0, 0.0), **ddr):
    params = {"wall_response": 0.4, **(VISCOSITY if viscous else {}), **ddr}
    doc = {"domain": {"size": list(size)},
           "fluid": [{"region": [1.0, 1.0, size[0] - 1.0, 0.55 * size[1]],
                      "spacing": "rest", "jitter": 0.4, "velocity": list(velocity)}],
           "ddr": params,
           "simulation": {"seed": 3, "precision": precision, "substeps": substeps}}
    return DDRModel(validate_document(doc, "oracle").scenario)


def ddr_oracle(m):
    """naive.ddr_displacements for the model's current state (x, v in id order)."""
    p = m.scenario.ddr
    w, h = m.scenario.domain.size
    return naive.ddr_displacements(
        id_order(m, m.x), id_order(m, m.v), radius=p.radius, rest_density=p.rest_density,
        stiffness=p.stiffness, near_stiffness=p.near_stiffness, gravity=p.gravity,
        wall_response=p.wall_response, width=w, height=h, dt=m.dt,
        sigma=p.viscosity_linear, beta=p.viscosity_quadratic,
        coincident_dirs=m.coincident_dirs)


def set_state(m, x, v):
    """Put particles (id order; v per sub-step) into a model and recompute D for them."""
    m.ids[:] = np.arange(m.n)
    m.x[...] = x
    m.v[...] = v
    m.update_displacements()


def check_ddr(m):
    D, scale, rho, rho_near, P, Pn = ddr_oracle(m)
    tol = TOL[m.x.dtype.name]
    fr = m.frame(["displacement", "density", "near_density", "pressure", "near_pressure"])
    # the densities' own rounding scale: sum q^2 <= rho (positive terms), k (rho + rho0)
    p = m.scenario.ddr
    assert_within(fr.fields["density"], rho, rho + 1.0, tol, "rho")
    assert_within(fr.fields["near_density"], rho_near, rho_near + 1.0, tol, "rho_near")
    assert_within(fr.fields["pressure"], P, p.stiffness * (rho + p.rest_density) + 1e-300,
                  tol, "P")
    assert_within(fr.fields["displacement"], D, scale, D_TOL[m.x.dtype.name], "D")
    pair_and_walls = D + [0.0, p.gravity * m.dt**2]
    assert np.abs(pair_and_walls).max() > 2 * p.gravity * m.dt**2  # not negligible
    return D


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("viscous", [False, True], ids=["inviscid", "viscous"])
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_ddr_displacements_of_a_settling_pool(precision, viscous, substeps):
    """A rest-spacing pool with gravity, thrown at the floor and the right wall, after 12
    steps (particles past both walls): D as the last sub-step left it equals the naive D."""
    m = ddr_model(precision, viscous, substeps, velocity=(0.4, -0.6))
    assert m.advance(12) is None
    x = m.frame([]).position
    assert (x[:, 0] > 30).sum() >= 5 and (x[:, 1] < 0).sum() >= 5
    check_ddr(m)


@pytest.mark.parametrize("viscous", [False, True], ids=["inviscid", "viscous"])
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_ddr_displacements_of_a_random_cloud_past_every_wall(precision, viscous):
    """Uniformly random positions over the box and 1.5 beyond each side (every wall spring
    acts), random velocities (approaching and receding pairs), 2 sub-steps."""
    m = ddr_model(precision, viscous, substeps=2, size=(20.0, 16.0))
    rng = np.random.default_rng(11)
    x = rng.uniform([-1.5, -1.5], [21.5, 17.5], size=(m.n, 2))
    v = rng.uniform(-0.3, 0.3, size=(m.n, 2)) * m.dt
    set_state(m, x, v)
    for past in (x[:, 0] < 0, x[:, 0] > 20, x[:, 1] < 0, x[:, 1] > 16):
        assert past.sum() >= 3  # every wall acts on some particles
    check_ddr(m)


def test_ddr_displacements_with_coincident_particles():
    """Piles of 2 and 3 particles at one point in a random cloud (viscous, so the rule that
    a coincident pair has only pressure terms is exercised): the hashed directions."""
    m = ddr_model("float64", viscous=True, size=(20.0, 20.0))
    rng = np.random.default_rng(5)
    x = rng.uniform(0.5, 19.5, size=(m.n, 2))
    assert m.n > 60
    x[[7, 40]] = x[7]  # a pair
    x[[3, 50, 59]] = x[50]  # a triple
    v = rng.uniform(-0.3, 0.3, size=(m.n, 2))
    set_state(m, x, v)
    D = check_ddr(m)
    assert np.all(np.isfinite(D))


def test_ddr_obstacles_and_pointers():
    """External pass (docs/models/ddr.md "Obstacles", "Pointer interactions"): particles
    inside a rectangle (entering from each side and from inside), inside a circle, and in
    an attract and a repel pointer whose centres move; at step 3, sub-step 0."""
    doc = {"domain": {"size": [30.0, 30.0]},
           "fluid": [{"region": [1.0, 1.0, 29.0, 29.0], "count": 200, "jitter": 0.0}],
           "obstacles": [{"shape": "rectangle", "region": [8.0, 8.0, 16.0, 13.0]},
                         {"shape": "circle", "center": [22.0, 20.0], "radius": 4.0}],
           "interactions": [{"kind": "attract", "center": [5.0, 22.0], "radius": 5.0,
                             "start": 1, "velocity": [0.5, -0.25], "strength": 0.01},
                            {"kind": "repel", "center": [20.0, 6.0], "radius": 6.0,
                             "start": 0, "stop": 10}],
           "ddr": {"obstacle_response": 0.2, **VISCOSITY},
           "simulation": {"substeps": 2}}
    m = DDRModel(validate_document(doc, "oracle").scenario)
    rng = np.random.default_rng(2)
    x = rng.uniform(0.5, 29.5, size=(m.n, 2))
    v = rng.uniform(-0.5, 0.5, size=(m.n, 2))
    inside_rect = np.array([[8.5, 12.5], [8.2, 8.3], [8.4, 10.0], [15.8, 11.0], [12.0, 10.5]])
    came_from = np.array([[0.0, -1.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 0.0], [0.1, 0.1]])
    x[:5], v[:5] = inside_rect, came_from  # top, bottom, left, right, already inside
    x[5], v[5] = (22.0, 20.0), (0.0, 0.0)  # the circle's exact centre
    m.step = 3
    set_state(m, x, v)
    D, scale, *_ = ddr_oracle(m)
    pointers = [("attract", (5.0 + 0.5 * 2, 22.0 - 0.25 * 2), 5.0, 0.01),
                ("repel", (20.0, 6.0), 6.0, 1 / 256)]
    D = naive.ddr_external(x, v, D, rects=[[8.0, 8.0, 16.0, 13.0]], circles=[[22.0, 20.0, 4.0]],
                           pointers=pointers, obstacle_response=0.2, dt=m.dt)
    in_circle = np.hypot(x[:, 0] - 22, x[:, 1] - 20) < 4
    assert in_circle.sum() >= 4
    fr = m.frame(["displacement"])
    assert_within(fr.fields["displacement"], D, scale + np.abs(D).max(1), TOL["float64"], "D")


# --- WCSPH: density, pressure, wall pressure, forces ------------------------------------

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
density = "summation"  # the oracle sums the density (the default, continuity, integrates it)
# the oracle's momentum equation: none of the cubic's and quintic's tank terms (KERNEL_TERMS)
artificial_pressure = 0.0
pressure_correction = "none"
wall_rows = "lattice"
"""
KERNELS = ["wendland", "cubic", "gaussian", "poly6_spiky", "quintic"]


def disordered_tank(kernel, alpha, clamp=True, t=0.04, disorder=0.15, seed=7, **sph):
    """A 12 x 10 fluid block in a walled 0.2 x 0.16 m tank, positions perturbed by
    N(0, disorder dx), velocities N(0, 0.5 m/s), restarted at time t (ramp 0.1 s):
    accelerations, densities and wall pressures recomputed there. Returns the model and
    the naive state for its positions (fluid in id order, walls in the model's order).
    `sph`: more [sph] keys."""
    doc = tomllib.loads(TANK)
    doc["sph"].update(kernel=kernel, alpha=alpha,
                      negative_pressure="clamp" if clamp else "allow", **sph)
    m = WCSPHModel(validate_document(doc, "oracle").scenario)
    rng = np.random.default_rng(seed)
    lattice = m.frame([]).position
    m.start_from_frame(lattice + rng.normal(0.0, disorder * m.dx, lattice.shape),
                       rng.normal(0.0, 0.5, lattice.shape), 3, t)
    p = m.scenario.sph
    ref = naive.wcsph_state(id_order(m, m.x), id_order(m, m.v), m.xw, kernel=kernel, h=m.h,
                            mass=m.mass, rho0=p.rest_density, c0=m.c0, gamma=p.gamma,
                            alpha=p.alpha, g=p.gravity, t=t, ramp=p.gravity_ramp,
                            clamp=clamp)
    return m, ref


def pressure_scale(m, p):
    """Rounding of B ((rho/rho0)^gamma - 1) is of the size of B gamma eps whatever p is."""
    sph = m.scenario.sph
    b = sph.rest_density * m.c0**2 / sph.gamma
    return np.abs(p) + b * sph.gamma


@pytest.mark.parametrize("alpha", [0.0, 0.5])
@pytest.mark.parametrize("kernel", KERNELS)
def test_wcsph_accelerations_of_a_disordered_tank(kernel, alpha):
    """Summation density (fluid + walls), clamped Tait pressure and the momentum equation
    (pressure with wall particles, Monaghan viscosity, ramped gravity), per particle."""
    m, ref = disordered_tank(kernel, alpha)
    tol = TOL["float64"]
    assert_within(id_order(m, m.rho), ref["rho"], ref["rho"], tol, "rho")
    assert_within(id_order(m, m.press), ref["p"], pressure_scale(m, ref["p"]), tol, "p")
    assert_within(id_order(m, m.a), ref["a"], ref["a_scale"], tol, "a")
    assert (ref["p"] == 0).sum() > 10 and (ref["p"] > 0).sum() > 10  # the clamp acts
    assert np.abs(ref["a"]).max() > 100 * np.abs(ref["g"]).max()  # pair forces dominate


@pytest.mark.parametrize("clamp", [True, False], ids=["clamp", "allow"])
@pytest.mark.parametrize("kernel", KERNELS)
def test_wcsph_wall_pressure(kernel, clamp):
    """Adami 2012 eq. 27 as documented: p_w from the fluid within the support plus the
    hydrostatic term with g(t), rho_w by the inverse Tait equation; walls without fluid in
    reach at p = 0, rho0. Milder disorder (0.1 dx), so the hydrostatic term still
    matters; clamped during the ramp, unclamped (negative wall pressures) after it. Some
    wall-fluid pairs lie in the outer tenth of the support (the cut-off is exercised)."""
    t = 0.04 if clamp else 0.3
    m, ref = disordered_tank(kernel, 0.1, clamp, t=t, disorder=0.1, seed=3)
    tol = TOL["float64"]
    rho_w = m.wall_rho
    assert_within(rho_w, ref["rho_w"], ref["rho_w"], tol, "rho_w")
    p_w = m.wall_p_over_rho2 * rho_w**2
    assert_within(p_w, ref["p_w"], pressure_scale(m, ref["p_w"]), tol, "p_w")
    rho0 = m.scenario.sph.rest_density
    _, d_wf = naive._pair_geometry(m.xw, id_order(m, m.x))
    far = ~(d_wf < m.support).any(1)  # no fluid in reach (the lid, the upper sides)
    assert far.sum() > 20 and np.all(rho_w[far] == rho0) and np.all(p_w[far] == 0)
    assert (ref["p_w"] > 0).sum() > 5
    if not clamp:
        assert (ref["p_w"] < 0).sum() > 5
    assert ((d_wf > 0.9 * m.support) & (d_wf < m.support)).sum() > 5
    # the hydrostatic term is resolved: it shifts p_w by more than 1e6 x the tolerance
    no_g = naive.wcsph_state(id_order(m, m.x), id_order(m, m.v), m.xw, kernel=kernel, h=m.h,
                             mass=m.mass, rho0=rho0, c0=m.c0, gamma=m.scenario.sph.gamma,
                             alpha=0.1, g=(0.0, 0.0), clamp=clamp)
    shift = np.abs(no_g["p_w"] - ref["p_w"]) / pressure_scale(m, ref["p_w"])
    assert shift.max() > 1e6 * tol


def test_wcsph_moving_no_slip_walls():
    """Walls that carry velocity, as documented: a tank oscillating as d(t) = A sin(2 pi f t)
    whose lid also carries sph.wall_velocity.top, no-slip walls in the laminar term.
    Against the naive all-pairs state: the walls' positions x0 + d(t) and velocities
    v_side + d'(t), the wall pressure with g - d''(t) (Adami 2012 eq. 27), the no-slip wall
    velocity 2 v_w - (Shepard fluid velocity) (Adami 2012 eq. 23) and the accelerations
    (artificial viscosity with v_w, the laminar term with the no-slip velocity), per
    particle. One solver variant (summation density, all wall terms on)."""
    from sphcli.models.walls import wall_particles_labelled

    doc = tomllib.loads(TANK)
    doc["sph"].update(kernel="wendland", alpha=0.2, viscosity=2e-3, wall_slip="no_slip",
                      wall_velocity={"top": [0.7, 0.0]},
                      wall_motion={"amplitude": [0.01, 0.004], "frequency": 3.0})
    sc = validate_document(doc, "oracle").scenario
    m = WCSPHModel(sc)
    rng = np.random.default_rng(5)
    lattice = m.frame([]).position
    t = 0.37
    m.start_from_frame(lattice + rng.normal(0.0, 0.1 * m.dx, lattice.shape),
                       rng.normal(0.0, 0.5, lattice.shape), 3, t)
    om = 2 * np.pi * 3.0
    amp = np.array([0.01, 0.004])
    d, vel, acc = amp * np.sin(om * t), amp * om * np.cos(om * t), -amp * om**2 * np.sin(om * t)
    x0, side = wall_particles_labelled(sc)
    slot = m.motion[5]  # set-up index of each sorted wall slot
    np.testing.assert_allclose(m.xw - m.offset, x0[slot] + d, rtol=0, atol=1e-14)
    vw = np.where((side[slot] == 3)[:, None], [0.7, 0.0], [0.0, 0.0]) + vel
    n_w = m.n_walls
    np.testing.assert_allclose(m.wlanes[WK.W_VX, :n_w], vw[:, 0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(m.wlanes[WK.W_VY, :n_w], vw[:, 1], rtol=0, atol=1e-14)
    p = sc.sph
    kw = dict(kernel="wendland", h=m.h, mass=m.mass, rho0=p.rest_density, c0=m.c0,
              gamma=p.gamma, alpha=p.alpha, g=p.gravity, t=t, ramp=p.gravity_ramp)
    xf, vf = id_order(m, m.x), id_order(m, m.v)
    ref = naive.wcsph_state(xf, vf, m.xw, nu=p.viscosity, vw=vw, aw=acc, no_slip=True, **kw)
    tol = TOL["float64"]
    assert_within(id_order(m, m.rho), ref["rho"], ref["rho"], tol, "rho")
    assert_within(m.wall_rho, ref["rho_w"], ref["rho_w"], tol, "rho_w")
    p_w = m.wall_p_over_rho2 * m.wall_rho**2
    assert_within(p_w, ref["p_w"], pressure_scale(m, ref["p_w"]), tol, "p_w")
    u_w = np.stack([m.wlanes[WK.W_UX, :n_w], m.wlanes[WK.W_UY, :n_w]], 1)
    assert_within(u_w, ref["u_w"], np.abs(ref["u_w"]).max(1) + 1.0, tol, "u_w")
    assert_within(id_order(m, m.a), ref["a"], ref["a_scale"], tol, "a")
    # every wall term is resolved: dropping one moves a or p_w by more than 1e6 x tol
    for what, other in (("no-slip", dict(nu=p.viscosity, vw=vw, aw=acc, no_slip=False)),
                        ("wall velocity", dict(nu=p.viscosity, vw=None, aw=acc, no_slip=True)),
                        ("tank acceleration", dict(nu=p.viscosity, vw=vw, aw=(0.0, 0.0),
                                                   no_slip=True))):
        alt = naive.wcsph_state(xf, vf, m.xw, **other, **kw)
        shift = max(np.max(np.abs(alt["a"] - ref["a"]) / ref["a_scale"][:, None]),
                    np.max(np.abs(alt["p_w"] - ref["p_w"]) / pressure_scale(m, ref["p_w"])))
        assert shift > 1e6 * tol, what


# --- WCSPH: the time step ---------------------------------------------------------------

def dt_params(h=0.013, c0=15.0, cfl=0.3, alpha=0.0, dt_fixed=0.0):
    prm = np.zeros(WK.N_PARAMS)
    prm[WK.P_H], prm[WK.P_C0], prm[WK.P_CFL] = h, c0, cfl
    prm[WK.P_ALPHA], prm[WK.P_DT_FIXED] = alpha, dt_fixed
    return prm


def check_dt(v, a, n_chunks, **kw):
    got, limiter = WK.next_dt(v, a, dt_params(**kw), np.zeros((n_chunks, 2)))
    want, want_limiter = naive.wcsph_time_step(v, a, h=kw.get("h", 0.013),
                                               c0=kw.get("c0", 15.0), cfl=kw.get("cfl", 0.3),
                                               alpha=kw.get("alpha", 0.0),
                                               dt_fixed=kw.get("dt_fixed", 0.0))
    assert got == pytest.approx(want, rel=1e-14, abs=0)
    assert limiter == want_limiter
    return limiter


@pytest.mark.parametrize("n_chunks", [1, 3, 64])
def test_next_dt_each_limit_wins(n_chunks):
    """Hand-picked cases in which each condition wins, for several chunkings (64 chunks >
    50 particles: empty chunks)."""
    rng = np.random.default_rng(n_chunks)
    v = rng.normal(0, 2.0, (50, 2))
    a = rng.normal(0, 1.0, (50, 2))
    v[17] = (30.0, -40.0)  # |v|max = 50, in the middle of a chunk
    assert check_dt(v, a, n_chunks) == WK.LIMIT_CFL  # 0.3 h / (15 + 50) = 6.0e-5
    a[49] = (0.0, 5e5)  # the last particle: 0.3 sqrt(0.013 / 5e5) = 4.8e-5 < 6.0e-5
    assert check_dt(v, a, n_chunks) == WK.LIMIT_FORCE
    assert check_dt(v, a, n_chunks, alpha=20.0) == WK.LIMIT_VISCOUS  # 0.013 / 300 = 4.3e-5
    assert check_dt(v, a, n_chunks, alpha=20.0, dt_fixed=1e-3) == WK.LIMIT_FIXED
    assert check_dt(v, np.zeros_like(a), n_chunks) == WK.LIMIT_CFL  # no force condition
    assert check_dt(np.zeros_like(v), np.zeros_like(a), n_chunks) == WK.LIMIT_CFL
    assert check_dt(np.zeros_like(v), np.zeros_like(a), n_chunks, alpha=0.01) == WK.LIMIT_CFL


def test_next_dt_random_states():
    """200 random states: sizes 1-500, speeds and accelerations over 6 decades, alpha 0 or
    random; each limiter must win in some of them. Near ties (within 1e-12) are skipped."""
    rng = np.random.default_rng(42)
    wins = {WK.LIMIT_CFL: 0, WK.LIMIT_FORCE: 0, WK.LIMIT_VISCOUS: 0}
    for _ in range(200):
        n = int(rng.integers(1, 500))
        v = rng.normal(0, 1, (n, 2)) * 10.0 ** rng.uniform(-3, 2)
        a = rng.normal(0, 1, (n, 2)) * 10.0 ** rng.uniform(-1, 6)
        kw = {"h": 10.0 ** rng.uniform(-3, -1), "c0": 10.0 ** rng.uniform(0, 2),
              "cfl": rng.uniform(0.1, 0.5),
              "alpha": 0.0 if rng.random() < 0.3 else 10.0 ** rng.uniform(-1, 1.5)}
        h, c0, cfl, alpha = kw["h"], kw["c0"], kw["cfl"], kw["alpha"]
        cands = sorted([cfl * h / (c0 + np.hypot(*v.T).max()),
                        cfl * np.sqrt(h / np.hypot(*a.T).max())]
                       + ([h / (alpha * c0)] if alpha > 0 else []))
        if len(cands) > 1 and cands[1] - cands[0] < 1e-12 * cands[0]:
            continue
        wins[check_dt(v, a, int(rng.integers(1, 65)), **kw)] += 1
    assert min(wins.values()) >= 10, wins
