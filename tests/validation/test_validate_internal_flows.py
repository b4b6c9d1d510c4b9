"""Full-size internal-flow validation (`make validate`): the Taylor-Green vortex and the
reverse Poiseuille flow of scenarios/validation/, run through the CLI; each prints its
measures (pytest -s shows them)."""

from pathlib import Path

import numpy as np
import pytest

from tests.validation.test_validate_wcsph import run_case

ROOT = Path(__file__).resolve().parents[2]


def tgv_measures(tr):
    t, err = tr.observable("tgv_error")
    _, amp = tr.observable("tgv_amplitude_error")
    _, l2 = tr.observable("tgv_l2")
    return t, err, amp, l2


def summary(name, t, err, amp, l2, t_max):
    keep = t <= t_max + 1e-9
    return (f"{name} to t = {t_max:g}: max |tgv_error| (max speed) {np.abs(err[keep]).max():.4f}, "
            f"max |tgv_amplitude_error| {np.abs(amp[keep]).max():.4f}, max tgv_l2 "
            f"{l2[keep].max():.4f}")


# The scene before 2026-12-18 (branch tgv2): summation density, neither Taylor-Green key.
OLD_SCENE = ["sph.density=summation", "sph.taylor_green_pressure=false",
             "sph.laminar_correction=none"]


@pytest.mark.validate
def test_taylor_green_vortex(tmp_path):
    """Re = 100, 50 x 50, h = 2 dx, relaxed noisy start, transport velocity, continuity
    density, the vortex's pressure laid on, the lattice-normalised laminar term, to t = 5.
    Measured 2026-12-18: to t = 1 max speed 1.60 %, amplitude 0.99 %, rms 0.92 %; to t = 5
    8.0 %, 11.4 % (the mode decays too fast after t = 2.5), 9.0 % (the vortex is down to
    2 % of U there, the particle noise is not)."""
    tr, output = run_case("taylor_green", tmp_path, ["simulation.t_end=5.0"])
    with tr:
        t, err, amp, l2 = tgv_measures(tr)
    print(summary("transport velocity", t, err, amp, l2, 1.0))
    print(summary("transport velocity", t, err, amp, l2, 5.0))
    assert "tgv_error" in output
    keep = t <= 1.0 + 1e-9
    assert np.abs(amp[keep]).max() <= 0.015
    assert l2[keep].max() <= 0.015
    assert np.abs(amp).max() <= 0.13
    assert np.abs(err).max() <= 0.10


@pytest.mark.validate
def test_taylor_green_max_speed_target(tmp_path):
    """The issue's measure and target: max |tgv_error| (the largest particle speed against
    U exp(-8 pi^2 t / Re)) <= 2 % over the frames to t = 1, the relaxed noisy start.
    Measured 2026-12-18: 1.60 % (seeds 1 and 2 of the relaxation's noise: 1.51 %, 1.43 %);
    the scene before (summation density, neither Taylor-Green key) 4.12 %."""
    tr, _ = run_case("taylor_green", tmp_path)
    with tr:
        t, err, amp, l2 = tgv_measures(tr)
    print(summary("transport velocity (target)", t, err, amp, l2, 1.0))
    assert t[-1] == pytest.approx(1.0)
    assert np.abs(err).max() <= 0.02, np.abs(err).max()


@pytest.mark.validate
def test_taylor_green_with_the_quintic_spline_at_adami_set_up(tmp_path):
    """The quintic spline at h = dx and dt = 0.25 dx / (c0 + |v|max) (Adami 2013, JAX-SPH),
    summation density as theirs, the relaxed start, to t = 1: within the figures of JAX-SPH
    0.0.3's own run of the case (max speed 8.84 %, amplitude 4.12 %, rms 5.86 %, measured
    2026-12-18). sphcli measured 5.41 %, 4.06 %, 6.06 %; the amplitude is low (the mode
    decays too fast), as JAX-SPH's (-4.06 % against -4.17 % at t = 1; docs/validation.md)."""
    tr, _ = run_case("taylor_green", tmp_path, OLD_SCENE + [
        "sph.kernel=quintic", "sph.h_factor=1.0", "sph.cfl=0.25",
        # not the quintic's tank terms (params.KERNEL_TERMS): JAX-SPH's momentum equation
        "sph.artificial_pressure=0.0", 'sph.pressure_correction="none"'])
    with tr:
        t, err, amp, l2 = tgv_measures(tr)
    print(summary("quintic, h = dx", t, err, amp, l2, 1.0))
    assert t[-1] == pytest.approx(1.0)
    assert np.abs(err).max() <= 0.09
    assert np.abs(amp).max() <= 0.05
    assert -0.05 <= amp[-1] < 0.0
    assert l2.max() <= 0.07


@pytest.mark.validate
def test_taylor_green_without_transport_velocity(tmp_path):
    """Plain WCSPH, the scene's start and keys otherwise, to t = 1: what the transport
    velocity buys. The assertion is only that it is worse on the rms field error than the
    scene's 0.92 % (measured values are printed and in docs/validation.md)."""
    tr, _ = run_case("taylor_green", tmp_path, ["sph.transport_velocity=false"])
    with tr:
        t, err, amp, l2 = tgv_measures(tr)
    print(summary("plain WCSPH", t, err, amp, l2, 1.0))
    assert l2.max() > 0.0092


@pytest.mark.validate
def test_reverse_poiseuille_flow(tmp_path):
    """The LagrangeBench case (1 x 2 periodic, F = +-1, nu = 0.1, dx = 0.025, 3,200
    particles, Wendland C2 at h = 1.3 dx with the lattice laminar correction, transport
    velocity) to t = 10 s: the row-mean x velocity against the steady piecewise parabola,
    rpf_error = max over rows |u_row - u_exact| / max u_exact. Measured 2026-12-18:
    0.071-0.098 % over the frames from t = 7 s (the slowest start-up mode is down to 1e-3
    there), 0.081 % at t = 10 s; without the correction 4.9 % (Wendland's laminar lattice
    factor 0.953 predicts the flow 4.96 % fast); the cubic spline at 1.3 dx (the scene
    before) 0.38-1.03 %. Bound 0.3 %."""
    tr, output = run_case("reverse_poiseuille", tmp_path)
    with tr:
        t, err = tr.observable("rpf_error")
    steady = t >= 7.0 - 1e-9
    print(f"reverse Poiseuille: rpf_error at t = {t[-1]:g}: {err[-1]:.4f}; over t >= 7: "
          f"{err[steady].min():.4f}-{err[steady].max():.4f}; at t = 5: "
          f"{err[np.argmin(np.abs(t - 5))]:.4f}")
    assert "rpf_error" in output
    assert t[-1] == pytest.approx(10.0)
    assert err[steady].max() <= 0.003, err[steady].max()


@pytest.mark.validate
def test_lagrangebench_rpf_layout_from_a_short_run(tmp_path):
    """scenarios/datasets/lagrangebench/rpf.toml run for 3,000 steps (31 frames, 50
    relaxation steps) through sweep and export as its comment says (--skip-frames 10 for the
    998 of the full run; --allow-sparse-frames: the published frame spacing lets the fluid
    move about one connectivity radius per frame): one trajectory cut in time 2:1:1 as LagrangeBench's gen_dataset.py
    (21 frames: valid and test ceil(21 / 4) = 6, train 9), 3,200 fluid particles (type 0) in
    every split, dt 0.0005 and write_every 100, periodic in x and y with the box [0, 1] x
    [0, 2] as bounds, the connectivity radius 1.45 dx = 0.0362 (LagrangeBench's 0.036), and
    a force.py with the two body-force regions."""
    import json

    import h5py
    from click.testing import CliRunner

    from sphcli.cli import main

    src = ROOT / "scenarios" / "datasets" / "lagrangebench" / "rpf.toml"
    r = CliRunner().invoke(main, ["sweep", str(src), "-o", str(tmp_path / "rpf"), "--threads",
                                  "1", "--set", "simulation.steps=3000", "--set",
                                  "sph.relax_steps=50"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["export", str(tmp_path / "rpf"), "--format", "lagrangebench",
                                  "--case", "RPF", "--skip-frames", "10", "--allow-sparse-frames", "--name",
                                  "2D_RPF_3200_20kevery100", "-o", str(tmp_path / "lb")])
    assert r.exit_code == 0, r.output
    ds = tmp_path / "lb" / "2D_RPF_3200_20kevery100"
    meta = json.loads((ds / "metadata.json").read_text())
    assert meta["case"] == "RPF"
    assert meta["write_every"] == 100 and meta["dt"] == pytest.approx(5e-4, rel=1e-9)
    assert meta["num_particles_max"] == 3200
    assert meta["periodic_boundary_conditions"] == [True, True]
    assert np.allclose(meta["bounds"], [[0.0, 1.0], [0.0, 2.0]], atol=1e-9)
    assert meta["default_connectivity_radius"] == pytest.approx(0.0362)  # 1.45 dx, 3 digits
    assert meta["g_ext_magnitude"] == 1.0  # the body force's, as LagrangeBench's 2D_RPF
    assert meta["sequence_length_train"] == 8 and meta["sequence_length_test"] == 5
    force = (ds / "force.py").read_text()
    assert "force_fn" in force and "REGIONS" in force
    for split, frames in (("train", 9), ("valid", 6), ("test", 6)):
        with h5py.File(ds / f"{split}.h5") as f:
            assert list(f) == ["00000"]
            pos, types = f["00000/position"], f["00000/particle_type"][:]
            assert pos.shape == (frames, 3200, 2)
            assert np.bincount(types).tolist() == [3200]
            assert pos[:].min() >= 0.0 and pos[:, :, 0].max() < 1.0 and pos[:, :, 1].max() < 2.0
