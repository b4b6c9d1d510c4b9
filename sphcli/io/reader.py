"""Reading sphcli trajectory files (see h5md.py for the layout).

Every failure to read a file that is not ours, is truncated, misses datasets, is damaged or
was crafted is an `InputError` with a one-line message naming the file, raised when the file
is opened (`Trajectory` checks the layout, the kind and shape of every dataset a command
reads, the /parameters attributes it knows, that no dataset declares more data than the
file can hold, and reads the last committed frame of every dataset) or, for damage the
first reads cannot see, by the reading methods themselves. Every command that takes a
trajectory opens it here.

What a read may allocate is bounded by the file (`storage_problem`): the bytes a dataset's
rows decode to must fit in the bytes stored for it (times 1032, deflate's largest ratio,
when it is compressed), every chunk of the rows read must have been written, and no dataset
or attribute may claim more stored bytes than the file has. A header that declares a huge
dataset with nothing behind it is refused before anything is read.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
from pathlib import Path

import h5py
import numpy as np

from sphcli.errors import InputError
from sphcli.io import checkpoint

# What h5py raises for a damaged file or a wrong layout (plus KeyError for a missing
# object, TypeError / ValueError for a dataset of an unexpected kind, OverflowError for a
# negative size, IndexError for a dataset of too few dimensions).
_READ_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, AttributeError,
                OverflowError, IndexError)

# The largest ratio of decoded to stored bytes of a filter sphcli writes: deflate's 1032
# (a 258-byte match coded in two bits); LZF's (88) and szip's are smaller.
MAX_RATIO = 1032
_SIZE_NEUTRAL_FILTERS = (h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_FLETCHER32)
_COMPRESSING_FILTERS = (h5py.h5z.FILTER_DEFLATE, h5py.h5z.FILTER_SZIP, 32000)  # 32000: LZF


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().strip("'\"")
    m = re.search(r"\(([^()]*)\)\s*$", text)  # HDF5: "Unable to ... (addr overflow, ...)"
    text = m.group(1) if m else text
    return (text.splitlines()[0][:120] if text else type(exc).__name__)


def _bytes(n: int) -> str:
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("kB", 1000)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} bytes"


def _compressing(ds: h5py.Dataset) -> tuple[int, bool]:
    """(number of compressing filters, whether every filter is one sphcli may write)."""
    dcpl = ds.id.get_create_plist()
    ids = [dcpl.get_filter(i)[0] for i in range(dcpl.get_nfilters())]
    packing = [f for f in ids if f not in _SIZE_NEUTRAL_FILTERS]
    return len(packing), all(f in _COMPRESSING_FILTERS for f in packing)


def storage_problem(ds: h5py.Dataset, rows: int | None, file_size: int) -> str | None:
    """Why reading the first `rows` rows of `ds` (None: all of it) would decode more bytes
    than the file stores for it, or read rows that were never written; None when the read
    is bounded by the file. Never reads the data."""
    try:
        shape = ds.shape
        if shape is None:  # an empty dataspace
            return None
        itemsize = ds.dtype.itemsize
        total = shape[0] if shape else 1
        r = total if rows is None else min(int(rows), total)
        need = r * math.prod(shape[1:]) * itemsize
        if need == 0:
            return None
        stored = ds.id.get_storage_size()
        if stored > file_size:
            return f"{ds.name}: claims {_bytes(stored)} stored in a file of {_bytes(file_size)}"
        packing, known = _compressing(ds)
        if packing > 1 or not known:
            return f"{ds.name}: compressed with filters sphcli does not write"
        bound = stored * (MAX_RATIO if packing else 1)
        if ds.chunks is not None:
            chunk_bytes = math.prod(ds.chunks) * itemsize
            if chunk_bytes > max(bound, 0) and stored:
                return (f"{ds.name}: chunks of {_bytes(chunk_bytes)}, more than its "
                        f"{_bytes(stored)} stored can hold")
            per_row = math.prod(-(-s // c) for s, c in zip(shape[1:], ds.chunks[1:]))
            required = -(-r // ds.chunks[0]) * per_row if shape else 1
            if ds.id.get_num_chunks() < required:
                return f"{ds.name}: {r} rows declared, not all of them written"
        if need > bound:
            return (f"{ds.name}: declares {_bytes(need)}, more than the {_bytes(stored)} "
                    "stored for it can hold")
    except _READ_ERRORS as exc:
        return f"{ds.name}: {_reason(exc)}"
    return None


def read_attr(obj, key: str, file_size: int):
    """An attribute's value, refused (ValueError) when it declares more bytes than the file
    holds (attribute data are stored whole in the object header)."""
    aid = h5py.h5a.open(obj.id, key.encode() if isinstance(key, str) else key)
    shape = aid.shape
    count = math.prod(shape) if shape is not None else 0
    if count * aid.dtype.itemsize > file_size:
        raise ValueError(f"attribute {key} declares {_bytes(count * aid.dtype.itemsize)}, "
                         "more than the file holds")
    return obj.attrs[key]


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _json_object(text) -> bool:
    if not isinstance(text, str):
        return False
    if not text:
        return True
    try:
        return isinstance(json.loads(text), dict)
    except (ValueError, RecursionError):
        return False


# /parameters attributes the commands read, and what each must be (docs: h5md.py).
_KNOWN_ATTRS = {
    "frames_committed": (lambda v: _is_int(v) and v >= 0, "a non-negative integer"),
    "expected_frames": (lambda v: _is_int(v) and v >= 0, "a non-negative integer"),
    "resumes": (lambda v: _is_int(v) and v >= 0, "a non-negative integer"),
    "seed": (_is_int, "an integer"),
    "threads": (lambda v: _is_int(v) and v >= 1, "a positive integer"),
    "completed": (lambda v: isinstance(v, bool) or (_is_int(v) and v in (0, 1)),
                  "true or false"),
    "domain_size": (lambda v: isinstance(v, list) and len(v) == 2
                    and all(_is_number(x) and math.isfinite(x) and x > 0 for x in v),
                    "two positive finite numbers"),
    "particle_radius": (lambda v: _is_number(v) and math.isfinite(v) and v > 0,
                        "a positive finite number"),
    "summary": (_json_object, "a JSON object"),
    **{key: (lambda v: isinstance(v, str), "a string")
       for key in ("status", "model", "scenario", "started_from", "sphcli_version",
                   "precision", "source", "units")},
}


# /parameters attributes every sphcli file has from its creation (a run modifies them in
# place: h5md.H5MDWriter._write_parameters)
RUN_ATTRS = ("status", "completed", "frames_committed", "summary", "resumes", "started_from")


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def attr_problem(key: str, value) -> str | None:
    """Why a known /parameters attribute's plain value is not what sphcli writes."""
    check = _KNOWN_ATTRS.get(key)
    if check is None or check[0](value):
        return None
    return f"parameters {key}: expected {check[1]}, got {_shown(value)}"


class Trajectory:
    """Read-only view of an sphcli H5MD file. Use as a context manager."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise InputError(f"{self.path}: no such file")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a directory, expected a trajectory file")
        if not self.path.is_file():  # a FIFO or a device: opening it could block or never end
            raise InputError(f"{self.path}: not a regular file, expected a trajectory file")
        try:
            self.size = self.path.stat().st_size
            # no HDF5 file lock: reading a file that a run is still appending to is allowed
            # (readers trust only `frames_committed` frames, flushed before the counter)
            self.file = h5py.File(self.path, "r", locking=False)
        except _READ_ERRORS as exc:
            raise InputError(f"{self.path}: {_open_failure(exc)}") from None
        try:
            self._check()
        except _READ_ERRORS as exc:
            self.file.close()
            raise InputError(f"{self.path}: damaged file ({_reason(exc)}); "
                             f"`sphcli repair {self.path}` may recover its frames") from None
        except InputError:
            self.file.close()
            raise

    def _damaged(self, what: str) -> InputError:
        return InputError(f"{self.path}: damaged file ({what}); `sphcli repair {self.path}` "
                          "may recover its frames")

    def _check(self) -> None:
        """The layout every reader relies on, then the committed frames' first reads."""
        f = self.file
        if "h5md" not in f:
            raise InputError(f"{self.path}: not an H5MD file (no /h5md group)")
        if "particles" not in f or not isinstance(f["particles"], h5py.Group) \
                or len(f["particles"]) == 0:
            raise InputError(f"{self.path}: no particle groups (missing /particles)")
        if "parameters" not in f or not isinstance(f["parameters"], h5py.Group):
            raise InputError(f"{self.path}: not an sphcli file (missing /parameters)")
        self._check_links()
        self._attrs, self.unreadable_attrs = {}, []
        params = f["parameters"]
        for key in params.attrs.keys():
            try:
                self._attrs[key] = _plain(read_attr(params, key, self.size))
            except _READ_ERRORS:  # a kill while an attribute was rewritten: that one only
                self.unreadable_attrs.append(key)
        if "frames_committed" in self.unreadable_attrs:
            raise self._damaged("parameters frames_committed unreadable")
        committed = self._attrs.get("frames_committed")
        if committed is not None and attr_problem("frames_committed", committed):
            raise InputError(f"{self.path}: {attr_problem('frames_committed', committed)}")
        rows = []
        per_frame: list[h5py.Dataset] = []   # read for the committed frames
        whole: list[h5py.Dataset] = []       # read whole (time-independent)
        for group in self.groups:
            g = f["particles"][group]
            if not isinstance(g, h5py.Group):
                raise InputError(f"{self.path}: particles/{group} is not a group")
            el = g.get("position")
            if isinstance(el, h5py.Dataset):  # time-independent positions (a static group)
                self._check_static(group, g)
                whole += [g[name] for name in self.fields(group)]
                continue
            for part in ("value", "step", "time"):
                if not isinstance(g.get(f"position/{part}"), h5py.Dataset):
                    raise InputError(f"{self.path}: missing dataset particles/{group}/"
                                     f"position/{part}")
            pos = g["position/value"]
            if pos.ndim != 3 or pos.shape[2] not in (2, 3):
                raise InputError(f"{self.path}: particles/{group}/position/value: expected "
                                 f"[frames, N, 3], got shape {list(pos.shape)}")
            n = pos.shape[1]
            step, time = g["position/step"], g["position/time"]
            for ds, kinds, what in ((pos, "f", "floating-point"), (step, "iu", "integer"),
                                    (time, "fiu", "numeric")):
                if ds.dtype.kind not in kinds:
                    raise InputError(f"{self.path}: {ds.name.lstrip('/')}: expected "
                                     f"{what} values, got {ds.dtype}")
            for ds in (step, time):
                if ds.ndim != 1:
                    raise InputError(f"{self.path}: {ds.name.lstrip('/')}: expected a dataset "
                                     f"[frames], got shape {list(ds.shape)}")
            rows += [pos.shape[0], step.shape[0], time.shape[0]]
            per_frame += [step, time]
            for name in self.fields(group):
                el = g[name]
                if not isinstance(el, h5py.Group) or not isinstance(el.get("value"),
                                                                    h5py.Dataset):
                    raise InputError(f"{self.path}: particles/{group}/{name}: expected an "
                                     "element with a value dataset")
                ds = el["value"]
                if ds.ndim not in (2, 3) or ds.shape[1] != n:
                    raise InputError(f"{self.path}: particles/{group}/{name}/value: expected "
                                     f"[frames, {n}] or [frames, {n}, 3], got shape "
                                     f"{list(ds.shape)}")
                if ds.dtype.kind not in "fiu":
                    raise InputError(f"{self.path}: particles/{group}/{name}/value: expected "
                                     f"numeric values, got {ds.dtype}")
                rows.append(ds.shape[0])
                (per_frame if _per_frame(ds) else whole).append(ds)
        for name in self.observables():
            g = f["observables"][name]
            ds = g.get("value") if isinstance(g, h5py.Group) else None
            if not isinstance(ds, h5py.Dataset) or ds.ndim != 1:
                raise InputError(f"{self.path}: observables/{name}/value: expected a "
                                 "dataset [frames]")
            if ds.dtype.kind not in "fiu":
                raise InputError(f"{self.path}: observables/{name}/value: expected numeric "
                                 f"values, got {ds.dtype}")
            rows.append(ds.shape[0])
            per_frame.append(ds)
            for part in ("step", "time"):
                t = g.get(part)
                if t is not None and (not isinstance(t, h5py.Dataset) or t.ndim != 1
                                      or t.dtype.kind not in "fiu"):
                    raise InputError(f"{self.path}: observables/{name}/{part}: expected a "
                                     "numeric dataset [frames]")
                if t is not None:
                    per_frame.append(t)
        # what every writer of the file creates with it (resume appends to them)
        if not isinstance(f["particles"].get("fluid"), h5py.Group) or self.is_static("fluid"):
            raise InputError(f"{self.path}: not an sphcli file (no time-dependent particle "
                             "group particles/fluid)")
        if not isinstance(f.get("observables"), h5py.Group):
            raise InputError(f"{self.path}: not an sphcli file (missing /observables)")
        if committed is None:
            raise self._damaged("parameters frames_committed missing")
        self._rows = min(rows) if rows else 0
        self._n_frames = min(self._rows, int(committed))
        for ds in per_frame:
            problem = storage_problem(ds, self._n_frames, self.size)
            if problem:
                raise InputError(f"{self.path}: {problem.lstrip('/')}")
        for ds in whole:
            problem = storage_problem(ds, None, self.size)
            if problem:
                raise InputError(f"{self.path}: {problem.lstrip('/')}")
        for key, value in self._attrs.items():
            problem = attr_problem(key, value)
            if problem:
                raise InputError(f"{self.path}: {problem}")
        self._rectangles = self._geometry("rectangles", 4)
        self._circles = self._geometry("circles", 3)
        self._probe()

    def _check_links(self) -> None:
        """sphcli links objects only by hard links: an external link would make a reader
        open another file (perhaps one that never ends); a soft link is not ours either."""
        def visit(name, link):
            if not isinstance(link, h5py.HardLink):
                kind = "external" if isinstance(link, h5py.ExternalLink) else "soft"
                return f"{top}/{name}: a {kind} link (sphcli writes none)"
            return None

        for top in ("particles", "observables", "parameters"):
            link = self.file.get(top, getlink=True)
            if link is None:
                continue
            if not isinstance(link, h5py.HardLink):
                raise InputError(f"{self.path}: /{top}: not an sphcli file (a link to "
                                 "elsewhere)")
            if isinstance(self.file[top], h5py.Group):
                found = self.file[top].visititems_links(visit)
                if found:
                    raise InputError(f"{self.path}: {found}")

    def _check_static(self, group: str, g: h5py.Group) -> None:
        """A time-independent group (wall particles): position [M, 2 or 3] and datasets of
        numbers."""
        pos = g["position"]
        if pos.ndim != 2 or pos.shape[1] not in (2, 3) or pos.dtype.kind != "f":
            raise InputError(f"{self.path}: particles/{group}/position: expected a "
                             f"time-independent dataset [N, 3] of positions, got "
                             f"{pos.dtype}{list(pos.shape)}")
        for name in self.fields(group):
            ds = g[name]
            if ds.ndim < 1 or ds.dtype.kind not in "fiu":
                raise InputError(f"{self.path}: particles/{group}/{name}: expected a "
                                 f"dataset of numbers, got {ds.dtype}{list(ds.shape)}")

    def _probe(self) -> None:
        """Read what a torn file breaks first: every step and time, and the last committed
        frame of every dataset."""
        n = self._n_frames
        steps = self.steps()
        times = self.times()
        if n and not (np.all(np.diff(steps) > 0) and np.all(np.isfinite(times))):
            raise InputError(f"{self.path}: damaged file (steps not increasing or times not "
                             f"finite); `sphcli repair {self.path}` may recover its frames")
        if n:
            for ds in self.datasets().values():
                if _per_frame(ds):
                    ds[n - 1]

    def verify(self) -> None:
        """Read everything a command reads, once: raises InputError on the first problem.
        `sphcli repair` calls a file healthy only when this passes."""
        if self.unreadable_attrs:
            raise self._damaged(f"parameters {', '.join(self.unreadable_attrs)} unreadable")
        missing = [k for k in RUN_ATTRS if k not in self._attrs]
        if missing:  # the writer creates them with the file; a run modifies them in place
            raise self._damaged(f"parameters {', '.join(missing)} missing")
        committed = int(self._attrs["frames_committed"])
        if committed > self._rows:
            raise self._damaged(f"{committed} frames committed, the datasets hold "
                                f"{self._rows}")
        _ = (self.rectangles, self.circles, self.divergence, self.summary,
             self.checkpoint_every, self.checkpoints())
        self._check_checkpoint_layout()
        for name in self.datasets():
            values = self.values(name)
            if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
                raise self._damaged(f"non-finite values in {name}")
        for name in self.observables():
            self.observable(name)

    def _check_checkpoint_layout(self) -> None:
        """Both slots hold the same entries (names, shapes, dtypes): a checkpoint is written
        into either."""
        f = self.file
        if f.get(checkpoint.GROUP, getlink=True) is None:
            return
        with self._reading("the checkpoints"):
            if not self._has_checkpoint_group() or not checkpoint.has_slots(f):
                raise self._damaged("checkpoint slots missing")
            layouts = []
            for slot in checkpoint.SLOTS:
                s = f[checkpoint.GROUP][slot]
                layouts.append({k: (s[k].shape, s[k].dtype.str) for k in s.keys()
                                if isinstance(s[k], h5py.Dataset)})
                for key in ("step", "frames", "crc32"):
                    if not _is_int(_plain(s.attrs[key])):
                        raise self._damaged(f"checkpoint/{slot} {key} not an integer")
            if layouts[0] != layouts[1]:
                raise self._damaged("the two checkpoint slots differ in layout")
            if _plain(f[checkpoint.GROUP].attrs["committed"]) not in (-1, 0, 1):
                raise self._damaged("checkpoint committed slot out of range")

    def __enter__(self) -> "Trajectory":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.file.id.valid:
            self.file.close()

    # --- metadata -----------------------------------------------------------------------
    @property
    def attrs(self) -> dict:
        """/parameters attributes as plain Python values (read and checked when the file is
        opened)."""
        return dict(self._attrs)

    @property
    def groups(self) -> list[str]:
        """Particle group names, fluid first, then in name order."""
        return sorted(self.file["particles"].keys(), key=lambda g: (g != "fluid", g))

    @property
    def model(self) -> str:
        return str(self.attrs.get("model", "unknown"))

    @property
    def status(self) -> str:
        return str(self.attrs.get("status", "unknown"))

    @property
    def completed(self) -> bool:
        return bool(self.attrs.get("completed", False))

    @property
    def scenario_toml(self) -> str:
        return str(self.attrs.get("scenario", ""))

    @property
    def domain_size(self) -> tuple[float, float]:
        w, h = self.attrs.get("domain_size", (1.0, 1.0))
        return float(w), float(h)

    @property
    def particle_radius(self) -> float:
        return float(self.attrs.get("particle_radius", 1.0))

    def _geometry(self, key: str, width: int) -> np.ndarray:
        g = self.file["parameters"].get("geometry")
        if g is None or key not in g.attrs:
            return np.zeros((0, width))
        a = np.asarray(read_attr(g, key, self.size))
        if a.dtype.kind not in "fiu" or a.size % width or not np.all(np.isfinite(a)):
            raise InputError(f"{self.path}: parameters/geometry {key}: expected finite "
                             f"numbers in rows of {width}, got {a.dtype}{list(a.shape)}")
        return a.astype(np.float64).reshape(-1, width)

    @property
    def rectangles(self) -> np.ndarray:
        """[M, 4] obstacle rectangles (checked when the file is opened)."""
        return self._rectangles.copy()

    @property
    def circles(self) -> np.ndarray:
        """[K, 3] obstacle circles (checked when the file is opened)."""
        return self._circles.copy()

    @property
    def divergence(self) -> dict | None:
        """/parameters/divergence (a diverged run): step, criterion, message, ...,
        particle_ids; None when the run did not diverge."""
        with self._reading("parameters/divergence"):
            g = self.file["parameters"].get("divergence")
            if g is None:
                return None
            if not isinstance(g, h5py.Group):
                raise InputError(f"{self.path}: parameters/divergence: expected a group")
            d = {k: _plain(read_attr(g, k, self.size)) for k in g.attrs.keys()}
            ids = g.get("particle_ids")
            if isinstance(ids, h5py.Dataset):
                problem = storage_problem(ids, None, self.size)
                if problem or ids.dtype.kind not in "iu":
                    raise InputError(f"{self.path}: parameters/divergence/particle_ids: "
                                     f"{problem or 'expected integers'}")
                d["particle_ids"] = np.asarray(ids[()]).reshape(-1).tolist()
            else:
                d["particle_ids"] = []
        if not isinstance(d.get("message", ""), str):
            raise InputError(f"{self.path}: parameters/divergence message: expected a string")
        d.setdefault("message", f"diverged at step {d.get('step', '?')}")
        return d

    @property
    def summary(self) -> dict:
        s = self.attrs.get("summary")
        return json.loads(s) if s else {}  # checked when the file was opened

    # --- time-dependent data --------------------------------------------------------------
    def n_particles(self, group: str = "fluid") -> int:
        if self.is_static(group):
            return int(self._element(group, "position").shape[0])
        return int(self._element(group, "position")["value"].shape[1])

    def is_static(self, group: str) -> bool:
        """True for a group whose positions are time-independent (wcsph wall particles)."""
        return isinstance(self._element(group, "position"), h5py.Dataset)

    @property
    def n_frames(self) -> int:
        """Frames safe to read: the committed count (a killed run may have more allocated),
        and no more than every dataset holds; fixed when the file is opened."""
        return self._n_frames

    @contextlib.contextmanager
    def _reading(self, what: str):
        """A read that fails on a damaged file becomes a one-line InputError."""
        try:
            yield
        except _READ_ERRORS as exc:
            raise InputError(f"{self.path}: cannot read {what} ({_reason(exc)}); "
                             f"`sphcli repair {self.path}` may recover the file") from None

    def checkpoints(self) -> list[checkpoint.Checkpoint]:
        """Valid checkpoints (states loaded), newest first (see io/checkpoint.py). A slot
        whose data the file cannot hold, or that links elsewhere, is not a checkpoint."""
        with self._reading("the checkpoints"):
            f = self.file
            if not self._has_checkpoint_group() or not checkpoint.has_slots(f):
                return []
            problems = {slot: self._slot_problem(slot) for slot in checkpoint.SLOTS}
            committed = _plain(f[checkpoint.GROUP].attrs.get("committed", -1))
            slot = checkpoint.SLOTS[committed] if committed in (0, 1) else None
            if slot is not None and problems[slot]:
                # the committed slot was flushed whole before `committed` moved to it: no
                # kill leaves it without its data (a torn write of the other slot can)
                raise self._damaged(problems[slot].lstrip("/"))
            return _valid_slots(f, self.n_frames, {s for s, p in problems.items() if p})

    def _has_checkpoint_group(self) -> bool:
        """/checkpoint exists as a group of this file (not a link to another file)."""
        link = self.file.get(checkpoint.GROUP, getlink=True)
        return isinstance(link, h5py.HardLink) and isinstance(self.file[checkpoint.GROUP],
                                                              h5py.Group)

    def _slot_problem(self, slot: str) -> str | None:
        s = self.file.get(f"{checkpoint.GROUP}/{slot}", getlink=True)
        if not isinstance(s, h5py.HardLink):
            return f"{checkpoint.GROUP}/{slot}: not a group of this file"
        s = self.file[checkpoint.GROUP][slot]
        if not isinstance(s, h5py.Group):
            return f"{checkpoint.GROUP}/{slot}: not a group"
        for name in s.keys():
            if not isinstance(s.get(name, getlink=True), h5py.HardLink):
                return f"{s.name}/{name}: a link to elsewhere"
            ds = s[name]
            if not isinstance(ds, h5py.Dataset):
                return f"{s.name}/{name}: not a dataset"
            problem = storage_problem(ds, None, self.size)
            if problem:
                return problem
        return None

    @property
    def checkpoint_every(self) -> int:
        """The run's --checkpoint-every (0: none asked for)."""
        with self._reading("checkpoint every"):
            every = checkpoint.every(self.file) if self._has_checkpoint_group() else 0
        if every < 0:
            raise InputError(f"{self.path}: checkpoint every: expected a non-negative "
                             f"integer, got {every}")
        return every

    def values(self, name: str) -> np.ndarray:
        """A dataset of `datasets()` (for compare): its committed frames, or all of it for
        a time-independent dataset."""
        with self._reading(name):
            ds = self.file[name]
            return np.asarray(ds[: self.n_frames] if _per_frame(ds) else ds[()])

    def _element(self, group: str, name: str):
        try:
            return self.file["particles"][group][name]
        except KeyError:
            raise InputError(f"{self.path}: missing dataset particles/{group}/{name}") from None

    def fields(self, group: str = "fluid") -> list[str]:
        """Per-particle elements of a group: time-dependent ones, or the datasets of a
        time-independent group."""
        if group not in self.file["particles"]:
            raise InputError(f"{self.path}: no particle group particles/{group}")
        g = self.file["particles"][group]
        return sorted(k for k in g.keys() if (isinstance(g[k], h5py.Group) and "value" in g[k])
                      or (isinstance(g[k], h5py.Dataset) and k != "box"))

    def steps(self) -> np.ndarray:
        with self._reading("the steps"):
            return self._element("fluid", "position")["step"][: self.n_frames]

    def times(self) -> np.ndarray:
        with self._reading("the times"):
            return self._element("fluid", "position")["time"][: self.n_frames]

    def frame_index(self, frame: int) -> int:
        n = self.n_frames
        if n == 0:
            raise InputError(f"{self.path}: the file holds no frames")
        k = frame + n if frame < 0 else frame
        if not 0 <= k < n:
            raise InputError(f"{self.path}: frame {frame} out of range (file has {n} frames)")
        return k

    def read(self, name: str, frame: int, group: str = "fluid") -> np.ndarray:
        """One frame of a per-particle field; vectors are returned as [N, 2]."""
        k = self.frame_index(frame)
        if name not in self.fields(group):
            raise InputError(f"{self.path}: no field '{name}' in particles/{group} "
                             f"(has: {', '.join(self.fields(group))})")
        el = self.file["particles"][group][name]
        if isinstance(el, h5py.Dataset):  # time-independent: the same in every frame
            with self._reading(f"particles/{group}/{name}"):
                data = el[()]
            return np.asarray(data[:, :2] if data.ndim == 2 and data.shape[1] == 3 else data)
        ds = el["value"]
        with self._reading(f"frame {k} of particles/{group}/{name}"):
            data = ds[k]
        return np.asarray(data[:, :2] if ds.ndim == 3 else data)

    def positions(self, frame: int, group: str = "fluid") -> np.ndarray:
        return self.read("position", frame, group)

    def all_positions(self, group: str = "fluid", dtype=np.float32, start: int = 0,
                      stop: int | None = None) -> np.ndarray:
        """[frames, N, 2] positions of every committed frame of a time-dependent group (or
        of frames start .. stop - 1 of them)."""
        ds = self._element(group, "position")["value"]
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        with self._reading(f"particles/{group}/position"):
            return np.asarray(ds[start:stop, :, :2], dtype)

    def static_positions(self, group: str) -> np.ndarray | None:
        """[M, 2] positions of a time-independent group (wall particles), None when the
        file has no such group; a group that is not [M, 2 or 3] of finite values is bad
        input."""
        if group not in self.file["particles"]:
            return None
        el = self._element(group, "position")
        if not isinstance(el, h5py.Dataset) or el.ndim != 2 or el.shape[1] < 2:
            raise InputError(f"{self.path}: particles/{group}/position: expected a "
                             f"time-independent dataset [N, 3] of positions")
        with self._reading(f"particles/{group}/position"):
            out = np.asarray(el[:, :2], np.float64)
        if not np.all(np.isfinite(out)):
            raise InputError(f"{self.path}: particles/{group}/position: non-finite position")
        return out

    def observables(self) -> list[str]:
        g = self.file.get("observables")
        return sorted(g.keys()) if isinstance(g, h5py.Group) else []

    def observable(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(time, value) of an observable over the committed frames."""
        if name not in self.observables():
            raise InputError(f"{self.path}: no observable '{name}'")
        g = self.file["observables"][name]
        n = min(self.n_frames, g["value"].shape[0])
        with self._reading(f"observables/{name}"):
            t = g["time"] if isinstance(g.get("time"), h5py.Dataset) \
                else self._element("fluid", "position")["time"]
            return t[:n], g["value"][:n]

    def per_frame_columns(self, names) -> np.ndarray:
        """[n_frames, len(names)] the named observables side by side (a moving tank's wall
        displacement, say). Each must hold one finite value per frame: an InputError naming
        the observable otherwise."""
        columns = []
        for name in names:
            if name not in self.observables():
                raise InputError(f"{self.path}: no observable '{name}' (one value per frame "
                                 "expected)")
            values = np.asarray(self.observable(name)[1], np.float64)
            if values.shape != (self.n_frames,) or not np.all(np.isfinite(values)):
                got = values.shape[0] if values.ndim == 1 else values.shape
                raise InputError(f"{self.path}: observables/{name}: expected {self.n_frames} "
                                 f"finite values (one per frame), got {got}"
                                 + (" with non-finite ones" if got == self.n_frames else ""))
            columns.append(values)
        return np.stack(columns, 1) if columns else np.zeros((self.n_frames, 0))

    def datasets(self) -> dict[str, h5py.Dataset]:
        """Every time-dependent value dataset by path (for compare)."""
        out: dict[str, h5py.Dataset] = {}
        for group in self.groups:
            for name in self.fields(group):
                el = self.file["particles"][group][name]
                if isinstance(el, h5py.Dataset):
                    out[f"particles/{group}/{name}"] = el
                else:
                    out[f"particles/{group}/{name}/value"] = el["value"]
        pos = self._element("fluid", "position")
        out["particles/fluid/position/step"] = pos["step"]
        out["particles/fluid/position/time"] = pos["time"]
        for name in self.observables():
            out[f"observables/{name}/value"] = self.file["observables"][name]["value"]
        return out


def _valid_slots(f: h5py.File, max_frames: int, skip: set[str]) -> list[checkpoint.Checkpoint]:
    """checkpoint.valid, without the slots in `skip` (never read: the file cannot hold
    their data), and with any read error of a slot (h5py raises RuntimeError too) making
    that slot, not the file, unusable."""
    out = []
    for slot in checkpoint.SLOTS:
        if slot in skip:
            continue
        try:
            s = f[checkpoint.GROUP][slot]
            frames = int(s.attrs["frames"])
            if frames < 0 or frames > max_frames:
                continue
            state = checkpoint.read_state(f, slot)
            if checkpoint.crc32(state) != int(s.attrs["crc32"]):
                continue
            out.append(checkpoint.Checkpoint(slot, int(s.attrs["step"]), float(s.attrs["time"]),
                                             frames, state))
        except _READ_ERRORS:  # a damaged slot is not a checkpoint
            continue
    return sorted(out, key=lambda c: -c.step)


def _per_frame(ds: h5py.Dataset) -> bool:
    """Time-dependent: one row per frame (the writer makes the first axis unlimited)."""
    return bool(ds.maxshape) and ds.maxshape[0] is None


def _open_failure(exc: BaseException) -> str:
    text = str(exc)
    m = re.search(r"truncated file: eof = (\d+).*stored_eof = (\d+)", text)
    if m:
        return (f"truncated HDF5 file ({m.group(1)} of {m.group(2)} bytes); `sphcli repair` "
                "may recover the frames before the cut")
    if "file signature not found" in text or "not an HDF5" in text:
        return "not an HDF5 file (or truncated/corrupt)"
    if "ermission denied" in text:
        return "cannot read (permission denied)"
    return "not an HDF5 file (or truncated/corrupt)"


def _plain(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v
