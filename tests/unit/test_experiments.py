"""The comparison with the dam-break experiments (sphcli/studies/experiments.py) on
constructed fronts with a known deviation."""

import numpy as np
import pytest

from sphcli.studies.experiments import (
    BOTH_COLUMNS,
    FRONT_SERIES,
    MARTIN_MOYCE_1952,
    RELEASE_SHIFT,
    fit_release_shift,
    front_deviation,
    honest_comparison,
)

A, G = 2.0, 9.81


def run_following(series, scale=1.0, shift=0.0):
    """A run whose Z(T) is the series' points (linearly joined) x scale, delayed by shift:
    Z_run(T) = scale Z_exp(T + shift)."""
    pts = FRONT_SERIES[series]
    # frames at the experiment's times (shifted) too: linear interpolation is then exact
    big_t = np.union1d(np.linspace(0.0, 3.5, 701), pts[:, 0] - shift)
    z = scale * np.interp(big_t + shift, pts[:, 0], pts[:, 1])
    return big_t / np.sqrt(2 * G / A), z * A


def test_a_run_on_the_experiment_deviates_by_zero_and_one_ahead_by_its_excess():
    name = "Martin & Moyce 1952, a = 1.125 in"
    t, front = run_following(name)
    r = front_deviation(t, front, A, G)[name]
    np.testing.assert_array_equal(r["T"], [1.212, 1.602, 2.283, 2.950])  # T in [1, 3]
    assert r["mean"] == pytest.approx(0.0, abs=1e-12)
    t, front = run_following(name, scale=1.05)
    r = front_deviation(t, front, A, G)[name]
    np.testing.assert_allclose(r["d"], 0.05, atol=1e-12)
    assert r["mean"] == pytest.approx(0.05) and r["max"] == pytest.approx(0.05)


def test_both_columns_pools_the_two_martin_moyce_series():
    t, front = run_following("Martin & Moyce 1952, a = 2.25 in", scale=1.1)
    dev = front_deviation(t, front, A, G)
    n = sum(len(dev[k]["d"]) for k in MARTIN_MOYCE_1952)
    assert len(dev[BOTH_COLUMNS]["d"]) == n == 7
    pooled = np.concatenate([dev[k]["d"] for k in MARTIN_MOYCE_1952])
    assert dev[BOTH_COLUMNS]["mean"] == pytest.approx(np.mean(np.abs(pooled)))


def test_a_delayed_run_is_recovered_by_the_shift_and_only_by_it():
    """A run 0.2 T ahead of Koshizuka & Oka: deviation without a shift, none once read at
    T - 0.2, and the fit finds 0.2 (on a run made for it, not the documented T0)."""
    name = "Koshizuka & Oka 1996"
    t, front = run_following(name, shift=0.2)
    comp = honest_comparison(t, front, A, G, shift=0.2)
    assert comp["no shift"][name]["mean"] > 0.05
    assert comp["shift T0 = 0.200"][name]["mean"] == pytest.approx(0.0, abs=1e-9)
    assert list(honest_comparison(t, front, A, G)) == ["no shift",
                                                       f"shift T0 = {RELEASE_SHIFT:.3f}"]


def test_fit_release_shift_finds_a_known_delay():
    pts = FRONT_SERIES["Koshizuka & Oka 1996"]
    big_t = np.linspace(0.0, 3.5, 701)
    # a smooth front ahead of every series by the same delay cannot exist; use the KO curve
    # and check the fit's own minimum instead: no other grid value does better
    z = np.interp(big_t + 0.15, pts[:, 0], pts[:, 1])
    t, front = big_t / np.sqrt(2 * G / A), z * A
    best = fit_release_shift(t, front, A, G)

    def cost(s):
        dev = front_deviation(t, front, A, G, s)
        return np.nanmean([dev[k]["mean"] for k in FRONT_SERIES])

    assert all(cost(best) <= cost(s) + 1e-15 for s in np.arange(0.0, 0.5, 0.01))
    assert 0.0 < best < 0.5
