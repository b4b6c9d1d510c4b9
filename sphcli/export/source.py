"""The members of a sweep folder, as an export sees them: which are usable, their seeds,
frame spacing, particle counts and model facts (lattice spacing, body force, wall margin).

A member is usable when the manifest and its file both say "completed"; every other member
(diverged, failed, interrupted, pending, missing or unreadable file) is excluded with its
reason. Nothing here reads the particle positions but `read_positions`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sphcli.errors import InputError, SphcliError
from sphcli.io.reader import Trajectory
from sphcli.models import REGISTRY, spec_of, validate_document
from sphcli.models.base import ExportFacts

WALL_GROUP = "walls"  # boundary particles: particles/walls/position [Nw, 3], time-independent
FLUID_GROUP = "fluid"


ModelFacts = ExportFacts  # what a dataset's metadata needs from the model of a member


@dataclass
class Member:
    run_id: str
    seed: int
    path: Path
    n_frames: int = 0
    n_fluid: int = 0
    n_walls: int = 0
    steps: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    domain_size: tuple[float, float] = (0.0, 0.0)
    walls_lo: np.ndarray | None = None  # [2] min of the wall particles (None: no walls)
    walls_hi: np.ndarray | None = None
    # the wall particles the export adds for a model without its own (add_kinematic), or
    # the model's dataset walls instead of the file's (ExportFacts.dataset_walls)
    kinematic: np.ndarray | None = None
    wall_kinds: np.ndarray | None = None  # per exported wall: 1 at rest, 2 moving
    wall_offset: np.ndarray | None = None  # [n_frames of the file, 2]: walls that move with
    #                                        their container (ExportFacts.wall_offsets)
    first_frame: int = 0                  # the member's frames are first_frame + [0, n_frames)
    facts: ModelFacts | None = None
    scenario_toml: str = ""
    written_by: str = ""                # sphcli version that wrote the file

    @property
    def n_particles(self) -> int:
        return self.n_fluid + self.n_walls

    @property
    def adaptive(self) -> bool:
        """A model that adapts its step lands frames on a fixed interval: steps per frame
        vary."""
        return self.facts is not None and self.facts.adaptive

    @property
    def write_every(self) -> int:
        return 1 if self.adaptive else int(self.steps[1] - self.steps[0])

    @property
    def dt(self) -> float:
        """Time of one solver step (frames are dt * write_every apart); for an adaptive
        step, the frame interval (write_every = 1)."""
        return float(self.times[1] - self.times[0]) / self.write_every


@dataclass(frozen=True)
class Excluded:
    run_id: str
    seed: int | None
    status: str
    reason: str


@dataclass
class SweepMembers:
    folder: Path
    source: str                      # what the sweep was made from (manifest "source")
    description: str
    usable: list[Member]
    excluded: list[Excluded]


def scan_sweep(folder: str | Path) -> SweepMembers:
    """Read the manifest and the metadata of every member file (no positions)."""
    from sphcli.sweep.manifest import MANIFEST_JSON, read_manifest

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such sweep folder")
    if not (folder / MANIFEST_JSON).exists():
        raise InputError(f"{folder}: not a sweep folder (no {MANIFEST_JSON}); export reads "
                         f"the folder written by sphcli sweep -o")
    man = read_manifest(folder)
    usable, excluded = [], []
    for row in man.get("members", []):
        run_id, seed = str(row.get("run_id")), row.get("seed")
        status = str(row.get("status", "unknown"))
        if status != "completed":
            reason = row.get("error") or status
            excluded.append(Excluded(run_id, seed, status, reason.splitlines()[0] if reason else status))
            continue
        path = folder / row.get("path", f"runs/{run_id}.h5")
        try:
            member = _read_member(run_id, int(seed), path)
        except SphcliError as exc:
            excluded.append(Excluded(run_id, seed, "unreadable", str(exc).splitlines()[0]))
            continue
        if isinstance(member, Excluded):
            excluded.append(member)
        else:
            usable.append(member)
    return SweepMembers(folder, str(man.get("source", "")), str(man.get("description", "")),
                        usable, excluded)


def _read_member(run_id: str, seed: int, path: Path) -> Member | Excluded:
    if not path.exists():
        return Excluded(run_id, seed, "missing", f"{path}: no such file")
    with Trajectory(path) as tr:
        if tr.status != "completed":
            div = tr.divergence
            reason = div["message"] if div else f"file status {tr.status}"
            return Excluded(run_id, seed, tr.status, reason)
        m = Member(run_id, seed, path)
        m.n_frames = tr.n_frames
        m.steps = np.asarray(tr.steps(), np.int64)
        m.times = np.asarray(tr.times(), np.float64)
        m.n_fluid = tr.n_particles(FLUID_GROUP)
        m.domain_size = tr.domain_size
        m.scenario_toml = tr.scenario_toml
        m.written_by = str(tr.attrs.get("sphcli_version", ""))
        walls = tr.static_positions(WALL_GROUP)
        if walls is not None:
            m.n_walls = walls.shape[0]
            if m.n_walls:
                m.walls_lo, m.walls_hi = walls.min(0), walls.max(0)
        m.facts = model_facts(tr.model, m.scenario_toml, tr.attrs, path)
        if m.facts.wall_offsets is not None:
            m.wall_offset = _wall_offset(tr, m)
            if m.walls_lo is not None:  # the bounds hold the walls wherever they go
                m.walls_lo = m.walls_lo + m.wall_offset.min(0)
                m.walls_hi = m.walls_hi + m.wall_offset.max(0)
    return m


def _wall_offset(tr: Trajectory, m: Member) -> np.ndarray:
    """[n_frames, 2] the walls' displacement at every frame (ExportFacts.wall_offsets)."""
    try:
        return tr.per_frame_columns(m.facts.wall_offsets)
    except InputError as err:
        raise InputError(f"{err} (the walls of {m.run_id} move with their tank)") from None


def add_kinematic(m: Member, dx: float, reach: float) -> None:
    """A member whose file holds no wall particles gets its model's export wall particles
    (ExportFacts.kinematic_particles: every wall and obstacle surface sampled at spacing dx,
    `reach` deep), when the model has walls the file does not hold."""
    if m.facts is not None and m.facts.dataset_walls is not None:
        walls, kinds = m.facts.dataset_walls()
        m.kinematic = np.asarray(walls, np.float64).reshape(-1, 2)
        m.wall_kinds = np.asarray(kinds, np.int64)
        m.n_walls = m.kinematic.shape[0]
        if m.n_walls:  # the bounds still span the file's every wall layer (the solver's box)
            lo, hi = m.kinematic.min(0), m.kinematic.max(0)
            if m.walls_lo is not None:
                lo, hi = np.minimum(lo, m.walls_lo), np.maximum(hi, m.walls_hi)
            m.walls_lo, m.walls_hi = lo, hi
        return
    if m.n_walls or m.facts is None or m.facts.kinematic_particles is None:
        return
    walls = np.asarray(m.facts.kinematic_particles(dx, reach), np.float64).reshape(-1, 2)
    if len(walls):
        m.kinematic = walls
        m.n_walls = walls.shape[0]
        m.walls_lo, m.walls_hi = walls.min(0), walls.max(0)


def read_positions(m: Member, offset=(0.0, 0.0)) -> np.ndarray:
    """float32 [T, N, 2]: the fluid positions of every frame, then the wall particles
    (the file's, or those add_kinematic gave; repeated in every frame, plus the frame's
    displacement when they move with their container), each plus `offset` (added in
    float64, then rounded once to float32)."""
    with Trajectory(m.path) as tr:
        fluid = tr.all_positions(FLUID_GROUP, np.float64, m.first_frame,
                                 m.first_frame + m.n_frames)
        if m.kinematic is not None:
            walls = m.kinematic
        else:
            walls = tr.static_positions(WALL_GROUP) if m.n_walls else None
    if fluid.shape[:2] != (m.n_frames, m.n_fluid):
        raise InputError(f"{m.path}: {m.run_id}: holds {fluid.shape[0]} frames of "
                         f"{fluid.shape[1]} particles, expected {m.n_frames} of {m.n_fluid}")
    off = np.asarray(offset, np.float64)
    pos = np.empty((m.n_frames, m.n_particles, 2), np.float32)
    pos[:, : m.n_fluid] = np.asarray(fluid, np.float64)[..., :2] + off
    if m.n_walls:
        walls = np.asarray(walls, np.float64)[:, :2] + off
        if m.wall_offset is not None:  # walls that move with their container
            shift = m.wall_offset[m.first_frame: m.first_frame + m.n_frames]
            pos[:, m.n_fluid:] = walls[None] + shift[:, None, :]
        else:
            pos[:, m.n_fluid:] = walls[None]
    return pos


def model_facts(model: str, scenario_toml: str, attrs: dict, path: Path) -> ModelFacts:
    """dx, body force and wall margin of a member, from its resolved scenario: a registered
    model's spec says (ModelSpec.export_facts). A model that is not registered (a file of
    another sphcli): dx = twice the file's particle radius, gravity from
    `[<model>] gravity` (a number along -y or an [x, y] vector), no margin beyond its
    wall particles."""
    try:
        doc = tomllib.loads(scenario_toml)
    except tomllib.TOMLDecodeError:
        raise InputError(f"{path}: parameters/scenario: not a readable TOML scenario") from None
    if model in REGISTRY.names():
        sc = validate_document(doc, f"{path} parameters/scenario").scenario
        return spec_of(sc).export_facts(sc)
    section = doc.get(model, {}) if isinstance(doc.get(model), dict) else {}
    g = section.get("gravity", 0.0)
    if isinstance(g, (int, float)):
        gravity = (0.0, -float(g))
    elif isinstance(g, list) and len(g) >= 2:
        gravity = (float(g[0]), float(g[1]))
    else:
        gravity = (0.0, 0.0)
    radius = float(attrs.get("particle_radius", 0.0) or 0.0)
    viscosity = section.get("viscosity", 0.0)
    return ModelFacts(model, 2.0 * radius, gravity, 0.0,
                      float(viscosity) if isinstance(viscosity, (int, float)) else 0.0,
                      f"sphcli {model}",
                      gravity_note=f"[{model}] gravity, in the model's length per time^2")


def check_spacing(m: Member) -> None:
    """Frames must be evenly spaced in steps and time (at least 3 of them)."""
    if m.n_frames < 3:
        raise InputError(f"{m.path}: {m.run_id} has {m.n_frames} frames; a trajectory needs "
                         f"at least 3 (one acceleration)")
    d = np.diff(m.steps)
    if not m.adaptive and (np.any(d != d[0]) or d[0] <= 0):
        raise InputError(f"{m.path}: {m.run_id}: frames are not evenly spaced (steps "
                         f"{m.steps[0]}, {m.steps[1]}, ..., {m.steps[-2]}, {m.steps[-1]}); use "
                         f"a simulation.steps that is a multiple of simulation.output_every")
    t = np.diff(m.times)
    if not np.allclose(t, t[0], rtol=1e-9, atol=0.0) or not t[0] > 0 or not math.isfinite(t[0]):
        raise InputError(f"{m.path}: {m.run_id}: frame times are not evenly spaced")
