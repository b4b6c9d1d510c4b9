"""`export_sweep`: a sweep folder -> a LagrangeBench or GNS dataset with a dataset card.

Steps: scan the members (usable / excluded), check frame spacing and model facts agree,
give a model without wall particles its export wall particles (ExportFacts.
kinematic_particles), split by seed, check equal lengths per split, then write every
trajectory (shifted so the bounds start at 0, each checked for non-finite and out-of-bounds
positions) into a temporary folder beside the target, refuse a median fluid displacement per
frame above SPARSE_LIMIT connectivity radii (unless allowed), add metadata.json (statistics,
layout), force.py and README.md, and only then move it into place. A refusal at any point
leaves the target as it was.

Units (metadata `dt`, `write_every`, `dx`): `write_every` is the number of solver steps
between frames (from the files' step counters), `dt` the time of one step (frame time
spacing / write_every). For the thesis model time is counted in steps, so dt = 1 and frames
are `simulation.output_every` apart (sub-steps are internal to a step); `dx` is the lattice
spacing the fluid blocks start with.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sphcli import __version__
from sphcli.errors import InputError
from sphcli.export import card
from sphcli.export.source import (
    Excluded,
    Member,
    add_kinematic,
    check_spacing,
    read_positions,
    scan_sweep,
)
from sphcli.export.splits import SPLITS, parse_split, split_by_seed
from sphcli.export.stats import Statistics, minimum_image
from sphcli.export.writers import (
    GNS_KINEMATIC,
    GNS_WATER,
    LB_FLUID,
    LB_MOVING_WALL,
    LB_WALL,
    GNSSplit,
    LagrangeBenchSplit,
    force_py,
)

FORMATS = ("lagrangebench", "gns")
CONNECTIVITY_PER_DX = 1.45  # default_connectivity_radius = 1.45 dx, as the published sets
CARD_MARKER = "<!-- sphcli dataset card -->"
# Largest median displacement per frame of the fluid particles, in connectivity radii, that
# an export accepts without --allow-sparse-frames: beyond it most graph edges of a frame
# are gone in the next one (the thesis sweep at 1.86 R kept 12 % of them).
SPARSE_LIMIT = 0.5


@dataclass
class ExportResult:
    path: Path                          # the dataset folder
    format: str
    splits: dict[str, list[Member]]
    excluded: list[Excluded]
    metadata: dict
    bytes: int


def _case(case: str | None, model: str) -> str:
    case = case if case is not None else model[:3].upper()
    if not (len(case) == 3 and case.isascii() and case.isalpha() and case.isupper()):
        raise InputError(f"--case {case}: expected three capital letters (LagrangeBench infers "
                         f"the case from the folder name 2D_<CASE>_...)")
    return case


def _same_run_setup(usable: list[Member]) -> None:
    ref = usable[0]
    for m in usable[1:]:
        if m.facts.model != ref.facts.model:
            raise InputError(f"{m.path}: {m.run_id} is model {m.facts.model}, {ref.run_id} is "
                             f"{ref.facts.model}; a dataset holds one model")
        if m.write_every != ref.write_every or not math.isclose(m.dt, ref.dt, rel_tol=1e-9):
            raise InputError(f"{m.path}: {m.run_id} writes a frame every {m.write_every} steps "
                             f"of {m.dt:g}, {ref.run_id} every {ref.write_every} of {ref.dt:g}; "
                             f"a dataset needs one frame spacing")
        if not np.allclose(m.facts.gravity, ref.facts.gravity, rtol=1e-12, atol=0.0):
            raise InputError(f"{m.path}: {m.run_id} has gravity {list(m.facts.gravity)}, "
                             f"{ref.run_id} {list(ref.facts.gravity)}; a dataset has one body "
                             f"force (force.py)")


def _same_particle_count(folder, usable: list[Member]) -> None:
    """LagrangeBench batches trajectories of one particle count: its Trainer fails on
    mixed counts ("vmap got inconsistent sizes" at batch size 1, "all input arrays must
    have the same shape" at 2, measured with lagrangebench 0.2.0)."""
    counts = sorted({m.n_particles for m in usable})
    if len(counts) > 1:
        raise InputError(f"{folder}: members hold {counts[0]} to {counts[-1]} particles; a "
                         f"LagrangeBench dataset needs one particle count (its Trainer "
                         f"stacks trajectories): keep the count per seed (randomize."
                         f"fluid_scale = [1.0, 1.0], or count with spacing = \"rest\" for "
                         f"the thesis model), or export --format gns")


def _equal_lengths(splits: dict[str, list[Member]]) -> None:
    for name, members in splits.items():
        lengths = {m.n_frames for m in members}
        if len(lengths) > 1:
            shown = ", ".join(f"{m.run_id}: {m.n_frames}" for m in members[:4])
            raise InputError(f"{name}: trajectories of one split need equal lengths, got "
                             f"{sorted(lengths)} frames ({shown}{', ...' if len(members) > 4 else ''})")


def _bounds(usable: list[Member], dx: float) -> list[list[float]]:
    """In simulation coordinates: the box of every member widened by its model's wall
    margin and by its wall particles plus dx/2 (LagrangeBench's 2D_DAM: the outer wall
    layer half a spacing inside the bounds), so every legal position lies strictly inside."""
    lo = np.full(2, np.inf)
    hi = np.full(2, -np.inf)
    for m in usable:
        margin = m.facts.wall_margin
        lo = np.minimum(lo, [-margin, -margin])
        hi = np.maximum(hi, np.asarray(m.domain_size, float) + margin)
        if m.walls_lo is not None:
            lo = np.minimum(lo, m.walls_lo - 0.5 * dx)
            hi = np.maximum(hi, m.walls_hi + 0.5 * dx)
    # a periodic axis: the box exactly (LagrangeBench's periodic displacement wraps by it)
    for d in range(2):
        if usable[0].facts.periodic[d]:
            lo[d], hi[d] = 0.0, float(usable[0].domain_size[d])
    return [[float(lo[d]), float(hi[d])] for d in range(2)]


def _shifted(bounds: list[list[float]], radius: float,
             periodic=(False, False)) -> tuple[list[float], list[list[float]]]:
    """(offset, exported bounds): positions are written plus offset = -lower bound, so the
    bounds start at 0. LagrangeBench's neighbour search (jax_md's cell list) bins absolute
    positions into cells covering [0, upper - lower) and misses the pairs of particles
    outside it; its wall-distance feature uses the bounds as given. The upper bounds are
    raised to the nearest cell-grid-safe float32 (_cell_grid_safe), except along a periodic
    axis, whose bounds are the period."""
    offset = [_round_sig(-lo, 12) for lo, _ in bounds]  # 0.15, not 0.15000000000000002
    return offset, [[0.0, _round_sig(hi + off, 12) if periodic[d] else
                     _cell_grid_safe(_round_sig(hi + off, 12), radius)]
                    for d, ((_, hi), off) in enumerate(zip(bounds, offset))]


def _cell_grid_safe(upper: float, radius: float) -> float:
    """The smallest float32 upper bound >= `upper` on which LagrangeBench's neighbour
    search counts the cells it fills as it lays them out. jax_md's neighbor_list casts
    the box to float32; its cell list lays out n = floor(box / R) cells of size box / n,
    but sizes its cells' capacity by recounting floor(box / size) cells: for a box such as
    132 with R = 2.09 that is 62, not 63, the capacity is estimated on the wrong grid, and
    LagrangeBench reallocates its neighbour list forever (measured with lagrangebench
    0.2.0 / jax-sph 0.0.3)."""
    r = np.float32(radius)

    def safe(value: float) -> bool:
        box = np.float32(value)
        cells = np.floor(box / r)
        return bool(cells < 1 or np.floor(box / (box / cells)) == cells)

    if safe(upper) or upper <= 0:
        return upper
    step = 10.0 ** (math.floor(math.log10(upper)) - 6)  # 132 -> 132.0003
    for k in range(1, 100_000):
        value = float(f"{upper + k * step:.12g}")
        if safe(value):
            return value
    return upper


def _frame_spacing(moved: list[np.ndarray], radius: float) -> dict:
    """Median and 90th percentile of |x[t+1] - x[t]| over every fluid particle and frame of
    every member, in connectivity radii."""
    d = np.concatenate([a.ravel() for a in moved]) / radius
    return {"median": float(np.median(d)), "p90": float(np.percentile(d, 90))}


def _check_frame_spacing(folder, spacing: dict, per_member: list[tuple[float, Member]],
                         allow: bool) -> None:
    if spacing["median"] <= SPARSE_LIMIT or allow:
        return
    worst, m = max(per_member, key=lambda t: t[0])
    raise InputError(f"{folder}: fluid particles move a median {spacing['median']:.2f} "
                     f"connectivity radii per frame (p90 {spacing['p90']:.2f}; {m.run_id}: "
                     f"{worst:.2f}), more than {SPARSE_LIMIT:g}: a learned simulator cannot "
                     f"follow them from frame to frame; write frames closer together "
                     f"(simulation.output_every or output.interval) or pass "
                     f"--allow-sparse-frames")


def _check_positions(m: Member, pos: np.ndarray, bounds: list[list[float]],
                     offset: list[float]) -> None:
    """pos as exported (plus offset) against the exported bounds; the message gives the
    simulation's coordinates."""
    finite = np.isfinite(pos).all(axis=2)
    if not finite.all():
        t, i = map(int, np.argwhere(~finite)[0])
        raise InputError(f"{m.path}: {m.run_id}: non-finite position of particle {i} in frame "
                         f"{t}; refusing to export it")
    lo = np.array([b[0] for b in bounds], np.float32)
    hi = np.array([b[1] for b in bounds], np.float32)
    inside = ((pos >= lo) & (pos < hi)).all(axis=2)
    if not inside.all():
        t, i = map(int, np.argwhere(~inside)[0])
        x, y = (float(pos[t, i, d]) - offset[d] for d in range(2))
        sim = [[b[0] - offset[d], b[1] - offset[d]] for d, b in enumerate(bounds)]
        raise InputError(f"{m.path}: {m.run_id}: particle {i} at ({x:.6g}, {y:.6g}) in frame {t} "
                         f"is outside the bounds {_fmt_bounds(sim)} (box plus wall margin); "
                         f"refusing to export it")


def _fmt_bounds(b) -> str:
    return "[" + ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in b) + "]"


def _round_sig(x: float, digits: int = 3) -> float:
    return float(f"{x:.{digits}g}") if x else 0.0


def _is_ours(path: Path) -> bool:
    readme = path / "README.md"
    try:
        return (path / "metadata.json").exists() and readme.read_text(
            encoding="utf-8").startswith(CARD_MARKER)
    except OSError:
        return False


def _check_target(target: Path, force: bool) -> None:
    if target.exists() and not target.is_dir():
        raise InputError(f"{target}: exists and is not a folder")
    if target.is_dir() and any(target.iterdir()):
        if not force:
            raise InputError(f"{target}: output exists; pass --force to replace it")
        if not _is_ours(target):
            raise InputError(f"{target}: exists and is not an sphcli dataset (no dataset card); "
                             f"--force replaces only sphcli exports, choose another -o")


def _claim_target(target: Path, force: bool):
    """Claim the dataset folder's name for the whole export (io/h5md.py `claim_output`:
    refused while another live process holds it, with or without `force`), then check
    it (_check_target)."""
    from sphcli.io.h5md import OutputInUse, claim_output

    try:
        claim = claim_output(target)
    except OutputInUse:
        raise
    except InputError:
        _check_target(target, force)
        raise
    try:
        _check_target(target, force)
    except BaseException:
        claim.release()
        raise
    return claim


class _LagrangeBenchSplitOnDisk(LagrangeBenchSplit):
    """A LagrangeBench split written through io/h5md.py's file-object driver, which stops
    passing writes to the disk after the first failure and keeps it: on a full disk HDF5
    still closes the file, and the failure is one error line. (HDF5 writing to a full disk
    by itself keeps a metadata cache it can never flush: the file never closes, every later
    h5py call prints a traceback and the process crashes at exit.)"""

    def __init__(self, path: Path):
        from sphcli.io.h5md import create_empty, open_rw

        self.path = Path(path)
        self.count = 0
        create_empty(self.path, 0)
        self.file, self._raw = open_rw(self.path)

    def add(self, positions: np.ndarray, n_fluid: int, n_walls: int,
            wall_kinds: np.ndarray | None = None) -> str:
        try:
            key = super().add(positions, n_fluid, n_walls, wall_kinds)
        except (OSError, RuntimeError):
            self._raise_first()
            raise
        self._raise_first()
        return key

    def close(self) -> None:
        try:
            super().close()
        except (OSError, RuntimeError):
            self._raise_first()
            raise
        finally:
            self._raw.close()
        self._raise_first()

    def _raise_first(self) -> None:
        """The first write that failed (a full disk), if any."""
        if self._raw.error is not None:
            raise self._raw.error


def _write_reason(exc: BaseException) -> str:
    """One line: the operating system's reason (HDF5's messages hold a ctime() date, with
    its newline, and the whole buffer description)."""
    from sphcli.io.h5md import os_reason

    text = str(exc)
    if "error message = " in text or "errno = " in text:  # HDF5's: the OS reason inside
        reason = os_reason(exc)
    else:
        reason = getattr(exc, "strerror", None) or os_reason(exc)
    return reason.strip().splitlines()[0] if reason and reason.strip() else type(exc).__name__


def _swap_in(tmp: Path, target: Path) -> None:
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def export_sweep(sweep_dir: str | Path, fmt: str, out: str | Path, *,
                 split: str | tuple[int, int, int] = "2:1:1", force: bool = False,
                 case: str | None = None, allow_sparse_frames: bool = False,
                 skip_frames: int = 0, name: str | None = None) -> ExportResult:
    """Export the completed members of a sweep folder as a `fmt` dataset under `out`.

    lagrangebench: the dataset folder is `out/2D_{CASE}_{num_particles_max}_{T}every{write_every}`
    (T = frames per training trajectory), or `out/{name}`; gns: `out` itself. Existing
    output is refused unless `force` (and then replaced only if it is an sphcli dataset).
    Frames whose fluid moves a median of more than SPARSE_LIMIT connectivity radii are
    refused unless `allow_sparse_frames`. The first `skip_frames` frames of every
    trajectory are left out (a burn-in: LagrangeBench's skip_first_n_frames). A sweep of one
    member is split in time as LagrangeBench's generator splits one long trajectory
    (time_split)."""
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt}: expected lagrangebench or gns")
    ratio = parse_split(split) if isinstance(split, str) else tuple(split)
    found = scan_sweep(sweep_dir)
    usable = found.usable
    if not usable:
        raise InputError(f"{found.folder}: no completed members to export "
                         f"({len(found.excluded)} excluded)")
    for m in usable:
        check_spacing(m)
    if name is not None and (not name or Path(name).name != name or name.startswith(".")):
        raise InputError(f"--name {name}: expected a folder name (no path separators, not "
                         f"hidden)")
    if skip_frames:
        usable = [_skip(m, skip_frames) for m in usable]
    _same_run_setup(usable)
    dxs = [m.facts.dx for m in usable]
    dx = float(np.mean(dxs))
    radius = _round_sig(CONNECTIVITY_PER_DX * dx)
    for m in usable:
        add_kinematic(m, dx, radius)
    if fmt == "lagrangebench":
        _same_particle_count(found.folder, usable)
    case = _case(case, usable[0].facts.model)
    splits = time_split(usable[0], ratio) if len(usable) == 1 else split_by_seed(usable, ratio)
    _equal_lengths(splits)
    ref = splits["train"][0]
    sim_bounds = _bounds(usable, dx)
    periodic = tuple(bool(p) for p in ref.facts.periodic)
    offset, bounds = _shifted(sim_bounds, radius, periodic)
    period = ([bounds[d][1] if periodic[d] else 0.0 for d in range(2)] if any(periodic)
              else None)
    n_max = max(m.n_particles for m in usable)
    frames = {name: ms[0].n_frames for name, ms in splits.items()}
    out = Path(out)
    if fmt == "lagrangebench":
        target = out / (name or f"2D_{case}_{n_max}_{frames['train']}every{ref.write_every}")
    else:
        target = out
    made = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
    claim = _claim_target(target, force)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
    except OSError as exc:
        claim.release()
        raise InputError(f"{target}: cannot write output ({exc.strerror or exc})") from None
    try:
        stats = Statistics(dim=2)
        keys: dict[str, list[tuple[str, Member]]] = {}
        moved, per_member = [], []
        for name in SPLITS:
            if fmt == "lagrangebench":
                writer = _LagrangeBenchSplitOnDisk(tmp / f"{name}.h5")
            else:
                writer = GNSSplit(tmp / f"{name}.npz")
            keys[name] = []
            try:
                for m in splits[name]:
                    pos = read_positions(m, offset)
                    if period is not None:  # float32 rounding may land a position on L
                        for d in range(2):
                            if period[d] > 0:
                                edge = pos[..., d] >= np.float32(period[d])
                                pos[..., d][edge] -= np.float32(period[d])
                    _check_positions(m, pos, bounds, offset)
                    fluid = pos[:, : m.n_fluid]
                    stats.add(fluid, period)
                    step = np.linalg.norm(minimum_image(np.diff(fluid.astype(np.float64),
                                                                axis=0), period), axis=2)
                    moved.append(step.astype(np.float32))
                    per_member.append((float(np.median(step)) / radius, m))
                    keys[name].append((writer.add(pos, m.n_fluid, m.n_walls, m.wall_kinds), m))
            finally:
                writer.close()
        spacing = _frame_spacing(moved, radius)
        _check_frame_spacing(found.folder, spacing, per_member, allow_sparse_frames)
        moments = stats.result()
        meta = _metadata(fmt, case, ref, splits, frames, bounds, n_max, dx, moments, found)
        meta["periodic_boundary_conditions"] = list(periodic)
        meta.update(_layout(usable, offset, spacing, fmt))
        (tmp / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
        gravity = ref.facts.gravity
        if fmt == "lagrangebench" and (any(g != 0.0 for g in gravity)
                                       or ref.facts.body_regions):
            regions = [((lo[0] + offset[0], lo[1] + offset[1], lo[2] + offset[0],
                         lo[3] + offset[1]), acc) for lo, acc in ref.facts.body_regions]
            (tmp / "force.py").write_text(force_py(gravity, _gravity_note(ref), regions),
                                          encoding="utf-8")
        text = card.dataset_card(CARD_MARKER, fmt, target.name, found, splits, keys, meta,
                                 dx_range=(min(dxs), max(dxs)))
        (tmp / "README.md").write_text(text, encoding="utf-8")
        size = sum(p.stat().st_size for p in tmp.iterdir() if p.is_file())
        _swap_in(tmp, target)
    except (OSError, RuntimeError) as exc:  # reading member files is checked in
        # read_positions: a write failed (h5py raises RuntimeError for some of them)
        shutil.rmtree(tmp, ignore_errors=True)
        raise InputError(f"{target}: cannot write output ({_write_reason(exc)})") from None
    except BaseException:  # a refusal (frame spacing, bounds) leaves nothing behind
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        claim.release()
        if not target.exists():
            _remove_empty(made)
    return ExportResult(target, fmt, splits, found.excluded, meta, size)


def _window(m: Member, lo: int, hi: int) -> Member:
    """The member's frames lo .. hi - 1 as a member of their own."""
    return dataclasses.replace(m, first_frame=m.first_frame + lo, n_frames=hi - lo,
                               steps=m.steps[lo:hi], times=m.times[lo:hi])


def _skip(m: Member, n: int) -> Member:
    if m.n_frames - n < 3:
        raise InputError(f"--skip-frames {n}: {m.run_id} has {m.n_frames} frames; at least 3 "
                         f"must remain")
    return _window(m, n, m.n_frames)


def time_split(m: Member, ratio: tuple[int, int, int]) -> dict[str, list[Member]]:
    """One trajectory cut in time, as LagrangeBench's generator (gen_dataset.py, one long
    trajectory) does: valid and test each get ceil(valid / total x frames) frames, train
    the first rest; each split is one trajectory."""
    n = m.n_frames
    n_eval = math.ceil(ratio[1] / sum(ratio) * n)
    if n - 2 * n_eval < 3 or n_eval < 3:
        raise InputError(f"--split {':'.join(map(str, ratio))}: one trajectory of {n} frames "
                         f"is split in time, and each split needs at least 3 frames (train "
                         f"{n - 2 * n_eval}, valid and test {n_eval} each)")
    cut = [0, n - 2 * n_eval, n - n_eval, n]
    return {s: [_window(m, cut[k], cut[k + 1])] for k, s in enumerate(SPLITS)}


def _layout(usable: list[Member], offset: list[float], spacing: dict, fmt: str) -> dict:
    """What the arrays hold beyond the published keys: the type ids, where the walls come
    from, the shift of every position, the fluid's box in exported coordinates and the
    measured frame spacing."""
    fluid, wall = (LB_FLUID, LB_WALL) if fmt == "lagrangebench" else (GNS_WATER, GNS_KINEMATIC)
    moving = any(m.wall_kinds is not None and np.any(m.wall_kinds == 2) for m in usable)
    ids = {"fluid": fluid, "wall": wall}
    if moving and fmt == "lagrangebench":
        ids["moving_wall"] = LB_MOVING_WALL
    w = max(m.domain_size[0] for m in usable)
    h = max(m.domain_size[1] for m in usable)
    walls = sorted({m.n_walls for m in usable})
    if walls == [0]:
        source = "none"
    elif any(m.wall_kinds is not None for m in usable):
        source = ("the solver's own boundary particles, as the model gives them for "
                  "datasets (ExportFacts.dataset_walls)")
    elif any(m.kinematic is not None for m in usable):
        source = ("added by the export: the model's walls and obstacles sampled at dx, "
                  "their first layer on the surface, layers reaching the connectivity radius "
                  "deep")
    else:
        source = "the solver's own boundary particles (particles/walls)"
    return {
        "particle_type_ids": ids,
        "num_wall_particles": walls[0] if len(walls) == 1 else walls,
        "wall_particles": source,
        "position_offset": offset,
        "fluid_box": [[offset[0], offset[0] + w], [offset[1], offset[1] + h]],
        "frame_displacement": {"median": _round_sig(spacing["median"]),
                               "p90": _round_sig(spacing["p90"]), "limit": SPARSE_LIMIT,
                               "unit": "default_connectivity_radius"},
    }


def _remove_empty(made: list[Path]) -> None:
    """Remove the folders a failed export created (innermost first), while empty."""
    for folder in made:
        try:
            folder.rmdir()
        except OSError:
            break


def _gravity_note(m: Member) -> str:
    return m.facts.gravity_note


def _metadata(fmt, case, ref: Member, splits, frames, bounds, n_max, dx, moments, found) -> dict:
    radius = _round_sig(CONNECTIVITY_PER_DX * dx)
    gravity = ref.facts.gravity
    common = {
        "dim": 2,
        "bounds": bounds,
        "periodic_boundary_conditions": [False, False],
        "default_connectivity_radius": radius,
        **moments,
    }
    counts = {f"num_trajs_{name}": len(ms) for name, ms in splits.items()}
    lengths = {f"sequence_length_{name}": frames[name] - 1 for name in SPLITS}
    t_end = float(ref.times[frames["train"] - 1] - ref.times[0])
    info = {
        "sphcli_version": __version__,
        "sphcli_model": ref.facts.model,
        "source_sweep": str(found.folder),
        "units": ref.facts.units + ("; dt is the time between frames (GNS)" if fmt == "gns"
                                    else "; frames are dt x write_every apart "
                                         "(LagrangeBench)"),
        "excluded_members": [e.run_id for e in found.excluded],
    }
    if fmt == "lagrangebench":
        meta = {
            "case": case,
            "solver": ref.facts.solver,
            "dx": dx,
            "dt": ref.dt,
            "write_every": ref.write_every,
            "t_end": t_end,
            "viscosity": ref.facts.viscosity,
            # LagrangeBench's magnitude of the external force: gravity's, or else the largest
            # body-force region's (its 2D_RPF has 1.0)
            "g_ext_magnitude": float(math.hypot(*gravity)) or max(
                (float(math.hypot(*acc)) for _, acc in ref.facts.body_regions), default=0.0),
            **lengths,
            **counts,
            "num_particles_max": n_max,
            **common,
            **info,
        }
    else:
        meta = {
            "dt": ref.dt * ref.write_every,
            "sequence_length": frames["train"] - 1,
            **lengths,
            **counts,
            "dx": dx,
            "num_particles_max": n_max,
            **common,
            **info,
        }
    return meta
