"""Terms added for the tank at rest (issue 16 point 2; docs/validation.md, "Wall rows,
artificial pressure and the tank at rest"): sph.wall_rows = "hydrostatic" (the side walls'
rows level with the fluid rows, so that the wall lattice exerts no tangential force on the
fluid next to it), sph.delta_form = "fourtakas" (the density diffusion less its hydrostatic
part) and sph.artificial_pressure (Monaghan 2000). The last two compile new kernel
specialisations, so their checks are in `make validate`."""

from pathlib import Path

import numpy as np
import pytest

from sphcli.models import load_scenario
from sphcli.models.wcsph.model import WCSPHModel

ROOT = Path(__file__).resolve().parents[2]
TANK_AT_REST = ROOT / "scenarios" / "validation" / "tank_at_rest.toml"


def start(rows: str, dx: float = 0.04, sets=()
          ) -> tuple[WCSPHModel, np.ndarray, np.ndarray, np.ndarray]:
    """The tank at rest built in hydrostatic equilibrium (no gravity ramp: the compressed
    lattice and hydrostatic densities at t = 0, v = 0); (model, fluid x, fluid a, wall x)
    in the box's coordinates, fluid in id order."""
    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", dx), ("sph.gravity_ramp", 0.0),
                                      ("sph.wall_rows", rows), *sets]).scenario
    m = WCSPHModel(sc)
    order = np.argsort(m.ids)
    return m, m.x[order] - m.offset, m.a[order], m.xw - m.offset


def side_wall_excess(m: WCSPHModel, x: np.ndarray, a: np.ndarray) -> float:
    """|mean vertical acceleration of the fluid within dx of a side wall - the interior's|,
    both at mid-depth (0.3 < y < 0.7), of the tank at rest in the box's coordinates."""
    side = (x[:, 0] < m.dx) | (x[:, 0] > 1.0 - m.dx)
    mid = (x[:, 1] > 0.3) & (x[:, 1] < 0.7)
    return float(abs(a[side & mid, 1].mean() - a[~side & mid, 1].mean()))


def test_hydrostatic_wall_rows_are_level_with_the_fluid_rows():
    """Every fluid particle of the first and last column has a wall particle at its exact
    height on its side (dx 0.04: the box is 1.3 m high, 32.5 dx, so the lattice walls are
    spaced 1.3 / 32 = 1.016 dx and drift 0.2 dx away from the fluid rows by mid-depth)."""
    for rows, level in (("hydrostatic", True), ("lattice", False)):
        m, x, _, xw = start(rows)
        dx = m.dx
        for col, wall in ((x[:, 0] < dx, xw[:, 0] < 0.0), (x[:, 0] > 1.0 - dx, xw[:, 0] > 1.0)):
            gap = np.abs(x[col, 1][:, None] - xw[wall, 1][None, :]).min(axis=1)
            if level:
                assert gap.max() < 1e-12, gap.max()
            else:
                assert gap.max() > 0.1 * dx, gap.max()


def test_hydrostatic_wall_rows_remove_the_side_walls_vertical_force():
    """At t = 0 of the equilibrium start the fluid column next to a side wall (mid-depth,
    0.3 < y < 0.7) has the interior's mean vertical acceleration with level wall rows;
    with the lattice walls it differs by 0.065 m/s^2 (Wendland at 2 dx, measured
    2026-12-18; the cubic at 1.3 dx: 1.16 m/s^2)."""
    diffs = {rows: side_wall_excess(*start(rows)[:3]) for rows in ("lattice", "hydrostatic")}
    assert diffs["lattice"] > 0.03, diffs
    assert diffs["hydrostatic"] < 1e-3, diffs


@pytest.mark.validate
def test_fourtakas_diffusion_is_nearly_zero_for_the_hydrostatic_start():
    """At rest (v = 0) drho/dt is the density diffusion alone. For the equilibrium start
    Molteni's form diffuses the hydrostatic profile (max |drho/dt| 30.1 kg/m^3/s, dx 0.04,
    Wendland); Fourtakas's, which subtracts the pair's hydrostatic density difference
    rho0 ((1 + rho0 g.x_ji / B)^(1/gamma) - 1), leaves 2.4 % of that (0.72, from taking the
    difference about rho0 rather than rho_i), Antuono's 0.06 % (0.017; measured
    2026-12-18)."""
    worst = {}
    for form in ("molteni", "fourtakas", "antuono"):
        m, _, _, _ = start("lattice", sets=[("sph.delta_form", form)])
        assert np.all(m.v == 0.0)
        worst[form] = np.abs(m.drho).max()
    assert worst["fourtakas"] < 0.05 * worst["molteni"], worst
    assert worst["antuono"] < worst["fourtakas"], worst


@pytest.mark.validate
def test_artificial_pressure_matches_a_brute_force_sum():
    """sph.artificial_pressure = eps adds eps (|p_i|/rho_i^2 + |p_j|/rho_j^2) (W_ij /
    W(dx))^4 to the pair's pressure term (Monaghan 2000): the model's acceleration of three
    particles (next to a side wall, the interior, near the surface) against an O(N) sum over
    every fluid and wall particle, cubic spline at 1.3 dx, with and without the term. The
    cubic's default lattice normalisation of the pressure term is off here (it has its own
    brute-force test: test_pressure_correction.py); with it on, this sum is off by the
    moment's 1.1 % (found by the 2026-12-18 make validate run, after that default came)."""
    from sphcli.models.wcsph import kernels as K
    from sphcli.numerics.sph_kernels import W, dW
    for eps in (0.0, 0.2):
        m, x, a, xw = start("hydrostatic", sets=[("sph.kernel", "cubic"),
                                                 ("sph.artificial_pressure", eps),
                                                 ("sph.pressure_correction", "none")])
        order = np.argsort(m.ids)
        rho, p = m.rho[order], m.press[order]
        nw = m.n_walls
        porw = m.wlanes[K.W_POR2, :nw]
        w_dx = W(m.kid, np.array([m.dx]), m.h)[0]
        for target in ([0.02, 0.5], [0.5, 0.5], [0.5, 0.95]):
            i = int(np.argmin(np.hypot(*(x - target).T)))
            total = np.array([0.0, -9.81])
            for xj, porj in ((x, p / rho**2), (xw, porw)):
                d = x[i] - xj
                r = np.hypot(*d.T)
                f = np.where(r > 0, dW(m.kid, r, m.h) / np.where(r > 0, r, 1.0), 0.0)
                por_i = p[i] / rho[i] ** 2
                term = por_i + porj + eps * (abs(por_i) + np.abs(porj)) * (
                    W(m.kid, r, m.h) / w_dx) ** 4
                total -= m.mass * ((term * f)[:, None] * d).sum(0)
            assert np.allclose(a[i], total, rtol=1e-9, atol=1e-9), (eps, target, a[i], total)


def test_hexagonal_walls_remove_the_side_walls_vertical_force():
    """The hexagonal lattice with its walls on the same lattice and level rows (Wendland,
    whose kernel the tests above compile; poly6/spiky's defaults, measured the same way:
    3.5e-7 against 0.60 m/s^2): at t = 0 of the equilibrium start the fluid next to a side
    wall (mid-depth) has the interior's mean vertical acceleration to 1e-5 m/s^2 (measured
    4.9e-7). With the walls' rows left where the uncompressed lattice puts them
    (sph.wall_rows = "lattice") it differs by 0.029 m/s^2 (measured), so the check can
    fail."""
    diffs = {rows: side_wall_excess(*start(rows, sets=[("sph.lattice", "hexagonal")])[:3])
             for rows in ("lattice", "hydrostatic")}
    assert diffs["lattice"] > 0.01, diffs
    assert diffs["hydrostatic"] < 1e-5, diffs


@pytest.mark.validate
def test_reduced_poly6_spiky_tank_holds_still_on_the_hexagonal_lattice():
    """tank_at_rest.toml with sph.kernel = "poly6_spiky" (its defaults: h = 1.5 dx, the
    hexagonal lattice and walls, level rows, AP 0.01, the lattice pressure correction, alpha
    0.5) at dx = 0.05 (400 particles) for 3 s holds the reduced tank's bounds (measured
    2026-12-18: 1.00x, drift 0.015 dx, 0.34 % per row); from the square lattice with the
    same terms the kinetic energy bounces to 7.7x its running minimum (measured), so the
    bounds can fail. In make validate beside the full size (dx 0.02, 10 s): its own kernel
    specialisation costs make test a compile of about 50 s."""
    from tests.physics.test_wcsph import assert_tank_holds_still, run_model
    def run(sets):
        sc = load_scenario(TANK_AT_REST, [("simulation.spacing", 0.05), ("simulation.t_end", 3.0),
                                          ("sph.kernel", "poly6_spiky"), *sets]).scenario
        result, frames = run_model(WCSPHModel(sc))
        assert result.status == "completed"
        return frames
    frames = run([])
    assert_tank_holds_still(frames, 0.05)
    square = run([("sph.lattice", "square")])
    t = np.array([f.time for f in square])
    ke = np.array([f.observables["kinetic_energy"] for f in square])[t >= 2.0 - 1e-9]
    assert np.max(ke / np.minimum.accumulate(ke)) > 4.0
