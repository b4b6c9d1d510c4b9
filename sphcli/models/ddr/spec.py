"""The thesis model's spec: its tables, checks, what it builds, cost, ranges, export and
stability facts (docs/models/ddr.md)."""

from __future__ import annotations

import functools
import math

import numpy as np

from sphcli.models.base import (
    Conserved,
    CostFacts,
    ExportFacts,
    Knob,
    Lattice,
    ModelSpec,
    StabilityFacts,
)
from sphcli.models.ddr import kernels as K
from sphcli.models.ddr.model import (
    CELLS_PER_RADIUS,
    DEFAULT_JITTER,
    DEFAULT_STEPS,
    ENERGY,
    OBSERVABLES,
    DDRModel,
    block_spacing,
    count_lattice,
    parameter_vector,
    rest_spacing,
)
from sphcli.models.ddr.model import COINCIDENT_FRACTION as COINCIDENT
from sphcli.models.ddr.params import DDR, Interaction
from sphcli.numerics.grid import grid_shape
from sphcli.scenario.checks import total_errors
from sphcli.scenario.geometry import box_depth, lattice_shape
from sphcli.scenario.limits import (
    FLOAT_MAX,
    fmt,
    grid_problem,
    position_problem,
    speed_problems,
    where,
)
from sphcli.scenario.schema import F, Scenario

FIELDS = ("velocity", "density", "near_density", "pressure", "near_pressure", "displacement")
# Rate table, seconds per particle-sub-step = T0 + T1 x neighbours at 1 thread. Measured
# 2026-12-13 with benchmarks/bench_estimate.py on this project's machine (2 shared cores,
# Xeon with AVX-512), after the lane-structured pair sums (sphcli/numerics/lanes.py): pools
# of 2e4 particles at radius 6, 9, 12 (41, 90, 159 neighbours: 3.45e-7, 5.37e-7, 7.77e-7 s,
# fitted) without viscosity, whose cost viscosity multiplies by VISCOSITY_FACTOR
# (benchmarks/bench_terms.py: 1.134 / 1.015).
RATE_T0, RATE_T1 = 2.0e-7, 3.64e-9
VISCOSITY_FACTOR = 1.12
# A frame's energy observable (model.energy) gathers the state again in id order, as float64
# (x, v, D, both densities) beside the frame's own copies: the frame's peak, measured with
# tracemalloc on the 4e5-particle pool (velocity, density; 2026-12-18), is 200 B per particle
# over the model's arrays, of which the estimate's frame terms count 104.
FRAME_ENERGY_BYTES = 96.0
CALIBRATION_N = 91  # 7 x 13: a count that no fixed array dimension of the model equals
LEAK_DEPTH = 0.5       # x r past a wall / inside an obstacle
LEAK_FRACTION = 0.01   # of the particles, at any frame
ALL_SIDES = ("left", "right", "bottom", "top")  # penalty walls on every side of the box


def count_spacing(region: list[float], count: int) -> float:
    """sqrt(area / count), the starting spacing of a block given by count (computed so that
    a huge or tiny region neither overflows nor underflows)."""
    x0, y0, x1, y1 = region
    s = float(np.sqrt((x1 - x0) * (y1 - y0) / count))
    if not (math.isfinite(s) and s > 0):
        s = math.sqrt(x1 - x0) * math.sqrt(y1 - y0) / math.sqrt(count)
    return s


def block_count(sc: Scenario, block) -> int:
    if block.count is not None:
        return block.count
    nx, ny = lattice_shape(block.region, block_spacing(sc, block))
    return nx * ny


def nominal_spacing(sc: Scenario) -> float:
    """Mean lattice spacing of the fluid blocks (for rendering radii)."""
    sp = []
    for b in sc.fluid:
        s = block_spacing(sc, b)
        if s is not None:
            sp.append(s)
        else:
            sp.append(count_spacing(b.region, b.count))
    return float(np.mean(sp))


NOT_IN_KERNELS = ("heating_limit", "on_heating")  # the heating criterion: not kernel inputs


def _parameters(sc):
    """(key, value) of every number the ddr kernels take."""
    for name, v in sc.ddr.model_dump().items():
        if name not in NOT_IN_KERNELS:
            yield f"ddr.{name}", v
    yield "domain.size", max(abs(v) for v in sc.domain.size)
    for i, b in enumerate(sc.fluid):
        yield f"fluid.{i}.region", max(abs(v) for v in b.region)
        yield f"fluid.{i}.velocity", max(abs(v) for v in b.velocity)
        if b.jitter is not None:
            yield f"fluid.{i}.jitter", b.jitter
    for i, o in enumerate(sc.obstacles):
        vals = o.region if o.shape == "rectangle" else [*o.center, o.radius]
        yield f"obstacles.{i}", max(abs(v) for v in vals)
    for i, it in enumerate(sc.interactions):
        yield f"interactions.{i}", max(abs(v) for v in [*it.center, it.radius, it.strength,
                                                         *it.velocity])


def _leak_fraction(tr, sc: Scenario, n0: int) -> float:
    """The largest fraction, over the frames, of particles deeper than LEAK_DEPTH r past a
    wall of the box or inside an obstacle."""
    length = sc.ddr.radius
    worst = 0.0
    for k in range(tr.n_frames):
        d = box_depth(sc, tr.positions(k), ALL_SIDES)
        worst = max(worst, float(np.mean(d > LEAK_DEPTH * length)))
    return worst


# the kernel parameters (kernels.P_*): the key each comes from and how a message names it;
# those marked True must not underflow to 0 (they divide, or bound a distance)
PARAMETER_KEYS = {
    K.P_RADIUS: ("ddr.radius", "r", True), K.P_INV_RADIUS: ("ddr.radius", "1/r", True),
    K.P_MAX_DISP: ("ddr.radius", "r/2", True), K.P_OUT_LIMIT: ("ddr.radius", "r", True),
    K.P_COINCIDENT2: ("ddr.radius", f"({COINCIDENT:g} r)^2", True),
    K.P_REST: ("ddr.rest_density", "rho0", False), K.P_K: ("ddr.stiffness", "k", False),
    K.P_KNEAR: ("ddr.near_stiffness", "kn", False),
    K.P_GRAV_DT2: ("ddr.gravity", "G dt^2", False),
    K.P_WALL_DT2: ("ddr.wall_response", "response dt^2", False),
    K.P_OBST_DT2: ("ddr.obstacle_response", "response dt^2", False),
    K.P_SIGMA: ("ddr.viscosity_linear", "sigma", False),
    K.P_BETA: ("ddr.viscosity_quadratic", "beta", False),
    K.P_WIDTH: ("domain.size", "width", False), K.P_HEIGHT: ("domain.size", "height", False),
}


def _value(sc: Scenario, key: str) -> float:
    table, name = key.split(".")
    value = getattr(getattr(sc, table), name)
    return max(abs(v) for v in value) if isinstance(value, list) else value


def block_speed(b) -> float:
    """The largest initial speed of a block: jitter in each component plus its velocity."""
    jitter = DEFAULT_JITTER if b.jitter is None else b.jitter
    return math.sqrt(2.0) * jitter + math.hypot(*b.velocity)


def derived_problems(sc: Scenario, n: int) -> list[tuple[str, str]]:
    """What a run computes from the scenario, checked before anything is built: the kernel
    parameters (finite in the compute precision; the radius's not underflowing to 0),
    positions and initial speeds that fit where they are computed and stored, the kinetic
    energy in float64, the pointers' rows and the neighbour grid's size."""
    sim = sc.simulation
    prec = sim.precision
    out: list[tuple[str, str]] = []
    try:
        prm64 = parameter_vector(sc, np.float64)
    except OverflowError:  # (1e-6 r)^2 in Python floats
        return [("ddr.radius", f"expected a radius whose kernel parameters fit float64 "
                 f"(({COINCIDENT:g} r)^2 <= {fmt(FLOAT_MAX['float64'])}), got "
                 f"{fmt(sc.ddr.radius)}")]
    with np.errstate(all="ignore"):  # an overflow in the cast is what is checked
        prm = prm64.astype(prec)
    seen = set()
    for idx, (key, name, nonzero) in PARAMETER_KEYS.items():
        if key in seen:
            continue
        got = fmt(_value(sc, key))
        if not (np.isfinite(prm64[idx]) and np.isfinite(prm[idx])):
            out.append((key, f"expected a value whose kernel parameter {name} fits "
                        f"simulation.precision = \"{prec}\" (<= {fmt(FLOAT_MAX[prec])}), got "
                        f"{got} ({name} = {fmt(prm64[idx])})"))
            seen.add(key)
        elif nonzero and prm[idx] == 0:
            out.append((key, f"expected a value whose kernel parameter {name} stays above 0 "
                        f"in simulation.precision = \"{prec}\", got {got} ({name} underflows "
                        "to 0)"))
            seen.add(key)
    if out:
        return out
    w, h = sc.domain.size
    extent = max([w, h] + [abs(v) for b in sc.fluid for v in b.region])
    out += position_problem(sc, extent, sc.ddr.radius, "ddr.radius",
                            "ddr.radius: how far a particle may leave the box")
    speeds = []
    for i, b in enumerate(sc.fluid):
        jitter = DEFAULT_JITTER if b.jitter is None else b.jitter
        key = f"fluid.{i}.jitter" if math.sqrt(2.0) * jitter >= math.hypot(*b.velocity) \
            else f"fluid.{i}.velocity"
        speeds.append((key, block_speed(b)))
    out += speed_problems(sc, speeds, n, 0.5)
    out += pointer_problems(sc)
    _, ncx, ncy, _ = grid_shape(w, h, sc.ddr.radius, n, CELLS_PER_RADIUS)
    out += grid_problem("domain.size", ncx, ncy, "domain.size over ddr.radius")
    return out


def pointer_problems(sc: Scenario) -> list[tuple[str, str]]:
    """A pointer's rows in the compute precision (its centre where it moves to by the last
    step, radius^2) and the largest displacement it gives (radius x strength) must be
    finite."""
    prec = sc.simulation.precision
    lim = FLOAT_MAX[prec]
    steps = DEFAULT_STEPS if sc.simulation.steps is None else sc.simulation.steps
    out = []
    for i, it in enumerate(sc.interactions):
        end = max(abs(c) for c in it.center) + max(abs(v) for v in it.velocity) * steps
        if not end <= lim:
            out.append((f"interactions.{i}.velocity", f"expected a centre that stays within "
                        f"simulation.precision = \"{prec}\" over the run (|center| + "
                        f"|velocity| x steps <= {fmt(lim)}), got {fmt(end)}"))
        if not it.radius * it.radius <= lim:
            out.append((f"interactions.{i}.radius", f"expected radius^2 <= {fmt(lim)} "
                        f"(simulation.precision = \"{prec}\"), got radius {fmt(it.radius)}"))
        elif not it.radius * it.strength <= lim:
            out.append((f"interactions.{i}.strength", f"expected a largest pointer "
                        f"displacement radius x strength <= {fmt(lim)} (simulation.precision "
                        f"= \"{prec}\"), got {fmt(it.radius * it.strength)}"))
    return out


def _lattice(a: float, b: float, dx: float, before: int = 0, after: int = 0) -> np.ndarray:
    """Points a + j ds, j = -before .. n + after, ds = (b - a) / n the spacing nearest dx
    that fits [a, b] exactly (both ends are points)."""
    n = max(1, int(round((b - a) / dx)))
    ds = (b - a) / n
    return a + np.arange(-before, n + after + 1) * ds


def export_wall_particles(sc: Scenario, dx: float, reach: float) -> np.ndarray:
    """[M, 2] static particles a dataset export writes for the penalty walls and obstacles
    (the model has no wall particles): lattices at the dataset's spacing dx whose first layer
    lies on the surface (the four box sides, every obstacle's outline), then layers every
    ds into the wall / obstacle as deep as `reach`: every wall point within `reach` of a
    fluid particle on or above a surface is there, as in a half-space of particles. Box
    layers run round the corners; obstacle points within dx/2 of the box sides or outside
    it are left to the box layers."""
    w, h = sc.domain.size
    out = []
    kx = int(math.floor(reach / (w / max(1, round(w / dx))) + 1e-9))  # layers <= reach deep
    ky = int(math.floor(reach / (h / max(1, round(h / dx))) + 1e-9))
    gx, gy = np.meshgrid(_lattice(0.0, w, dx, kx, kx), _lattice(0.0, h, dx, ky, ky))
    gx, gy = gx.ravel(), gy.ravel()
    eps = 1e-9 * max(w, h)
    outside = (gx <= eps) | (gx >= w - eps) | (gy <= eps) | (gy >= h - eps)
    out.append(np.stack([gx[outside], gy[outside]], 1))
    for o in sc.obstacles:
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            ox, oy = np.meshgrid(_lattice(x0, x1, dx), _lattice(y0, y1, dx))
            ox, oy = ox.ravel(), oy.ravel()
            depth = np.minimum.reduce([ox - x0, x1 - ox, oy - y0, y1 - oy])
            pts = np.stack([ox[depth <= reach + eps], oy[depth <= reach + eps]], 1)
        else:
            cx, cy = o.center
            rings, k = [], 0
            while o.radius - k * dx > 0.5 * dx and k * dx <= reach + eps:
                r = o.radius - k * dx
                m = max(3, int(round(2 * math.pi * r / dx)))
                ang = 2 * math.pi * np.arange(m) / m
                rings.append(np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], 1))
                k += 1
            if o.radius - k * dx <= 0.5 * dx:  # the band reaches the centre
                rings.append(np.array([[cx, cy]]))
            pts = np.concatenate(rings)
        keep = ((pts[:, 0] >= 0.5 * dx) & (pts[:, 0] <= w - 0.5 * dx)
                & (pts[:, 1] >= 0.5 * dx) & (pts[:, 1] <= h - 0.5 * dx))
        out.append(pts[keep])
    return np.concatenate(out)


class DDRSpec(ModelSpec):
    name = "ddr"
    summary = ("the thesis's double density relaxation liquid (Clavet 2005), screen units")
    sections = {
        "ddr": (DDR, F(DDR(), "Thesis model parameters (model = \"ddr\").")),
        "interactions": (list[Interaction], F([], "Pointer interactions ([[interactions]]).",
                                              max_length=1000)),
    }
    owned_keys = (("ddr", None), ("interactions", None), ("simulation", "substeps"))
    output_fields = FIELDS
    units = {}  # screen units: no H5MD unit attributes (see io/h5md.py)
    knobs = {"simulation.substeps": Knob("max", lambda v: 1.0 / float(v), "dt = 1/substeps")}

    # --- scenario ----------------------------------------------------------------------
    def check(self, sc: Scenario) -> list[tuple[str, str]]:
        out: list[tuple[str, str]] = []
        w, h = sc.domain.size
        total = 0
        for i, b in enumerate(sc.fluid):
            x0, y0, x1, y1 = b.region
            if not (x1 > x0 and y1 > y0):
                out.append((f"fluid.{i}.region", f"expected x1 > x0 and y1 > y0, got {b.region}"))
                continue
            if b.count is None and b.spacing is None:
                out.append((f"fluid.{i}", "expected count or spacing"))
                continue
            if b.count is not None and b.spacing not in (None, "rest"):
                out.append((f"fluid.{i}", "expected count or a numeric spacing, not both "
                            "(count combines with spacing = \"rest\")"))
                continue
            if w > 0 and h > 0 and not (0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h):
                out.append((f"fluid.{i}.region", f"expected a region inside the domain "
                            f"[0, 0, {w:g}, {h:g}], got {b.region}"))
            if b.spacing is None:  # the lattice the model builds for count, bounded
                try:
                    count_lattice(b.region, b.count)
                except ValueError as exc:
                    out.append((f"fluid.{i}.region", str(exc)))
                    continue
            n = block_count(sc, b)
            s = block_spacing(sc, b)
            if n < 1:
                out.append((f"fluid.{i}.spacing", f"expected a spacing that fits at least one "
                            f"particle in the region, got {s:g}"))
            elif b.count is not None and s is not None:
                nx, ny = lattice_shape(b.region, s)
                if nx < 1 or nx * ny < b.count:
                    out.append((f"fluid.{i}.count", f"expected at most {nx * ny} particles: "
                                f"the region holds {nx} x {ny} at the rest spacing {s:.4g}, "
                                f"got {b.count}"))
            total += n
        out += total_errors(total)
        for i, it in enumerate(sc.interactions):
            if it.stop is not None and it.stop <= it.start:
                out.append((f"interactions.{i}.stop", f"expected a step after start "
                            f"({it.start}), got {it.stop}"))
        return out

    def check_values(self, sc: Scenario) -> list[tuple[str, str]]:
        """Values whose derived quantities overflow their compute or storage precision. The
        bounds are worst cases (a density of N, every particle within the radius)."""
        sim, outp = sc.simulation, sc.output
        fields = set(outp.fields)
        out = []
        if sim.precision == "float32":
            lim = FLOAT_MAX["float32"]
            for key, v in _parameters(sc):
                if abs(v) > lim:
                    out.append((key, f"expected |value| <= {fmt(lim)} (simulation.precision "
                                f"= \"float32\"), got {fmt(v)}"))
            if out:
                return out
        n_particles = sum(block_count(sc, b) for b in sc.fluid)
        p = sc.ddr
        worst = max(p.rest_density, float(n_particles))
        for field, key, value, what in (
                ("pressure", "ddr.stiffness", p.stiffness * worst, "k x max(rho0, N)"),
                ("near_pressure", "ddr.near_stiffness", p.near_stiffness * n_particles,
                 "kn x N")):
            lim = FLOAT_MAX[sim.precision]
            if field in fields:
                lim = min(lim, FLOAT_MAX[outp.precision])
            if value > lim:
                out.append((key, f"expected pressures that fit "
                            f"{where(sim.precision, outp.precision, field in fields)} ({what} "
                            f"<= {fmt(lim)}), got {what} = {fmt(value)}"))
        return out + derived_problems(sc, n_particles)

    def block_spacing(self, sc: Scenario, block) -> float | None:
        return block_spacing(sc, block)

    # --- what it builds ----------------------------------------------------------------
    def build(self, sc: Scenario) -> DDRModel:
        return DDRModel(sc)

    def lattices(self, sc: Scenario) -> list[Lattice]:
        """Rows of a block filled from the bottom may end with a partial row."""
        out = []
        for b in sc.fluid:
            s = block_spacing(sc, b)
            if s is None:
                s = count_spacing(b.region, b.count)
            nx, ny = lattice_shape(b.region, s)
            n = nx * ny if b.count is None else b.count
            nx = max(1, min(nx, n))
            out.append(Lattice(n, float(s), nx, max(1, math.ceil(n / nx))))
        return out

    def reach(self, sc: Scenario) -> float:
        return float(sc.ddr.radius)

    def spacing(self, sc: Scenario) -> float:
        return nominal_spacing(sc)

    def observables(self, sc: Scenario) -> tuple[str, ...]:
        return OBSERVABLES

    def run_facts(self, sc: Scenario) -> dict:
        return {"substeps": sc.simulation.substeps}

    def last_step(self, sc: Scenario) -> int | None:
        return sc.simulation.steps

    def length_text(self, sc: Scenario) -> str:
        steps = sc.simulation.steps
        return f"{steps if steps is not None else DEFAULT_STEPS} steps"

    # --- cost, rendering, export, studies ----------------------------------------------
    def cost(self, sc: Scenario, n: int, n_walls: int) -> CostFacts:
        sim, p = sc.simulation, sc.ddr
        steps = DEFAULT_STEPS if sim.steps is None else sim.steps
        every = sim.output_every
        viscous = p.viscosity_linear > 0 or p.viscosity_quadratic > 0
        near = p.near_stiffness > 0 or bool({"near_density", "near_pressure"}
                                            & set(sc.output.fields))
        doc = sc.model_dump(mode="python", exclude_none=True)
        doc.pop("randomize", None)
        doc["simulation"]["steps"] = 1
        r = p.radius
        doc["domain"]["size"] = [10 * r, 10 * r]
        doc["fluid"] = [{"region": [r, r, 9 * r, 9 * r], "count": CALIBRATION_N,
                         "jitter": 0.0}]
        key = ("ddr", sim.precision, viscous, near, p.radius,
               sum(o.shape == "rectangle" for o in sc.obstacles),
               sum(o.shape == "circle" for o in sc.obstacles), len(sc.interactions))
        w, h = sc.domain.size
        _, ncx, ncy, _ = grid_shape(w, h, p.radius, n, CELLS_PER_RADIUS)
        return CostFacts(t0=RATE_T0, t1=RATE_T1, factor=VISCOSITY_FACTOR if viscous else 1.0,
                         steps=steps, substeps=sim.substeps,
                         frames=steps // every + 1 + (1 if steps % every else 0), dt=None,
                         open_lattice=False, reach_name="radius", calibration=doc,
                         calibration_key=key, grid_bytes=8.0 * (ncx * ncy + 1),
                         frame_bytes=FRAME_ENERGY_BYTES)

    def field_range(self, sc: Scenario, field: str) -> tuple[float, float]:
        p = sc.ddr
        if field in ("density", "near_density"):
            return 0.0, 1.5 * p.rest_density
        if field in ("speed", "velocity"):
            return 0.0, max(1e-9, p.radius / 4)
        if field in ("pressure",):
            return -p.stiffness * p.rest_density, p.stiffness * p.rest_density
        return 0.0, 1.0

    def export_facts(self, sc: Scenario) -> ExportFacts:
        """dx: the lattice spacing sphcli starts the blocks with (the "rest" spacing, a
        numeric spacing, or the spacing that fills the region with count particles);
        gravity G along -y in length per step^2; positions may be up to one interaction
        radius outside the box (the divergence criterion of the penalty walls)."""
        p = sc.ddr
        g = float(p.gravity)
        return ExportFacts(
            "ddr", nominal_spacing(sc), (0.0, -g), float(p.radius), float(p.viscosity_linear),
            "sphcli ddr: Clavet double density relaxation (thesis model)",
            units="thesis model: screen units (length), time in steps",
            gravity_note=f"ddr.gravity = {g!r} along -y, in screen length per step^2 "
                         f"(a displacement per step squared)",
            kinematic_particles=functools.partial(export_wall_particles, sc))

    def conserved(self, sc: Scenario) -> Conserved | None:
        """The energy (kinetic + gravity + pair potential + springs) is conserved by the
        inviscid step and only lost to viscosity; pointers drive it from outside, so it is
        measured from the step the last one stops (none when one never stops)."""
        stops = [it.stop for it in sc.interactions]
        if any(s is None for s in stops):
            return None
        p = sc.ddr
        return Conserved(ENERGY, float(p.heating_limit), p.on_heating, "ddr.heating_limit",
                         "ddr.on_heating", from_step=max(stops, default=0))

    def stability_facts(self, sc: Scenario) -> StabilityFacts:
        return StabilityFacts(length=float(sc.ddr.radius), leak_fraction=_leak_fraction,
                              leak_limit=LEAK_FRACTION,
                              leak_reason="{lf:.3g} of the particles > "
                                          f"{LEAK_DEPTH:g} r past a wall",
                              rest_density=float(sc.ddr.rest_density))

    def rest_lattice(self, sc: Scenario) -> float:
        p = sc.ddr
        return rest_spacing(p.radius, p.rest_density, p.stiffness, p.near_stiffness)

    def benchmark_document(self, n: int, substeps: int = 1, precision: str = "float64") -> dict:
        """A resting viscous pool of about n particles, 25 layers deep (`sphcli bench`)."""
        spacing, layers = 1.55, 25
        rows = max(1, min(layers, n))
        cols = max(1, n // rows)
        width = cols * spacing
        return {
            "simulation": {"model": self.name, "steps": 10, "substeps": substeps,
                           "precision": precision},
            "domain": {"size": [width + 40.0, rows * spacing * 3 + 20.0]},
            "fluid": [{"region": [0.0, 0.0, width, rows * spacing], "spacing": spacing}],
            "ddr": {"stiffness": 0.02, "near_stiffness": 0.04, "viscosity_linear": 0.1,
                    "viscosity_quadratic": 0.05},
            "output": {"fields": ["velocity"]},
        }


SPEC = DDRSpec()
