"""Moving and no-slip walls at full size (`make validate`): the lid-driven cavity at
Re = 100 against Ghia, Ghia & Shin 1982 and the sloshing tank, run through the CLI."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.models import load_scenario
from sphcli.models.wcsph.reference import GHIA_RE100_U, GHIA_RE100_V, interpolate_velocity
from tests.validation.test_validate_wcsph import run_case

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.validate
def test_cavity_re100_against_ghia(tmp_path):
    """dx = 0.02 (2,500 particles), t = 20 s: the centre-line profiles u(0.5, y) and
    v(x, 0.5) within 5 % of the lid speed of Ghia et al.'s Re = 100 points (max over the
    points, ghia_u_error and ghia_v_error), in every frame from t = 15 s on (the profiles
    are steady by then; the particles' disorder makes single frames scatter)."""
    tr, _ = run_case("cavity", tmp_path)
    with tr:
        t, eu = tr.observable("ghia_u_error")
        _, ev = tr.observable("ghia_v_error")
        _, leaks = tr.observable("leaks")
        x = np.asarray(tr.positions(len(t) - 1), np.float64)[:, :2]
        v = np.asarray(tr.read("velocity", len(t) - 1), np.float64)[:, :2]
    sc = load_scenario(ROOT / "scenarios/validation/cavity.toml", []).scenario
    radius = 2 * sc.sph.h_factor * sc.simulation.spacing
    u = interpolate_velocity(x, v, np.array([[0.5, y] for y, _ in GHIA_RE100_U]), radius)
    w = interpolate_velocity(x, v, np.array([[xx, 0.5] for xx, _ in GHIA_RE100_V]), radius)
    print("y       u_Ghia   u (t_end)")
    for (y, g), uu in zip(GHIA_RE100_U, u[:, 0]):
        print(f"{y:.4f}  {g:+.5f}  {uu:+.5f}")
    print("x       v_Ghia   v (t_end)")
    for (xx, g), vv in zip(GHIA_RE100_V, w[:, 1]):
        print(f"{xx:.4f}  {g:+.5f}  {vv:+.5f}")
    late = t >= 15.0 - 1e-9
    print(f"ghia_u_error: last {eu[-1]:.4f}, max over t >= 15 s {eu[late].max():.4f}, "
          f"mean {eu[late].mean():.4f}")
    print(f"ghia_v_error: last {ev[-1]:.4f}, max over t >= 15 s {ev[late].max():.4f}, "
          f"mean {ev[late].mean():.4f}")
    assert np.all(leaks == 0)
    assert eu[late].max() <= 0.05, eu[late]
    assert ev[late].max() <= 0.05, ev[late]


@pytest.mark.validate
def test_sloshing_ten_times_its_length(tmp_path):
    """sloshing.toml run 10x its length (t = 50 s, 30 periods of the tank): completes with
    no particle ever behind a wall of the moving tank (leaks = 0 in every frame), the
    density within 3 % of rho0 (max_compression), the walls at d(t) = A sin(2 pi f t), and
    the fluid's mean x following the tank (within the 0.3 m depth's slosh, |mean x - L/2 -
    d| < 5 cm)."""
    tr, output = run_case("sloshing", tmp_path, ["simulation.t_end=50.0",
                                                 "output.interval=0.1"])
    with tr:
        assert tr.status == "completed"
        t, leaks = tr.observable("leaks")
        _, comp = tr.observable("max_compression")
        _, d = tr.observable("tank_offset_x")
        mean_x = np.array([np.asarray(tr.positions(k), np.float64)[:, 0].mean()
                           for k in range(len(t))])
    assert t[-1] == pytest.approx(50.0)
    print(f"leaks max {leaks.max():g}; max_compression max {comp.max():.4f}; "
          f"|mean x - 0.5 - d| max {np.abs(mean_x - 0.5 - d).max():.4f} m")
    assert np.all(leaks == 0)
    assert comp.max() < 0.03
    np.testing.assert_allclose(d, 0.02 * np.sin(2 * np.pi * 0.6 * t), atol=1e-12)
    assert np.abs(mean_x - 0.5 - d).max() < 0.05


def poiseuille_run(tmp_path):
    tr, _ = run_case("poiseuille", tmp_path)
    with tr:
        t, err = tr.observable("poiseuille_error")
        _, leaks = tr.observable("leaks")
        v = np.asarray(tr.read("velocity", len(t) - 1), np.float64)
    for when in (0.025, 0.1, 0.25, 0.5, 1.0):
        k = int(np.argmin(np.abs(t - when)))
        print(f"t = {t[k]:.3f} s: poiseuille_error {err[k]:.4f}")
    return t, err, leaks, v


@pytest.mark.validate
def test_poiseuille_against_the_start_up_series(tmp_path):
    """Morris, Fox & Zhu 1997's plane Poiseuille flow (dx = L / 40, the cubic spline at
    h = 1.3 dx, periodic in x, no-slip plates) to t = 1 s (= L^2 / nu): poiseuille_error (the
    largest deviation of a particle row's mean u from the series solution, / u_max) printed
    at several times; measured 0.12 / 0.17 / 0.20 / 0.21 / 0.21 % at t = 0.025 / 0.1 / 0.25 /
    0.5 / 1 s (2026-12-18; Wendland at h = 2 dx gave 1.7 % at t = 1 s). Target: within 1 % at
    steady state. The centre-line speed runs 0.11 % fast; the kernel's lattice Laplacian
    factor (0.9999) predicts 0.01 %, so the walls and the row means add about 0.1 %."""
    from sphcli.numerics.sph_kernels import KERNEL_IDS, laminar_lattice_factor

    t, err, leaks, v = poiseuille_run(tmp_path)
    assert t[-1] == pytest.approx(1.0)
    assert np.all(leaks == 0)
    assert err[-1] <= 0.01, err[-1]
    assert err.max() <= 0.01, err.max()
    excess = v[:, 0].max() / 1.25e-5 - 1.0
    predicted = 1.0 / laminar_lattice_factor(KERNEL_IDS["cubic"], 1.3, 1.0, 0.01 * 1.3**2) - 1
    print(f"centre-line excess {excess:.4f}, the lattice factor predicts {predicted:.4f}")
    assert abs(excess - predicted) < 0.003


@pytest.mark.validate
def test_lagrangebench_ldc_layout_from_a_short_run(tmp_path):
    """scenarios/datasets/lagrangebench/ldc.toml run for 2 s (51 frames) through sweep and
    export as its comment says (--skip-frames 10 for the 1248 of the full run): one
    trajectory cut in time 2:1:1 (19 / 11 / 11 frames), 2,708 particles of types 0 / 1 / 2
    (2,500 / 152 / the lid's 56) in every split, dt 0.0004 and write_every 100 (a fixed
    sph.dt lands 100 steps on every frame), bounds [0, 1.12]^2 as LagrangeBench's 2D_LDC."""
    import json

    import h5py

    src = ROOT / "scenarios" / "datasets" / "lagrangebench" / "ldc.toml"
    r = CliRunner().invoke(main, ["sweep", str(src), "-o", str(tmp_path / "ldc"), "--threads",
                                  "1", "--set", "simulation.t_end=2.0"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["export", str(tmp_path / "ldc"), "--format", "lagrangebench",
                                  "--case", "LDC", "--skip-frames", "10", "--name",
                                  "2D_LDC_2708_10kevery100", "-o", str(tmp_path / "lb")])
    assert r.exit_code == 0, r.output
    ds = tmp_path / "lb" / "2D_LDC_2708_10kevery100"
    meta = json.loads((ds / "metadata.json").read_text())
    assert meta["write_every"] == 100 and meta["dt"] == pytest.approx(4e-4, rel=1e-9)
    assert meta["num_particles_max"] == 2708 and meta["particle_type_ids"]["moving_wall"] == 2
    assert np.allclose(meta["bounds"], [[0.0, 1.12], [0.0, 1.12]], atol=1e-6)
    for split, frames in (("train", 19), ("valid", 11), ("test", 11)):
        with h5py.File(ds / f"{split}.h5") as f:
            assert list(f) == ["00000"]
            pos, types = f["00000/position"], f["00000/particle_type"][:]
            assert pos.shape == (frames, 2708, 2)
            assert np.bincount(types).tolist() == [2500, 152, 56]
