"""The WCSPH solver: integrator, conservation, density vs a brute-force oracle, reduced
validation cases (the full sizes run in `make validate`), determinism, leaks, CLI."""

import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.models import load_scenario, validate_document
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.numerics.sph_kernels import KERNEL_IDS, W
from sphcli.run.driver import run, set_threads
from tests.naive import summation_density

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
TANK = ROOT / "scenarios" / "validation" / "hydrostatic.toml"


def scenario(text: str, overrides=()):
    return validate_document(tomllib.loads(text), "test", overrides).scenario


FREE_BLOB = """
[simulation]
model = "wcsph"
spacing = 0.02
t_end = 0.05
[domain]
size = [1.0, 1.0]
[[fluid]]
region = [0.3, 0.3, 0.7, 0.7]
jitter = 0.5
[sph]
gravity = [0.0, 0.0]
alpha = 0.0
sound_speed = 20.0
negative_pressure = "allow"
# summation density at h = 1.3 dx (the defaults until 2026-12-18): the energy and density
# tests below are of this path, which stays a key
density = "summation"
h_factor = 1.3
walls = []
"""


def run_model(m: WCSPHModel):
    frames = []

    class Keep:
        def on_frame(self, fr):
            frames.append(fr)

        def on_progress(self, *a):
            pass

    result = run(m.scenario, [Keep()], model=m)
    return result, frames


def test_free_fall_is_exact_and_frames_land_on_the_interval():
    """One particle, no neighbours: leapfrog integrates constant gravity exactly, and the
    shortened steps put every frame on a multiple of output.interval."""
    sc = scenario("""
[simulation]
model = "wcsph"
spacing = 0.1
t_end = 0.5
[domain]
size = [1.0, 10.0]
[[fluid]]
region = [0.45, 8.45, 0.55, 8.55]
[output]
interval = 0.07
""")
    m = WCSPHModel(sc)
    assert m.n == 1
    y0 = float(m.frame([]).position[0, 1])
    result, frames = run_model(m)
    assert result.status == "completed"
    times = np.array([f.time for f in frames])
    expected = np.append(np.arange(8) * 0.07, 0.5)
    assert np.allclose(times, expected, rtol=0, atol=1e-12)
    for f in frames:
        y = f.position[0, 1]
        assert y == pytest.approx(y0 - 0.5 * 9.81 * f.time**2, rel=0, abs=1e-12)


# make test: the default kernel; the others (a cold compile of 30 s each) in make validate.
# Every kernel's summation density with walls is also checked against the naive oracle in
# make test (tests/unit/test_naive_oracles.py, the disordered tank).
@pytest.mark.parametrize("kernel", [k if k == "wendland" else
                                    pytest.param(k, marks=pytest.mark.validate)
                                    for k in sorted(KERNEL_IDS)])
def test_summation_density_matches_brute_force(kernel):
    sc = scenario(FREE_BLOB.replace('walls = []', 'walls = ["left", "bottom"]')
                  .replace("[0.3, 0.3, 0.7, 0.7]", "[0.0, 0.0, 0.2, 0.16]"),
                  [("sph.kernel", kernel)])
    m = WCSPHModel(sc)
    frame = m.frame(["density"])
    xw = m.wall_positions()
    oracle = summation_density(frame.position, xw, m.mass, lambda r: W(m.kid, r, m.h))
    assert np.allclose(frame.fields["density"], oracle, rtol=1e-12)


def _energy(m: WCSPHModel) -> tuple[float, float]:
    """(kinetic, internal) energy; internal e(rho) = int p / rho^2 drho for the Tait EOS."""
    p = m.scenario.sph
    b = p.rest_density * m.c0**2 / p.gamma
    g, r0 = p.gamma, p.rest_density
    e = b * (m.rho ** (g - 1) / (r0**g * (g - 1)) + 1.0 / m.rho)
    return 0.5 * m.mass * float(np.sum(m.v * m.v)), m.mass * float(np.sum(e))


def test_energy_is_conserved_to_second_order_in_dt():
    """Without walls, gravity or viscosity, summation density with the symmetric pressure
    force conserves energy in semi-discrete form: the leapfrog error must fall as dt^2,
    and momentum must be conserved to rounding."""
    errors = []
    for dt in (2e-4, 1e-4):
        m = WCSPHModel(scenario(FREE_BLOB, [("sph.dt", dt)]))
        ke0, ie0 = _energy(m)
        p0 = m.v.sum(0)
        result, _ = run_model(m)
        assert result.status == "completed"
        ke, ie = _energy(m)
        errors.append(abs(ke + ie - ke0 - ie0) / ke0)
        assert np.abs(m.v.sum(0) - p0).max() < 1e-9 * np.abs(m.v).sum()
    order = np.log2(errors[0] / errors[1])
    assert 1.7 < order < 2.3, (errors, order)
    assert errors[1] < 0.02


def reduced_dam_break(threads: int, t_end: float = 1.0):
    set_threads(threads)
    try:
        sc = load_scenario(DAM, [("simulation.spacing", 0.05), ("simulation.t_end", t_end),
                                 ("output.interval", 0.05)]).scenario
        m = WCSPHModel(sc)
        result, frames = run_model(m)
    finally:
        set_threads(None)
    return result, frames


def test_reduced_dam_break_bound_leaks_and_impact():
    """dx = 0.05 (800 particles): the front never outruns the shallow-water bound, reaches
    the far wall (x = 4 a) before t = 1 s, and no particle crosses a wall - including the
    violent impact on the far wall."""
    result, frames = reduced_dam_break(2, t_end=1.2)
    assert result.status == "completed"
    excess = np.array([f.observables["front_excess"] for f in frames])
    assert np.all(excess <= 0), excess.max()
    leaks = np.array([f.observables["leaks"] for f in frames])
    assert np.all(leaks == 0)
    front = {round(f.time, 6): f.observables["surge_front"] for f in frames}
    assert front[0.0] < 1.0
    assert front[1.0] > 3.8  # the surge has hit the wall at x = 4 m
    assert all(np.isfinite(f.position).all() for f in frames)
    assert max(f.observables["max_compression"] for f in frames) < 0.2


def test_leaks_count_centres_deeper_than_half_a_spacing_into_a_wall():
    """A leak is a centre more than dx/2 past a lined surface (among the wall particles) or
    into an obstacle; nearer than that it is the contact zone (wall_penetration reports
    it); a splash over an open top is outside the box, not in a wall."""
    m = WCSPHModel(load_scenario(DAM, [("simulation.spacing", 0.1)]).scenario)  # open top
    dx = 0.1
    pts = np.array([[-0.4 * dx, 1.0],       # contact zone of the left wall
                    [-0.6 * dx, 1.0],       # among the left wall's first layer: leak
                    [2.0, -0.6 * dx],       # into the floor: leak
                    [4.0 + 0.6 * dx, 1.0],  # into the right wall: leak
                    [-0.6 * dx, 5.0],       # over the open top, left of the wall: no leak
                    [2.0, 3.5],             # above the open top: no leak
                    [-5.0, -5.0]])          # far through the left-bottom corner: leak
    assert [m.leaks(p[None]) for p in pts] == [0, 1, 1, 1, 0, 0, 1]
    depth = m.wall_depth(pts)
    assert depth[0] == pytest.approx(0.4 * dx) and depth[4] == 0.0 and depth[5] == 0.0
    with_block = scenario(FREE_BLOB.replace("walls = []", "walls = []\n[[obstacles]]\n"
                                            "shape = \"rectangle\"\n"
                                            "region = [0.0, 0.0, 0.2, 0.2]"))
    b = WCSPHModel(with_block)
    inside = np.array([[0.1, 0.2 - 0.004], [0.1, 0.2 - 0.011], [0.1, 0.1]])  # dx = 0.02
    assert [b.leaks(p[None]) for p in inside] == [0, 1, 1]
    assert b.wall_depth(inside)[2] == pytest.approx(0.1)


@pytest.mark.parametrize("seed", range(10))
def test_shipped_dataset_scene_does_not_leak(seed):
    """scenarios/datasets/wcsph_dam_break.toml (closed tank, a block on the floor, per-seed
    geometry): no centre ever goes deeper than dx/2 into a wall or the block."""
    sc = load_scenario(ROOT / "scenarios" / "datasets" / "wcsph_dam_break.toml",
                       [("simulation.seed", seed)]).scenario
    result, frames = run_model(WCSPHModel(sc))
    assert result.status == "completed"
    assert max(f.observables["leaks"] for f in frames) == 0
    assert max(f.observables["wall_penetration"] for f in frames) < 0.5 * 0.05


def test_dam_break_is_identical_with_one_and_two_threads():
    _, one = reduced_dam_break(1, t_end=0.4)
    _, two = reduced_dam_break(2, t_end=0.4)
    assert len(one) == len(two)
    for a, b in zip(one, two):
        assert a.time == b.time
        assert np.array_equal(a.position, b.position)
        assert a.observables == b.observables


def test_reduced_hydrostatic_tank():
    """dx = 0.05 (400 particles, 20 deep, h = 2 dx, continuity density, delta-SPH): the
    per-row and per-particle pressure errors within 1 % of rho g H (measured 0.21 % both;
    with summation density 17 %), the start-up transient's kinetic energy below 1 % of its
    peak at the end (measured 0.1 %), no leaks."""
    sc = load_scenario(TANK, [("simulation.spacing", 0.05), ("simulation.t_end", 2.0)]).scenario
    result, frames = run_model(WCSPHModel(sc))
    assert result.status == "completed"
    err = frames[-1].observables["hydrostatic_error"]
    assert err < 0.01, err
    assert frames[-1].observables["hydrostatic_error_max"] < 0.01
    ke = np.array([f.observables["kinetic_energy"] for f in frames])
    assert ke[-1] < 0.01 * ke.max()
    assert all(f.observables["leaks"] == 0 for f in frames)


def test_cli_run_writes_fluid_and_walls(tmp_path):
    out = tmp_path / "db.h5"
    r = CliRunner().invoke(main, ["run", str(DAM), "-o", str(out), "--threads", "1",
                                  "--set", "simulation.spacing=0.1",
                                  "--set", "simulation.t_end=0.1"])
    assert r.exit_code == 0, r.output
    with h5py.File(out, "r") as f:
        assert list(f["particles"]) == ["fluid", "walls"]
        walls = f["particles/walls/position"]
        assert walls.ndim == 2 and walls.shape[1] == 3
        assert "position: m" in f["parameters"].attrs["units"]
        times = f["particles/fluid/position/time"][()]
        assert np.allclose(times, np.arange(6) * 0.02, atol=1e-12)
        assert f["parameters"].attrs["model"] == "wcsph"
        assert "front_excess" in f["observables"]
        assert "wall_penetration" in f["observables"]
    lines = r.output.splitlines()
    assert "leaks, max over frames: 0" in lines
    assert ("wall_penetration (deepest fluid centre past a wall surface; a leak beyond dx/2), "
            "max over frames: 0 m") in lines


def test_mdanalysis_reads_a_wcsph_file(tmp_path):
    import MDAnalysis as mda

    out = tmp_path / "db.h5"
    r = CliRunner().invoke(main, ["run", str(DAM), "-o", str(out), "--threads", "1", "-q",
                                  "--set", "simulation.spacing=0.1",
                                  "--set", "simulation.t_end=0.1"])
    assert r.exit_code == 0, r.output
    with h5py.File(out, "r") as f:
        n = f["particles/fluid/position/value"].shape[1]
        last = f["particles/fluid/position/value"][-1]
    u = mda.Universe.empty(n, trajectory=True)
    u.load_new(str(out), format="H5MD", convert_units=False)
    assert len(u.trajectory) == 6
    u.trajectory[-1]
    np.testing.assert_array_equal(u.trajectory.ts.positions, last)
    assert u.trajectory.ts.time == pytest.approx(0.1)


def test_cli_divergence_stop(tmp_path):
    out = tmp_path / "bad.h5"
    r = CliRunner().invoke(main, ["run", str(DAM), "-o", str(out), "--threads", "1",
                                  "--set", "simulation.spacing=0.1", "--set", "sph.dt=0.01",
                                  "--set", "simulation.t_end=1.0"])
    assert r.exit_code == 3, r.output
    assert "diverged at step" in r.output
    assert "lower sph.cfl (or sph.dt), or raise sph.sound_speed" in r.output
    with h5py.File(out, "r") as f:
        assert f["parameters"].attrs["status"] == "diverged"
        assert np.isfinite(f["particles/fluid/position/value"][()]).all()


@pytest.mark.parametrize("sets,message", [
    (["simulation.spacing=0.0"], "simulation.spacing: expected > 0, got 0.0 (set by --set)"),
    (["simulation.precision=\"float32\""],
     "simulation.precision: expected \"float64\" (the wcsph kernels compute in float64), got \"float32\" (set by --set)"),
    (["ddr.stiffness=0.1"],
     "ddr: expected no [ddr] with simulation.model = \"wcsph\" (it belongs to model \"ddr\") (set by --set)"),
    (["simulation.spacing=5.0"],
     "fluid.0.region: expected a region that holds at least one particle at simulation.spacing = 5, got [0.0, 0.0, 1.0, 2.0]"),
    (["simulation.substeps=4"],
     "simulation.substeps: expected no simulation.substeps with simulation.model = \"wcsph\" (it belongs to model \"ddr\") (set by --set)"),
    (["output.fields=[\"near_density\"]"],
     "output.fields: expected fields of model \"wcsph\" (velocity, density, pressure), got near_density (set by --set)"),
])
def test_cli_rejects_bad_wcsph_input(tmp_path, sets, message):
    args = ["validate", str(DAM)]
    for s in sets:
        args += ["--set", s]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2, r.output
    assert r.output == f"error: {DAM}: {message}\n"


def test_checkpoint_state_continues_bit_for_bit():
    """checkpoint_state() mid-run, restored into a fresh model, continues identically."""
    sc = load_scenario(DAM, [("simulation.spacing", 0.1), ("simulation.t_end", 0.3),
                             ("output.interval", 0.05)]).scenario
    a = WCSPHModel(sc)
    a.advance(10**9)
    a.advance(10**9)
    state = a.checkpoint_state()
    b = WCSPHModel(sc)
    b.restore_state(state)
    for m in (a, b):
        while not m.done():
            m.advance(37)
    fa, fb = a.frame(["velocity", "pressure"]), b.frame(["velocity", "pressure"])
    assert fa.time == fb.time and a.step == b.step
    assert np.array_equal(fa.position, fb.position)
    assert np.array_equal(fa.fields["pressure"], fb.fields["pressure"])
    bad = dict(state, ids=np.zeros_like(state["ids"]))
    with pytest.raises(ValueError, match="not a permutation"):
        b.restore_state(bad)


TANK_AT_REST = ROOT / "scenarios" / "validation" / "tank_at_rest.toml"


def test_reduced_tank_at_rest_holds_still():
    """tank_at_rest.toml (the default terms since 2026-12-18: continuity density, delta-SPH
    0.1, h = 2 dx; gravity ramped in over 0.5 s) at dx = 0.05 (400 particles) for 3 s:
    kinetic energy at most 2x its running minimum from t = 2 s, drift below 0.2 dx from 2 s
    to 3 s, per-row and per-particle pressure error below 1 % (measured 2026-12-18: kinetic energy at most 1.23x its running minimum, drift 0.033 dx, 0.27 % and 0.28 %). The
    full size (dx 0.02, 10 s) is in make validate."""
    dx = 0.05
    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", dx), ("simulation.t_end", 3.0)]
                       ).scenario
    m = WCSPHModel(sc)
    result, frames = run_model(m)
    assert result.status == "completed"
    row = assert_tank_holds_still(frames, dx)
    part = frames[-1].observables["hydrostatic_error_max"]
    assert row <= part < 0.01, part


def assert_tank_holds_still(frames, dx: float) -> float:
    """The reduced tank's bounds from t = 2 s: kinetic energy at most 2x its running
    minimum, drift below 0.2 dx to the end, per-row pressure error below 1 % at the end, no
    leaks. Returns the per-row error."""
    t = np.array([f.time for f in frames])
    ke = np.array([f.observables["kinetic_energy"] for f in frames])
    after = t >= 2.0 - 1e-9
    assert np.max(ke[after] / np.minimum.accumulate(ke[after])) <= 2.0
    x2 = frames[int(np.argmin(np.abs(t - 2.0)))].position
    drift = np.max(np.hypot(*(frames[-1].position - x2).T)) / dx
    assert drift < 0.2, drift
    row = frames[-1].observables["hydrostatic_error"]
    assert row < 0.01, row
    assert all(f.observables["leaks"] == 0 for f in frames)
    return row


def test_summation_tank_drifts_where_the_defaults_do_not():
    """The same reduced tank with the old defaults (summation density at h = 1.3 dx, no
    gravity ramp): its pressure profile is 80x worse (measured 20 % per row at t = 1 s, the
    new defaults 0.25 %), so the reduced test above can fail."""
    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", 0.05), ("simulation.t_end", 1.0),
                                      ("sph.density", "summation"), ("sph.delta", 0.0),
                                      ("sph.h_factor", 1.3), ("sph.gravity_ramp", 0.0)]
                       ).scenario
    result, frames = run_model(WCSPHModel(sc))
    assert result.status == "completed"
    assert frames[-1].observables["hydrostatic_error"] > 0.05


def test_delta_needs_continuity_density():
    r = CliRunner().invoke(main, ["validate", str(TANK_AT_REST), "--set",
                                  "sph.density=\"summation\"", "--set", "sph.delta=0.1"])
    assert r.exit_code == 2, r.output
    assert r.output == (f"error: {TANK_AT_REST}: sph.delta: expected sph.density = "
                        "\"continuity\" with a density diffusion sph.delta > 0 (summation "
                        "density has none), got density = \"summation\" (set by --set)\n")


def test_wall_density_is_finite_under_tension():
    """negative_pressure = "allow": a fluid pressure below -B has no inverse Tait density;
    the wall pressure is raised to that of rho = rho0 / 2 (NaN wall densities before)."""
    from sphcli.models.wcsph import kernels as K

    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", 0.1),
                                      ("sph.negative_pressure", "allow")]).scenario
    m = WCSPHModel(sc)
    b = m.prm[K.P_B]
    press = np.full(m.n, -3.0 * b)
    ncx, ncy, reach = (int(v) for v in m.grid_i)
    K.wall_pressure_call(m.kid, m.xw, m.x, m.v, m.rho, press, m.prm, 0.0, 0.0, m.inv_cell, ncx,
                    ncy, reach, m.cell_start, m.wall_rho, m.wall_p_over_rho2, m.wlanes, None,
                    None)
    assert np.all(np.isfinite(m.wall_rho)) and np.all(np.isfinite(m.wall_p_over_rho2))
    near = m.wall_rho < 1000.0  # walls with fluid in reach
    assert near.any()
    np.testing.assert_allclose(m.wall_rho[near], 500.0, rtol=1e-12)


@pytest.mark.validate  # in `make validate`: its two solver variants (continuity density with
# no artificial viscosity, with and without the Morris term) compile for ~50 s on a cold
# cache, which `make test` cannot afford; the term's determinism stays in `make test` below
def test_laminar_viscosity_decays_a_shear_wave_at_nu_k2():
    """A free blob (no walls, gravity or artificial viscosity; continuity density) with
    v_x = U sin(k y): the Morris term damps the mode at exp(-nu k^2 t) (the Navier-Stokes
    rate; the pressure stays uniform in a divergence-free shear). Measured: within 1 % at
    t = 0.2 s; the bound is 5 %; without the term the amplitude stays within 1 %."""
    k = 2 * np.pi / 0.5
    doc = FREE_BLOB.replace("jitter = 0.5\n", "").replace("[0.3, 0.3, 0.7, 0.7]",
                                                          "[0.0, 0.0, 1.0, 1.0]")
    doc = doc.replace("t_end = 0.05", "t_end = 0.2").replace("size = [1.0, 1.0]",
                                                             "size = [1.0, 1.0]")

    def amplitude(m):
        fr = m.frame(["velocity"])
        x, v = fr.position, fr.fields["velocity"]
        inner = np.all((x > 0.2) & (x < 0.8), axis=1)
        s = np.sin(k * x[inner, 1])
        return float(np.dot(s, v[inner, 0]) / np.dot(s, s))

    decay = {}
    for nu in (0.0, 0.01):
        sc = scenario(doc, [("sph.density", "continuity"), ("sph.delta", 0.0),
                            ("sph.viscosity", nu)])
        m = WCSPHModel(sc)
        y = m.x[:, 1] - m.offset[1]
        m.v[:, 0] = 0.01 * np.sin(k * y)
        m.v[:, 1] = 0.0
        m.start_from_frame(m.frame([]).position, m.frame(["velocity"]).fields["velocity"], 0,
                           0.0)
        a0 = amplitude(m)
        result, _ = run_model(m)
        assert result.status == "completed"
        decay[nu] = amplitude(m) / a0
    assert decay[0.0] == pytest.approx(1.0, abs=0.01)
    assert decay[0.01] == pytest.approx(np.exp(-0.01 * k * k * 0.2), rel=0.05)


def test_continuity_terms_are_identical_with_one_and_two_threads_and_resume_bit_for_bit():
    """The default terms (continuity density, Antuono delta-SPH) with laminar viscosity on
    the reduced dam break: 1 vs 2 threads bitwise, and a checkpoint restored into a fresh model
    continues identically (the density is state)."""
    sets = [("simulation.spacing", 0.1), ("simulation.t_end", 0.3),
            ("output.interval", 0.05), ("sph.viscosity", 1e-3)]
    sc = load_scenario(DAM, sets).scenario
    out = []
    for threads in (1, 2):
        set_threads(threads)
        try:
            m = WCSPHModel(sc)
            m.advance(10**9)
            m.advance(10**9)
            state = m.checkpoint_state()
            while not m.done():
                m.advance(37)
            out.append(m.frame(["density", "pressure"]))
        finally:
            set_threads(None)
    assert np.array_equal(out[0].position, out[1].position)
    assert np.array_equal(out[0].fields["density"], out[1].fields["density"])
    b = WCSPHModel(sc)
    b.restore_state(state)
    while not b.done():
        b.advance(37)
    fb = b.frame(["density", "pressure"])
    assert np.array_equal(fb.position, out[1].position)
    assert np.array_equal(fb.fields["density"], out[1].fields["density"])
