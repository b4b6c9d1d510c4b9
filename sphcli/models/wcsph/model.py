"""Weakly compressible SPH ("wcsph") in SI units: set-up from a scenario, stepping, frames.

Equations in kernels.py, smoothing kernels in sphcli/numerics/sph_kernels.py
(docs/models/wcsph.md). One key sets the resolution: `simulation.spacing` = dx;
h = sph.h_factor dx; wall layers fill the kernel support;
the particle mass m = rho0 / sum_j W_ij on the initial lattice, so the initial lattice
is exactly at rest density in the interior (for every kernel and h).
"""

from __future__ import annotations

import math

import numpy as np

from sphcli.core import Divergence, Frame
from sphcli.models.base import ClockedModel
from sphcli.models.state import check_state
from sphcli.models.walls import OBSTACLE, SIDES, wall_layers, wall_particles_labelled
from sphcli.models.wcsph import kernels as K
from sphcli.models.wcsph import shifting as S
from sphcli.models.wcsph.reference import (
    cavity_errors,
    dam_break_column,
    front_excess,
    hydrostatic_error,
    hydrostatic_error_max,
    poiseuille_error,
    reverse_poiseuille_error,
    taylor_green_amplitude_error,
    taylor_green_error,
    taylor_green_l2,
)
from sphcli.numerics.fronts import leading_edge
from sphcli.numerics.grid import counting_sort, periodic_grid_shape, wrap_positions
from sphcli.numerics.lanes import padded_rows
from sphcli.numerics.sph_kernels import (
    KERNEL_IDS,
    SUPPORT_FACTOR,
    W,
    hexagonal_lattice_sum,
    laminar_lattice_factor,
    lattice_sum,
    normalisation,
    pressure_lattice_moment,
)
from sphcli.scenario.geometry import inside_obstacles, obstacle_depth
from sphcli.scenario.limits import frame_value_problem
from sphcli.scenario.schema import Scenario

# grid cell = support / CELLS_PER_SUPPORT. With lane-structured sums (lanes.py) wide cells
# win: longer row spans fill the 16-lane chunks (1e5 tank, Wendland, 1 thread: 3.32e6
# particle-steps/s at support / 3, 3.56e6 at / 2, 3.96e6 at / 1). The Gaussian sums one
# candidate at a time (exp has no vector form), so it keeps the narrow cells, fewest
# candidates.
CELLS_PER_SUPPORT = {"gaussian": 3}
DEFAULT_CELLS_PER_SUPPORT = 1


def cells_per_support(kernel: str) -> int:
    return CELLS_PER_SUPPORT.get(kernel, DEFAULT_CELLS_PER_SUPPORT)
# cell budget: a tank is mostly air. The dam break needs 6.7 cells of support/3 per particle;
# under grid.py's default budget of 4 its cells were 1.3x too wide (2.7 instead of 1.7
# candidates per neighbour) and a step 1.4x slower
CELLS_PER_PARTICLE = 16
MAX_CHUNKS = 64
LIMITERS = {K.LIMIT_CFL: "cfl", K.LIMIT_FORCE: "force", K.LIMIT_VISCOUS: "viscous",
            K.LIMIT_FIXED: "fixed", K.LIMIT_LAMINAR: "laminar"}
BASE_OBSERVABLES = ("kinetic_energy", "max_compression", "surge_front", "dt", "dt_limit",
                    "leaks", "wall_penetration")
# a moving tank's displacement d(t) (its walls are written once, where they start)
TANK_OBSERVABLES = ("tank_offset_x", "tank_offset_y")
UNITS = {"time": "s", "position": "m", "velocity": "m s-1", "density": "kg m-3",
         "pressure": "Pa"}


def observables_for(sc: Scenario) -> tuple[str, ...]:
    extra = ()
    if sc.reference is not None:
        extra = {"hydrostatic": ("hydrostatic_error", "hydrostatic_error_max"),
                 "dam_break": ("front_excess", "column_height"),
                 "cavity": ("ghia_u_error", "ghia_v_error"),
                 "taylor_green": ("tgv_error", "tgv_amplitude_error", "tgv_l2"),
                 "reverse_poiseuille": ("rpf_error",),
                 "poiseuille": ("poiseuille_error",)}[sc.reference.case]
    if tank_motion(sc) is not None:
        extra = extra + TANK_OBSERVABLES
    return BASE_OBSERVABLES + extra


def tank_motion(sc: Scenario) -> np.ndarray | None:
    """[A_x, A_y, omega] of a moving tank (sph.wall_motion), None when it stays in place."""
    m = sc.sph.wall_motion
    if m.frequency > 0 and any(a != 0 for a in m.amplitude):
        return np.array([m.amplitude[0], m.amplitude[1], 2.0 * math.pi * m.frequency])
    return None


def tank_pad(sc: Scenario) -> tuple[float, float]:
    """The internal grid's margin on each side along x and y: the wall layers plus one dx,
    plus the amplitude of a moving tank."""
    pad = (wall_layers(sc) + 1) * sc.simulation.spacing
    kin = tank_motion(sc)
    if kin is None:
        return pad, pad
    return pad + abs(kin[K.M_AX]), pad + abs(kin[K.M_AY])


def wall_velocities(sc: Scenario, side: np.ndarray) -> np.ndarray:
    """Each wall particle's prescribed velocity in place (sph.wall_velocity of its side;
    obstacles 0)."""
    table = np.zeros((len(SIDES) + 1, 2))
    for k, name in enumerate(SIDES):
        table[k] = getattr(sc.sph.wall_velocity, name)
    return table[side]


def wall_speed(sc: Scenario) -> float:
    """The fastest wall: a side's sph.wall_velocity plus a moving tank's A omega."""
    sides = max(math.hypot(*getattr(sc.sph.wall_velocity, k)) for k in SIDES)
    m = sc.sph.wall_motion
    return sides + math.hypot(*m.amplitude) * 2.0 * math.pi * m.frequency


def box_grid(sc: Scenario, support: float, n: int, cells_per_support_: int):
    """(offset, grid, periodic) of a scene: internal coordinates are shifted by `offset`
    so that the padded box (the wall layers behind each non-periodic side) starts at 0; a
    periodic axis is not padded and its grid spans the box length exactly. grid = (cell,
    ncx, ncy, reach) or None (periodic lengths with no common cell); periodic =
    [per_x, per_y, L_x, L_y] or None when no axis is periodic (compiled out)."""
    w, hgt = sc.domain.size
    pad_x, pad_y = tank_pad(sc)  # the wall layers (and a moving tank's amplitude)
    per = (bool(sc.domain.periodic[0]), bool(sc.domain.periodic[1]))
    offset = np.array([0.0 if per[0] else pad_x, 0.0 if per[1] else pad_y])
    lengths = (w if per[0] else w + 2 * pad_x, hgt if per[1] else hgt + 2 * pad_y)
    grid = periodic_grid_shape(lengths, per, support, n, cells_per_support_, CELLS_PER_PARTICLE)
    vec = np.array([float(per[0]), float(per[1]), w, hgt]) if any(per) else None
    return offset, grid, vec


def periodic_grid_problem(sc: Scenario, grid) -> str | None:
    """Why the grid of a periodic scene cannot hold minimum-image pairs, or None: the
    periodic lengths need a common cell at least the support wide (the cell budget can
    widen it) and at least 2 reach + 1 cells (a span wrapped past one side must not reach
    the cells it started from)."""
    per = sc.domain.periodic
    if not any(per):
        return None
    if grid is None:
        return ("expected periodic lengths with a common cell size (their ratio a ratio of "
                f"small whole numbers), got {sc.domain.size}")
    cell, ncx, ncy, reach = grid
    for d, (name, count) in enumerate((("width", ncx), ("height", ncy))):
        if per[d] and count < 2 * reach + 1:
            return (f"expected a periodic {name} of at least {2 * reach + 1} grid cells of "
                    f"{cell:.3g} (the kernel support {reach} cell(s) on each side and the "
                    f"particle's own), got {count} ({sc.domain.size[d]:g})")
    return None


def sound_speed(sc: Scenario) -> tuple[float, float]:
    """(c0, expected max velocity): c0 = 10 v_max makes density vary about (v/c0)^2 = 1 %."""
    p = sc.sph
    v_max = p.max_velocity
    if v_max is None:
        g = math.hypot(*p.gravity)
        top = max(b.region[3] for b in sc.fluid)
        v_max = math.sqrt(2.0 * g * top)
        v_max = max(v_max, *(math.hypot(*b.velocity) for b in sc.fluid), wall_speed(sc),
                    p.taylor_green)
    c0 = p.sound_speed if p.sound_speed is not None else 10.0 * v_max
    return c0, v_max


def hexagonal_shape(region, dx: float) -> tuple[int, int]:
    """(sites per row, rows) of hexagonal_lattice's block: a0 = dx sqrt(2 / sqrt 3), rows
    sqrt(3)/2 a0 apart, each rounded to fill the block."""
    x0, y0, x1, y1 = region
    a0 = dx * math.sqrt(2.0 / math.sqrt(3.0))
    return (max(int(round((x1 - x0 - dx) / a0)) + 1, 2),
            max(int(round((y1 - y0) / (0.5 * math.sqrt(3.0) * a0))), 1))


def hexagonal_lattice(region, dx: float) -> tuple[np.ndarray, float, float]:
    """A triangular (hexagonal close-packed) lattice filling `region` with about dx^2 per
    site: rows b apart (the first and last b/2 from the bottom and top), sites a apart
    along a row, every other row offset by a/2; a0 = dx sqrt(2 / sqrt 3) (equilateral,
    a0 b0 = dx^2) rounded to fill the block. A row cannot sit dx/2 from both sides as on
    the square lattice: each row is g = dx/2 - a/4 from one side and g + a/2 from the
    other, alternately, so the mean gap is the square lattice's dx/2 (with gaps a/2 and a
    the tank at rest circulated up the side walls: drift 11 dx at dx 0.04, measured).
    (sites, a, b)."""
    x0, y0, x1, y1 = region
    nx, ny = hexagonal_shape(region, dx)
    a, b = (x1 - x0 - dx) / (nx - 1), (y1 - y0) / ny
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    px = x0 + 0.5 * dx - 0.25 * a + (i + 0.5 * (j % 2)) * a
    py = y0 + (j + 0.5) * b
    return np.stack([px.ravel(), py.ravel()], 1), a, b


def fluid_particles(sc: Scenario, rng: np.random.Generator, with_blocks: bool = False):
    """Square lattices of spacing dx filling each block from its lower-left corner (with
    sph.lattice = "hexagonal" the triangular lattice of hexagonal_lattice), minus the points
    within dx/2 of an obstacle; velocities = block velocity (+ jitter); with `with_blocks`
    also each particle's block index."""
    dx = sc.simulation.spacing
    pos, vel, blocks = [], [], []
    for k, b in enumerate(sc.fluid):
        x0, y0, x1, y1 = b.region
        if sc.sph.lattice == "hexagonal":
            p = hexagonal_lattice(b.region, dx)[0]
        else:
            nx = int(math.floor((x1 - x0) / dx + 1e-9))
            ny = int(math.floor((y1 - y0) / dx + 1e-9))
            gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * dx,
                                 y0 + (np.arange(ny) + 0.5) * dx)
            p = np.stack([gx.ravel(), gy.ravel()], 1)
        jitter = b.jitter or 0.0
        v = np.tile(np.asarray(b.velocity, float), (len(p), 1))
        if jitter > 0:
            v = v + rng.uniform(-1.0, 1.0, size=p.shape) * jitter
        pos.append(p)
        vel.append(v)
        blocks.append(np.full(len(p), k, np.int64))
    x = np.concatenate(pos)
    v = np.concatenate(vel)
    keep = ~inside_obstacles(sc, x, 0.5 * dx)
    if with_blocks:
        return x[keep], v[keep], np.concatenate(blocks)[keep]
    return x[keep], v[keep]


def _hexagonal_band(x0: float, y0: float, a: float, b: float, dx: float, box,
                    mirror: float | None = None) -> np.ndarray:
    """The sites of the triangular lattice x = x0 + dx/2 - a/4 + (i + (j mod 2)/2) a,
    y = y0 + (j + 1/2) b (hexagonal_lattice's, continued) strictly inside box = (xa, ya,
    xb, yb); with `mirror` = w the lattice mirrored about x = w/2 with its row parity
    swapped (the continuation across x = w of a block [0, w])."""
    xa, ya, xb, yb = box
    j = np.arange(int(math.floor((ya - y0) / b)) - 1, int(math.ceil((yb - y0) / b)) + 1)
    y = y0 + (j + 0.5) * b
    j, y = j[(y > ya) & (y < yb)], y[(y > ya) & (y < yb)]
    lo, hi = (xa, xb) if mirror is None else (mirror - xb, mirror - xa)
    i = np.arange(int(math.floor((lo - x0) / a)) - 2, int(math.ceil((hi - x0) / a)) + 2)
    parity = (j + (0 if mirror is None else 1)) % 2
    px = x0 + 0.5 * dx - 0.25 * a + (i[None, :] + 0.5 * parity[:, None]) * a
    if mirror is not None:
        px = mirror - px
    py = np.broadcast_to(y[:, None], px.shape)
    keep = (px > xa) & (px < xb)
    return np.stack([px[keep], py[keep]], 1)


def hexagonal_walls(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """sph.lattice = "hexagonal": the box sides' wall particles on the first fluid block's
    triangular lattice continued behind them (as wall_particles_labelled: (positions, side
    index in SIDES), the same band depth, corners in the bottom and top bands; obstacles
    keep their layout). The bottom and top bands continue the block's rows and columns,
    the left band its rows from x = 0 and the right band their mirror image (so a block
    spanning the box continues into both without a seam). On the square wall lattice the
    hexagonal fluid's side rows crept 0.35 dx in a tank at rest (docs/validation.md)."""
    xw, side = wall_particles_labelled(sc)
    dx = sc.simulation.spacing
    w, hgt = sc.domain.size
    x0, y0 = sc.fluid[0].region[:2]
    _, a, b = hexagonal_lattice(sc.fluid[0].region, dx)
    depth = wall_layers(sc) * dx
    walls = set(sc.sph.walls)
    xa = -depth if "left" in walls else 0.0
    xb = w + depth if "right" in walls else w
    bands = {"bottom": _hexagonal_band(x0, y0, a, b, dx, (xa, -depth, xb, 0.0)),
             "top": _hexagonal_band(x0, y0, a, b, dx, (xa, hgt, xb, hgt + depth)),
             "left": _hexagonal_band(0.0, y0, a, b, dx, (-depth, 0.0, 0.0, hgt)),
             "right": _hexagonal_band(0.0, y0, a, b, dx, (w, 0.0, w + depth, hgt), mirror=w)}
    lined = [k for k in SIDES if k in walls]
    pts = [bands[k] for k in lined] + [xw[side == OBSTACLE]]
    labels = [np.full(len(bands[k]), SIDES.index(k), np.int64) for k in lined]
    labels.append(side[side == OBSTACLE])
    return np.concatenate(pts), np.concatenate(labels)


def box_walls(sc: Scenario, c0: float) -> tuple[np.ndarray, np.ndarray]:
    """The wall particles (positions, side index) where the model places them: the square
    layers of models/walls.py, or hexagonal_walls with sph.lattice = "hexagonal", and the
    side rows lifted by hydrostatic_side_walls with sph.wall_rows = "hydrostatic"."""
    if sc.sph.lattice == "hexagonal" and sc.fluid:
        xw, side = hexagonal_walls(sc)
    else:
        xw, side = wall_particles_labelled(sc)
    if sc.sph.wall_rows == "hydrostatic":
        xw = hydrostatic_side_walls(sc, xw, side, c0)
    return xw, side


def particle_lattice_sum(sc: Scenario, kid: int, h: float) -> float:
    """The initial lattice's kernel sum (the mass m = rho0 / this): the square lattice's,
    or the hexagonal one's of the first block (its a, b; other blocks differ by rounding)."""
    dx = sc.simulation.spacing
    if sc.sph.lattice == "hexagonal" and sc.fluid:
        _, a, b = hexagonal_lattice(sc.fluid[0].region, dx)
        return hexagonal_lattice_sum(kid, h, a, b)
    return lattice_sum(kid, h, dx)


def parameter_vector(sc: Scenario, kid: int, h: float, support: float, mass: float,
                     c0: float) -> np.ndarray:
    """Every number the kernels take (kernels.P_*); the spec's check_values asks for it
    too (each entry must be finite)."""
    p = sc.sph
    sigma, sigma_d = normalisation(kid, h)
    prm = np.zeros(K.N_PARAMS)
    prm[K.P_INV_H] = 1.0 / h
    prm[K.P_H] = h
    prm[K.P_SIGMA] = sigma
    prm[K.P_SIGMA_D] = sigma_d
    prm[K.P_SUPPORT2] = support**2
    prm[K.P_MASS] = mass
    prm[K.P_RHO0] = p.rest_density
    prm[K.P_B] = p.rest_density * c0**2 / p.gamma
    prm[K.P_GAMMA] = p.gamma
    prm[K.P_C0] = c0
    prm[K.P_ALPHA] = p.alpha
    prm[K.P_ETA2] = 0.01 * h**2
    prm[K.P_GX], prm[K.P_GY] = p.gravity
    prm[K.P_RAMP] = p.gravity_ramp
    prm[K.P_CFL] = p.cfl
    prm[K.P_DT_FIXED] = p.dt or 0.0
    prm[K.P_CLAMP] = 1.0 if p.negative_pressure == "clamp" else 0.0
    prm[K.P_MAX_DISP] = h
    prm[K.P_DELTA] = p.delta
    prm[K.P_NU] = p.viscosity
    prm[K.P_BODY_ZERO_MEAN] = 1.0 if p.body_force_mean == "removed" else 0.0
    prm[K.P_PRESSURE_SCALE] = 1.0  # x 1.0 leaves every default run bit for bit as it was
    if p.pressure_correction == "lattice":
        hexagonal = (hexagonal_lattice(sc.fluid[0].region, sc.simulation.spacing)[1:]
                     if p.lattice == "hexagonal" and sc.fluid else None)
        prm[K.P_PRESSURE_SCALE] = -1.0 / pressure_lattice_moment(
            kid, h, sc.simulation.spacing, p.artificial_pressure, hexagonal)
    if p.laminar_correction == "lattice" and p.viscosity > 0:
        prm[K.P_NU] /= laminar_lattice_factor(kid, h, sc.simulation.spacing, prm[K.P_ETA2])
    if p.transport_velocity:
        prm[K.P_PB] = (p.background_pressure if p.background_pressure is not None
                       else prm[K.P_B])
    return prm


def taylor_green(sc: Scenario, x: np.ndarray) -> np.ndarray:
    """u = -U cos(2 pi x / W) sin(2 pi y / H), v = U sin(2 pi x / W) cos(2 pi y / H) (Taylor &
    Green 1937; the 2D case of Adami, Hu & Adams 2013 sec. 4.1), U = sph.taylor_green."""
    u0 = sc.sph.taylor_green
    w, h = sc.domain.size
    kx, ky = 2.0 * np.pi * x[:, 0] / w, 2.0 * np.pi * x[:, 1] / h
    return np.stack([-u0 * np.cos(kx) * np.sin(ky), u0 * np.sin(kx) * np.cos(ky)], 1)


def taylor_green_pressure(sc: Scenario, x: np.ndarray) -> np.ndarray:
    """The vortex's pressure p = -rho0 U^2/4 (cos(4 pi x / W) + cos(4 pi y / H)) (Taylor &
    Green 1937; zero mean)."""
    w, h = sc.domain.size
    return (-0.25 * sc.sph.rest_density * sc.sph.taylor_green**2
            * (np.cos(4.0 * np.pi * x[:, 0] / w) + np.cos(4.0 * np.pi * x[:, 1] / h)))


def taylor_green_displacement(sc: Scenario, x: np.ndarray, c0: float) -> np.ndarray:
    """xi = U^2 / (8 c0^2) (W sin(4 pi x / W), H sin(4 pi y / H)) / (2 pi): a summation
    density rho0 (1 - div xi) = rho0 (1 + p / (rho0 c0^2)) carries the vortex's pressure p
    (taylor_green_pressure) to first order in the displacement (|xi| ~ 2e-4 L at c0 = 10 U)."""
    w, h = sc.domain.size
    s = sc.sph.taylor_green**2 / (8.0 * c0**2) / (2.0 * np.pi)
    return np.stack([s * w * np.sin(4.0 * np.pi * x[:, 0] / w),
                     s * h * np.sin(4.0 * np.pi * x[:, 1] / h)], 1)


def body_regions(sc: Scenario, offset: np.ndarray):
    """Rows (x0, y0, x1, y1, ax, ay) of sph.body_force in internal coordinates, or None."""
    if not sc.sph.body_force:
        return None
    return np.array([[b.region[0] + offset[0], b.region[1] + offset[1],
                      b.region[2] + offset[0], b.region[3] + offset[1], *b.acceleration]
                     for b in sc.sph.body_force], np.float64)


def position_noise(sc: Scenario, x: np.ndarray) -> np.ndarray:
    """The lattice displaced by N(0, (sph.position_noise dx)^2) per component, from its own
    stream of simulation.seed (default_rng([seed, 2]): the velocity jitter's draws stay)."""
    sigma = sc.sph.position_noise * sc.simulation.spacing
    rng = np.random.default_rng([sc.simulation.seed, 2])
    return x + rng.normal(0.0, sigma, x.shape)


def hydrostatic_lift(y: np.ndarray, y0: float, top: float, rho0: float, g: float, b: float,
                     gamma: float) -> np.ndarray:
    """Heights y of a column [y0, top] at rest at rho0 moved to its hydrostatic
    compression, y' = y0 + int_y0^y rho0 / rho(s) ds with rho = rho0 (rho0 g (top - s) / B +
    1)^(1/gamma) (mass per column kept); above the top shifted by the column's whole
    shortening, below y0 unchanged."""
    s = np.linspace(y0, top, 4097)
    inv = (rho0 * g * (top - s) / b + 1.0) ** (-1.0 / gamma)
    lift = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))])
    out = np.where(y <= top, y0 + np.interp(y, s, lift), y - (top - y0 - lift[-1]))
    return np.where(y < y0, y, out)


def hydrostatic_start(sc: Scenario, x: np.ndarray, c0: float, block: np.ndarray,
                      g0: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The continuity density's start, a column at rest in equilibrium: (x, rho) with
    p = rho0 max(-g_y(0), 0) (top - y) the weight above a lattice site at height y of its
    block [x0, y0, x1, top], rho = rho0 (p / B + 1)^(1/gamma), and the lattice compressed
    vertically to match (hydrostatic_lift: the volume m / rho of every particle is its
    share of the column; a density raised without moving the particles steepened the
    profile by 1.2 % at dx = 0.04, measured). With g(0) = 0 (a gravity ramp) it is the
    lattice at rho0."""
    p = sc.sph
    rho0 = p.rest_density
    b = rho0 * c0**2 / p.gamma
    g = max(-g0[1], 0.0)
    x = x.copy()
    rho = np.full(len(x), rho0)
    if g == 0.0:
        return x, rho
    for k, bl in enumerate(sc.fluid):
        y0, top = bl.region[1], bl.region[3]
        mine = block == k
        y = x[mine, 1]
        x[mine, 1] = hydrostatic_lift(y, y0, top, rho0, g, b, p.gamma)
        rho[mine] = rho0 * (rho0 * g * np.maximum(top - y, 0.0) / b + 1.0) ** (1.0 / p.gamma)
    return x, rho


def hydrostatic_side_walls(sc: Scenario, xw: np.ndarray, side: np.ndarray, c0: float
                           ) -> np.ndarray:
    """sph.wall_rows = "hydrostatic": the rows of the left and right walls put level with
    the rows of the fluid block that touches that side, at rest under the full gravity: row k
    of the side (walls.py spaces them H / round(H / dx), not dx, when the box height H is no
    multiple of dx) at the block's lattice height y0 + (k + 1/2) dx (shifted by whole dx to
    start above the floor), then hydrostatic_lift. A fluid particle offset by delta from the
    wall rows feels the tangential force -(p_i/rho_i^2 + p_w/rho_w^2) m sum_w dW/dy of the
    wall lattice (Adami 2012's walls), 0 only at delta = 0 (m / rho0 dx sum_w dW/dy = 1.5e-3
    at delta = 0.05 dx for the cubic at 1.3 dx, 1.2e-5 for Wendland at 2 dx;
    docs/validation.md)."""
    p = sc.sph
    rho0 = p.rest_density
    b = rho0 * c0**2 / p.gamma
    g = max(-p.gravity[1], 0.0)
    dx = sc.simulation.spacing
    width, height = sc.domain.size
    ds = height / max(1, int(round(height / dx)))  # walls._along's row spacing
    xw = xw.copy()
    for name, edge, k in (("left", 0.0, 0), ("right", width, 2)):
        mine = side == SIDES.index(name)
        for bl in sc.fluid:
            if abs(bl.region[k] - edge) < 1e-9 * max(1.0, width):
                y0, top = bl.region[1], bl.region[3]
                if p.lattice == "hexagonal":
                    y = xw[mine, 1]  # hexagonal_walls' rows continue the block's already
                else:
                    row = np.rint(xw[mine, 1] / ds - 0.5)
                    phase = y0 - np.floor(y0 / dx + 1e-9) * dx
                    y = phase + (row + 0.5) * dx
                if g > 0.0:
                    y = hydrostatic_lift(y, y0, top, rho0, g, b, p.gamma)
                xw[mine, 1] = y
                break
    return xw


class WCSPHModel(ClockedModel):
    """Owns the particle state of one WCSPH run and advances it with the compiled kernels."""

    name = "wcsph"
    substeps = 1
    can_checkpoint = True
    can_start_from_frame = True

    def __init__(self, sc: Scenario, grid_cells_per_support: int | None = None):
        self.scenario = sc
        p = sc.sph
        if grid_cells_per_support is None:
            grid_cells_per_support = cells_per_support(p.kernel)
        dx = self.dx = sc.simulation.spacing
        self.kid = KERNEL_IDS[p.kernel]
        self.h = p.h_factor * dx
        self.support = SUPPORT_FACTOR[self.kid] * self.h
        self.c0, self.v_max = sound_speed(sc)
        rng = np.random.default_rng(sc.simulation.seed)
        x, v, block = fluid_particles(sc, rng, with_blocks=True)
        xw, side = box_walls(sc, self.c0)
        self.n = x.shape[0]
        self.n_walls = xw.shape[0]
        self.mass = p.rest_density / particle_lattice_sum(sc, self.kid, self.h)
        # internal coordinates: shifted so the padded box starts at 0 (the grid's origin)
        self.offset, grid, self.periodic = box_grid(sc, self.support, self.n + self.n_walls,
                                                    grid_cells_per_support)
        problem = periodic_grid_problem(sc, grid)
        if problem is not None:
            raise ValueError(f"domain: {problem}")
        cell, ncx, ncy, reach = grid
        self.inv_cell = 1.0 / cell
        self.grid_i = np.array([ncx, ncy, reach], np.int64)
        rho_start = None
        if p.density == "continuity":
            g0 = (p.gravity[0], p.gravity[1] * (0.0 if p.gravity_ramp > 0 else 1.0))
            x, rho_start = hydrostatic_start(sc, x, self.c0, block, g0)
        if p.position_noise > 0:
            x = position_noise(sc, x)
        self.x = np.ascontiguousarray(x + self.offset)
        if self.periodic is not None:
            wrap_positions(self.x, self.periodic)
        self.v = np.ascontiguousarray(v, dtype=np.float64)
        self.a = np.zeros_like(self.x)
        self.ids = np.arange(self.n, dtype=np.int64)
        self.cell_start = np.zeros(ncx * ncy + 1, np.int64)
        xw = np.ascontiguousarray(xw + self.offset)
        self.xw, self.wall_start, worder = self._sorted_walls(xw, ncx, ncy)
        self.lanes = padded_rows(K.N_LANE_ROWS, self.n, np.float64)  # pair-pass scratch
        self.wlanes = padded_rows(K.N_WALL_ROWS, self.n_walls, np.float64)
        self.wlanes[K.W_X, :self.n_walls] = self.xw[:, 0]
        self.wlanes[K.W_Y, :self.n_walls] = self.xw[:, 1]
        self.wlanes[K.W_RHO, :self.n_walls] = p.rest_density
        # walls that carry a velocity (in place: sph.wall_velocity; or a moving tank)
        wv0 = np.ascontiguousarray(wall_velocities(sc, side))
        self.wlanes[K.W_VX, :self.n_walls] = wv0[worder, 0]
        self.wlanes[K.W_VY, :self.n_walls] = wv0[worder, 1]
        self.kinematics = tank_motion(sc)
        self.motion = None
        if self.kinematics is not None:
            n_w = self.n_walls
            self.motion = (self.kinematics, xw, wv0, np.empty(n_w, np.int64),
                           np.empty(n_w, np.int64), worder.copy(), np.empty((n_w, 2)),
                           np.empty(n_w))
        self.x_tmp = np.empty_like(self.x)
        self.v_tmp = np.empty_like(self.v)
        self.ids_tmp = np.empty_like(self.ids)
        self.keys = np.empty(self.n, np.int64)
        self.order = np.empty(self.n, np.int64)
        self.rho = np.zeros(self.n)
        self.rho_tmp = np.empty(self.n)
        self.drho = np.zeros(self.n)  # continuity density: drho/dt of the last step
        self.press = np.zeros(self.n)
        self.p_over_rho2 = np.zeros(self.n)
        self.wall_rho = np.full(self.n_walls, p.rest_density)
        self.wall_p_over_rho2 = np.zeros(self.n_walls)
        self.flag = np.zeros(self.n, np.int8)
        self.chunk_out = np.zeros((max(1, min(MAX_CHUNKS, self.n // 256)), 2))
        # a term the scene does not declare is passed as None: compiled out of the loop
        self.viscous = np.zeros(1) if p.alpha > 0 else None
        self.continuity = np.zeros(1) if p.density == "continuity" else None
        continuity = self.continuity is not None
        self.diffusion = np.zeros(1) if continuity and p.delta > 0 else None
        self.renorm = (np.zeros(1) if self.diffusion is not None and p.delta_form == "antuono"
                       else None)
        self.hydro = (np.zeros(1) if self.diffusion is not None and p.delta_form == "fourtakas"
                      else None)
        # Monaghan 2000's artificial pressure: [eps, 1 / W(dx), sigma] (None: off)
        self.tensile = None
        if p.artificial_pressure > 0:
            sig = normalisation(self.kid, self.h)[0]
            w_dx = float(W(self.kid, np.array([dx]), self.h)[0])
            self.tensile = np.array([p.artificial_pressure, 1.0 / w_dx, sig])
        # the laminar term: None (off), a marker (Morris' sum as it is), or with
        # laminar_correction = "particle" the lanes row the per-particle factors are written to
        self.laminar = None
        if p.viscosity > 0:
            self.laminar = (self.lanes[K.L_LAP] if p.laminar_correction == "particle"
                            else np.zeros(1))
        self.wallv = (np.zeros(1) if self.motion is not None or np.any(wv0 != 0.0) else None)
        self.noslip = (np.zeros(1) if self.laminar is not None and p.wall_slip == "no_slip"
                       else None)
        self.body = body_regions(sc, self.offset)
        self.transport = np.zeros((self.n, 2)) if p.transport_velocity else None
        self.prm = self.parameter_vector()
        # particle shifting (shifting.py): None = compiled out; else (delta r, grad rho,
        # lambda, walls in reach) scratch and its parameters
        self.shift = None
        if p.shifting != "none":
            self.shift = (np.zeros((self.n, 2)), np.zeros((self.n, 2)), np.zeros(self.n),
                          np.zeros(self.n))
            self.sprm = S.shift_parameters(p.shifting_coefficient, self.h, self.v_max,
                                           float(W(self.kid, np.array([dx]), self.h)[0]), dx,
                                           p.shifting_tensile)
        if rho_start is not None:
            self.rho[:] = rho_start
        self.clock = np.zeros(4)  # t, dt_next, limiter, dt_last
        self.step = 0
        self.max_steps = sc.simulation.steps
        self.t_end = sc.simulation.t_end
        self.interval = sc.output.interval
        self.every = sc.simulation.output_every
        self._frame_due = False
        if p.relax_steps > 0:
            self._relax(p.relax_steps)
        if p.taylor_green > 0:
            if p.taylor_green_pressure:
                self._lay_on_taylor_green_pressure()
            self.v += taylor_green(sc, self.x - self.offset)
        self._start()

    # --- set-up ----------------------------------------------------------------------------
    def _sorted_walls(self, xw, ncx, ncy):
        n = xw.shape[0]
        keys = np.empty(n, np.int64)
        order = np.empty(n, np.int64)
        start = np.zeros(ncx * ncy + 1, np.int64)
        if n:
            counting_sort(np.ascontiguousarray(xw), self.inv_cell, ncx, ncy, keys, order, start)
        return (np.ascontiguousarray(xw[order] if n else xw.reshape(0, 2)), start,
                order if n else np.zeros(0, np.int64))

    def parameter_vector(self) -> np.ndarray:
        return parameter_vector(self.scenario, self.kid, self.h, self.support, self.mass,
                                self.c0)

    def _relax(self, steps: int) -> None:
        """Overdamped relaxation of the initial positions: `steps` leapfrog steps without
        gravity or body force (zeroed, not removed: the same compiled variant), the velocity
        reset to 0 after each, so
        particles creep down the pressure gradient (and the background pressure's, with the
        transport velocity) to a uniform distribution; then the clock is reset."""
        prm, body = self.prm, self.body
        self.prm = prm.copy()
        self.prm[K.P_GX] = self.prm[K.P_GY] = 0.0
        if body is not None:
            self.body = body.copy()
            self.body[:, 4:] = 0.0
        self.v[...] = 0.0
        self._start()
        for _ in range(steps):
            self.advance(1)
            self.v[...] = 0.0  # a stays: the force at the new positions
        self.clock[:] = 0.0
        self.prm, self.body = prm, body
        self.step = 0
        if self.transport is not None:
            self.transport[...] = 0.0

    def _lay_on_taylor_green_pressure(self) -> None:
        """sph.taylor_green_pressure: the vortex's pressure at t = 0 (taylor_green_pressure):
        summation density through a displacement of the positions whose compression
        -div xi = p / (rho0 c0^2), continuity density through rho itself."""
        sc, p = self.scenario, self.scenario.sph
        x = self.x - self.offset
        if p.density == "continuity":
            press = taylor_green_pressure(sc, x)
            self.rho[:] = p.rest_density * np.power(1.0 + press / self.prm[K.P_B],
                                                    1.0 / p.gamma)
            return
        self.x += taylor_green_displacement(sc, x, self.c0)
        if self.periodic is not None:
            wrap_positions(self.x, self.periodic)

    def _start(self) -> None:
        self._accelerations(0.0)
        dt, limiter = K.next_dt(self.v, self.a, self.prm, self.chunk_out)
        self.clock[:] = (0.0, dt, limiter, 0.0)

    def _accelerations(self, t: float) -> None:
        """a (and drho/dt) at time t of the current state (continuity: rho kept, dt = 0)."""
        K.accelerations_call(self.kid, self.x, self.v, self.ids, self.xw, self.prm, self.grid_i,
                        self.inv_cell, self.cell_start, self.wall_start, self.x_tmp, self.v_tmp,
                        self.ids_tmp, self.keys, self.order, self.lanes, self.wlanes,
                        self.rho, self.drho, self.rho_tmp, self.press, self.p_over_rho2,
                        self.wall_rho, self.wall_p_over_rho2, self.viscous, self.continuity,
                        self.diffusion, self.renorm, self.hydro, self.tensile, self.laminar,
                        self.wallv, self.noslip, self.motion, self.periodic, self.body, self.transport, t,
                        0.0, self.a)

    # --- the driver's interface ------------------------------------------------------------
    def _next_output_time(self) -> float:
        t = self.time
        stops = []
        if self.t_end is not None:
            stops.append(self.t_end)
        if self.interval is not None:
            k = math.floor(t / self.interval + 1e-9) + 1
            stops.append(k * self.interval)
        return min(stops) if stops else math.inf

    def advance(self, n_steps: int) -> Divergence | None:
        """Advance up to n_steps, stopping at the next output time or t_end."""
        if self.shift is not None:
            return self._advance_shifted(n_steps)
        return self._advance(n_steps)

    def _advance_shifted(self, n_steps: int) -> Divergence | None:
        """One step at a time, each followed by the particle shift (shifting.py)."""
        for _ in range(n_steps):
            bad = self._advance(1)
            if bad is not None:
                return bad
            rho = self.rho if self.continuity is not None else None
            S.shift_particles_call(self.kid, self.x, rho, self.lanes,
                              self.wlanes, self.prm, self.sprm, float(self.clock[3]),
                              self.inv_cell, self.grid_i, self.cell_start, self.wall_start,
                              self.periodic, *self.shift)
            if self._frame_due or self.done():
                break
        return None

    def _advance(self, n_steps: int) -> Divergence | None:
        done, landed, n_bad = K.advance_call(
            self.kid, self.x, self.v, self.a, self.ids, self.xw, self.prm, self.grid_i,
            self.inv_cell, self.cell_start, self.wall_start, self.x_tmp, self.v_tmp,
            self.ids_tmp, self.keys, self.order, self.lanes, self.wlanes, self.rho,
            self.drho, self.rho_tmp, self.press, self.p_over_rho2, self.wall_rho,
            self.wall_p_over_rho2, self.viscous, self.continuity, self.diffusion, self.renorm,
            self.hydro, self.tensile, self.laminar, self.wallv, self.noslip, self.motion, self.periodic, self.body,
            self.transport, self.clock, n_steps, self._next_output_time(), self.flag,
            self.chunk_out)
        self.step += int(done)
        self._frame_due = bool(landed)
        if n_bad == 0:
            return None
        return self._divergence(self.step + 1)

    def _divergence(self, step: int) -> Divergence:
        slots = np.nonzero(self.flag)[0]
        code = int(self.flag[slots].min())
        slots = slots[self.flag[slots] == code]
        ids = np.sort(self.ids[slots]).tolist()
        if code == K.DISPLACEMENT:
            speed = np.hypot(self.v[slots, 0], self.v[slots, 1])  # no overflow warning
            value = float(speed.max() * self.clock[1])
            what = (f"particle {ids[0]} moved {value:.3g} m > h = {self.h:.3g} m in one step")
            knob = "lower sph.cfl (or sph.dt), or raise sph.sound_speed"
            criterion = "displacement"
        else:
            value = float("nan")
            what = f"non-finite position of particle {ids[0]}"
            knob = "lower sph.cfl (or sph.dt)"
            criterion = "non-finite position"
        t = self.time
        msg = f"diverged at step {step} (t = {t:.6g} s): {what} - {knob}"
        return Divergence(step, criterion, value, self.h, ids[:1000], msg)

    # --- checkpoints ---------------------------------------------------------------------------
    _STATE = ("x", "v", "a", "ids", "rho", "drho", "press", "p_over_rho2", "wall_rho",
              "wall_p_over_rho2", "clock")

    def _state_names(self) -> tuple[str, ...]:
        # the transport velocity's a_b of the last step drives the next drift
        return self._STATE + (("transport",) if self.transport is not None else ())

    def checkpoint_state(self) -> dict[str, np.ndarray]:
        """Everything that evolves, as copies; `restore_state` of it continues the run bit
        for bit: x, v, a (the leapfrog's last acceleration) and ids in internal cell order,
        the fluid and wall densities/pressures (frames write them), the clock (t, the next
        adaptive dt, its limiter, the last dt) and step; drho/dt (continuity density; 0
        otherwise). Wall positions are fixed; the grid
        and scratch arrays are rewritten before they are read each step."""
        out = {name: getattr(self, name).copy() for name in self._state_names()}
        out["step"] = np.array(self.step, dtype=np.int64)
        return out

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a `checkpoint_state()` dict of a model of the same scenario."""
        check_state(self.checkpoint_state(), state, self.n)
        for name in self._state_names():
            getattr(self, name)[...] = state[name]
        self._place_walls()  # a moving tank: the walls where they were at t (before W_RHO)
        # the continuity pass reads the walls' density of the last step from wlanes
        self.wlanes[K.W_RHO, :self.n_walls] = self.wall_rho
        self.wlanes[K.W_POR2, :self.n_walls] = self.wall_p_over_rho2
        self.step = int(state["step"])
        self._frame_due = False

    def _place_walls(self) -> None:
        """A moving tank: its walls at the current time (their slots are a function of t)."""
        if self.motion is not None:
            ncx, ncy, _ = (int(v) for v in self.grid_i)
            K.place_walls(self.motion, self.time, self.xw, self.wlanes, self.inv_cell, ncx,
                          ncy, self.wall_start)

    def start_from_frame(self, position: np.ndarray, velocity: np.ndarray, step: int,
                         time: float) -> None:
        """Start from a stored frame (fluid in id order, SI velocity) at (step, time) when no
        checkpoint exists for it: accelerations and densities recomputed for that state, the
        next dt chosen afresh. Not bitwise the run that wrote the frame (its internal order
        and the file's float32 positions differ). A continuity density restarts from the
        summation density of the frame's positions, raised to rho0 where it is lower (a
        free surface's summation density is deficient by construction)."""
        if position.shape != (self.n, 2) or velocity.shape != (self.n, 2):
            raise ValueError(f"expected {self.n} particles, the frame has {position.shape[0]}")
        problem = frame_value_problem(position, velocity, np.float64)
        if problem is not None:
            raise ValueError(problem)
        self.x[...] = np.asarray(position, np.float64) + self.offset
        if self.periodic is not None:
            wrap_positions(self.x, self.periodic)
        self.v[...] = velocity
        self.ids[...] = np.arange(self.n)
        self.step = int(step)
        self.clock[0] = float(time)
        self._place_walls()
        if self.continuity is not None:
            self._restart_density(float(time))
        self._accelerations(float(time))
        dt, limiter = K.next_dt(self.v, self.a, self.prm, self.chunk_out)
        self.clock[:] = (float(time), dt, limiter, 0.0)

    def _restart_density(self, t: float) -> None:
        ncx, ncy, reach = (int(v) for v in self.grid_i)
        K.sort_state(self.x, self.v, self.ids, self.inv_cell, ncx, ncy, self.keys, self.order,
                     self.cell_start, self.x_tmp, self.v_tmp, self.ids_tmp)
        K.fill_lanes(self.x, self.v, self.lanes)
        prm = self.prm.copy()
        prm[K.P_CLAMP] = 0.0
        K.density_call(self.kid, self.lanes, self.wlanes, prm, self.inv_cell, ncx, ncy, reach,
                  self.cell_start, self.wall_start, self.rho, self.press, self.p_over_rho2,
                  self.periodic)
        np.maximum(self.rho, self.scenario.sph.rest_density, out=self.rho)

    # --- output ------------------------------------------------------------------------------
    def wall_positions(self) -> np.ndarray:
        """Wall particles where they start (a moving tank's at d(0) = 0)."""
        if self.motion is not None:
            return self.motion[1] - self.offset
        return self.xw - self.offset

    def tank_offset(self) -> tuple[float, float]:
        """d(t) of a moving tank, (0, 0) otherwise."""
        if self.kinematics is None:
            return 0.0, 0.0
        d, _, _ = K.tank_kinematics(self.kinematics, self.time)
        return float(d[0]), float(d[1])

    def static_groups(self) -> dict[str, np.ndarray]:
        return {"walls": self.wall_positions()}

    def wall_depth(self, x: np.ndarray) -> np.ndarray:
        """Depth of each fluid particle past a wall surface (0 if none): past the lined sides
        of the box - only when every side it is past is lined (a splash that leaves over an
        open top is outside the box, not in a wall) - or inside an obstacle; a moving tank's
        sides and obstacles where they are at the current time."""
        dx0, dy0 = self.tank_offset()
        if dx0 or dy0:
            x = x - np.array([dx0, dy0])
        w, h = self.scenario.domain.size
        sides = set(self.scenario.sph.walls)
        past = {"left": -x[:, 0], "right": x[:, 0] - w, "bottom": -x[:, 1],
                "top": x[:, 1] - h}
        depth = np.zeros(len(x))
        through_open = np.zeros(len(x), bool)
        for side, d in past.items():
            if side in sides:
                depth = np.maximum(depth, d)
            else:
                through_open |= d > 0
        depth[through_open] = 0.0
        return np.maximum(depth, obstacle_depth(self.scenario, x))

    def leaks(self, x: np.ndarray) -> int:
        """Fluid particles that went through a wall: centres deeper than dx/2 past its
        surface, i.e. among or behind the first layer of wall particles (which sit at
        (i + 1/2) dx). Closer than that a centre is in the contact zone of the fluid
        particles next to a wall, which sit dx/2 off the surface at rest; impacts push
        them in by up to 0.3 dx (observable wall_penetration reports the depth)."""
        return self._count_leaks(self.wall_depth(x))

    def _count_leaks(self, depth: np.ndarray) -> int:
        return int(np.count_nonzero(depth > 0.5 * self.dx))

    def frame(self, fields: list[str]) -> Frame:
        """Current state in id order, as float64 copies."""
        inv = np.empty(self.n, np.int64)
        inv[self.ids] = np.arange(self.n)
        x = self.x[inv] - self.offset
        v = self.v[inv]
        rho = self.rho[inv]
        press = self.press[inv]
        available = {"velocity": v, "density": rho, "pressure": press}
        rho0 = self.scenario.sph.rest_density
        depth = self.wall_depth(x)  # once for both leaks and wall_penetration
        obs = {"kinetic_energy": float(0.5 * self.mass * np.sum(v * v)),
               # compression, not |rho/rho0 - 1|: summation density is deficient at a free
               # surface by construction (missing neighbours), which says nothing of the error
               "max_compression": float(np.max(rho) / rho0 - 1.0),
               # the leading edge of the connected bulk (sphcli/numerics/fronts.py)
               "surge_front": leading_edge(x, self.dx),
               "dt": float(self.clock[1]),  # the adaptive step (a landing step may be shorter)
               "dt_limit": float(self.clock[2]),
               "leaks": float(self._count_leaks(depth)),
               "wall_penetration": float(np.max(depth, initial=0.0))}
        if self.kinematics is not None:
            obs["tank_offset_x"], obs["tank_offset_y"] = self.tank_offset()
        ref = self.scenario.reference
        if ref is not None and ref.case == "hydrostatic":
            g_now = math.hypot(*K.gravity_at(self.prm, self.time))
            obs["hydrostatic_error"] = hydrostatic_error(self.scenario, x, press, self.support,
                                                         g_now)
            obs["hydrostatic_error_max"] = hydrostatic_error_max(self.scenario, x, press,
                                                                 self.support, g_now)
        elif ref is not None and ref.case == "dam_break":
            obs["front_excess"] = front_excess(self.scenario, obs["surge_front"], self.time)
            obs["column_height"] = dam_break_column(self.scenario, x, self.dx)
        elif ref is not None and ref.case == "cavity":
            obs["ghia_u_error"], obs["ghia_v_error"] = cavity_errors(self.scenario, x, v,
                                                                     self.support)
        elif ref is not None and ref.case == "taylor_green":
            obs["tgv_error"] = taylor_green_error(self.scenario, v, self.time)
            obs["tgv_amplitude_error"] = taylor_green_amplitude_error(self.scenario, x, v,
                                                                      self.time)
            obs["tgv_l2"] = taylor_green_l2(self.scenario, x, v, self.time)
        elif ref is not None and ref.case == "reverse_poiseuille":
            obs["rpf_error"] = reverse_poiseuille_error(self.scenario, x, v, self.dx)
        elif ref is not None and ref.case == "poiseuille":
            obs["poiseuille_error"] = poiseuille_error(self.scenario, x, v, self.time)
        return Frame(self.step, self.time, x, {k: available[k] for k in fields}, obs)
