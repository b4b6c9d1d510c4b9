"""Checkpoints: the complete evolving state of a model, kept inside its trajectory file.

The model decides what its state is (`model.checkpoint_state() -> dict[str, ndarray]`,
`model.restore_state(dict)`); this module stores that dict without knowing what the arrays
mean, next to the step, time and frame count the run had reached::

    /checkpoint             attrs committed (slot of the newest checkpoint, -1: none yet),
                            every (--checkpoint-every, 0: only at a stop), format
    /checkpoint/slot0, slot1
                            one dataset per state entry (contiguous, uncompressed, shapes
                            fixed when the file is created), attrs step, time, frames
                            (-1: never written), crc32 (of names, dtypes, shapes and bytes)

Two slots, written alternately, so a kill while one is being overwritten leaves the other
intact. A slot is trusted only when its crc32 matches its data (the attributes and the
data are flushed before `committed` moves to it), so a torn write is detected, not
restored. The datasets are created with the file (allocated at their first write) and only
overwritten in place afterwards: a checkpoint adds no HDF5 object while a run is going on.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass

import h5py
import numpy as np

GROUP = "checkpoint"
SLOTS = ("slot0", "slot1")
FORMAT = 1
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class Checkpoint:
    slot: str
    step: int
    time: float
    frames: int  # frames the file held when the state was saved
    state: dict[str, np.ndarray] | None = None


def crc32(state: dict[str, np.ndarray]) -> int:
    """Checksum of a state dict: entry names, dtypes, shapes and bytes, in name order."""
    c = 0
    for name in sorted(state):
        a = np.ascontiguousarray(state[name])
        c = zlib.crc32(f"{name}:{a.dtype.str}:{a.shape};".encode(), c)
        c = zlib.crc32(memoryview(a.reshape(-1).view(np.uint8)), c)
    return c


def create(f: h5py.File, template: dict[str, np.ndarray], every: int) -> None:
    """Create the (empty) checkpoint slots for states shaped like `template`."""
    g = f.create_group(GROUP)
    g.attrs["format"] = np.int64(FORMAT)
    g.attrs["committed"] = np.int64(-1)
    g.attrs["every"] = np.int64(every)
    for slot in SLOTS:
        s = g.create_group(slot)
        for name, value in template.items():
            if not _NAME.match(name):
                raise ValueError(f"checkpoint entry name {name!r}: expected an identifier")
            a = np.asarray(value)
            s.create_dataset(name, shape=a.shape, dtype=a.dtype)
        s.attrs["step"] = np.int64(-1)
        s.attrs["time"] = np.float64(0.0)
        s.attrs["frames"] = np.int64(-1)
        s.attrs["crc32"] = np.int64(-1)


def has_slots(f: h5py.File) -> bool:
    return GROUP in f and all(s in f[GROUP] for s in SLOTS)


def save(f: h5py.File, state: dict[str, np.ndarray], step: int, time: float,
         frames: int) -> str:
    """Overwrite the older slot with `state`, flush, then mark it committed and flush.
    Returns the slot name. Raises ValueError if the state does not fit the slots."""
    g = f[GROUP]
    committed = int(g.attrs["committed"])
    slot = SLOTS[1] if committed == 0 else SLOTS[0]
    s = g[slot]
    if set(state) != set(s.keys()):
        raise ValueError(f"checkpoint state has entries {sorted(state)}, the file's slots "
                         f"{sorted(s.keys())}")
    for name, value in state.items():
        a = np.asarray(value)
        ds = s[name]
        if a.shape != ds.shape or a.dtype != ds.dtype:
            raise ValueError(f"checkpoint entry {name}: {a.dtype}{list(a.shape)}, the file's "
                             f"slot holds {ds.dtype}{list(ds.shape)} (state shapes are fixed)")
        ds[...] = a
    s.attrs.modify("step", np.int64(step))
    s.attrs.modify("time", np.float64(time))
    s.attrs.modify("frames", np.int64(frames))
    s.attrs.modify("crc32", np.int64(crc32(state)))
    f.flush()
    g.attrs.modify("committed", np.int64(SLOTS.index(slot)))
    f.flush()
    return slot


def read_state(f: h5py.File, slot: str) -> dict[str, np.ndarray]:
    s = f[GROUP][slot]
    return {name: np.asarray(s[name][()]) for name in s.keys()}


def valid(f: h5py.File, max_frames: int) -> list[Checkpoint]:
    """Checkpoints whose data match their checksum and whose frames are all in the file
    (`max_frames` committed frames), newest step first, each with its state loaded."""
    if not has_slots(f):
        return []
    out = []
    for slot in SLOTS:
        try:
            s = f[GROUP][slot]
            frames = int(s.attrs["frames"])
            if frames < 0 or frames > max_frames:
                continue
            state = read_state(f, slot)
            if crc32(state) != int(s.attrs["crc32"]):
                continue
            out.append(Checkpoint(slot, int(s.attrs["step"]), float(s.attrs["time"]), frames,
                                  state))
        except (OSError, KeyError, ValueError, TypeError):  # a damaged slot is not a checkpoint
            continue
    return sorted(out, key=lambda c: -c.step)


def every(f: h5py.File) -> int:
    """The run's --checkpoint-every (0: none asked for)."""
    return int(f[GROUP].attrs.get("every", 0)) if GROUP in f else 0
