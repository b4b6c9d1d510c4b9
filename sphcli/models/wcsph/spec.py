"""The WCSPH model's spec: its tables, checks, what it builds, cost, ranges, export and
stability facts (docs/models/wcsph.md)."""

from __future__ import annotations

import functools
import math
import sys

import numpy as np

from sphcli.models.base import (
    CostFacts,
    ExportFacts,
    ExternalReference,
    Knob,
    Lattice,
    ModelSpec,
    StabilityFacts,
)
from sphcli.models.walls import (
    SIDES,
    wall_layers,
    wall_particle_count,
)
from sphcli.models.wcsph import kernels as K
from sphcli.models.wcsph.model import (
    MAX_CHUNKS,
    TANK_OBSERVABLES,
    UNITS,
    WCSPHModel,
    box_grid,
    box_walls,
    cells_per_support,
    hexagonal_shape,
    observables_for,
    parameter_vector,
    periodic_grid_problem,
    sound_speed,
    tank_motion,
    tank_pad,
    wall_speed,
)
from sphcli.models.wcsph.params import SPH, Reference
from sphcli.models.wcsph.reference import CAVITY_RE
from sphcli.numerics.sph_kernels import KERNEL_IDS, SUPPORT_FACTOR, lattice_sum
from sphcli.scenario.checks import lattice_block_errors
from sphcli.scenario.geometry import inside_obstacles, lattice_shape, obstacle_depth
from sphcli.scenario.limits import (
    FLOAT_MAX,
    INT64_SAFE,
    MAX_FRAMES,
    fmt,
    grid_problem,
    position_problem,
    speed_problems,
)
from sphcli.scenario.schema import MAX_PARTICLES, MAX_STEPS, F, Scenario

FIELDS = ("velocity", "density", "pressure")
DENSITY_MARGIN = 2.0  # stored density up to 2 rho0 (far beyond weak compression)
# Rate table, seconds per fluid particle-step = T0 + T1 x neighbours at 1 thread: a 2e4
# tank with Wendland (20 neighbours) 2.34e-7 s, the dam break at dx = 0.02 2.69e-7
# (benchmarks/bench_wcsph.py, 2026-12-13); the table takes 2.5e-7 at 20 neighbours, split
# into T0 and T1 in the earlier measured ratio. The Gaussian (44 neighbours, an exp() per
# pair, summed one candidate at a time) 1.55e-6 s: KERNEL_FACTOR on top of the neighbour
# term.
RATE_T0, RATE_T1 = 7.2e-8, 9.0e-9
KERNEL_FACTOR = {"gaussian": 3.3}
# the optional terms' cost on top, as measured 2026-12-17 (2e4 resting tank, Wendland
# 1.3 dx, 1 thread, particle-steps/s against summation density's 1.94e6: continuity 1.68e6,
# with Molteni delta 1.47e6, with Antuono delta 0.98e6; laminar viscosity 1.42e6)
# shifting (2026-12-18, 1 thread, loaded machine): the cubic tank at dx 0.04 1.31e5 vs
# 2.21e5 particle-steps/s, the dam break at dx 0.04 1.24e5 vs 2.47e5
# fourtakas (2026-12-18) is not measured: taken as Molteni's pass (plus a pow per pair);
# artificial_pressure: the cubic at its defaults with and without it, 1.176 (dam break dx
# 0.02) and 1.181 (2e4 tank), benchmarks/bench_kernel_terms.py (2026-12-18, 1 thread, best
# of 3 interleaved, load 3)
TERM_FACTOR = {"continuity": 1.16, "molteni": 1.32, "fourtakas": 1.32, "antuono": 2.0,
               "laminar": 1.36, "transport": 1.15, "shifting": 1.8,
               "artificial_pressure": 1.18}


def term_factor(p: SPH) -> float:
    """The cost of the declared optional terms relative to summation density alone."""
    f = 1.0
    if p.density == "continuity":
        f = TERM_FACTOR[p.delta_form] if p.delta > 0 else TERM_FACTOR["continuity"]
    if p.viscosity > 0:
        f *= TERM_FACTOR["laminar"]
    if p.transport_velocity:
        f *= TERM_FACTOR["transport"]
    if p.shifting != "none":
        f *= TERM_FACTOR["shifting"]
    if p.artificial_pressure > 0:
        f *= TERM_FACTOR["artificial_pressure"]
    return f
DENSITY_RANGE = 0.05  # live colour range of density: rho0 (1 -+ this)


def geometry(sc: Scenario) -> tuple[float, float, float, int]:
    """(h, support, pad, wall layers) of a wcsph scenario."""
    dx = sc.simulation.spacing
    h = sc.sph.h_factor * dx
    support = SUPPORT_FACTOR[KERNEL_IDS[sc.sph.kernel]] * h
    layers = wall_layers(sc)
    return h, support, max(tank_pad(sc)), layers


def time_step(sc: Scenario) -> float:
    """The time step the adaptive scheme takes at the expected speed (or sph.dt). In
    numpy float64 arithmetic (the same values as Python floats), so that at the extremes
    it is 0 or inf instead of raising (validation checks it is finite and positive)."""
    p = sc.sph
    if p.dt is not None:
        return p.dt
    h, _, _, _ = geometry(sc)
    c0, v_max = sound_speed(sc)
    h, c0, v_max, cfl = np.float64(h), np.float64(c0), np.float64(v_max), np.float64(p.cfl)
    with np.errstate(all="ignore"):
        dt = cfl * h / (c0 + v_max)
        g = np.float64(math.hypot(*p.gravity))
        if g > 0:
            dt = min(dt, cfl * np.sqrt(h / g))
        if p.alpha > 0:
            dt = min(dt, h / (np.float64(p.alpha) * c0))
        if p.viscosity > 0:
            dt = min(dt, 0.125 * h * h / np.float64(p.viscosity))
    return float(dt)


def _limiter(sc: Scenario) -> str:
    """The key that sets the estimated time step (for messages)."""
    p = sc.sph
    if p.dt is not None:
        return "sph.dt"
    h, _, _, _ = geometry(sc)
    c0, v_max = sound_speed(sc)
    with np.errstate(all="ignore"):
        cfl_dt = np.float64(p.cfl) * h / (np.float64(c0) + v_max)
        visc_dt = h / (np.float64(p.alpha) * c0) if p.alpha > 0 else math.inf
        lam_dt = 0.125 * h * h / np.float64(p.viscosity) if p.viscosity > 0 else math.inf
    if lam_dt < min(cfl_dt, visc_dt):
        return "sph.viscosity"
    return "sph.alpha" if visc_dt < cfl_dt else "sph.cfl"


MIN_NORMAL = sys.float_info.min  # the smallest normal float64
RHO_FLOOR = 1e-3  # densities down to rho0 / 1000 keep p / rho^2 finite


def _pressure_driver(sc: Scenario) -> str:
    """The key that sets the pressure scale rho0 c0^2 / gamma (for messages)."""
    p = sc.sph
    return ("sph.sound_speed" if p.sound_speed is not None else
            "sph.max_velocity" if p.max_velocity is not None else
            "sph.rest_density" if p.rest_density > 1e150 else "sph.gravity")


# kernel parameters (kernels.P_*) that must stay finite and above 0, and the key that sets
# each; the others are keys as given (finite by the schema) or checked on their own
_NONZERO = {K.P_INV_H: "1/h", K.P_H: "h", K.P_SIGMA: "sigma", K.P_SIGMA_D: "sigma'",
            K.P_SUPPORT2: "support^2", K.P_ETA2: "0.01 h^2", K.P_MAX_DISP: "h"}


def derived_problems(sc: Scenario) -> list[tuple[str, str]]:
    """What a run computes from the scenario, checked before anything is built: the kernel
    parameters (finite, and those that divide above 0), the pressure at 2 rho0, the time
    step and the number of steps and frames it gives, wall particles, positions and
    initial speeds that fit where they are computed and stored, and the neighbour grid."""
    sim, p, outp = sc.simulation, sc.sph, sc.output
    dx = sim.spacing
    kid = KERNEL_IDS[p.kernel]
    h, support, pad, layers = geometry(sc)
    c0, v_max = sound_speed(sc)
    out: list[tuple[str, str]] = []
    # the kernels' normalisation divides by h^2 (compiled: a division by 0 raises)
    if not (math.isfinite(support) and h * h > 0):
        return [("simulation.spacing", f"expected a spacing whose smoothing length h and "
                 f"h^2 are finite and above 0 in float64, got {fmt(dx)} (h = {fmt(h)})")]
    with np.errstate(all="ignore"):
        try:
            ls = np.float64(lattice_sum(kid, h, dx))
            prm = parameter_vector(sc, kid, np.float64(h), np.float64(support),
                                   np.float64(p.rest_density) / ls, np.float64(c0))
        except (ZeroDivisionError, OverflowError):  # the kernel's normalisation
            return [("simulation.spacing", f"expected a spacing whose kernel normalisation "
                     f"({p.kernel}) is finite and above 0 in float64, got {fmt(dx)}")]
        mass = np.float64(p.rest_density) / ls
    for idx, name in _NONZERO.items():
        if not (np.isfinite(prm[idx]) and prm[idx] != 0):
            state = "underflows to 0" if prm[idx] == 0 else f"= {fmt(prm[idx])}"
            return [("simulation.spacing", f"expected a spacing whose kernel parameter "
                     f"{name} is finite and above 0 in float64, got {fmt(dx)} ({name} "
                     f"{state})")]
    if not (np.isfinite(mass) and mass > 0):
        key, v = (("sph.rest_density", p.rest_density) if np.isfinite(ls) and ls > 0
                  else ("simulation.spacing", dx))
        return [(key, f"expected a particle mass rho0 / sum W that is finite and above 0 "
                 f"in float64, got {fmt(v)} (mass = {fmt(mass)})")]
    driver = _pressure_driver(sc)
    scale = p.rest_density * c0 * c0 / p.gamma
    if not scale >= MIN_NORMAL:  # the wall pressure divides by it
        return [(driver, f"expected a pressure scale rho0 c0^2 / gamma above "
                 f"{fmt(MIN_NORMAL)} (float64), got {fmt(p.rest_density)} x {fmt(c0)}^2 / "
                 f"{fmt(p.gamma)} = {fmt(scale)}")]
    low = math.sqrt(MIN_NORMAL) / RHO_FLOOR
    high = math.sqrt(FLOAT_MAX["float64"]) / DENSITY_MARGIN
    if not low <= p.rest_density <= high:  # p / rho^2 from rho0 / 1000 to 2 rho0
        out.append(("sph.rest_density", f"expected rho0 whose squared densities stay normal "
                    f"in float64 ({fmt(low)} <= rho0 <= {fmt(high)}), got "
                    f"{fmt(p.rest_density)}"))
    # the viscous time step h / (alpha c0) divides by it (compiled: a division by 0 raises)
    if p.alpha > 0 and not p.alpha * c0 > 0:
        out.append(("sph.alpha", f"expected alpha x c0 above 0 in float64 (the viscous "
                    f"time step h / (alpha c0)), got {fmt(p.alpha)} x {fmt(c0)} = 0"))
    if scale > 0 and (p.gamma * math.log(DENSITY_MARGIN) + math.log(scale)
                      > math.log(FLOAT_MAX["float64"])):
        out.append(("sph.gamma", f"expected a pressure at {DENSITY_MARGIN:g} rho0 that fits "
                    f"float64 (rho0 c0^2 / gamma x {DENSITY_MARGIN:g}^gamma <= "
                    f"{fmt(FLOAT_MAX['float64'])}), got gamma = {fmt(p.gamma)}"))
    out += wall_problems(sc)
    if out:
        return out
    w, hgt = sc.domain.size
    extent = max([w, hgt] + [abs(v) for b in sc.fluid for v in b.region]
                 + [max(abs(v) for v in o.region) if o.shape == "rectangle"
                    else max(abs(c) for c in o.center) + o.radius for o in sc.obstacles])
    out += position_problem(sc, extent, pad, "simulation.spacing",
                            "the wall layers behind the box sides")
    n = sum(b.count for b in SPEC.lattices(sc))
    speeds = []
    for i, b in enumerate(sc.fluid):
        jitter = b.jitter or 0.0
        key = f"fluid.{i}.jitter" if math.sqrt(2.0) * jitter >= math.hypot(*b.velocity) \
            else f"fluid.{i}.velocity"
        speeds.append((key, math.sqrt(2.0) * jitter + math.hypot(*b.velocity)))
    out += speed_problems(sc, speeds, n, float(mass))
    if out:
        return out
    dt = time_step(sc)
    if not (math.isfinite(dt) and dt > 0):
        key = _limiter(sc)
        out.append((key, f"expected a time step that is finite and above 0, got dt = "
                    f"{fmt(dt)} (from {key})"))
        return out
    if p.dt is None:  # the first adaptive step also sees the jitter (time_step does not)
        fastest = max(math.sqrt(2.0) * (b.jitter or 0.0) + math.hypot(*b.velocity)
                      for b in sc.fluid)
        with np.errstate(all="ignore"):
            dt = min(dt, float(np.float64(p.cfl) * h / (np.float64(c0) + fastest)))
    if sim.t_end is not None:
        steps = sim.t_end / dt if dt > 0 else math.inf
        if sim.steps is None and steps > MAX_STEPS:
            out.append(("simulation.t_end", f"expected a run of at most {MAX_STEPS:.3g} "
                        f"steps (t_end / dt, dt = {fmt(dt)} s from {_limiter(sc)}), got "
                        f"{fmt(steps)} steps"))
        elif not steps <= INT64_SAFE:
            out.append(("simulation.t_end", f"expected t_end / dt <= {fmt(INT64_SAFE)} "
                        f"(dt = {fmt(dt)} s from {_limiter(sc)}), got {fmt(steps)}"))
        if outp.interval is not None and not sim.t_end / outp.interval <= MAX_FRAMES:
            out.append(("output.interval", f"expected at most {MAX_FRAMES:.3g} frames "
                        f"(t_end / interval), got {fmt(sim.t_end / outp.interval)}"))
    if out:
        return out
    n_walls = SPEC.wall_count(sc)
    _, grid, _ = box_grid(sc, support, n + n_walls, cells_per_support(p.kernel))
    problem = periodic_grid_problem(sc, grid)
    if problem is not None:
        return out + [("domain.size", problem)]
    _, ncx, ncy, _ = grid
    out += grid_problem("domain.size", ncx, ncy, "the padded box over the kernel support")
    return out


def field_errors(sc: Scenario) -> list[tuple[str, str]]:
    """Body-force regions, the background pressure and the references of the internal
    flows (they need the set-up their analytic solution is for)."""
    p = sc.sph
    out = []
    for i, b in enumerate(p.body_force):
        x0, y0, x1, y1 = b.region
        if not (x1 > x0 and y1 > y0):
            out.append((f"sph.body_force.{i}.region", f"expected x1 > x0 and y1 > y0, got "
                        f"{b.region}"))
    if p.body_force_mean == "removed" and not p.body_force:
        out.append(("sph.body_force_mean", "expected [[sph.body_force]] regions with "
                    "sph.body_force_mean = \"removed\" (it removes their net part)"))
    if p.background_pressure is not None and not p.transport_velocity:
        out.append(("sph.background_pressure", "expected sph.transport_velocity = true with "
                    "a background pressure (it acts only through the transport velocity)"))
    if p.taylor_green_pressure and p.taylor_green <= 0:
        out.append(("sph.taylor_green_pressure", "expected sph.taylor_green > 0 (it lays on "
                    "that vortex's pressure)"))
    elif p.taylor_green_pressure and sc.domain.size[0] != sc.domain.size[1]:
        out.append(("sph.taylor_green_pressure", f"expected a square box (the vortex's "
                    f"pressure is for W = H), got domain.size = {sc.domain.size}"))
    if p.laminar_correction != "none" and p.viscosity <= 0:
        out.append(("sph.laminar_correction", "expected sph.viscosity > 0 (it normalises "
                    "the laminar term)"))
    case = sc.reference.case if sc.reference is not None else None
    if case in ("taylor_green", "reverse_poiseuille"):
        if not all(sc.domain.periodic):
            out.append(("domain.periodic", f"expected [true, true] for reference.case = "
                        f"\"{case}\" (its analytic solution is for a periodic box), got "
                        f"[{', '.join(str(v).lower() for v in sc.domain.periodic)}]"))
        if p.viscosity <= 0:
            out.append(("sph.viscosity", f"expected a kinematic viscosity > 0 for "
                        f"reference.case = \"{case}\" (the analytic solution is viscous)"))
    if case == "taylor_green":
        w, h = sc.domain.size
        if p.taylor_green <= 0:
            out.append(("sph.taylor_green", "expected an amplitude U > 0 for reference.case "
                        "= \"taylor_green\""))
        if w != h:
            out.append(("domain.size", f"expected a square box for reference.case = "
                        f"\"taylor_green\", got {sc.domain.size}"))
    if case == "reverse_poiseuille" and not p.body_force:
        out.append(("sph.body_force", "expected body-force regions for reference.case = "
                    "\"reverse_poiseuille\" (the flow they drive is the reference)"))
    return out


AXES = (("x", ("left", "right")), ("y", ("bottom", "top")))


def periodic_errors(sc: Scenario) -> list[tuple[str, str]]:
    """A periodic axis: no wall on its sides, a length of whole spacings (the lattice
    continues across the sides at dx), obstacles inside the box along it (their wall
    particles must lie in the grid, which spans the box length exactly)."""
    out = []
    dx = sc.simulation.spacing
    for d, (axis, sides) in enumerate(AXES):
        if not sc.domain.periodic[d]:
            continue
        lined = [s for s in sides if s in sc.sph.walls]
        if lined:
            out.append(("sph.walls", f"expected no wall on the sides of periodic axis {axis} "
                        f"(domain.periodic), got {', '.join(lined)}"))
        length = sc.domain.size[d]
        if dx is not None and length > 0:
            cells = length / dx
            if abs(cells - round(cells)) > 1e-6 * max(1.0, cells):
                out.append(("domain.size", f"expected a periodic length along {axis} that is "
                            f"a whole number of simulation.spacing = {dx:g}, got "
                            f"{length:g} ({cells:.6g} spacings)"))
        for i, o in enumerate(sc.obstacles):
            lo, hi = ((o.region[d], o.region[d + 2]) if o.shape == "rectangle"
                      else (o.center[d] - o.radius, o.center[d] + o.radius))
            if lo < 0 or hi > length:
                out.append((f"obstacles.{i}", f"expected an obstacle inside the box along "
                            f"periodic axis {axis} [0, {length:g}], got [{lo:g}, {hi:g}]"))
    return out


def wall_problems(sc: Scenario) -> list[tuple[str, str]]:
    """Wall particles the model would build, bounded before it builds them: the layers
    behind the box sides, the lattice of a rectangle obstacle (its band is cut from it)
    and the rings of a circle."""
    dx = sc.simulation.spacing
    w, h = sc.domain.size
    layers = wall_layers(sc)
    out = []
    sides = 2 * layers * (w / dx + h / dx + 2 * layers)
    if not sides <= MAX_PARTICLES:
        out.append(("simulation.spacing", f"expected at most {MAX_PARTICLES} wall particles "
                    f"along the box sides ({layers} layers), got about {fmt(sides)}"))
    pad = (layers + 1) * dx
    for i, o in enumerate(sc.obstacles):
        box = o.region if o.shape == "rectangle" else \
            [o.center[0] - o.radius, o.center[1] - o.radius, o.center[0] + o.radius,
             o.center[1] + o.radius]
        if not (box[0] < w + pad and box[2] > -pad and box[1] < h + pad and box[3] > -pad):
            out.append((f"obstacles.{i}", f"expected an obstacle that reaches into the box "
                        f"and its wall layers [{fmt(-pad)}, {fmt(-pad)}, {fmt(w + pad)}, "
                        f"{fmt(h + pad)}] (its wall particles would lie outside the "
                        f"neighbour grid), got one within [{', '.join(fmt(v) for v in box)}]"))
            continue
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            sites = max(1.0, (x1 - x0) / dx) * max(1.0, (y1 - y0) / dx)
            if not sites <= 4 * MAX_PARTICLES:
                out.append((f"obstacles.{i}.region", f"expected a rectangle of at most "
                            f"{4 * MAX_PARTICLES} lattice sites at simulation.spacing "
                            f"(its wall band is cut from them), got about {fmt(sites)}"))
        else:
            ring = layers * (2 * math.pi * o.radius / dx + 1)
            if not ring <= MAX_PARTICLES:
                out.append((f"obstacles.{i}.radius", f"expected a circle of at most "
                            f"{MAX_PARTICLES} wall particles at simulation.spacing, got "
                            f"about {fmt(ring)}"))
    return out


def wall_key_errors(sc: Scenario) -> list[tuple[str, str]]:
    """sph.wall_slip, sph.wall_velocity and sph.wall_motion: no-slip needs the laminar term;
    a side's velocity is tangential and on a lined side; a motion has both an amplitude
    and a frequency."""
    p = sc.sph
    out = []
    if p.wall_slip == "no_slip" and p.viscosity == 0:
        out.append(("sph.wall_slip", "expected sph.viscosity > 0 with wall_slip = \"no_slip\" "
                    "(it sets the walls in the laminar term), got viscosity = 0"))
    for k, side in enumerate(SIDES):
        vel = getattr(p.wall_velocity, side)
        if vel == [0.0, 0.0]:
            continue
        normal = vel[0] if side in ("left", "right") else vel[1]
        if side not in p.walls:
            out.append((f"sph.wall_velocity.{side}", f"expected a side in sph.walls "
                        f"{list(p.walls)} (an open side has no wall particles), got velocity "
                        f"{vel} on the open {side} side"))
        elif normal != 0:
            axis = "x" if side in ("left", "right") else "y"
            out.append((f"sph.wall_velocity.{side}", f"expected a velocity along the {side} "
                        f"wall (its {axis} component 0: the wall stays in place; a moving "
                        f"tank is sph.wall_motion), got {vel} m/s"))
    m = p.wall_motion
    moving_a = any(a != 0 for a in m.amplitude)
    if moving_a and m.frequency == 0:
        out.append(("sph.wall_motion.frequency", f"expected a frequency > 0 (Hz) with "
                    f"sph.wall_motion.amplitude = {m.amplitude} m, got 0"))
    elif m.frequency > 0 and not moving_a:
        out.append(("sph.wall_motion.amplitude", f"expected a non-zero amplitude (m) with "
                    f"sph.wall_motion.frequency = {m.frequency:g} Hz, got [0, 0]"))
    elif moving_a and any(sc.domain.periodic):
        out.append(("sph.wall_motion", "expected a tank without periodic axes "
                    "(domain.periodic): a moving tank's walls are placed in a padded box"))
    return out


def cavity_key_errors(sc: Scenario) -> list[tuple[str, str]]:
    """reference.case = "cavity" compares with Ghia et al.'s Re = 100 square cavity: a
    square box, a lid velocity along +x, Re = U L / nu = 100 within 1 %."""
    w, h = sc.domain.size
    lid = sc.sph.wall_velocity.top[0]
    nu = sc.sph.viscosity
    if w != h:
        return [("domain.size", f"expected a square box for reference.case = \"cavity\", got "
                 f"[{w:g}, {h:g}]")]
    if lid <= 0:
        return [("sph.wall_velocity.top", f"expected a lid moving along +x ([U, 0], U > 0) for "
                 f"reference.case = \"cavity\", got {sc.sph.wall_velocity.top}")]
    re = lid * w / nu if nu > 0 else math.inf
    if not abs(re / CAVITY_RE - 1) <= 0.01:
        return [("sph.viscosity", f"expected Re = U L / nu = {CAVITY_RE:g} (Ghia et al.'s "
                 f"table) within 1 % for reference.case = \"cavity\", got {fmt(re)} (nu = "
                 f"{fmt(nu)} m^2/s)")]
    return []


def poiseuille_key_errors(sc: Scenario) -> list[tuple[str, str]]:
    """reference.case = "poiseuille": plates at the bottom and top (no-slip), periodic in
    x, a body force along x only, a viscosity."""
    p = sc.sph
    if list(sc.domain.periodic) != [True, False]:
        return [("domain.periodic", f"expected [true, false] (periodic along the plates) for "
                 f"reference.case = \"poiseuille\", got {list(sc.domain.periodic)}")]
    if sorted(p.walls) != ["bottom", "top"] or p.wall_slip != "no_slip":
        return [("sph.walls", f"expected the plates as no-slip bottom and top walls "
                 f"(walls = [\"bottom\", \"top\"], wall_slip = \"no_slip\") for "
                 f"reference.case = \"poiseuille\", got {list(p.walls)}, {p.wall_slip}")]
    if p.gravity[0] == 0 or p.gravity[1] != 0:
        return [("sph.gravity", f"expected a body force along x only ([F, 0], F != 0) for "
                 f"reference.case = \"poiseuille\", got {list(p.gravity)}")]
    return []


def dataset_walls(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The wall particles of a dataset export (sph.dataset_walls) and their kinds (1 at
    rest, 2 a side with a wall_velocity: LagrangeBench's MOVING_WALL). first_layer: the
    particles less than dx behind every lined side they are behind (the ring next to the
    fluid, corners included; obstacles' first band likewise), and a moving side's whole first
    row, its corner columns too (LagrangeBench's LDC generator keeps them: 2,708 = 2,500
    fluid + 208)."""
    x, side = box_walls(sc, sound_speed(sc)[0])
    dx = sc.simulation.spacing
    w, h = sc.domain.size
    moving = np.array([getattr(sc.sph.wall_velocity, k) != [0.0, 0.0] for k in SIDES]
                      + [False])[side]
    if tank_motion(sc) is not None:  # a moving tank: every wall moves (ExportFacts.wall_offsets)
        moving = np.ones(len(x), bool)
    kinds = np.where(moving, 2, 1)
    if sc.sph.dataset_walls == "all":
        return x, kinds
    behind = np.stack([-x[:, 0], x[:, 0] - w, -x[:, 1], x[:, 1] - h], 1)
    depth = np.max(behind, axis=1)  # Chebyshev depth behind the box (corners: both sides)
    row = np.zeros(len(x))
    for k in range(len(SIDES)):
        row = np.where(side == k, behind[:, k], row)
    inside = side == len(SIDES)
    first = np.where(inside, obstacle_depth(sc, x) < dx, depth < dx)
    first |= moving & (row < dx)
    return x[first], kinds[first]


def site_errors(sc: Scenario, chunk: int = 1_000_000) -> list[tuple[str, str]]:
    """A block whose every lattice site lies in an obstacle (the model drops the sites
    within dx/2 of one) would start with no particle."""
    if not sc.obstacles:
        return []
    dx = sc.simulation.spacing
    out = []
    for i, b in enumerate(sc.fluid):
        x0, y0, _, _ = b.region
        nx, ny = lattice_shape(b.region, dx)
        kept = 0
        for start in range(0, nx * ny, chunk):
            k = np.arange(start, min(nx * ny, start + chunk))
            pts = np.stack([x0 + (k % nx + 0.5) * dx, y0 + (k // nx + 0.5) * dx], axis=1)
            kept += int(np.count_nonzero(~inside_obstacles(sc, pts, 0.5 * dx)))
            if kept:
                break
        if nx * ny and not kept:
            out.append((f"fluid.{i}.region", f"expected a block with lattice sites outside "
                        f"the obstacles, but all {nx * ny} lie within simulation.spacing / 2 "
                        f"of an obstacle"))
    return out


def _leak_fraction(tr, sc: Scenario, n0: int) -> float:
    """The largest `leaks` observable (fluid centres deeper than dx/2 into a wall or an
    obstacle) over the frames, as a fraction of the particles."""
    leaks = np.asarray(tr.observable("leaks")[1], np.float64)
    return float(leaks.max()) / max(1, n0)


class WCSPHSpec(ModelSpec):
    name = "wcsph"
    summary = "weakly compressible SPH in SI units ([sph] table)"
    sections = {
        "sph": (SPH, F(SPH(), "WCSPH parameters (model = \"wcsph\").")),
        "reference": (Reference | None, F(None, "Validation reference of the scene "
                                                "([reference]).")),
    }
    owned_keys = (("sph", None), ("reference", None), ("simulation", "t_end"),
                  ("simulation", "spacing"), ("output", "interval"))
    output_fields = FIELDS
    units = UNITS
    periodic = True
    knobs = {"sph.cfl": Knob("min", float, "cfl"), "sph.dt": Knob("min", float, "dt")}

    # --- scenario ----------------------------------------------------------------------
    def check(self, sc: Scenario) -> list[tuple[str, str]]:
        out: list[tuple[str, str]] = []
        sim = sc.simulation
        w, h = sc.domain.size
        dx = sim.spacing
        if dx is None:
            out.append(("simulation.spacing", "expected a particle spacing (m) for "
                        "simulation.model = \"wcsph\""))
        if sim.t_end is None and sim.steps is None:
            out.append(("simulation.t_end", "expected t_end (s) or steps for "
                        "simulation.model = \"wcsph\""))
        if sim.precision != "float64":
            out.append(("simulation.precision", "expected \"float64\" (the wcsph kernels "
                        f"compute in float64), got \"{sim.precision}\""))
        if "output_every" in sim.model_fields_set and sc.output.interval is not None:
            out.append(("simulation.output_every", "expected either output.interval or "
                        "simulation.output_every, not both"))
        bad = [f for f in sc.output.fields if f not in FIELDS]
        if bad:
            out.append(("output.fields", f"expected fields of model \"wcsph\" "
                        f"({', '.join(FIELDS)}), got {', '.join(bad)}"))
        out += periodic_errors(sc)
        out += field_errors(sc)
        p = sc.sph
        # (the default delta is 0 with summation density: params.SPH)
        if p.delta > 0 and p.density != "continuity":
            out.append(("sph.delta", "expected sph.density = \"continuity\" with a density "
                        f"diffusion sph.delta > 0 (summation density has none), got "
                        f"density = \"{p.density}\""))
        # the shifting's coefficients without shifting (at their defaults: a resolved
        # scenario writes every key)
        if p.shifting == "none":
            for key in ("shifting_coefficient", "shifting_tensile"):
                if getattr(p, key) != SPH.model_fields[key].default:
                    out.append((f"sph.{key}", "expected sph.shifting = \"fickian\" with "
                                f"sph.{key} set, got shifting = \"none\""))
        # a resolved scenario (a sweep member's, every output's /parameters) writes every
        # key, sph.cfl at its default too: only a cfl of another value contradicts sph.dt
        if (p.dt is not None and "cfl" in p.model_fields_set
                and p.cfl != SPH.model_fields["cfl"].default):
            out.append(("sph.dt", "expected either sph.dt (fixed) or sph.cfl (adaptive), "
                        "not both"))
        if math.hypot(*p.gravity) == 0 and p.max_velocity is None and p.sound_speed is None \
                and p.taylor_green == 0 and all(math.hypot(*b.velocity) == 0 for b in sc.fluid) \
                and wall_speed(sc) == 0:
            out.append(("sph.sound_speed", "expected sph.sound_speed or sph.max_velocity: "
                        "without gravity, an initial velocity or a moving wall there is no "
                        "speed to derive it from"))
        out += wall_key_errors(sc)
        out += lattice_block_errors(sc, "wcsph")
        if sc.reference is not None and len(sc.fluid) != 1:
            out.append(("reference", "expected exactly one [[fluid]] block (the reference "
                        "case takes its column from it)"))
        if sc.reference is not None and sc.reference.case == "cavity":
            out += cavity_key_errors(sc)
        if sc.reference is not None and sc.reference.case == "poiseuille":
            out += poiseuille_key_errors(sc)
        return out

    def check_values(self, sc: Scenario) -> list[tuple[str, str]]:
        """A pressure scale or stored values beyond their precision; blocks inside
        obstacles."""
        outp = sc.output
        fields = set(outp.fields)
        out = []

        def limit(field: str) -> float:
            lim = FLOAT_MAX[sc.simulation.precision]
            return min(lim, FLOAT_MAX[outp.precision]) if field in fields else lim

        p = sc.sph
        c0, v_max = sound_speed(sc)
        scale = p.rest_density * c0 * c0 / p.gamma
        driver = _pressure_driver(sc)
        if not math.isfinite(scale):
            out.append((driver, f"expected a pressure scale rho0 c0^2 / gamma within float64 "
                        f"range, got {fmt(p.rest_density)} x {fmt(c0)}^2 / {fmt(p.gamma)}"))
            return out
        if "density" in fields and DENSITY_MARGIN * p.rest_density > limit("density"):
            out.append(("sph.rest_density", f"expected densities that fit output.precision = "
                        f"\"{outp.precision}\" ({DENSITY_MARGIN:g} rho0 <= "
                        f"{fmt(limit('density'))}), got rho0 = {fmt(p.rest_density)}"))
        if "pressure" in fields and scale > limit("pressure"):
            out.append((driver, f"expected pressures that fit output.precision = "
                        f"\"{outp.precision}\" (rho0 c0^2 / gamma <= "
                        f"{fmt(limit('pressure'))}), got {fmt(scale)}"))
        if not out:
            out.extend(derived_problems(sc))
        if not out:
            out.extend(site_errors(sc))
        return out

    def block_spacing(self, sc: Scenario, block) -> float | None:
        return sc.simulation.spacing

    # --- what it builds ----------------------------------------------------------------
    def build(self, sc: Scenario) -> WCSPHModel:
        return WCSPHModel(sc)

    def lattices(self, sc: Scenario) -> list[Lattice]:
        dx = float(sc.simulation.spacing)
        shape = hexagonal_shape if sc.sph.lattice == "hexagonal" else lattice_shape
        out = []
        for b in sc.fluid:
            nx, ny = shape(b.region, dx)
            out.append(Lattice(nx * ny, dx, nx, ny))
        return out

    def wall_count(self, sc: Scenario) -> int:
        """Wall particles (built when few, else counted by formula; the square layers'
        formula for the hexagonal walls too, which have about as many)."""
        count = wall_particle_count(sc, wall_layers(sc))
        if sc.sph.lattice == "hexagonal" and sc.fluid and count < 2_000_000:
            return int(box_walls(sc, sound_speed(sc)[0])[0].shape[0])
        return count

    def reach(self, sc: Scenario) -> float:
        return geometry(sc)[1]

    def spacing(self, sc: Scenario) -> float:
        return float(sc.simulation.spacing)

    def observables(self, sc: Scenario) -> tuple[str, ...]:
        return observables_for(sc)

    def run_facts(self, sc: Scenario) -> dict:
        return {"kernel": sc.sph.kernel, "spacing": sc.simulation.spacing}

    def length_text(self, sc: Scenario) -> str:
        sim = sc.simulation
        return f"t_end {sim.t_end:g} s" if sim.t_end is not None else f"{sim.steps} steps"

    # --- cost, rendering, export, studies ----------------------------------------------
    def cost(self, sc: Scenario, n: int, n_walls: int) -> CostFacts:
        # Work per step besides the fluid particles' (1 thread, 2026-12-14: 100 fluid
        # particles in strips and squares of 2.4e3-2.4e5 wall particles and 6e3-3.9e5 grid
        # cells, least squares, each point within 15 %): a wall particle's pressure
        # extrapolation 1.65e-8 s (any kernel), a cell of the grid's counting sort 1.7e-9 s
        rate_wall, rate_cell = 1.65e-8, 1.7e-9
        sim = sc.simulation
        dt = time_step(sc)
        cap = 2**62  # "more than can be run": absurd inputs give the guard a number

        def count(x: float) -> int:  # whole steps for x steps' worth of time
            return min(cap, math.ceil(x - 1e-9)) if math.isfinite(x) else cap

        def per(t: float) -> float:  # steps' worth of t seconds
            return t / dt if dt > 0 else math.inf

        interval = sc.output.interval
        if sim.t_end is not None and interval is not None:
            # the step is shortened to land on every output time: an interval takes
            # ceil(interval / dt) steps (at least one), and each ends with a frame
            whole = sim.t_end / interval + 1e-9
            n_int = min(cap, math.floor(whole)) if math.isfinite(whole) else cap
            rest = sim.t_end - n_int * interval if n_int < 2**52 else 0.0
            tail = rest > 1e-9 * interval
            each = max(1, count(per(interval)))
            steps = min(cap, n_int * each + (count(per(rest)) if tail else 0))
            frames = min(cap, 1 + n_int + tail)
        elif sim.t_end is not None:
            steps = count(per(sim.t_end))
            frames = None
        else:
            steps = cap if sim.steps is None else sim.steps
            frames = None
        if sim.steps is not None and sim.steps < steps:
            steps = sim.steps
            frames = None if frames is None else min(frames, steps // each + 2)
        if frames is None:
            frames = steps // sim.output_every + 2
        frames = min(frames, steps + 1)
        # obstacles are wall particles: counted per wall particle
        doc = sc.model_dump(mode="python", exclude_none=True)
        doc.pop("randomize", None)
        doc["simulation"]["steps"] = 1
        doc["obstacles"] = []
        dx = sim.spacing
        doc["domain"]["size"] = [30 * dx, 30 * dx]
        doc["fluid"] = [{"region": [0.0, 0.0, 7 * dx, 13 * dx], "velocity": [0.0, 0.0]}]
        doc.pop("reference", None)
        key = ("wcsph", sc.sph.kernel, sc.sph.alpha > 0, sim.spacing, sc.sph.h_factor,
               tuple(sc.sph.walls), sc.sph.density, sc.sph.delta > 0, sc.sph.delta_form,
               sc.sph.viscosity > 0, tuple(sc.domain.periodic), sc.sph.wall_slip,
               wall_speed(sc) > 0, tank_pad(sc)[0] != tank_pad(sc)[1] or wall_speed(sc) > 0,
               bool(sc.sph.body_force), sc.sph.transport_velocity, sc.sph.shifting)
        _, support, pad, _ = geometry(sc)
        _, grid, _ = box_grid(sc, support, n + n_walls, cells_per_support(sc.sph.kernel))
        _, ncx, ncy, _ = grid if grid is not None else (0, 1, 1, 1)
        factor = KERNEL_FACTOR.get(sc.sph.kernel, 1.0) * term_factor(sc.sph)
        return CostFacts(t0=RATE_T0, t1=RATE_T1, factor=factor,
                         steps=steps, substeps=1, frames=frames, dt=dt, open_lattice=True,
                         reach_name="kernel support", calibration=doc, calibration_key=key,
                         grid_bytes=2.0 * 8 * (ncx * ncy + 1),
                         extra_bytes=2.0 * 8 * max(1, min(MAX_CHUNKS, n // 256)),
                         step_seconds=rate_wall * n_walls + rate_cell * ncx * ncy)

    def field_range(self, sc: Scenario, field: str) -> tuple[float, float]:
        """density: rho0 (1 -+ 5 %) (weak compression keeps it within about 1 %, a free
        surface's summation density is lower); speed: 0 to the expected maximum speed;
        pressure: 0 to the hydrostatic pressure rho0 |g| H at the floor (H the highest
        fluid top), or rho0 v_max^2 without gravity."""
        p = sc.sph
        rho0 = p.rest_density
        c0, v_max = sound_speed(sc)
        if field == "density":
            return rho0 * (1.0 - DENSITY_RANGE), rho0 * (1.0 + DENSITY_RANGE)
        if field in ("speed", "velocity"):
            return 0.0, max(1e-9, v_max)
        if field == "pressure":
            top = max(b.region[3] for b in sc.fluid)
            hi = rho0 * math.hypot(*p.gravity) * top or rho0 * v_max * v_max
            return 0.0, max(1e-9, hi)
        return 0.0, 1.0

    def export_facts(self, sc: Scenario) -> ExportFacts:
        """dx = simulation.spacing, gravity = sph.gravity, no margin beyond its wall
        particles (a centre deeper than dx/2 into a wall is a leak); frames land on a time
        interval with an adaptive step."""
        p = sc.sph
        walls = None
        if p.dataset_walls == "first_layer" or wall_speed(sc) > 0:
            walls = functools.partial(dataset_walls, sc)
        # a fixed sph.dt: dt and write_every from the steps (frames must then be evenly
        # spaced in steps, which export checks)
        adaptive = p.dt is None
        terms = [f"artificial viscosity alpha = {p.alpha:g}"]
        if p.viscosity > 0:
            terms.append(f"laminar viscosity nu = {p.viscosity:g} m^2/s")
        if p.transport_velocity:
            terms.append("transport velocity")
        if p.body_force and p.body_force_mean == "removed":
            terms.append("body force minus its mean over the particles (no net momentum)")
        return ExportFacts(
            "wcsph", float(sc.simulation.spacing), tuple(p.gravity), 0.0, p.viscosity,
            f"sphcli wcsph: weakly compressible SPH ({p.kernel} kernel, {', '.join(terms)}), "
            f"SI units", adaptive=adaptive,
            units=("SI: m, s; the solver step is adaptive, so frames are written at a fixed "
                   "interval and write_every = 1" if adaptive else
                   "SI: m, s; a fixed solver step dt, a frame every write_every steps"),
            gravity_note="[wcsph] gravity, in the model's length per time^2",
            periodic=(bool(sc.domain.periodic[0]), bool(sc.domain.periodic[1])),
            body_regions=tuple((tuple(b.region), tuple(b.acceleration))
                               for b in p.body_force),
            dataset_walls=walls,
            wall_offsets=TANK_OBSERVABLES if tank_motion(sc) is not None else None)

    def stability_facts(self, sc: Scenario) -> StabilityFacts:
        return StabilityFacts(length=geometry(sc)[1], leak_fraction=_leak_fraction,
                              leak_limit=0.0, leak_reason="leaks {lf:.3g} of the particles")

    def tradeoff_observable(self, sc: Scenario) -> str:
        if sc.reference is not None and sc.reference.case == "hydrostatic":
            return "hydrostatic_error"
        return "surge_front"

    def external_reference(self, sc: Scenario) -> ExternalReference | None:
        """The [reference] cases: the analytic hydrostatic profile (hydrostatic_error is
        already the error), the dam-break experiments for the leading edge (surge_front)."""
        case = sc.reference.case if sc.reference is not None else None
        if case == "hydrostatic":
            return ExternalReference("hydrostatic_error", "value",
                                     "the analytic hydrostatic profile rho0 |g| (H - y)",
                                     "analytic_profile", exact=True)
        if case == "dam_break":
            x0, _, x1, _ = sc.fluid[0].region
            return ExternalReference("surge_front", "dam_break_front",
                                     "Martin & Moyce 1952 (both columns)", "martin_moyce_1952",
                                     (x1 - x0, math.hypot(*sc.sph.gravity)))
        return None


SPEC = WCSPHSpec()
