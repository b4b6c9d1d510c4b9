"""The convergence order of `sphcli tradeoff` (sphcli/studies/tradeoff.py) on constructed
exact ladders Q_h(t) = Q(t) + C h^p g(t): Richardson from three consecutive rungs recovers p;
the old method (the log-log slope of each rung's distance to the finest) does not."""

import math

import numpy as np
import pytest

from sphcli.studies.tradeoff import distance, fit_order, orders, richardson_order

T = np.linspace(0.0, 1.0, 41)
DOMAIN = (4.0, 3.0)


def ladder(p, hs):
    """Signatures of an exact order-p ladder (a surge_front-like time series)."""
    return {f"r{k}": (T, (1.0 + 2.0 * T + 0.3 * h ** p * (1.0 + T ** 2))[:, None])
            for k, h in enumerate(hs)}


def rows_of(hs):
    return [{"run_id": f"r{k}", "params": {"simulation.spacing": h}, "status": "completed",
             "reference": False, "error": math.nan} for k, h in enumerate(hs)]


@pytest.mark.parametrize("p", [0.6, 2.0])
def test_richardson_recovers_an_exact_order_the_finest_rung_method_does_not(p):
    hs = [0.04, 0.02, 0.01]
    sigs = ladder(p, hs)
    (o,) = orders(rows_of(hs), ["simulation.spacing"], sigs, "surge_front", DOMAIN)
    (tr,) = o["richardson"]
    assert tr["values"] == hs
    assert tr["order"] == pytest.approx(p, abs=1e-9)
    # the old measure: each coarser rung against the finest, log-log slope
    e_old = [distance(sigs[f"r{k}"], sigs["r2"], "surge_front", DOMAIN) for k in (0, 1)]
    old = fit_order(hs[:2], e_old)
    expected_old = {0.6: 1.33, 2.0: 2.32}[p]  # log2((h1^p - h3^p) / (h2^p - h3^p))
    assert old == pytest.approx(expected_old, abs=0.01)
    assert abs(old - p) > 0.3


def test_every_consecutive_triple_of_a_longer_ladder_and_unequal_ratios():
    hs = [0.08, 0.04, 0.02, 0.01]
    sigs = ladder(0.6, hs)
    (o,) = orders(rows_of(hs), ["simulation.spacing"], sigs, "surge_front", DOMAIN)
    assert [tr["values"] for tr in o["richardson"]] == [hs[:3], hs[1:]]
    for tr in o["richardson"]:
        assert tr["order"] == pytest.approx(0.6, abs=1e-9)
    # ratios 2 then 3: the bisection root
    h1, h2, h3 = 0.06, 0.03, 0.01
    e12, e23 = h1 ** 1.5 - h2 ** 1.5, h2 ** 1.5 - h3 ** 1.5
    assert richardson_order(h1, h2, h3, e12, e23) == pytest.approx(1.5, abs=1e-9)


def test_rungs_are_ordered_by_step_not_by_input_order():
    hs = [0.01, 0.04, 0.02]
    (o,) = orders(rows_of(hs), ["simulation.spacing"], ladder(2.0, hs), "surge_front", DOMAIN)
    assert o["richardson"][0]["values"] == [0.04, 0.02, 0.01]
    assert o["richardson"][0]["order"] == pytest.approx(2.0, abs=1e-9)


def test_growing_differences_give_a_negative_order_and_degenerate_ones_nan():
    assert richardson_order(0.04, 0.02, 0.01, 1.0, 2.0) == pytest.approx(-1.0)
    assert math.isnan(richardson_order(0.04, 0.02, 0.01, 1.0, 0.0))
    assert math.isnan(richardson_order(0.02, 0.04, 0.01, 1.0, 0.5))
    hs = [0.04, 0.02]
    (o,) = orders(rows_of(hs), ["simulation.spacing"], ladder(1.0, hs), "surge_front", DOMAIN)
    assert o["richardson"] == [] and o["points"] == 2
