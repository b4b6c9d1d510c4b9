"""The scenario model: every key a TOML scenario may contain, with type, unit and default.

Strict: unknown keys are errors, no silent type coercion (an int is accepted where a float is
expected, nothing else). Each field's description starts with its unit in brackets; the README
key reference is generated from these models (`sphcli keys`).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec2 = Annotated[list[Finite], Field(min_length=2, max_length=2)]
Rect = Annotated[list[Finite], Field(min_length=4, max_length=4)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def F(default, description: str, unit: str = "-", **kw):
    """A field with its unit recorded for the key reference."""
    return Field(default, description=description, json_schema_extra={"unit": unit}, **kw)


# Upper bounds that keep a typo from allocating the machine away; the cost guard
# (estimated memory / time) is a separate check.
MAX_PARTICLES = 20_000_000
MAX_STEPS = 1_000_000_000


class Simulation(_Strict):
    model: Literal["ddr", "wcsph"] = F("ddr", "Physics model: `ddr` = the thesis's double density relaxation liquid (Clavet 2005), screen units; `wcsph` = weakly compressible SPH in SI units ([sph] table).")
    steps: int | None = F(None, "Number of steps to run. ddr: 1000 when not given; wcsph: a cap on the number of time steps (none = run to t_end).", "step", ge=0, le=MAX_STEPS)
    t_end: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "wcsph: end time of the run (the run also stops after `steps` when given).", "s")
    spacing: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "wcsph: particle spacing dx; smoothing length, masses and wall layers follow from it.", "m")
    output_every: int = F(10, "Write a frame every this many steps (frame 0 is the initial state); wcsph: used when output.interval is not given.", "step", ge=1)
    seed: int = F(0, "Seed of the random initial velocities (numpy PCG64).", ge=0, le=2**63 - 1)
    substeps: int = F(1, "Sub-steps per step: dt = 1/substeps, every displacement scales with dt^2; 1 = the thesis's step.", ge=1, le=4096)
    precision: Literal["float64", "float32"] = F("float64", "Compute precision of the kernels (float32 kernels are compiled for float32 arrays).")


class Domain(_Strict):
    size: Vec2 = F([100.0, 100.0], "Box [width, height]; origin at (0, 0).", "length")


class FluidBlock(_Strict):
    region: Rect = F(..., "Block [x0, y0, x1, y1] filled with a square lattice of particles.", "length")
    count: int | None = F(None, "Number of particles. Alone: the lattice spacing is chosen to fill the region; with spacing = \"rest\": stacked in rows from the bottom of the region, centred across it.", ge=1, le=MAX_PARTICLES)
    spacing: Annotated[float, Field(gt=0, allow_inf_nan=False)] | Literal["rest"] | None = F(None, "Lattice spacing; a number fills the region (not with count). \"rest\" = the model's zero-pressure lattice spacing (ddr: where the lattice virial of P and Pn vanishes; 1.55 for r = 6, rho0 = 10, kn = 2k), which avoids an initial collapse or explosion.", "length")
    jitter: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = F(None, "Initial random velocity: each component uniform in [-jitter, jitter]. ddr: 0.5 when not given (the thesis's value); wcsph: 0.", "length/step", )
    velocity: Vec2 = F([0.0, 0.0], "Initial velocity of the block, added to the jitter.", "length/step")


class DDR(_Strict):
    """Thesis section 8 parameters (SEED_MODEL.md). The thesis contradicts itself on k and G;
    the defaults are thesis values that are stable with the default single sub-step."""

    radius: Finite = F(6.0, "Interaction radius r (thesis: 6).", "length", gt=0)
    rest_density: Finite = F(10.0, "Rest density rho0 (thesis: 10; 5 and 25 in its figures).", "-", ge=0)
    stiffness: Finite = F(0.005, "Pressure stiffness k, P = k (rho - rho0). The thesis states 0.005 (sec. 8) and 0.05 (sec. 8.2 reference); the default is 0.005, the only thesis value stable at 1 sub-step (0.05 needs 4, see scenarios/thesis.toml).", "-", ge=0)
    near_stiffness: Finite = F(0.01, "Near-pressure stiffness kn, Pn = kn rho_near (not stated in the thesis; 2k by default).", "-", ge=0)
    gravity: Finite = F(0.00981, "Gravity G along -y, a displacement per step^2. Thesis: 0.0981 (sec. 8) and 0.00981 (sec. 8.2 reference, taken).", "length/step^2")
    wall_response: Finite = F(1 / 3, "Box wall spring: D += (wall - x) * response for a particle past a wall. 1/30 (thesis's obstacle value) lets a pool sink through the floor; 1/3 holds it.", "1/step^2", ge=0)
    obstacle_response: Finite = F(1 / 30, "Obstacle spring, same form as the wall (thesis: 1/30 for the obstacle top).", "1/step^2", ge=0)
    viscosity_linear: Finite = F(0.0, "Clavet 2005 linear viscosity sigma (0 = the thesis exactly).", "-", ge=0)
    viscosity_quadratic: Finite = F(0.0, "Clavet 2005 quadratic viscosity beta (0 = the thesis exactly).", "step/length", ge=0)


class SPH(_Strict):
    """Weakly compressible SPH (model = "wcsph"): Tait EOS, summation density, Monaghan
    artificial viscosity, Adami 2012 wall particles, kick-drift-kick leapfrog."""

    kernel: Literal["wendland", "cubic", "gaussian", "poly6_spiky"] = F("wendland", "Smoothing kernel: Wendland C2, cubic spline (Monaghan 1992), Gaussian truncated at 3h and renormalised, or poly6 density with spiky gradient (Mueller 2003). Support 2h (Gaussian 3h).")
    h_factor: Finite = F(1.3, "Smoothing length h = h_factor * simulation.spacing.", "-", gt=0.5, le=4)
    rest_density: Finite = F(1000.0, "Rest density rho0 (masses per metre of depth: m = rho0 / sum_j W on the initial lattice).", "kg/m^3", gt=0)
    gamma: Finite = F(7.0, "Tait exponent: p = rho0 c0^2 / gamma ((rho/rho0)^gamma - 1).", "-", ge=1)
    max_velocity: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Expected maximum flow speed; none = sqrt(2 |g| H), H = the highest fluid top above the floor.", "m/s")
    sound_speed: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Artificial speed of sound c0; none = 10 max_velocity (density varies about 1 %).", "m/s")
    alpha: Finite = F(0.1, "Monaghan 1992 artificial viscosity alpha (0 = the term is compiled out).", "-", ge=0)
    gravity: Vec2 = F([0.0, -9.81], "Body acceleration.", "m/s^2")
    gravity_ramp: Finite = F(0.0, "Gravity rises smoothly from 0 over this time (damps the start-up transient of a tank at rest).", "s", ge=0)
    cfl: Finite = F(0.3, "Time-step factor: dt = min(cfl h / (c0 + |v|max), cfl sqrt(h / |a|max), h / (alpha c0)). 0.3 as Monaghan 1992 and PySPH: the dam break's surge front, the hydrostatic error and the wall penetration do not change between 0.1 and 0.4 (README, Benchmarks).", "-", gt=0)
    dt: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Fixed time step instead of the adaptive one.", "s")
    negative_pressure: Literal["clamp", "allow"] = F("clamp", "clamp: p = max(p, 0) (summation density is deficient at a free surface, which would pull it into clumps); allow: the EOS as is.")
    walls: list[Literal["left", "right", "bottom", "top"]] = F(["left", "right", "bottom", "top"], "Box sides lined with wall particles (others are open).")


class Rectangle(_Strict):
    shape: Literal["rectangle"] = F(..., "`rectangle`.")
    region: Rect = F(..., "Rectangle [x0, y0, x1, y1].", "length")


class Circle(_Strict):
    shape: Literal["circle"] = F(..., "`circle`.")
    center: Vec2 = F(..., "Centre [x, y].", "length")
    radius: Finite = F(..., "Radius.", "length", gt=0)


Obstacle = Annotated[Union[Rectangle, Circle], Field(discriminator="shape")]


class Interaction(_Strict):
    kind: Literal["attract", "repel"] = F(..., "The thesis's mouse: `attract` D -= (x - a) s, `repel` D += (x - a) s.")
    center: Vec2 = F(..., "Centre a at the start step.", "length")
    radius: Finite = F(..., "Only particles within this distance of the centre are affected.", "length", ge=0)
    strength: Finite = F(1 / 256, "s (thesis: 1/256).", "1/step^2", ge=0)
    start: int = F(0, "First step the interaction is active.", "step", ge=0)
    stop: int | None = F(None, "Step at which it stops (exclusive); none = until the end.", "step", ge=0)
    velocity: Vec2 = F([0.0, 0.0], "Velocity of the centre while active.", "length/step")


OutputField = Literal["velocity", "density", "near_density", "pressure", "near_pressure", "displacement"]


class Reference(_Strict):
    """A validation case's analytic reference; its error measure becomes an observable."""

    case: Literal["hydrostatic", "dam_break"] = F(..., "hydrostatic: pressure vs rho0 |g| (H - y) in the interior (observable hydrostatic_error, relative to rho0 |g| H); dam_break: surge front vs the shallow-water bound x - a <= 2 sqrt(|g| H) t (observable front_excess, <= 0).")


class Output(_Strict):
    fields: list[OutputField] = F(["velocity", "density"], "Per-particle fields written each frame besides position.")
    precision: Literal["float32", "float64"] = F("float32", "Stored precision of per-particle fields.")
    compression: Literal["gzip", "lzf", "none"] = F("gzip", "HDF5 compression filter of per-particle datasets.")
    interval: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "wcsph: write a frame every this much simulated time (the step is shortened to land on it).", "s")
    compression_level: int = F(1, "gzip level. 1 is compressed by sphcli with ISA-L (a standard zlib stream, 9x zlib's speed): writing every 10th frame of a 1e5-particle pool costs 7.5-9 % of the run; other levels go through HDF5's zlib (level 4 cost 18 % of a 1.7x slower run for 3 % smaller files).", ge=0, le=9)


Range = Annotated[list[Finite], Field(min_length=2, max_length=2)]


class Offset(_Strict):
    x: Range = F([0.0, 0.0], "Shift along x, drawn uniformly from [lo, hi] per seed.", "length")
    y: Range = F([0.0, 0.0], "Shift along y, drawn uniformly from [lo, hi] per seed.", "length")


class Randomize(_Strict):
    """Initial geometry drawn per `simulation.seed` within stated ranges (sphcli/scenario/
    randomize.py). Every fluid block and obstacle gets its own draws; each quantity has its
    own random stream derived from the seed, so the particle jitter is unchanged and adding
    one range does not change the draws of another."""

    fluid_offset: Offset = F(Offset(), "Shift of each fluid block (region moves, its size stays).")
    fluid_scale: Range = F([1.0, 1.0], "Size factor of each fluid block, drawn from [lo, hi] (lo > 0): width and height scale about the bottom centre of the region, before the shift. With count and spacing = \"rest\" the count stays (the block gets wider or narrower, and so lower or taller); with count alone the lattice spacing follows; with a spacing alone the count follows the area.", "-")
    obstacle_offset: Offset = F(Offset(), "Shift of each obstacle (rectangle region or circle centre).")
    velocity_amplitude: Range = F([0.0, 0.0], "Speed added to each fluid block's velocity, drawn from [lo, hi] (lo >= 0), in a direction drawn from velocity_angle.", "length/step")
    velocity_angle: Range = F([0.0, 360.0], "Direction of that velocity, drawn from [lo, hi], counter-clockwise from +x.", "degree")
    applied_seed: int | None = F(None, "Written by sphcli into resolved scenarios: the geometry is already the one drawn for this seed, so loading it again draws nothing (a different simulation.seed is then an error). Leave it out in scenarios you write.", ge=0, le=2**63 - 1)


class Scenario(_Strict):
    simulation: Simulation = F(Simulation(), "Run control.")
    domain: Domain = F(Domain(), "The box.")
    fluid: list[FluidBlock] = F(..., "Fluid blocks ([[fluid]], at least one).", min_length=1, max_length=1000)
    ddr: DDR = F(DDR(), "Thesis model parameters (model = \"ddr\").")
    sph: SPH = F(SPH(), "WCSPH parameters (model = \"wcsph\").")
    reference: Reference | None = F(None, "Validation reference of the scene ([reference]).")
    obstacles: list[Obstacle] = F([], "Obstacles inside the box ([[obstacles]]).", max_length=1000)
    interactions: list[Interaction] = F([], "Pointer interactions ([[interactions]]).", max_length=1000)
    output: Output = F(Output(), "What is written.")
    randomize: Randomize | None = F(None, "Per-seed randomised initial geometry ([randomize]).")
