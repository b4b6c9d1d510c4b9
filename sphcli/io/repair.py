"""`sphcli repair`: make a file that a kill, a full disk, a truncated copy or other damage left
unreadable readable again, and resumable.

Never in place. The file is copied to a temporary work copy next to the output; the work
copy gets its end-of-allocation address set to its size (io/superblock.py: raised, the
usual damage a kill in the middle of a flush leaves; lowered for a truncated copy). A fresh
file is built from it under a temporary name in the same directory: every frame that reads
back (committed, every chunk written and inside the file, increasing steps, finite values)
and everything else that reads. Only then is the original hard-linked to `<name>.bak`
(copied where hard links are not supported) and the fresh file renamed over it, so the
original bytes exist under one of the two names at every moment.

What the fresh file holds, so that `sphcli resume` continues it bit for bit:
- every /parameters attribute a run modifies exists (a kill or a cut may have lost one);
  `frames_committed` is the number of frames kept;
- when frames were lost (fewer kept than committed, or the count unreadable), the status of
  a completed or diverged run becomes "interrupted": resume recomputes the lost frames from
  the newest checkpoint still valid for the kept frames, or from step 0 (a run is
  deterministic); a divergence record is dropped with them (the resumed run finds it again);
- checkpoint slots keep their layout; a slot survives only if its checksum matches and its
  frames were kept, the other is emptied.

The fresh file must then pass every check the readers make (`Trajectory.verify`); damage that
leaves it failing, or that leaves nothing to recover (no readable root, no particle
positions), is bad input: one line, exit 2, nothing changed. No read allocates more than
the file can hold (reader.storage_problem).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from sphcli.errors import InputError
from sphcli.io import checkpoint, superblock
from sphcli.io.h5md import create_empty, open_rw, os_reason
from sphcli.io.reader import (
    _READ_ERRORS,
    MAX_RATIO,
    Trajectory,
    _compressing,
    _plain,
    _reason,
    attr_problem,
    read_attr,
    storage_problem,
)

_ERRORS = _READ_ERRORS
_BLOCK_BYTES = 64 * 2**20  # at most this much read at a time
_BLOCK = 64  # frames read at a time (fewer for large frames)
ESSENTIAL = ("particles/fluid/position/value", "particles/fluid/position/step",
             "particles/fluid/position/time")
# /parameters attributes a run modifies in place, and their values in a new file
# (h5md.H5MDWriter._write_parameters): a repaired file has every one of them.
# /parameters attributes whose damage cannot be undone: the readers' drawing depends on them
UNFIXABLE = ("particle_radius",)
RUN_ATTRS = {"status": "running", "completed": False, "frames_committed": np.int64(0),
             "summary": "", "resumes": np.int64(0), "started_from": ""}


@dataclass
class RepairResult:
    path: Path
    changed: bool
    frames: int  # frames in the repaired file
    committed: int | None  # frames the damaged file claimed (None: unreadable)
    steps: tuple[int, int] | None
    checkpoint_step: int | None
    status: str = ""
    backup: Path | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def lost(self) -> bool:
        """Frames were dropped (or the file's count of them was unreadable)."""
        return self.committed is None or self.frames < self.committed

    def line(self) -> str:
        if not self.changed:
            return f"{self.path}: healthy ({self.frames} frames); nothing to repair"
        span = f" (steps {self.steps[0]}..{self.steps[1]})" if self.steps else ""
        if self.committed is None:
            kept = f"kept {self.frames} frames{span} (its count of committed frames was " \
                   "unreadable)"
        else:
            kept = f"kept {self.frames} of {self.committed} committed frames{span}"
        if self.status == "completed":
            ck = "; the run is complete"
        elif self.status == "diverged":
            ck = "; the run diverged"
        else:
            verb = "recomputes the lost frames and continues" if self.lost else "continues"
            if self.checkpoint_step is not None:
                ck = (f"; `sphcli resume {self.path}` {verb} exactly from the checkpoint at "
                      f"step {self.checkpoint_step}")
            else:
                ck = f"; no checkpoint: `sphcli resume {self.path}` re-runs from the start"
        backup = f"; original kept as {self.backup}" if self.backup else ""
        return f"repaired {self.path}: {kept}{ck}{backup}"


def _healthy(path: Path) -> int | None:
    """Frames of a file that needs nothing (it passes every reader check), else None."""
    found = superblock.read_eoa(path)
    if found is not None and found[1] != path.stat().st_size:
        return None
    try:
        with Trajectory(path) as tr:
            tr.verify()
            return tr.n_frames
    except InputError:
        return None


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):  # e.g. never created on a read-only file system
        path.unlink(missing_ok=True)


def repair_file(path: str | os.PathLike, output: str | os.PathLike | None = None,
                force: bool = False) -> RepairResult:
    """Repair `path` (keeping the original as <name>.bak), or write the repaired copy to
    `output` and leave `path` untouched."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected a trajectory file")
    if not path.is_file():
        raise InputError(f"{path}: not a regular file, expected a trajectory file")
    out = Path(output) if output is not None else None
    if out is not None:
        if out.is_dir():
            raise InputError(f"{out}: is a directory, expected an output file")
        if out.exists() and os.path.samefile(out, path):
            raise InputError(f"{out}: is the file to repair; leave out -o to repair it in "
                             "place (the original is kept as .bak)")
        if out.exists() and not force:
            raise InputError(f"{out}: output exists; pass --force to overwrite it")
    try:
        n = _healthy(path) if out is None else None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if n is not None:
        return RepairResult(path, False, n, n, None, None)
    target = out or path
    work = target.with_name(f".{target.name}.repair-{os.getpid()}")
    fresh = target.with_name(f".{target.name}.repaired-{os.getpid()}")
    try:
        try:
            shutil.copyfile(path, work)
            superblock.match_eoa_to_file_size(work)
        except OSError as exc:
            if exc.filename == str(path):  # the input, not the work copy, failed
                raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
            raise
        result = _rebuild(work, fresh, path)
        _check_rebuilt(fresh, path)
        if out is None:
            result.backup = _backup(path)
        os.replace(fresh, target)
    except OSError as exc:
        where = target.parent if str(target.parent) else Path(".")
        raise InputError(f"{path}: cannot repair: cannot write in {where} "
                         f"({exc.strerror or os_reason(exc)}); {path} is unchanged") from None
    finally:
        _remove(work)
        _remove(fresh)
    result.path = target
    result.changed = True
    return result


def _check_rebuilt(fresh: Path, shown: Path) -> None:
    """The rebuilt file passes every reader check, or the damage is not repairable."""
    try:
        with Trajectory(fresh) as tr:
            tr.verify()
    except InputError as exc:
        text = str(exc)
        text = text[len(f"{fresh}: "):] if text.startswith(f"{fresh}: ") else text
        text = re.sub(r"; `sphcli repair [^`]*` may recover.*$", "", text)
        raise InputError(f"{shown}: cannot repair: {text}") from None


def _backup(path: Path) -> Path:
    backup = path.with_name(path.name + ".bak")
    k = 1
    while backup.exists():
        backup = path.with_name(f"{path.name}.bak{k}")
        k += 1
    try:
        os.link(path, backup)
    except OSError:
        shutil.copy2(path, backup)
    return backup


def _cannot(shown: Path, why: str) -> InputError:
    return InputError(f"{shown}: cannot repair: {why}")


def _rebuild(work: Path, fresh: Path, shown: Path) -> RepairResult:
    size = work.stat().st_size
    try:
        src = h5py.File(work, "r", locking=False)
    except _ERRORS:
        raise _cannot(shown, "not an HDF5 file sphcli can open, even after fixing its "
                             "end-of-file address") from None
    with src:
        try:
            for need in ("h5md", "particles", "parameters"):
                if need not in src:
                    raise _cannot(shown, f"not an sphcli file (no /{need})")
            for name in ESSENTIAL:
                if not isinstance(src.get(name), h5py.Dataset):
                    raise _cannot(shown, f"no readable {name}: no frame to recover")
        except _ERRORS as exc:
            raise _cannot(shown, f"its group structure is unreadable ({_reason(exc)}); "
                                 "nothing to recover") from None
        notes: list[str] = []
        attrs = _attributes(src["parameters"], size, notes)
        committed = attrs.get("frames_committed")
        committed = _plain(committed) if committed is not None else None
        if committed is not None and attr_problem("frames_committed", committed):
            notes.append(f"parameters frames_committed {committed!r} is not a frame count: "
                         "ignored")
            committed = None
        series = _time_dependent(src, notes)
        for name in ESSENTIAL:
            if src[name] not in series:
                raise _cannot(shown, f"{name} is not a dataset sphcli writes")
        problem = _layout_problem([src[name] for name in ESSENTIAL], series, size)
        if problem:
            raise _cannot(shown, problem)
        n = _readable_frames(series, committed, size)
        expected = _plain(attrs.get("expected_frames", 0))
        expected = expected if not attr_problem("expected_frames", expected) else 0
        lost = committed is None or n < committed
        try:
            create_empty(fresh, max(int(expected), n))
            dst, raw = open_rw(fresh)
        except _ERRORS as exc:
            raise OSError(getattr(exc, "errno", None) or 0, os_reason(exc)) from None
        try:
            with raw, dst:
                try:
                    status, ck_step = _fill(src, dst, series, n, attrs, committed, lost,
                                            size, notes)
                except InputError as exc:  # damage with no fix
                    raise _cannot(shown, str(exc)) from None
                steps = _steps(dst, n)
                dst.flush()
                dst.close()
                if raw.error is not None:
                    raise raw.error
        except _ERRORS as exc:
            if raw.error is not None:  # a full disk: what failed first
                raise raw.error from None
            if isinstance(exc, OSError):
                raise
            raise _cannot(shown, _reason(exc)) from None
        with open(fresh, "rb+") as fh:
            os.fsync(fh.fileno())
    return RepairResult(shown, True, n, committed, steps, ck_step, status, notes=notes)


def _fill(src, dst, series, n: int, attrs: dict, committed, lost: bool, size: int,
          notes: list[str]) -> tuple[str, int | None]:
    """Copy everything into the fresh file; returns (status, newest checkpoint step)."""
    links: dict = {}
    for top in ("h5md", "particles", "observables"):
        if top in src:
            g = dst.create_group(top)
            _copy_group(src[top], g, series, n, links, size, notes)
    status = _plain(attrs.get("status"))
    if not isinstance(status, str) or not status:
        notes.append("parameters status unreadable: set to interrupted")
        status = "interrupted"
    if lost and status in ("completed", "diverged"):
        notes.append(f"the run had {status}; frames were lost: status set to interrupted "
                     "(`sphcli resume` recomputes them)")
        status = "interrupted"
    p = dst.create_group("parameters")
    for key, value in attrs.items():
        problem = attr_problem(key, _plain(value))
        if problem and key == "domain_size":
            value = _domain_from_scenario(attrs.get("scenario"))
            if value is None:
                raise InputError(f"{problem}, and the stored scenario has no domain.size")
            notes.append(f"{problem}: set to the stored scenario's domain.size")
            problem = None
        if problem and key in UNFIXABLE:
            raise InputError(f"{problem} (sphcli cannot know the right value)")
        if problem and key not in RUN_ATTRS:
            notes.append(f"{problem}: dropped")
            continue
        if problem:
            if key != "frames_committed":  # noted above, and set to the frames kept
                notes.append(f"{problem}: reset")
            value = RUN_ATTRS[key]
        try:
            p.attrs[key] = value
        except _ERRORS:
            notes.append(f"parameters attribute {key} could not be copied: dropped")
    for key, value in RUN_ATTRS.items():
        if key not in p.attrs:
            p.attrs[key] = value
    p.attrs.modify("status", status)
    p.attrs.modify("completed", status == "completed")
    p.attrs.modify("frames_committed", np.int64(n))
    shown_committed = committed if committed is not None else "?"
    p.attrs["repaired"] = f"kept {n} of {shown_committed} committed frames"
    for name in _members(src["parameters"], notes):
        if name == "divergence" and status != "diverged":
            continue
        obj = _get(src["parameters"], name, notes)
        if isinstance(obj, h5py.Group):
            _copy_group(obj, p.create_group(name), series, n, links, size, notes)
        elif isinstance(obj, h5py.Dataset):
            _copy_static(obj, p, name, size, notes)
    ck_step = None
    if checkpoint.GROUP in src:
        ck_step = _copy_checkpoints(src, dst, n, size, notes)
    for ds in _time_dependent(dst, []):
        if ds.shape[0] == 0:  # the chunk index a new file has (h5md._write_skeleton)
            ds.resize((1,) + ds.shape[1:])
            ds[0] = np.zeros(ds.shape[1:], ds.dtype)
            ds.resize((0,) + ds.shape[1:])
    return status, ck_step


def _domain_from_scenario(text) -> np.ndarray | None:
    """domain.size of the stored (resolved) scenario, if it is two positive numbers."""
    import tomllib

    try:
        size = tomllib.loads(_plain(text))["domain"]["size"]
    except (TypeError, KeyError, ValueError, AttributeError, RecursionError):
        return None
    if attr_problem("domain_size", list(size) if isinstance(size, list) else size):
        return None
    return np.asarray(size, np.float64)


def _members(group: h5py.Group, notes: list[str]) -> list[str]:
    try:
        return list(group.keys())
    except _ERRORS as exc:
        notes.append(f"{group.name}: its members are unreadable ({_reason(exc)}): dropped")
        return []


def _get(group: h5py.Group, name: str, notes: list[str]):
    """A member reached by a hard link (sphcli writes no other), or None (noted)."""
    try:
        link = group.get(name, getlink=True)
        if not isinstance(link, h5py.HardLink):
            notes.append(f"{group.name}/{name}: a link to elsewhere: dropped")
            return None
        return group[name]
    except _ERRORS:
        notes.append(f"{group.name.rstrip('/')}/{name} unreadable: dropped")
        return None


def _attributes(obj, size: int, notes: list[str]) -> dict:
    """Every attribute of `obj` that reads (the others noted), in the file's order."""
    out = {}
    try:
        keys = list(obj.attrs.keys())
    except _ERRORS:  # the attribute table is damaged: open them one by one
        keys = []
        try:
            count = h5py.h5a.get_num_attrs(obj.id)
        except _ERRORS:
            count = 0
        for i in range(count):
            try:
                keys.append(h5py.h5a.open(obj.id, index=i).name.decode("utf-8", "replace"))
            except _ERRORS:
                notes.append(f"{obj.name} attribute #{i} unreadable: dropped")
    for key in keys:
        try:
            out[key] = read_attr(obj, key, size)
        except _ERRORS:
            notes.append(f"{obj.name.rstrip('/')} attribute {key} unreadable: dropped")
    return out


def _copy_attrs(src, dst, size: int, notes: list[str]) -> None:
    for key, value in _attributes(src, size, notes).items():
        try:
            dst.attrs[key] = value
        except _ERRORS:
            notes.append(f"{src.name} attribute {key} could not be copied: dropped")


def _time_dependent(f, notes: list[str]) -> list[h5py.Dataset]:
    """Per-frame datasets (first axis unlimited) reached by hard links under /particles and
    /observables, once each (step/time are hard links shared by the elements)."""
    out: list[h5py.Dataset] = []

    def walk(g):
        for name in _members(g, notes):
            obj = _get(g, name, notes)
            if isinstance(obj, h5py.Group):
                walk(obj)
            elif isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None \
                    and obj not in out:
                out.append(obj)

    for top in ("particles", "observables"):
        obj = _get(f, top, notes) if top in f else None
        if isinstance(obj, h5py.Group):
            walk(obj)
    return out


def _layout_problem(essential: list[h5py.Dataset], series: list[h5py.Dataset],
                    size: int) -> str | None:
    """The fluid's datasets in sphcli's layout (positions [F, N, 2|3] of floats, integer
    steps), every series of numbers chunked by frames, and frames that could fit in the
    file."""
    pos, step, time = essential
    if pos.ndim != 3 or pos.shape[2] not in (2, 3) or pos.dtype.kind != "f":
        return f"particles/fluid/position/value: {pos.dtype}{list(pos.shape)} is not sphcli's " \
               "[frames, N, 3] of floats"
    if step.ndim != 1 or step.dtype.kind not in "iu" or time.ndim != 1 \
            or time.dtype.kind not in "fiu":
        return "particles/fluid/position step/time are not sphcli's [frames] of numbers"
    for ds in series:
        if ds.ndim == 0 or ds.dtype.kind not in "fiu":
            return f"{ds.name.lstrip('/')}: {ds.dtype}{list(ds.shape)} is not a dataset of numbers"
        row = math.prod(ds.shape[1:]) * ds.dtype.itemsize
        if row > size * MAX_RATIO:
            return (f"{ds.name.lstrip('/')}: one frame declares {row} bytes, more than the "
                    f"file of {size} bytes can hold")
        if ds.chunks is None or tuple(ds.chunks[1:]) != tuple(ds.shape[1:]):
            return f"{ds.name.lstrip('/')}: not chunked by frames as sphcli writes"
    return None


def _frame_stored(ds: h5py.Dataset, k: int, size: int) -> bool:
    """Frame k's chunk was written, lies inside the file and decodes to no more than its
    bytes can hold (reading it allocates a bounded buffer)."""
    info = ds.id.get_chunk_info_by_coord((k - k % ds.chunks[0],) + (0,) * (ds.ndim - 1))
    if info.byte_offset is None or info.byte_offset + info.size > size:
        return False
    packing, known = _compressing(ds)
    chunk_bytes = math.prod(ds.chunks) * ds.dtype.itemsize
    return known and packing <= 1 and chunk_bytes <= info.size * (MAX_RATIO if packing else 1)


def _readable_frames(series: list[h5py.Dataset], committed: int | None, size: int) -> int:
    """Leading frames that read back from every series: each chunk stored in the file,
    finite values, increasing steps."""
    n = min(ds.shape[0] for ds in series)
    if committed is not None:
        n = min(n, committed)
    is_step = [ds.name.endswith("/step") for ds in series]
    last = [None] * len(series)
    row_bytes = max(math.prod(ds.shape[1:]) * ds.dtype.itemsize for ds in series)
    block = max(1, min(_BLOCK, _BLOCK_BYTES // max(1, row_bytes)))
    k = 0
    while k < n:
        b = min(n, k + block)
        good = b
        for ds in series:
            for j in range(k, good):
                try:
                    ok = _frame_stored(ds, j, size)
                except _ERRORS:
                    ok = False
                if not ok:
                    good = j
                    break
        rows = _rows(series, k, good)
        got = k + (len(rows[0]) if rows else 0)
        for j in range(got - k):
            for i, r in enumerate(rows):
                row = r[j]
                if is_step[i]:
                    if last[i] is not None and int(row) <= last[i]:
                        return k + j
                    last[i] = int(row)
                elif row.dtype.kind == "f" and not np.all(np.isfinite(row)):
                    return k + j
        if got < b:
            return got
        k = b
    return n


def _rows(series: list[h5py.Dataset], a: int, b: int) -> list[np.ndarray]:
    """Rows a..b of every series, or up to the first frame that does not read."""
    if b <= a:
        return [ds[a:a] for ds in series] if series else []
    try:
        return [ds[a:b] for ds in series]
    except _ERRORS:
        pass
    rows: list[list] = [[] for _ in series]
    for k in range(a, b):
        try:
            values = [ds[k] for ds in series]
        except _ERRORS:
            break
        for r, v in zip(rows, values):
            r.append(v)
    return [np.asarray(r, dtype=ds.dtype).reshape((-1,) + ds.shape[1:])
            for r, ds in zip(rows, series)]


def _copy_group(src: h5py.Group, dst: h5py.Group, series, n: int, links: dict, size: int,
                notes: list[str]) -> None:
    _copy_attrs(src, dst, size, notes)
    for name in _members(src, notes):
        obj = _get(src, name, notes)
        if obj is None:
            continue
        if obj in links:  # a hard link (step/time shared by the elements of a group)
            dst[name] = links[obj]
            continue
        if isinstance(obj, h5py.Group):
            g = dst.create_group(name)
            links[obj] = g
            _copy_group(obj, g, series, n, links, size, notes)
        elif obj in series:
            links[obj] = _copy_rows(obj, dst, name, n, size, notes)
        elif isinstance(obj, h5py.Dataset):
            copied = _copy_static(obj, dst, name, size, notes)
            if copied is not None:
                links[obj] = copied


def _copy_static(ds: h5py.Dataset, dst: h5py.Group, name: str, size: int,
                 notes: list[str]):
    """A time-independent dataset, whole, if the file holds it; else dropped (noted)."""
    problem = storage_problem(ds, None, size)
    if problem:
        notes.append(f"{problem}: dropped")
        return None
    try:
        dst.copy(ds, dst, name)
        return dst[name]
    except _ERRORS:
        notes.append(f"{ds.name} unreadable: dropped")
        with contextlib.suppress(_ERRORS):
            if name in dst:
                del dst[name]
        return None


def _copy_rows(ds: h5py.Dataset, dst: h5py.Group, name: str, n: int, size: int,
               notes: list[str]) -> h5py.Dataset:
    comp = {}
    if ds.compression:
        comp = {"compression": ds.compression, "compression_opts": ds.compression_opts}
    out = dst.create_dataset(name, shape=(n,) + ds.shape[1:], maxshape=ds.maxshape,
                             dtype=ds.dtype, chunks=ds.chunks, shuffle=ds.shuffle, **comp)
    row_bytes = math.prod(ds.shape[1:]) * ds.dtype.itemsize
    block = max(1, min(_BLOCK, _BLOCK_BYTES // max(1, row_bytes)))
    for a in range(0, n, block):
        b = min(n, a + block)
        out[a:b] = ds[a:b]
    _copy_attrs(ds, out, size, notes)
    return out


def _slot_layout(s, size: int) -> dict | None:
    """{entry: (shape, dtype)} of a checkpoint slot whose entries could be stored in the
    file (a slot is written whole, uncompressed), else None."""
    try:
        out = {}
        for name in s.keys():
            if not isinstance(s.get(name, getlink=True), h5py.HardLink):
                return None
            ds = s[name]
            if not isinstance(ds, h5py.Dataset) or ds.shape is None \
                    or math.prod(ds.shape) * ds.dtype.itemsize > size or ds.compression:
                return None
            out[name] = (ds.shape, ds.dtype)
        return out
    except _ERRORS:
        return None


def _slot_state(s, layout: dict, n: int, size: int):
    """(step, time, frames, state) of a slot that is a valid checkpoint for the kept
    frames, else None."""
    try:
        frames = int(_plain(read_attr(s, "frames", size)))
        if frames < 0 or frames > n:
            return None
        for name in layout:
            if storage_problem(s[name], None, size):
                return None
        state = {name: np.asarray(s[name][()]) for name in layout}
        if checkpoint.crc32(state) != int(_plain(read_attr(s, "crc32", size))):
            return None
        return (int(_plain(read_attr(s, "step", size))),
                float(_plain(read_attr(s, "time", size))), frames, state)
    except _ERRORS:
        return None


def _copy_checkpoints(src, dst, n: int, size: int, notes: list[str]) -> int | None:
    """The checkpoint slots with their layout; a slot that is not a valid checkpoint for
    the kept frames is emptied. Returns the newest valid step (None: none)."""
    g = _get(src, checkpoint.GROUP, notes)
    slots = {}
    if isinstance(g, h5py.Group):
        for slot in checkpoint.SLOTS:
            s = _get(g, slot, notes) if slot in g else None
            slots[slot] = s if isinstance(s, h5py.Group) else None
    layouts = [_slot_layout(s, size) for s in slots.values() if s is not None]
    layouts = [lay for lay in layouts if lay]
    if not layouts:
        notes.append("checkpoint slots unreadable: dropped (a resumed run writes none)")
        return None
    layout = layouts[0]
    if any(lay != layout for lay in layouts[1:]):
        # the slot that holds a valid state decides; else the first readable one
        for s in slots.values():
            lay = _slot_layout(s, size) if s is not None else None
            if lay and _slot_state(s, lay, n, size):
                layout = lay
                break
        notes.append("the checkpoint slots differed in layout: both now hold "
                     f"{', '.join(sorted(layout))}")
    every = 0
    try:
        every = int(_plain(read_attr(g, "every", size)))
    except _ERRORS:
        notes.append("checkpoint every unreadable: set to 0")
    if every < 0:
        every = 0
    template = {name: np.zeros(shape, dtype) for name, (shape, dtype) in layout.items()}
    checkpoint.create(dst, template, every)
    out = dst[checkpoint.GROUP]
    good = []
    for slot, s in slots.items():
        got = _slot_state(s, layout, n, size) if s is not None \
            and _slot_layout(s, size) == layout else None
        if got is None:
            continue
        step, time, frames, state = got
        d = out[slot]
        for name, value in state.items():
            d[name][...] = value
        d.attrs.modify("step", np.int64(step))
        d.attrs.modify("time", np.float64(time))
        d.attrs.modify("frames", np.int64(frames))
        d.attrs.modify("crc32", np.int64(checkpoint.crc32(state)))
        good.append((step, slot))
    if good:
        step, slot = max(good)
        out.attrs.modify("committed", np.int64(checkpoint.SLOTS.index(slot)))
        return step
    return None


def _steps(dst: h5py.File, n: int) -> tuple[int, int] | None:
    if n == 0:
        return None
    s = dst["particles/fluid/position/step"]
    return int(s[0]), int(s[n - 1])
