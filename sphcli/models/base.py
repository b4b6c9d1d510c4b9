"""The model interface: what every physics model provides, so that nothing outside its
package has to ask "which model is this?".

A model is a package under sphcli/models/ with two halves:

- a `ModelSpec` (one instance, registered by name in registry.py): everything about the
  model that is not stepping - its scenario tables, its checks, what it builds (counts,
  reach), its cost, its observables and units, colour ranges for rendering, the facts an
  export needs, its stability criteria;
- a `Model` (built by `ModelSpec.build`): the stepping object of one run.

Optional capabilities are declared, never probed: `Model.can_checkpoint` (checkpoint_state /
restore_state), `Model.can_start_from_frame`, and `Model.static_groups()` (particles that do
not move, written once: wall particles).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping

import numpy as np

from sphcli.core import Divergence, Frame
from sphcli.scenario.schema import Scenario

Problem = tuple[str, str]  # (key path, message) of a scenario error


class Model(ABC):
    """The stepping object of one run. The driver calls done / steps_to_next_frame /
    advance / frame_due / frame / progress; the runner reads n, step, time, substeps."""

    name: ClassVar[str]
    can_checkpoint: ClassVar[bool] = False
    can_start_from_frame: ClassVar[bool] = False
    n: int            # moving (fluid) particles
    step: int
    substeps: int = 1

    @property
    @abstractmethod
    def time(self) -> float: ...

    @abstractmethod
    def done(self) -> bool: ...

    @abstractmethod
    def steps_to_next_frame(self) -> int: ...

    @abstractmethod
    def advance(self, n_steps: int) -> Divergence | None:
        """Advance up to n_steps (stopping where a frame is due); on divergence the state
        is not valid any more."""

    @abstractmethod
    def frame_due(self) -> bool: ...

    @abstractmethod
    def progress(self) -> tuple[float, float, str]:
        """(value, total, unit) of the run's progress ("step" or "s")."""

    @abstractmethod
    def frame(self, fields: list[str]) -> Frame:
        """The current state in particle-id order, as float64 copies."""

    def frames_remaining(self) -> int:
        """About how many frames a complete run from here writes (sizes the writer's index
        and a renderer); at least 2."""
        value, total, _ = self.progress()
        return int(max(0.0, total - value)) + 2

    # --- optional capabilities ---------------------------------------------------------
    def static_groups(self) -> dict[str, np.ndarray]:
        """Particle groups that never move, name -> positions [M, 2], written once."""
        return {}

    def checkpoint_state(self) -> dict[str, np.ndarray]:
        """Everything that evolves, as copies (when `can_checkpoint`)."""
        raise NotImplementedError(f"model {self.name} cannot save its state")

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        raise NotImplementedError(f"model {self.name} cannot restore a state")

    def start_from_frame(self, position: np.ndarray, velocity: np.ndarray, step: int,
                         time: float) -> None:
        raise NotImplementedError(f"model {self.name} cannot start from a stored frame")


class ClockedModel(Model):
    """A model whose frames come every `every` steps or, with an output `interval`, at
    multiples of it in time (its step lands on them: `_frame_due`), ending at `max_steps`
    or `t_end`. Its `clock` array holds [time, dt, ...]. Subclasses set max_steps, t_end,
    interval, every, _frame_due and clock; `fallback_dt` sizes frames_remaining before the
    first step."""

    max_steps: int | None
    t_end: float | None
    interval: float | None
    every: int
    _frame_due: bool
    clock: np.ndarray

    @property
    def time(self) -> float:
        return float(self.clock[0])

    def fallback_dt(self) -> float:
        return 1.0

    def done(self) -> bool:
        if self.max_steps is not None and self.step >= self.max_steps:
            return True
        return self.t_end is not None and self.time >= self.t_end

    def steps_to_next_frame(self) -> int:
        cap = 2**62 if self.max_steps is None else self.max_steps - self.step
        if self.interval is None:
            cap = min(cap, (self.step // self.every + 1) * self.every - self.step)
        return cap

    def frame_due(self) -> bool:
        if self.done():
            return True
        if self.interval is None:
            return self.step % self.every == 0
        return self._frame_due

    def progress(self) -> tuple[float, float, str]:
        if self.t_end is not None:
            return self.time, self.t_end, "s"
        return float(self.step), float(self.max_steps or 0), "step"

    def frames_remaining(self) -> int:
        value, total, unit = self.progress()
        remaining = max(0.0, total - value)
        if unit == "s":
            if self.interval:
                return int(remaining / self.interval) + 2
            dt = float(self.clock[1]) or self.fallback_dt()
            return int(remaining / dt) // self.every + 2
        return int(remaining) // self.every + 2


@dataclass(frozen=True)
class Knob:
    """A key that trades speed for accuracy (`sphcli tradeoff`): which of its values is the
    most accurate, and its step h."""

    best: str                                  # "min" | "max" | "order"
    step: Callable[[Any], float] | None        # value -> h (None: not a resolution knob)
    step_name: str = ""
    order: tuple = ()                          # for best == "order": least to most accurate


@dataclass(frozen=True)
class Lattice:
    """One fluid block as the model builds it: particles, spacing, columns and rows."""

    count: int
    spacing: float
    columns: int
    rows: int


@dataclass(frozen=True)
class CostFacts:
    """What the cost estimate needs of a scenario (sphcli/cost/estimate.py).

    Time per particle-step is t0 + t1 x neighbours, times `factor` (kernel, optional
    terms), plus `step_seconds` per sub-step for the rest of what the model builds, from a
    rate table measured on this project's machine at 1 thread."""

    t0: float
    t1: float
    factor: float
    steps: int
    substeps: int
    frames: int
    dt: float | None                  # an adaptive model's estimated step (None: fixed)
    open_lattice: bool                # neighbours of an unbounded lattice (walls continue
                                      # it) instead of the finite block's
    reach_name: str                   # "radius" / "kernel support", for the report
    calibration: dict                 # a tiny scenario document of the same kind
    calibration_key: tuple            # what the calibration depends on (cache key)
    grid_bytes: float                 # the scene's cell grid
    extra_bytes: float = 0.0          # other arrays sized by the scene, not by particles
    step_seconds: float = 0.0         # work of one sub-step besides the fluid particles'
                                      # (wall particles, grid cells), s at 1 thread
    frame_bytes: float = 0.0          # bytes per particle a frame holds at its peak beyond
                                      # its float64 field copies (observables' gathers)


@dataclass(frozen=True)
class ExportFacts:
    """What a dataset export needs to know of a member's model."""

    model: str
    dx: float                         # fluid lattice spacing (length)
    gravity: tuple[float, float]      # body force per unit mass (length / time^2)
    wall_margin: float                # how far outside the box a position may legally be
    viscosity: float
    solver: str                       # one line for the dataset card
    adaptive: bool = False            # frames on a time interval, steps per frame vary
    units: str = "the model's units (see its scenario)"
    gravity_note: str = ""
    # For a model without wall particles of its own (walls and obstacles as penalty
    # surfaces): (dx, reach) -> [M, 2] static particles at spacing dx that sample every
    # wall and obstacle surface, so that a learned model sees them within `reach` (the
    # dataset's connectivity radius). None: the model writes its own wall particles
    # (Model.static_groups) or has no walls.
    kinematic_particles: Callable[[float, float], np.ndarray] | None = field(
        default=None, compare=False)
    periodic: tuple[bool, bool] = (False, False)   # periodic axes: bounds = the box exactly
    # body-force regions beyond gravity: ((x0, y0, x1, y1), (ax, ay)) each (force.py)
    body_regions: tuple = ()
    # For a model whose dataset walls differ from the file's (a subset, or walls that
    # carry a velocity): () -> ([M, 2] positions, [M] kinds: 1 a wall at rest, 2 a wall
    # that moves or carries a velocity), exported instead of the file's wall particles.
    dataset_walls: Callable[[], tuple[np.ndarray, np.ndarray]] | None = field(
        default=None, compare=False)
    # For walls that move with the container (a moving tank): the names of the two
    # observables (x, y) that hold their displacement from where the file's and
    # dataset_walls' particles are, at every frame; the export adds it per frame.
    wall_offsets: tuple[str, str] | None = None


@dataclass(frozen=True)
class StabilityFacts:
    """How `sphcli stability` measures and classifies a cell of this model."""

    length: float                     # the model's length scale (radius / support)
    leak_fraction: Any                # callable(trajectory, scenario, n0) -> float
    leak_limit: float                 # fraction above which a cell has leaked
    leak_reason: str                  # format with {lf}: the class's reason
    rest_density: float | None = None  # density_ratio is measured against it when given


@dataclass(frozen=True)
class ExternalReference:
    """What a scene's accuracy is measured against outside a resolution ladder
    (`sphcli tradeoff`): an analytic solution or an experiment, judged on one observable of
    the files. `kind` says how the study turns that observable into an error:

    - "value": the observable already is the error against the reference (its last frame);
    - "dam_break_front": the observable is a dam-break surge front x(t) in the model's
      length unit, compared with the published 2:1 dam-break experiments
      (sphcli/studies/experiments.py); `scales` = (a, g): the column width and |g|.
    """

    observable: str
    kind: str
    label: str                        # what the table, the CSV and the plot call it
    tag: str                          # a short name for file columns
    scales: tuple[float, ...] = ()
    exact: bool = False               # an exact solution of the model's equations: the
                                      # errors' log-log slope in a step is an order


@dataclass(frozen=True)
class Conserved:
    """A model's conserved observable and the heating criterion on it (`run`, `stability`).

    Growth at a frame is (E - E_ref) / |E_ref|: E the observable, E_ref its value at the
    first frame at or after `from_step` (the step from which nothing drives the system from
    outside). A run whose growth exceeds `limit` is heating: `action` "warn" prints one
    line and the run goes on, "stop" stops it like a divergence (criterion "heating")."""

    observable: str                   # the frame observable that holds it
    limit: float                      # relative growth above which the run is heating
    action: str                       # "warn" | "stop"
    limit_key: str                    # the key paths that set limit and action (messages)
    action_key: str
    from_step: int = 0
    meaning: str = "energy"           # what the observable is, for messages

    def track(self) -> "ConservedTrack":
        return ConservedTrack(self)


@dataclass
class ConservedTrack:
    """The drift of a conserved observable over the frames of one run (see Conserved)."""

    conserved: Conserved
    reference: float | None = None
    reference_step: int | None = None
    last: float = 0.0                 # growth at the last frame
    max_abs: float = 0.0              # largest |growth|
    max_growth: float = 0.0           # largest growth (heating is growth, not loss)
    heating_step: int | None = None   # first frame whose growth exceeded the limit
    heating_growth: float = 0.0

    def add(self, step: int, value: float) -> bool:
        """Take one frame's value; True when this frame is the first over the limit."""
        if step < self.conserved.from_step or not np.isfinite(value):
            return False
        if self.reference is None:
            self.reference, self.reference_step = float(value), int(step)
        scale = abs(self.reference)
        g = (value - self.reference) / scale if scale > 0 else 0.0
        self.last = g
        self.max_abs = max(self.max_abs, abs(g))
        self.max_growth = max(self.max_growth, g)
        if self.heating_step is None and g > self.conserved.limit:
            self.heating_step, self.heating_growth = int(step), g
            return True
        return False

    def summary(self) -> dict:
        c = self.conserved
        return {"observable": c.observable, "reference_step": self.reference_step,
                "reference": self.reference, "drift": self.last, "max_abs_drift": self.max_abs,
                "max_growth": self.max_growth, "limit": c.limit, "limit_key": c.limit_key,
                "heating_step": self.heating_step}


class ModelSpec(ABC):
    """Everything about a model that is not stepping (see the module docstring)."""

    name: ClassVar[str]
    summary: ClassVar[str]            # one line for help texts and keyref
    # scenario tables it owns: name -> (annotation, pydantic FieldInfo)
    sections: ClassVar[dict[str, tuple[Any, Any]]] = {}
    # (table, key) pairs only this model may set (key None: the whole table)
    owned_keys: ClassVar[tuple[tuple[str, str | None], ...]] = ()
    output_fields: ClassVar[tuple[str, ...]] = ("velocity",)
    units: ClassVar[Mapping[str, str]] = {}  # H5MD unit strings; empty: screen units
    # keys of its own that trade speed for accuracy (sphcli tradeoff)
    knobs: ClassVar[dict[str, Knob]] = {}
    # whether it implements domain.periodic (the common checks reject it otherwise)
    periodic: ClassVar[bool] = False

    # --- scenario ----------------------------------------------------------------------
    def resolve_defaults(self, sc: Scenario) -> None:
        """Fill in, in place, the defaults of keys the scenario left out whose value for
        this model differs from the table's default (a key shared with another model).
        Called once per validation, before the checks; a value set here is written into
        the resolved scenario, so it reloads as the same run."""

    def check(self, sc: Scenario) -> list[Problem]:
        """Semantic checks of the model's own keys and of the fluid blocks (all at once)."""
        return []

    def check_values(self, sc: Scenario) -> list[Problem]:
        """Checks that need a consistent scenario (run after every other check passed):
        values whose derived quantities overflow, blocks that build no particle."""
        return []

    def block_spacing(self, sc: Scenario, block) -> float | None:
        """The numeric lattice spacing of a fluid block (None when chosen from its count)."""
        return block.spacing if isinstance(block.spacing, float) else None

    # --- what it builds ----------------------------------------------------------------
    @abstractmethod
    def build(self, sc: Scenario) -> Model: ...

    @abstractmethod
    def lattices(self, sc: Scenario) -> list[Lattice]:
        """Every fluid block as the model builds it (before any obstacle cut)."""

    def wall_count(self, sc: Scenario) -> int:
        """Static (wall) particles the model builds."""
        return 0

    @abstractmethod
    def reach(self, sc: Scenario) -> float:
        """The interaction radius (the neighbour search radius)."""

    @abstractmethod
    def spacing(self, sc: Scenario) -> float:
        """The nominal particle spacing (drawing radius = spacing / 2, export dx)."""

    def observables(self, sc: Scenario) -> tuple[str, ...]:
        return ("kinetic_energy",)

    def run_facts(self, sc: Scenario) -> dict:
        """Extra attributes of /parameters (kernel, substeps, ...)."""
        return {}

    def last_step(self, sc: Scenario) -> int | None:
        """The scenario's last step when it is fixed in steps (a start frame must be
        before it); None when the run ends in time."""
        return None

    def length_text(self, sc: Scenario) -> str:
        """How long a run is, for study reports ("3000 steps", "t_end 1.5 s")."""
        return f"{sc.simulation.steps} steps"

    # --- cost, rendering, export, studies ----------------------------------------------
    @abstractmethod
    def cost(self, sc: Scenario, n: int, n_walls: int) -> CostFacts: ...

    def field_range(self, sc: Scenario, field: str) -> tuple[float, float]:
        """A natural colour range of a field (live rendering, no file to scan)."""
        return 0.0, 1.0

    @abstractmethod
    def export_facts(self, sc: Scenario) -> ExportFacts: ...

    def conserved(self, sc: Scenario) -> Conserved | None:
        """The scene's conserved observable and heating criterion (None: the model declares
        none, e.g. an adaptive or driven scheme; then nothing checks for heating)."""
        return None

    def stability_facts(self, sc: Scenario) -> StabilityFacts | None:
        """None: `sphcli stability` does not classify this model's cells."""
        return None

    def tradeoff_observable(self, sc: Scenario) -> str:
        """The default accuracy measure of `sphcli tradeoff` for this scene."""
        return "density_profile"

    def external_reference(self, sc: Scenario) -> ExternalReference | None:
        """The analytic or experimental reference of this scene, if it has one (None: the
        tradeoff measures against the ladder's most accurate configuration)."""
        return None

    def benchmark_document(self, n: int, substeps: int = 1,
                           precision: str = "float64") -> dict | None:
        """A resting scene of about n particles for `sphcli bench` (None: none)."""
        return None

    def rest_lattice(self, sc: Scenario) -> float | None:
        """The zero-pressure lattice spacing of the model's liquid, when it has one (a
        stability cell starts its blocks there)."""
        return None


@dataclass
class Registry:
    """Model specs by name; the first registered is the default model."""

    specs: dict[str, ModelSpec] = field(default_factory=dict)

    def register(self, spec: ModelSpec) -> ModelSpec:
        self.specs[spec.name] = spec
        return spec

    def unregister(self, name: str) -> None:
        self.specs.pop(name, None)
