"""`sphcli repair`: make a file that a kill (or a full disk) left damaged readable again.

Never in place. The file is copied to a temporary work copy; the work copy gets its
end-of-allocation address set to its size (io/superblock.py: raised, the usual damage a kill
in the middle of a flush leaves; lowered for a truncated copy); every frame that reads back (committed, increasing steps,
finite values) is copied with everything else that reads into a fresh file, built under a
temporary name in the same directory. Only then is the original hard-linked to
`<name>.bak` (copied where hard links are not supported) and the fresh file renamed over
it, so the original bytes exist under one of the two names at every moment. A checkpoint
slot survives only if its checksum matches and its frames were kept; `resume` then
continues from it.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from sphcli.errors import InputError
from sphcli.io import checkpoint, superblock
from sphcli.io.h5md import create_empty, open_rw
from sphcli.io.reader import Trajectory

_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, AttributeError)
_BLOCK = 64  # frames copied per read


@dataclass
class RepairResult:
    path: Path
    changed: bool
    frames: int  # frames in the repaired file
    committed: int  # frames the damaged file claimed
    steps: tuple[int, int] | None
    checkpoint_step: int | None
    status: str = ""
    backup: Path | None = None
    notes: list[str] = field(default_factory=list)

    def line(self) -> str:
        if not self.changed:
            return f"{self.path}: healthy ({self.frames} frames); nothing to repair"
        span = f" (steps {self.steps[0]}..{self.steps[1]})" if self.steps else ""
        if self.status == "completed":
            ck = "; the run is complete"
        elif self.checkpoint_step is not None:
            ck = (f"; checkpoint at step {self.checkpoint_step}: `sphcli resume {self.path}` "
                  "continues exactly")
        else:
            ck = f"; no checkpoint: `sphcli resume {self.path}` re-runs from the start"
        kept = f"; original kept as {self.backup}" if self.backup else ""
        return (f"repaired {self.path}: kept {self.frames} of {self.committed} committed "
                f"frames{span}{ck}{kept}")


def _healthy(path: Path) -> int | None:
    """Frames of a file that needs nothing, else None."""
    found = superblock.read_eoa(path)
    if found is not None and found[1] < path.stat().st_size:
        return None
    try:
        with Trajectory(path) as tr:
            if tr.unreadable_attrs:
                return None
            n = tr.n_frames
            for name in tr.datasets():
                values = tr.values(name)
                if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
                    return None
            return n
    except InputError:
        return None


def repair_file(path: str | os.PathLike, output: str | os.PathLike | None = None,
                force: bool = False) -> RepairResult:
    """Repair `path` (keeping the original as <name>.bak), or write the repaired copy to
    `output` and leave `path` untouched."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected a trajectory file")
    out = Path(output) if output is not None else None
    if out is not None and out.exists() and not force:
        raise InputError(f"{out}: output exists; pass --force to overwrite it")
    n = _healthy(path)
    if n is not None and out is None:
        return RepairResult(path, False, n, n, None, None)
    target = out or path
    work = path.with_name(f".{path.name}.repair-{os.getpid()}")
    fresh = target.with_name(f".{target.name}.repaired-{os.getpid()}")
    try:
        shutil.copyfile(path, work)
        superblock.match_eoa_to_file_size(work)
        result = _rebuild(work, fresh, path)
        if out is None:
            result.backup = _backup(path)
        os.replace(fresh, target)
    except OSError as exc:
        raise InputError(f"{path}: cannot repair ({exc.strerror or exc}); the file is "
                         "unchanged") from None
    finally:
        work.unlink(missing_ok=True)
        fresh.unlink(missing_ok=True)
    result.path = target
    result.changed = True
    return result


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


def _rebuild(work: Path, fresh: Path, shown: Path) -> RepairResult:
    try:
        src = h5py.File(work, "r", locking=False)
    except OSError:
        raise InputError(f"{shown}: cannot repair: not an HDF5 file sphcli can open, even "
                         "after fixing its end-of-file address") from None
    with src:
        for need in ("h5md", "particles", "parameters"):
            if need not in src:
                raise InputError(f"{shown}: cannot repair: not an sphcli file (no /{need})")
        params = src["parameters"]
        try:
            committed = int(params.attrs["frames_committed"])
        except _ERRORS:
            committed = None
        series = _time_dependent(src)
        if not series:
            raise InputError(f"{shown}: cannot repair: no time-dependent datasets")
        n = _readable_frames(src, series, committed)
        notes: list[str] = []
        try:
            expected = int(params.attrs.get("expected_frames", 0))
        except _ERRORS:
            expected = 0
        create_empty(fresh, max(expected, n))
        dst, raw = open_rw(fresh)
        with raw, dst:
            links: dict = {}
            _copy_group(src, dst, series, n, links, notes)
            p = dst["parameters"].attrs
            p["frames_committed"] = np.int64(n)
            if "status" not in p:
                p["status"] = "running"
                p["completed"] = False
            p["repaired"] = (f"kept {n} of {committed if committed is not None else '?'} "
                             "committed frames")
            ck_step = _settle_checkpoints(dst, n)
            steps = _steps(dst, n)
            status = str(_plain_attr(p, "status"))
            dst.flush()
            dst.close()
            if raw.error is not None:
                raise raw.error
        with open(fresh, "rb+") as fh:
            os.fsync(fh.fileno())
    return RepairResult(shown, True, n, committed if committed is not None else n, steps,
                        ck_step, status, notes=notes)


def _plain_attr(attrs, key: str):
    v = attrs.get(key, "")
    return v.decode() if isinstance(v, bytes) else v


def _time_dependent(f: h5py.File) -> list[h5py.Dataset]:
    out: list[h5py.Dataset] = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None \
                and obj not in out:  # once per object: step/time are hard links
            out.append(obj)

    for top in ("particles", "observables"):
        try:
            if top in f:
                f[top].visititems(visit)
        except _ERRORS:
            continue
    return out


def _rows(series: list[h5py.Dataset], a: int, b: int) -> tuple[list[np.ndarray], int]:
    """Rows a..b of every series, or up to the first frame that does not read."""
    try:
        return [ds[a:b] for ds in series], b
    except _ERRORS:
        pass
    rows: list[list] = [[] for _ in series]
    for k in range(a, b):
        try:
            values = [ds[k] for ds in series]
        except _ERRORS:
            return [np.asarray(r) for r in rows], k
        for r, v in zip(rows, values):
            r.append(v)
    return [np.asarray(r) for r in rows], b


def _readable_frames(src: h5py.File, series: list[h5py.Dataset], committed: int | None) -> int:
    """Leading frames that read back from every series: finite values, increasing steps."""
    n = min(ds.shape[0] for ds in series)
    if committed is not None:
        n = min(n, committed)
    is_step = [ds.name.endswith("/step") for ds in series]
    last = [None] * len(series)
    for a in range(0, n, _BLOCK):
        rows, got = _rows(series, a, min(n, a + _BLOCK))
        for k in range(got - a):
            for i, r in enumerate(rows):
                row = r[k]
                if is_step[i]:
                    if last[i] is not None and int(row) <= last[i]:
                        return a + k
                    last[i] = int(row)
                elif row.dtype.kind == "f" and not np.all(np.isfinite(row)):
                    return a + k
        if got < min(n, a + _BLOCK):
            return got
    return n


def _copy_attrs(src, dst, notes: list[str]) -> None:
    for key in src.attrs.keys():
        try:
            dst.attrs[key] = src.attrs[key]
        except _ERRORS:
            notes.append(f"{src.name} attribute {key} unreadable: dropped")


def _copy_group(src: h5py.Group, dst: h5py.Group, series, n: int, links: dict,
                notes: list[str]) -> None:
    _copy_attrs(src, dst, notes)
    for name in src.keys():
        try:
            obj = src[name]
        except _ERRORS:
            notes.append(f"{src.name}/{name} unreadable: dropped")
            continue
        if obj in links:  # a hard link (step/time shared by the elements of a group)
            dst[name] = links[obj]
            continue
        if isinstance(obj, h5py.Group):
            g = dst.create_group(name)
            links[obj] = g
            _copy_group(obj, g, series, n, links, notes)
        elif obj in series:
            links[obj] = _copy_rows(obj, dst, name, n)
        else:
            try:
                dst.copy(obj, dst, name)  # whole (checkpoint slots, static datasets)
                links[obj] = dst[name]
            except _ERRORS:
                notes.append(f"{obj.name} unreadable: dropped")


def _copy_rows(ds: h5py.Dataset, dst: h5py.Group, name: str, n: int) -> h5py.Dataset:
    comp = {}
    if ds.compression:
        comp = {"compression": ds.compression, "compression_opts": ds.compression_opts}
    out = dst.create_dataset(name, shape=(n,) + ds.shape[1:], maxshape=ds.maxshape,
                             dtype=ds.dtype, chunks=ds.chunks, shuffle=ds.shuffle, **comp)
    for a in range(0, n, _BLOCK):
        b = min(n, a + _BLOCK)
        out[a:b] = ds[a:b]
    for key in ds.attrs.keys():
        out.attrs[key] = ds.attrs[key]
    return out


def _settle_checkpoints(dst: h5py.File, n: int) -> int | None:
    """Keep only checkpoint slots that are valid for the kept frames; returns the newest
    valid step (None: no checkpoint left)."""
    if not checkpoint.has_slots(dst):
        return None
    good = checkpoint.valid(dst, n)
    g = dst[checkpoint.GROUP]
    for slot in checkpoint.SLOTS:
        if slot not in {c.slot for c in good}:
            g[slot].attrs.modify("frames", np.int64(-1))
    g.attrs.modify("committed", np.int64(checkpoint.SLOTS.index(good[0].slot) if good else -1))
    return good[0].step if good else None


def _steps(dst: h5py.File, n: int) -> tuple[int, int] | None:
    if n == 0:
        return None
    for grp in dst["particles"].values():
        if isinstance(grp.get("position"), h5py.Group) and "step" in grp["position"]:
            s = grp["position/step"]
            return int(s[0]), int(s[n - 1])
    return None
