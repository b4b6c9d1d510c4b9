"""The DFSPH model's spec: its table, checks, what it builds, cost, ranges, export and
stability facts (docs/models/dfsph.md)."""

from __future__ import annotations

import math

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
from sphcli.models.dfsph import kernels as K
from sphcli.models.dfsph.model import (
    CELLS_PER_PARTICLE,
    CELLS_PER_SUPPORT,
    UNITS,
    DFSPHModel,
    geometry,
    observables_for,
    parameter_vector,
    velocity_scale,
)
from sphcli.models.dfsph.params import DFSPH, H_FACTOR
from sphcli.models.walls import wall_particle_count
from sphcli.numerics.grid import grid_shape
from sphcli.numerics.sph_kernels import KERNEL_IDS, lattice_sum
from sphcli.scenario.checks import lattice_block_errors
from sphcli.scenario.geometry import inside_obstacles, lattice_shape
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
# the [sph] keys that mean the same here as in wcsph (the rest of [sph] is wcsph's alone)
SHARED_SPH = ("kernel", "h_factor", "rest_density", "alpha", "gravity", "walls")
# Rate table (1 thread): seconds per fluid particle and step = T0 + T1 x neighbours. From
# benchmarks/bench_dfsph.py's breakdown (2026-12-18, dam break dx 0.02, h = 1.3 dx, 5000
# particles, 19.1 pairs per particle, tolerance 1e-4, each part the median of 50 calls):
# neighbourhood 2.2 ms, non-pressure accelerations 0.4 ms, one solver iteration 0.37 ms,
# 13.0 + 1.0 iterations plus 2 warm-start kicks per step: 8.5 ms a step, 1.7e-6 s per
# particle-step, split as wcsph's table into a per-particle and a per-pair part (2026-12-17
# at tolerance 5e-4 and 4.6 + 1.0 iterations: 1.15e-6). (The run itself measured 37 ms a
# step on a 2-core machine at load 10-14, frames included.)
RATE_T0, RATE_T1 = 3.0e-7, 7.3e-8
PASSES_PER_STEP = 1.0
DENSITY_RANGE = 0.02


# The kernels dfsph is validated with. The quintic spline (added for wcsph's Taylor-Green)
# blew up in the tank at 1.3 dx (kinetic energy 4.6e11, dt down to 3e-7 s: a run that never
# ends) and divided by zero at 1.0 dx (2026-12-18, dx 0.05): refused until that is solved.
KERNELS = ("wendland", "cubic", "gaussian", "poly6_spiky")


def time_step(sc: Scenario) -> float:
    """The time step expected at the flow speed v_max (dfsph.dt when fixed)."""
    d = sc.dfsph
    if d.dt is not None:
        return d.dt
    h, _, _, _ = geometry(sc)
    c, v_max = velocity_scale(sc)
    dx = sc.simulation.spacing
    with np.errstate(all="ignore"):
        dt = np.float64(d.dt_max)
        if v_max > 0:
            dt = min(dt, np.float64(d.cfl) * dx / np.float64(v_max))
        g = math.hypot(*sc.sph.gravity)
        if g > 0:
            dt = min(dt, np.float64(d.cfl) * np.sqrt(dx / np.float64(g)))
        if sc.sph.alpha > 0:
            dt = min(dt, np.float64(h) / (np.float64(sc.sph.alpha) * np.float64(c)))
    return float(dt)


def derived_problems(sc: Scenario) -> list[tuple[str, str]]:
    """What a run computes from the scenario, checked before anything is built: the
    kernel parameters, the mass, positions, speeds, the step count and the grid."""
    sim, p, outp = sc.simulation, sc.sph, sc.output
    dx = sim.spacing
    kid = KERNEL_IDS[p.kernel]
    h, support, pad, layers = geometry(sc)
    if not (math.isfinite(support) and h * h > 0 and (h * h) ** 4 > 0):
        return [("simulation.spacing", f"expected a spacing whose smoothing length h and "
                 f"its powers are finite and above 0 in float64, got {fmt(dx)}")]
    with np.errstate(all="ignore"):
        try:
            ls = np.float64(lattice_sum(kid, h, dx))
            mass = np.float64(p.rest_density) / ls
            prm = parameter_vector(sc, kid, np.float64(h), mass)
        except (ZeroDivisionError, OverflowError):
            return [("simulation.spacing", f"expected a spacing whose kernel normalisation "
                     f"({p.kernel}) is finite and above 0 in float64, got {fmt(dx)}")]
    if not np.all(np.isfinite(prm)) or prm[K.P_SIGMA] == 0 or prm[K.P_SIGMA_D] == 0:
        return [("simulation.spacing", f"expected a spacing whose kernel parameters are "
                 f"finite and non-zero in float64, got {fmt(dx)}")]
    if not (np.isfinite(mass) and mass > 0 and np.isfinite(mass * mass) and mass * mass > 0):
        return [("sph.rest_density", f"expected a particle mass rho0 / sum W whose square "
                 f"is finite and above 0 in float64, got {fmt(p.rest_density)} (mass = "
                 f"{fmt(mass)})")]
    out: list[tuple[str, str]] = []
    w, hgt = sc.domain.size
    extent = max([w, hgt] + [abs(v) for b in sc.fluid for v in b.region]
                 + [max(abs(v) for v in o.region) if o.shape == "rectangle"
                    else max(abs(c) for c in o.center) + o.radius for o in sc.obstacles])
    out += position_problem(sc, extent, pad, "simulation.spacing",
                            "the wall layers behind the box sides")
    n = sum(b.count for b in SPEC.lattices(sc))
    speeds = [(f"fluid.{i}.velocity", math.sqrt(2.0) * (b.jitter or 0.0)
               + math.hypot(*b.velocity)) for i, b in enumerate(sc.fluid)]
    out += speed_problems(sc, speeds, n, float(mass))
    if out:
        return out
    d = sc.dfsph
    if d.dt_min is not None and d.dt_min >= d.dt_max:
        return [("dfsph.dt_min", f"expected a floor below dfsph.dt_max = {fmt(d.dt_max)} s, "
                 f"got {fmt(d.dt_min)} s")]
    dt = time_step(sc)
    if not (math.isfinite(dt) and dt > 0):
        return [("dfsph.dt_max", f"expected a time step that is finite and above 0, got "
                 f"dt = {fmt(dt)}")]
    if sim.t_end is not None:
        steps = sim.t_end / dt
        if sim.steps is None and steps > MAX_STEPS:
            out.append(("simulation.t_end", f"expected a run of at most {MAX_STEPS:.3g} "
                        f"steps (t_end / dt, dt = {fmt(dt)} s), got {fmt(steps)} steps"))
        elif not steps <= INT64_SAFE:
            out.append(("simulation.t_end", f"expected t_end / dt <= {fmt(INT64_SAFE)}, got "
                        f"{fmt(steps)}"))
        if outp.interval is not None and not sim.t_end / outp.interval <= MAX_FRAMES:
            out.append(("output.interval", f"expected at most {MAX_FRAMES:.3g} frames "
                        f"(t_end / interval), got {fmt(sim.t_end / outp.interval)}"))
    if out:
        return out
    layers_sides = 2 * layers * (w / dx + hgt / dx + 2 * layers)
    if not layers_sides <= MAX_PARTICLES:
        return [("simulation.spacing", f"expected at most {MAX_PARTICLES} wall particles "
                 f"along the box sides ({layers} layers), got about {fmt(layers_sides)}")]
    n_walls = SPEC.wall_count(sc)
    _, ncx, ncy, _ = grid_shape(w + 2 * pad, hgt + 2 * pad, support, n + n_walls,
                                CELLS_PER_SUPPORT, CELLS_PER_PARTICLE)
    out += grid_problem("domain.size", ncx, ncy, "the padded box over the kernel support")
    return out


def site_errors(sc: Scenario) -> list[tuple[str, str]]:
    """A block whose every lattice site lies within dx/2 of an obstacle builds nothing."""
    dx = sc.simulation.spacing
    out = []
    for i, b in enumerate(sc.fluid):
        if not sc.obstacles:
            break
        x0, y0, _, _ = b.region
        nx, ny = lattice_shape(b.region, dx)
        if nx * ny > 4_000_000:
            continue
        k = np.arange(nx * ny)
        pts = np.stack([x0 + (k % nx + 0.5) * dx, y0 + (k // nx + 0.5) * dx], axis=1)
        if nx * ny and not np.any(~inside_obstacles(sc, pts, 0.5 * dx)):
            out.append((f"fluid.{i}.region", f"expected a block with lattice sites outside "
                        f"the obstacles, but all {nx * ny} lie within simulation.spacing / 2 "
                        f"of an obstacle"))
    return out


def _leak_fraction(tr, sc: Scenario, n0: int) -> float:
    """The largest `leaks` observable over the frames, as a fraction of the particles."""
    leaks = np.asarray(tr.observable("leaks")[1], np.float64)
    return float(leaks.max()) / max(1, n0)


class DFSPHSpec(ModelSpec):
    name = "dfsph"
    summary = "divergence-free SPH (Bender & Koschier) in SI units ([dfsph] and shared [sph] keys)"
    sections = {"dfsph": (DFSPH, F(DFSPH(), "DFSPH solver parameters (model = \"dfsph\")."))}
    owned_keys = (("dfsph", None), ("reference", None), ("simulation", "t_end"),
                  ("simulation", "spacing"), ("output", "interval")) + tuple(
        ("sph", k) for k in SHARED_SPH)
    output_fields = FIELDS
    units = UNITS
    knobs = {"dfsph.tolerance": Knob("min", float, "tolerance"),
             "dfsph.cfl": Knob("min", float, "cfl")}

    # --- scenario ----------------------------------------------------------------------
    def resolve_defaults(self, sc: Scenario) -> None:
        """sph.h_factor not given: dfsph's own (params.H_FACTOR, 1.3 for every kernel), not
        the [sph] table's (wcsph's kernel default, Wendland 2 dx); sph.alpha likewise. Set in
        place (the table is frozen) and not marked as given; the resolved scenario writes
        them."""
        if "h_factor" not in sc.sph.model_fields_set:
            object.__setattr__(sc.sph, "h_factor", H_FACTOR)
        # alpha not given: the [sph] field's own default, not wcsph's kernel default (its
        # KERNEL_TERMS raise it for the cubic and quintic tanks)
        if "alpha" not in sc.sph.model_fields_set:
            object.__setattr__(sc.sph, "alpha", type(sc.sph).model_fields["alpha"].default)

    def check(self, sc: Scenario) -> list[tuple[str, str]]:
        out: list[tuple[str, str]] = []
        sim = sc.simulation
        w, h = sc.domain.size
        dx = sim.spacing
        if dx is None:
            out.append(("simulation.spacing", "expected a particle spacing (m) for "
                        "simulation.model = \"dfsph\""))
        if sim.t_end is None and sim.steps is None:
            out.append(("simulation.t_end", "expected t_end (s) or steps for "
                        "simulation.model = \"dfsph\""))
        if sim.precision != "float64":
            out.append(("simulation.precision", "expected \"float64\" (the dfsph kernels "
                        f"compute in float64), got \"{sim.precision}\""))
        if "output_every" in sim.model_fields_set and sc.output.interval is not None:
            out.append(("simulation.output_every", "expected either output.interval or "
                        "simulation.output_every, not both"))
        bad = [f for f in sc.output.fields if f not in FIELDS]
        if bad:
            out.append(("output.fields", f"expected fields of model \"dfsph\" "
                        f"({', '.join(FIELDS)}), got {', '.join(bad)}"))
        d = sc.dfsph
        # a sweep member is the resolved scenario, which writes every default: only a cfl
        # other than the default conflicts with a fixed dt
        if d.dt is not None and "cfl" in d.model_fields_set \
                and d.cfl != DFSPH.model_fields["cfl"].default:
            out.append(("dfsph.dt", "expected either dfsph.dt (fixed) or dfsph.cfl "
                        "(adaptive), not both"))
        if d.min_iterations > d.max_iterations:
            out.append(("dfsph.min_iterations", f"expected at most dfsph.max_iterations = "
                        f"{d.max_iterations}, got {d.min_iterations}"))
        if sc.sph.alpha > 0 and d.max_velocity is None and math.hypot(*sc.sph.gravity) == 0 \
                and all(math.hypot(*b.velocity) == 0 for b in sc.fluid):
            out.append(("dfsph.max_velocity", "expected dfsph.max_velocity with sph.alpha > 0: "
                        "without gravity or an initial velocity there is no speed to scale "
                        "the viscosity by"))
        if sc.sph.kernel not in KERNELS:
            out.append(("sph.kernel", f"expected one of {', '.join(KERNELS)} for "
                        f"simulation.model = \"dfsph\", got \"{sc.sph.kernel}\" (dfsph's "
                        "solve with it is not validated: docs/models/dfsph.md)"))
        out += lattice_block_errors(sc, "dfsph")
        if sc.reference is not None and len(sc.fluid) != 1:
            out.append(("reference", "expected exactly one [[fluid]] block (the reference "
                        "case takes its column from it)"))
        return out

    def check_values(self, sc: Scenario) -> list[tuple[str, str]]:
        """Stored values beyond their precision, then what the run derives; blocks inside
        obstacles."""
        outp = sc.output
        lim = min(FLOAT_MAX[sc.simulation.precision], FLOAT_MAX[outp.precision])
        out = []
        if "density" in outp.fields and 2.0 * sc.sph.rest_density > lim:
            out.append(("sph.rest_density", f"expected densities that fit output.precision = "
                        f"\"{outp.precision}\" (2 rho0 <= {fmt(lim)}), got rho0 = "
                        f"{fmt(sc.sph.rest_density)}"))
        if not out:
            out.extend(derived_problems(sc))
        if not out:
            out.extend(site_errors(sc))
        return out

    def block_spacing(self, sc: Scenario, block) -> float | None:
        return sc.simulation.spacing

    # --- what it builds ----------------------------------------------------------------
    def build(self, sc: Scenario) -> DFSPHModel:
        return DFSPHModel(sc)

    def lattices(self, sc: Scenario) -> list[Lattice]:
        dx = float(sc.simulation.spacing)
        out = []
        for b in sc.fluid:
            nx, ny = lattice_shape(b.region, dx)
            out.append(Lattice(nx * ny, dx, nx, ny))
        return out

    def wall_count(self, sc: Scenario) -> int:
        """Wall particles (built when few, else counted by formula)."""
        return wall_particle_count(sc, geometry(sc)[3])

    def reach(self, sc: Scenario) -> float:
        return geometry(sc)[1]

    def spacing(self, sc: Scenario) -> float:
        return float(sc.simulation.spacing)

    def observables(self, sc: Scenario) -> tuple[str, ...]:
        return observables_for(sc)

    def run_facts(self, sc: Scenario) -> dict:
        d = sc.dfsph
        return {"kernel": sc.sph.kernel, "spacing": sc.simulation.spacing,
                "tolerance": d.tolerance, "divergence_tolerance": d.divergence_tolerance}

    def length_text(self, sc: Scenario) -> str:
        sim = sc.simulation
        return f"t_end {sim.t_end:g} s" if sim.t_end is not None else f"{sim.steps} steps"

    # --- cost, rendering, export, studies ----------------------------------------------
    def cost(self, sc: Scenario, n: int, n_walls: int) -> CostFacts:
        sim = sc.simulation
        dt = time_step(sc)
        cap = 2**62

        def count(x: float) -> int:
            return min(cap, math.ceil(x - 1e-9)) if math.isfinite(x) else cap

        interval = sc.output.interval
        if sim.t_end is not None:
            steps = count(sim.t_end / dt)
            if interval is not None:  # each interval ends on a shortened step
                n_int = count(sim.t_end / interval)
                steps = min(cap, steps + n_int)
                frames = min(cap, n_int + 1)
            else:
                frames = None
        else:
            steps = cap if sim.steps is None else sim.steps
            frames = None
        if sim.steps is not None and sim.steps < steps:
            steps = sim.steps
            frames = None
        if frames is None:
            frames = steps // sim.output_every + 2
        frames = min(frames, steps + 1)
        doc = sc.model_dump(mode="python", exclude_none=True)
        doc.pop("randomize", None)
        doc.pop("reference", None)
        doc["simulation"]["steps"] = 1
        doc["obstacles"] = []
        dx = sim.spacing
        doc["domain"]["size"] = [30 * dx, 30 * dx]
        doc["fluid"] = [{"region": [0.0, 0.0, 7 * dx, 13 * dx], "velocity": [0.0, 0.0]}]
        doc["sph"] = {k: doc["sph"][k] for k in SHARED_SPH if k in doc.get("sph", {})}
        key = ("dfsph", sc.sph.kernel, sc.sph.alpha > 0, dx, sc.sph.h_factor,
               tuple(sc.sph.walls))
        w, h = sc.domain.size
        _, support, pad, _ = geometry(sc)
        _, ncx, ncy, _ = grid_shape(w + 2 * pad, h + 2 * pad, support, n + n_walls,
                                    CELLS_PER_SUPPORT, CELLS_PER_PARTICLE)
        return CostFacts(t0=RATE_T0 * PASSES_PER_STEP, t1=RATE_T1 * PASSES_PER_STEP,
                         factor=3.0 if sc.sph.kernel == "gaussian" else 1.0, steps=steps,
                         substeps=1, frames=frames, dt=dt, open_lattice=True,
                         reach_name="kernel support", calibration=doc, calibration_key=key,
                         grid_bytes=2.0 * 8 * (ncx * ncy + 1),
                         extra_bytes=3.0 * 8 * (n // K.BLOCK + 1),
                         step_seconds=1.7e-9 * ncx * ncy)

    def field_range(self, sc: Scenario, field: str) -> tuple[float, float]:
        """density: rho0 (1 -+ 2 %); speed: 0 to the expected maximum; pressure: 0 to
        rho0 |g| H (or rho0 v_max^2 without gravity)."""
        p = sc.sph
        rho0 = p.rest_density
        _, v_max = velocity_scale(sc)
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
        d = sc.dfsph
        return ExportFacts(
            "dfsph", float(sc.simulation.spacing), tuple(sc.sph.gravity), 0.0, 0.0,
            f"sphcli dfsph: divergence-free SPH (Bender & Koschier 2017; {sc.sph.kernel} "
            f"kernel, mean density error tolerance {d.tolerance:g}, artificial viscosity "
            f"alpha = {sc.sph.alpha:g}), SI units", adaptive=True,
            units="SI: m, s; the solver step is adaptive, so frames are written at a fixed "
                  "interval and write_every = 1",
            gravity_note="[sph] gravity, in the model's length per time^2")

    def stability_facts(self, sc: Scenario) -> StabilityFacts:
        return StabilityFacts(length=geometry(sc)[1], leak_fraction=_leak_fraction,
                              leak_limit=0.0, leak_reason="leaks {lf:.3g} of the particles")

    def tradeoff_observable(self, sc: Scenario) -> str:
        if sc.reference is not None and sc.reference.case == "hydrostatic":
            return "hydrostatic_error"
        return "surge_front"

    def external_reference(self, sc: Scenario) -> ExternalReference | None:
        """The [reference] cases, as wcsph's (the same observables, so a ladder that varies
        simulation.model measures every rung against one reference)."""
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

    def benchmark_document(self, n: int, substeps: int = 1,
                           precision: str = "float64") -> dict | None:
        """A tank of about n particles, 1 m wide (dx from n), 20 steps; alpha 0.1 as the
        validation tank (alpha 0 lets the side-wall columns reorganise)."""
        side = max(4, int(round(math.sqrt(n))))
        dx = 1.0 / side
        return {"simulation": {"model": "dfsph", "spacing": dx, "steps": 20,
                               "t_end": 100.0},
                "domain": {"size": [1.0, 1.2]},
                "fluid": [{"region": [0.0, 0.0, 1.0, 1.0]}],
                "sph": {"alpha": 0.1}}


SPEC = DFSPHSpec()
