"""Full-size tank at rest for every kernel (`make validate`): issue 16 point 2 asks the
WCSPH defaults to hold scenarios/validation/tank_at_rest.toml (dx 0.02, 10 s) with every
kernel, each at its default h (params.H_FACTOR). Wendland (h = 2 dx) holds it
(test_validate_wcsph.test_tank_at_rest_holds_still_with_the_defaults); the others do not
yet, so they are strict xfails carrying the measured figures (docs/validation.md, "Particle
shifting and the tank at rest" and "The start lattice and the tank at rest"): a physics
change that makes one pass turns its xfail into a failure, to be promoted. Neither particle
shifting (sph.shifting = "fickian") nor another start (sph.lattice = "hexagonal", a relaxed
noisy start) made any of them hold still; the cubic with shifting and the hexagonal starts
are kept as strict xfails beside them. Since then ("Wall rows, artificial pressure and the
tank at rest"): the source of the cubic's start-up circulation is the side walls' rows
(sph.wall_rows = "hydrostatic" removes it), its lattice is then unstable on its own, and
Monaghan's artificial pressure (sph.artificial_pressure) holds it still at the price of the
pressure profile; the best of those is a strict xfail too."""

import pytest

from tests.validation.test_validate_wcsph import check_tank_at_rest

KERNELS = [
    pytest.param("cubic", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18 at h = 1.3 dx: KE 1.95x, drift 1.48 dx (target < 0.2), row "
        "0.52 %: a slow circulation of mirror-symmetric cells (dx 0.04: 2.83x, 0.855 dx; "
        "from the hexagonal lattice 4.19x, 0.698 dx; relaxed start 1.95x, 2.96 dx), set off "
        "by the side walls' rows (wall_rows = hydrostatic: dx 0.02 2.75x, 1.33 dx, 0.34 %: "
        "the lattice is then unstable on its own); no density, diffusion, clamp or "
        "viscosity term is its source (dx 0.04, branch tank2)"))),
    pytest.param("gaussian", marks=pytest.mark.xfail(strict=True, reason=(
        "measured at dx 0.04 only (the Gaussian costs about 6x Wendland; a 10 s run at dx "
        "0.02 did not fit): h = 1.3 dx, KE 1.82x, drift 0.87 dx, row 0.42 %; with "
        "shifting 2.54x, 0.77 dx, 0.37 %; from the hexagonal lattice 1.06x, 1.24 dx, 0.28 %; "
        "wall_rows = hydrostatic with artificial_pressure 0.005: 40.5x, 0.565 dx, 0.36 %"))),
    pytest.param("poly6_spiky", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18 at its default h = 1.3 dx: KE 3.75x, drift 3.35 dx, row 5.2 % "
        "(its lattice gradient moment -0.947 makes the profile about 5 % too steep); at "
        "2.4 dx: 1.30x, 0.90 dx, 0.80 %; dx 0.04 from the square / hexagonal lattice: "
        "1.03x / 2.97x, 0.172 / 0.417 dx, 4.22 / 4.29 %"))),
    pytest.param("quintic", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18 at its default h = dx: KE 1.18x, drift 1.50 dx, row 0.28 % "
        "(dx 0.04: 8.6x, 0.93 dx, 0.37 %): the square lattice reorganises; dx 0.04 with "
        "wall_rows = hydrostatic 20.9x, 1.10 dx; with delta_form = fourtakas 30.1x, 1.21 dx; "
        "rows and artificial_pressure 0.01 1.93x, 0.72 dx, 0.48 %"))),
]


@pytest.mark.validate
@pytest.mark.parametrize("kernel", KERNELS)
def test_tank_at_rest_with_each_kernel_at_its_default_h(tmp_path, kernel):
    """tank_at_rest.toml with --set sph.kernel=KERNEL (its default h), the targets of
    check_tank_at_rest: kinetic energy at most 2x its running minimum from 2 s, drift below
    0.2 dx from 2 s to 10 s, per-row error of the last frame at most 1 %, 0 leaks."""
    check_tank_at_rest(tmp_path, (f'sph.kernel="{kernel}"',))


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-18: cubic at h = 1.3 dx with sph.shifting = \"fickian\": KE 1.89x, "
    "drift 1.90 dx (1.48 without shifting), row 0.45 %"))
def test_tank_at_rest_cubic_with_shifting(tmp_path):
    check_tank_at_rest(tmp_path, ('sph.kernel="cubic"', 'sph.shifting="fickian"'))


@pytest.mark.validate
@pytest.mark.parametrize("kernel", [
    pytest.param("wendland", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18, h = 2 dx, sph.lattice = \"hexagonal\": KE 1.38x, drift "
        "1.58 dx (1.83x, 0.144 dx from the square lattice), row 0.39 %"))),
    pytest.param("cubic", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18, h = 1.3 dx, sph.lattice = \"hexagonal\": KE 1.31x, drift "
        "1.56 dx (1.95x, 1.48 dx from the square lattice), row 0.66 %"))),
])
def test_tank_at_rest_from_the_hexagonal_lattice(tmp_path, kernel):
    """The same targets from the triangular start lattice (walls unchanged): it holds
    neither Wendland nor the cubic (docs/validation.md, "The start lattice and the tank at
    rest")."""
    check_tank_at_rest(tmp_path, (f'sph.kernel="{kernel}"', 'sph.lattice="hexagonal"'))


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-18 (branch tank2): cubic at 1.3 dx with level wall rows and "
    "Monaghan's artificial pressure 0.01: KE 2.35x (target 2), drift 0.064 dx (held: 0 "
    "particles moved 0.2 dx), row 1.44 % (target 1 %: the still square lattice's gradient "
    "moment -1.011 plus the term's steepening); at AP 0.005 26.7x, 0.127 dx, 1.18 %"))
def test_tank_at_rest_cubic_with_level_wall_rows_and_artificial_pressure(tmp_path):
    check_tank_at_rest(tmp_path, ('sph.kernel="cubic"', 'sph.wall_rows="hydrostatic"',
                                  "sph.artificial_pressure=0.01"))
