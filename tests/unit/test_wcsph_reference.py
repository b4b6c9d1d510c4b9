"""The hydrostatic measures of sphcli/models/wcsph/reference.py on constructed pressure
fields: a checkerboard between particle rows (which layer means one kernel support thick
average away), a checkerboard along the rows (which row means average away and the
per-particle measure sees), and the exact profile."""

import math
import tomllib

import numpy as np
import pytest

from sphcli.models import validate_document
from sphcli.models.wcsph.reference import hydrostatic_error, hydrostatic_error_max

DX = 0.02
TANK = f"""
[simulation]
model = "wcsph"
spacing = {DX}
t_end = 1.0
[domain]
size = [1.0, 1.3]
[[fluid]]
region = [0.0, 0.0, 1.0, 1.0]
[reference]
case = "hydrostatic"
"""
RHO0, G, H = 1000.0, 9.81, 1.0
SCALE = RHO0 * G * H
MARGIN = 2.6 * DX  # one kernel support at h = 1.3 dx


@pytest.fixture(scope="module")
def tank():
    sc = validate_document(tomllib.loads(TANK), "test").scenario
    n = round(1.0 / DX)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    x = np.stack([(i.ravel() + 0.5) * DX, (j.ravel() + 0.5) * DX], axis=1)
    exact = RHO0 * G * (H - x[:, 1])
    return sc, x, exact, i.ravel(), j.ravel()


def layer_mean_error(x, press, margin):
    """The measure replaced on 2026-12-17: layers one support thick (a naive copy)."""
    inner = ((x[:, 0] > margin) & (x[:, 0] < 1.0 - margin) & (x[:, 1] > margin)
             & (x[:, 1] < H - margin))
    y = x[inner, 1]
    err = press[inner] - RHO0 * G * (H - y)
    layer = np.floor((y - margin) / margin).astype(int)
    means = [err[layer == k].mean() for k in np.unique(layer)]
    return max(abs(m) for m in means) / SCALE


def test_exact_profile_gives_zero(tank):
    sc, x, exact, _, _ = tank
    assert hydrostatic_error(sc, x, exact, MARGIN, G) == pytest.approx(0.0, abs=1e-12)
    assert hydrostatic_error_max(sc, x, exact, MARGIN, G) == pytest.approx(0.0, abs=1e-12)


def test_row_checkerboard_is_seen_by_rows_and_hidden_by_layers(tank):
    """+e on even rows, -e on odd rows: every row is off by e, a layer of an even number
    of rows by 0 (2.6 dx layers hold two or three rows: about e/3 at most)."""
    sc, x, exact, _, row = tank
    e = 0.05 * SCALE
    press = exact + np.where(row % 2 == 0, e, -e)
    assert hydrostatic_error(sc, x, press, MARGIN, G) == pytest.approx(0.05, rel=1e-9)
    assert hydrostatic_error_max(sc, x, press, MARGIN, G) == pytest.approx(0.05, rel=1e-9)
    assert layer_mean_error(x, press, MARGIN) < 0.02


def test_column_checkerboard_is_seen_by_single_particles_only(tank):
    """+e and -e alternating along each row (an x-checkerboard): row means are exact, the
    per-particle maximum is e."""
    sc, x, exact, col, _ = tank
    e = 0.03 * SCALE
    inner = (x[:, 0] > MARGIN) & (x[:, 0] < 1.0 - MARGIN)
    assert np.count_nonzero(inner & (col % 2 == 0)) == np.count_nonzero(inner & (col % 2 == 1))
    press = exact + np.where(col % 2 == 0, e, -e)
    assert hydrostatic_error(sc, x, press, MARGIN, G) == pytest.approx(0.0, abs=1e-12)
    assert hydrostatic_error_max(sc, x, press, MARGIN, G) == pytest.approx(0.03, rel=1e-9)


def test_one_bad_row_and_the_ramped_gravity(tank):
    """A single row 2 % off is reported as 2 %; the exact profile under a ramped gravity
    g(t) = g/2 is measured against rho0 g(t) (H - y) and divided by rho0 |g| H."""
    sc, x, exact, _, row = tank
    press = exact + np.where(row == 20, 0.02 * SCALE, 0.0)
    assert hydrostatic_error(sc, x, press, MARGIN, G) == pytest.approx(0.02, rel=1e-9)
    half = 0.5 * exact
    assert hydrostatic_error(sc, x, half, MARGIN, 0.5 * G) == pytest.approx(0.0, abs=1e-12)
    assert hydrostatic_error(sc, x, half, MARGIN, G) == pytest.approx(
        0.5 * (H - 3 * DX - 0.5 * DX) / H, rel=1e-9)  # the lowest interior row


def test_no_interior_gives_nan(tank):
    sc, x, exact, _, _ = tank
    assert math.isnan(hydrostatic_error(sc, x, exact, 0.6, G))
    assert math.isnan(hydrostatic_error_max(sc, x, exact, 0.6, G))
