"""Full-size tank at rest for every kernel (`make validate`): issue 16 point 2 asks the
WCSPH defaults to hold scenarios/validation/tank_at_rest.toml (dx 0.02, 10 s) with every
kernel, each at its default h (params.H_FACTOR). Wendland (h = 2 dx) holds it
(test_validate_wcsph.test_tank_at_rest_holds_still_with_the_defaults); the others did not at
first, and were strict xfails carrying the measured figures (docs/validation.md, "Particle
shifting and the tank at rest" and "The start lattice and the tank at rest"): a physics
change that makes one pass turns its xfail into a failure, to be promoted. Neither particle
shifting (sph.shifting = "fickian") nor another start (sph.lattice = "hexagonal", a relaxed
noisy start) made any of them hold still; the cubic with shifting and the hexagonal starts
are kept as strict xfails beside them. Since then ("Wall rows, artificial pressure and the
tank at rest"): the source of the cubic's start-up circulation is the side walls' rows
(sph.wall_rows = "hydrostatic" removes it), its lattice is then unstable on its own, and
Monaghan's artificial pressure (sph.artificial_pressure) holds it still at the price of the
pressure profile; the best of those is a strict xfail too. Since 2026-12-18 ("The pressure
term normalised by its lattice moment"): with the pressure term divided by its lattice
gradient moment (sph.pressure_correction) the profile is kept, and the cubic (1.3 dx) and
the quintic (now 1.3 dx) hold the tank at their defaults, which carry those terms
(params.KERNEL_TERMS). Since the third session of 2026-12-18 ("The Gaussian and poly6/spiky
on the hexagonal lattice"): the Gaussian (1.3 dx) and poly6/spiky (1.5 dx) hold it with the
fluid and the box walls on one triangular lattice (sph.lattice = "hexagonal"), the same terms
and alpha 0.5, so every kernel's test passes at its defaults. The xfails of the earlier
attempts name every key they used, so they keep measuring what their reasons say."""


import pytest

from tests.validation.test_validate_wcsph import check_tank_at_rest

# the earlier attempts' terms (the table's defaults before KERNEL_TERMS)
PLAIN = ("sph.alpha=0.1", "sph.artificial_pressure=0.0", 'sph.pressure_correction="none"',
         'sph.wall_rows="lattice"')

KERNELS = [
    # 2026-12-18 at its defaults (1.3 dx, level rows, artificial pressure 0.01, the lattice
    # pressure correction, alpha 0.2): 1.71x, drift 0.069 dx, 0.27 % per row and particle
    # (dx 0.04: 1.16x, 0.069 dx, 0.28 %; without alpha 0.2 2.54x; plain terms 1.95x, 1.48 dx)
    "cubic",
    # 2026-12-18 (third session) at its defaults (1.3 dx, the hexagonal lattice and walls,
    # level rows, AP 0.01, the lattice pressure correction, alpha 0.5): 1.01x, drift 0.133 dx,
    # 0.32 % per row (dx 0.04: 1.20x, 0.112 dx, 0.36 %; from the square lattice with the
    # cubic's terms 57.8x at dx 0.04, a smooth growing mode; alpha 0.2: 1.73x, 0.201 dx)
    "gaussian",
    # 2026-12-18 (third session) at its defaults (1.5 dx, the same terms): 1.47x, drift
    # 0.029 dx, 0.32 % (dx 0.04: 1.00x, 0.030 dx, 0.36 %; alpha 0.2 / 0.3: 5.2 / 3.7x, the
    # start-up slosh; on the square lattice it turned hexagonal, 1.09 dx; hexagonal fluid on
    # square walls crept 0.362 dx beside them)
    "poly6_spiky",
    # 2026-12-18 at its defaults (now 1.3 dx, with the cubic's terms): 1.16x, drift 0.173 dx,
    # 0.31 % per row (dx 0.04: 1.27x, 0.159 dx, 0.34 %); at h = dx with those terms 3.86x,
    # 0.83 dx (dx 0.04); at h = dx, plain terms: 1.18x, 1.50 dx, 0.28 %
    "quintic",
]


@pytest.mark.validate
@pytest.mark.parametrize("kernel", KERNELS)
def test_tank_at_rest_with_each_kernel_at_its_default_h(tmp_path, kernel, figures):
    """tank_at_rest.toml with --set sph.kernel=KERNEL (its default h), the targets of
    check_tank_at_rest: kinetic energy at most 2x its running minimum from 2 s, drift below
    0.2 dx from 2 s to 10 s, per-row error of the last frame at most 1 %, 0 leaks."""
    check_tank_at_rest(tmp_path, (f'sph.kernel="{kernel}"',), figures=figures)


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-18: cubic at h = 1.3 dx with sph.shifting = \"fickian\": KE 1.89x, "
    "drift 1.90 dx (1.48 without shifting), row 0.45 %"))
def test_tank_at_rest_cubic_with_shifting(tmp_path, figures):
    check_tank_at_rest(tmp_path, ('sph.kernel="cubic"', 'sph.shifting="fickian"') + PLAIN,
                       figures=figures)


@pytest.mark.validate
@pytest.mark.parametrize("kernel", [
    pytest.param("wendland", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18 (third session, the walls on the hexagonal lattice too), h = 2 "
        "dx, sph.lattice = \"hexagonal\", the table's terms: KE 3.23x, drift 1.41 dx, row "
        "0.36 % (1.83x, 0.144 dx from the square lattice; 1.38x, 1.58 dx with square walls)"))),
    pytest.param("cubic", marks=pytest.mark.xfail(strict=True, reason=(
        "measured 2026-12-18 (third session, the walls on the hexagonal lattice too), h = "
        "1.3 dx, sph.lattice = \"hexagonal\", the table's terms: KE 3.23x, drift 2.21 dx, "
        "row 0.81 % (1.95x, 1.48 dx from the square lattice; 1.31x, 1.56 dx with square "
        "walls)"))),
])
def test_tank_at_rest_from_the_hexagonal_lattice(tmp_path, kernel, figures):
    """The same targets from the triangular lattice (fluid and walls) with the table's terms
    (PLAIN): it holds neither Wendland nor the cubic (docs/validation.md, "The start lattice
    and the tank at rest"); the Gaussian's and poly6/spiky's defaults, which hold it, add the
    holding terms and alpha 0.5."""
    check_tank_at_rest(tmp_path, (f'sph.kernel="{kernel}"', 'sph.lattice="hexagonal"') + PLAIN,
                       figures=figures)


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-18 (branch tank2): cubic at 1.3 dx with level wall rows and "
    "Monaghan's artificial pressure 0.01: KE 2.35x (target 2), drift 0.064 dx (held: 0 "
    "particles moved 0.2 dx), row 1.44 % (target 1 %: the still square lattice's gradient "
    "moment -1.011 plus the term's steepening); at AP 0.005 26.7x, 0.127 dx, 1.18 %"))
def test_tank_at_rest_cubic_with_level_wall_rows_and_artificial_pressure(tmp_path, figures):
    check_tank_at_rest(tmp_path, ('sph.kernel="cubic"', "sph.alpha=0.1",
                                  'sph.pressure_correction="none"',
                                  'sph.wall_rows="hydrostatic"', "sph.artificial_pressure=0.01"),
                       figures=figures)
