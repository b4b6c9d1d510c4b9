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


@pytest.mark.validate
def test_taylor_green_vortex(tmp_path):
    """Re = 100, 50 x 50, h = 2 dx, relaxed noisy start, transport velocity, to t = 5.
    Measured 2026-12-17: to t = 1 the mode amplitude within 1.56 % of U exp(-8 pi^2 t / Re),
    the field's rms error 2.8 %, the largest particle speed 4.1 % (noise biases it up); to
    t = 5 the amplitude 9.4 % high (the vortex decays about 2 % too slowly), the max speed
    38 % (the vortex is down to 2 % of U, the particle noise is not)."""
    tr, output = run_case("taylor_green", tmp_path, ["simulation.t_end=5.0"])
    with tr:
        t, err, amp, l2 = tgv_measures(tr)
    print(summary("transport velocity", t, err, amp, l2, 1.0))
    print(summary("transport velocity", t, err, amp, l2, 5.0))
    assert "tgv_error" in output
    keep = t <= 1.0 + 1e-9
    assert np.abs(amp[keep]).max() <= 0.02
    assert l2[keep].max() <= 0.05
    assert np.abs(err[keep]).max() <= 0.05
    assert np.abs(amp).max() <= 0.12


@pytest.mark.validate
def test_taylor_green_without_transport_velocity(tmp_path):
    """Plain WCSPH, the same relaxed start, to t = 1: what the transport velocity buys.
    The assertion is only that it is worse on the rms field error (measured values are
    printed and in docs/models/wcsph.md)."""
    tr, _ = run_case("taylor_green", tmp_path, ["sph.transport_velocity=false"])
    with tr:
        t, err, amp, l2 = tgv_measures(tr)
    print(summary("plain WCSPH", t, err, amp, l2, 1.0))
    assert l2.max() > 0.028


@pytest.mark.validate
def test_reverse_poiseuille_flow(tmp_path):
    """The LagrangeBench case (1 x 2 periodic, F = +-1, nu = 0.1, dx = 0.025, 3,200
    particles) to t = 10 s: the row-mean x velocity against the steady piecewise parabola,
    rpf_error = max over rows |u_row - u_exact| / max u_exact."""
    tr, output = run_case("reverse_poiseuille", tmp_path)
    with tr:
        t, err = tr.observable("rpf_error")
    print(f"reverse Poiseuille: rpf_error at t = {t[-1]:g}: {err[-1]:.4f}; "
          f"at t = 5: {err[np.argmin(np.abs(t - 5))]:.4f}")
    assert "rpf_error" in output
    assert err[-1] <= 0.05
