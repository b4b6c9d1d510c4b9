"""The scenario model: every key a TOML scenario may contain, with type, unit and default.

Strict: unknown keys are errors, no silent type coercion (an int is accepted where a float is
expected, nothing else). Each field's description starts with its unit in brackets; the
key reference is generated from these models (`sphcli keys`).
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec2 = Annotated[list[Finite], Field(min_length=2, max_length=2)]
Rect = Annotated[list[Finite], Field(min_length=4, max_length=4)]


class Strict(BaseModel):
    """A scenario table: unknown keys are errors, no type coercion, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


_Strict = Strict


def F(default, description: str, unit: str = "-", **kw):
    """A field with its unit recorded for the key reference."""
    return Field(default, description=description, json_schema_extra={"unit": unit}, **kw)


# Upper bounds that keep a typo from allocating the machine away; the cost guard
# (estimated memory / time) is a separate check.
MAX_PARTICLES = 20_000_000
MAX_STEPS = 1_000_000_000


class Simulation(_Strict):
    # the registry (sphcli/models/registry.py) narrows it to the registered names
    model: str = F("", "Physics model, by name (sphcli/models/registry.py).")
    steps: int | None = F(None, "Number of steps to run. ddr: 1000 when not given; wcsph: a cap on the number of time steps (none = run to t_end).", "step", ge=0, le=MAX_STEPS)
    t_end: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "wcsph: end time of the run (the run also stops after `steps` when given).", "s")
    spacing: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "wcsph: particle spacing dx; smoothing length, masses and wall layers follow from it.", "m")
    output_every: int = F(10, "Write a frame every this many steps (frame 0 is the initial state); wcsph: used when output.interval is not given.", "step", ge=1)
    seed: int = F(0, "Seed of the random initial velocities (numpy PCG64).", ge=0, le=2**63 - 1)
    substeps: int = F(1, "Sub-steps per step: dt = 1/substeps, every displacement scales with dt^2; 1 = the thesis's step.", ge=1, le=4096)
    precision: Literal["float64", "float32"] = F("float64", "Compute precision of the kernels (float32 kernels are compiled for float32 arrays).")


class Domain(_Strict):
    size: Vec2 = F([100.0, 100.0], "Box [width, height]; origin at (0, 0).", "length")
    periodic: Annotated[list[bool], Field(min_length=2, max_length=2)] = F([False, False], "Periodic boundaries per axis [x, y]: a particle leaving one side enters at the other and pairs across the sides interact by the minimum image (no ghost copies). A periodic axis has no wall on its sides; models that do not support it reject true.")


class FluidBlock(_Strict):
    region: Rect = F(..., "Block [x0, y0, x1, y1] filled with a square lattice of particles.", "length")
    count: int | None = F(None, "Number of particles. Alone: the lattice spacing is chosen to fill the region; with spacing = \"rest\": stacked in rows from the bottom of the region, centred across it.", ge=1, le=MAX_PARTICLES)
    spacing: Annotated[float, Field(gt=0, allow_inf_nan=False)] | Literal["rest"] | None = F(None, "Lattice spacing; a number fills the region (not with count). \"rest\" = the model's zero-pressure lattice spacing (ddr: where the lattice virial of P and Pn vanishes; 1.55 for r = 6, rho0 = 10, kn = 2k), which avoids an initial collapse or explosion.", "length")
    jitter: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = F(None, "Initial random velocity: each component uniform in [-jitter, jitter]. ddr: 0.5 when not given (the thesis's value); wcsph: 0.", "length/step", )
    velocity: Vec2 = F([0.0, 0.0], "Initial velocity of the block, added to the jitter.", "length/step")


class Rectangle(_Strict):
    shape: Literal["rectangle"] = F(..., "`rectangle`.")
    region: Rect = F(..., "Rectangle [x0, y0, x1, y1].", "length")


class Circle(_Strict):
    shape: Literal["circle"] = F(..., "`circle`.")
    center: Vec2 = F(..., "Centre [x, y].", "length")
    radius: Finite = F(..., "Radius.", "length", gt=0)


Obstacle = Annotated[Union[Rectangle, Circle], Field(discriminator="shape")]


class Output(_Strict):
    # the registry narrows it to the fields of the registered models
    fields: list[str] = F(["velocity", "density"], "Per-particle fields written each frame besides position.")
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


class CommonTables(_Strict):
    """The model-independent tables of a scenario, in file order."""

    simulation: Simulation = F(Simulation(), "Run control.")
    domain: Domain = F(Domain(), "The box.")
    fluid: list[FluidBlock] = F(..., "Fluid blocks ([[fluid]], at least one).", min_length=1, max_length=1000)
    obstacles: list[Obstacle] = F([], "Obstacles inside the box ([[obstacles]]).", max_length=1000)
    output: Output = F(Output(), "What is written.")
    randomize: Randomize | None = F(None, "Per-seed randomised initial geometry ([randomize]).")


class Scenario(_Strict):
    """A scenario: the type a file is validated with is composed by the registry
    (sphcli/models/registry.py) from `CommonTables` and every registered model's tables,
    and derives from this class. `catalog` is the object the scenario layer asks for a
    model's checks (the registry)."""

    catalog: ClassVar[Any] = None

    @model_validator(mode="after")
    def _model_defaults(self):
        """Defaults that depend on the scenario's model (ModelSpec.resolve_defaults, e.g. a
        shared key whose default differs between two models), filled in at validation, so
        every check, the run and the resolved scenario written out see the same value."""
        if self.catalog is not None:
            self.catalog.spec(self.simulation.model).resolve_defaults(self)
        return self
