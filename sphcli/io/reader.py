"""Reading sphcli trajectory files (see h5md.py for the layout).

Every failure to read a file that is not ours, is truncated, misses datasets or is damaged
is an `InputError` with a one-line message naming the file, raised when the file is opened
(`Trajectory` checks the layout and reads the last committed frame of every dataset) or, for
damage the first reads cannot see, by the reading methods themselves. Every command that
takes a trajectory opens it here.
"""

from __future__ import annotations

import contextlib
import json
import re
from pathlib import Path

import h5py
import numpy as np

from sphcli.errors import InputError
from sphcli.io import checkpoint

# What h5py raises for a damaged file or a wrong layout (plus KeyError for a missing
# object, TypeError / ValueError for a dataset of an unexpected kind).
_READ_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, AttributeError)


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().strip("'\"")
    m = re.search(r"\(([^()]*)\)\s*$", text)  # HDF5: "Unable to ... (addr overflow, ...)"
    text = m.group(1) if m else text
    return (text.splitlines()[0][:120] if text else type(exc).__name__)


class Trajectory:
    """Read-only view of an sphcli H5MD file. Use as a context manager."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise InputError(f"{self.path}: no such file")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a directory, expected a trajectory file")
        try:
            # no HDF5 file lock: reading a file that a run is still appending to is allowed
            # (readers trust only `frames_committed` frames, flushed before the counter)
            self.file = h5py.File(self.path, "r", locking=False)
        except OSError as exc:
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
        self._attrs, self.unreadable_attrs = {}, []
        for key in f["parameters"].attrs.keys():
            try:
                self._attrs[key] = _plain(f["parameters"].attrs[key])
            except _READ_ERRORS:  # a kill while an attribute was rewritten: that one only
                self.unreadable_attrs.append(key)
        if "frames_committed" in self.unreadable_attrs:
            raise InputError(f"{self.path}: damaged file (parameters frames_committed "
                             f"unreadable); `sphcli repair {self.path}` may recover its frames")
        committed = self._attrs.get("frames_committed")
        if committed is not None and not (np.ndim(committed) == 0
                                          and np.issubdtype(np.asarray(committed).dtype,
                                                            np.integer) and committed >= 0):
            raise InputError(f"{self.path}: parameters frames_committed: expected a "
                             f"non-negative integer, got {committed!r}")
        rows = []
        for group in self.groups:
            g = f["particles"][group]
            if not isinstance(g, h5py.Group):
                raise InputError(f"{self.path}: particles/{group} is not a group")
            el = g.get("position")
            if isinstance(el, h5py.Dataset):  # time-independent positions (a static group)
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
            rows += [pos.shape[0], g["position/step"].shape[0], g["position/time"].shape[0]]
            for name in self.fields(group):
                ds = g[name]["value"]
                if ds.ndim not in (2, 3) or ds.shape[1] != n:
                    raise InputError(f"{self.path}: particles/{group}/{name}/value: expected "
                                     f"[frames, {n}] or [frames, {n}, 3], got shape "
                                     f"{list(ds.shape)}")
                rows.append(ds.shape[0])
        for name in self.observables():
            ds = f["observables"][name].get("value")
            if not isinstance(ds, h5py.Dataset) or ds.ndim != 1:
                raise InputError(f"{self.path}: observables/{name}/value: expected a "
                                 "dataset [frames]")
            rows.append(ds.shape[0])
        n = min(rows) if rows else 0
        self._n_frames = min(n, int(committed)) if committed is not None else n
        self._probe()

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
        """/parameters attributes as plain Python values (read when the file is opened)."""
        return dict(self._attrs)

    @property
    def groups(self) -> list[str]:
        """Particle group names in name order (fluid first)."""
        return sorted(self.file["particles"].keys())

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

    @property
    def rectangles(self) -> np.ndarray:
        g = self.file["parameters"].get("geometry")
        return np.asarray(g.attrs["rectangles"]).reshape(-1, 4) if g is not None else np.zeros((0, 4))

    @property
    def circles(self) -> np.ndarray:
        g = self.file["parameters"].get("geometry")
        return np.asarray(g.attrs["circles"]).reshape(-1, 3) if g is not None else np.zeros((0, 3))

    @property
    def divergence(self) -> dict | None:
        g = self.file["parameters"].get("divergence")
        if g is None:
            return None
        d = {k: _plain(v) for k, v in g.attrs.items()}
        d["particle_ids"] = g["particle_ids"][()].tolist()
        return d

    @property
    def summary(self) -> dict:
        s = self.attrs.get("summary")
        return json.loads(s) if s else {}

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
        """Valid checkpoints (states loaded), newest first (see io/checkpoint.py)."""
        return checkpoint.valid(self.file, self.n_frames)

    @property
    def checkpoint_every(self) -> int:
        return checkpoint.every(self.file)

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
        g = self.file["particles"][group]
        return sorted(k for k in g.keys() if (isinstance(g[k], h5py.Group) and "value" in g[k])
                      or (isinstance(g[k], h5py.Dataset) and k != "box"))

    def steps(self) -> np.ndarray:
        with self._reading("the steps"):
            return self._element(self.groups[0], "position")["step"][: self.n_frames]

    def times(self) -> np.ndarray:
        with self._reading("the times"):
            return self._element(self.groups[0], "position")["time"][: self.n_frames]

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

    def all_positions(self, group: str = "fluid", dtype=np.float32) -> np.ndarray:
        """[frames, N, 2] positions of every committed frame of a time-dependent group."""
        ds = self._element(group, "position")["value"]
        with self._reading(f"particles/{group}/position"):
            return np.asarray(ds[: self.n_frames, :, :2], dtype)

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
        return sorted(self.file.get("observables", {}).keys())

    def observable(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(time, value) of an observable over the committed frames."""
        if name not in self.observables():
            raise InputError(f"{self.path}: no observable '{name}'")
        g = self.file["observables"][name]
        n = min(self.n_frames, g["value"].shape[0])
        with self._reading(f"observables/{name}"):
            return g["time"][:n], g["value"][:n]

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
        out[f"particles/{self.groups[0]}/position/step"] = self._element(self.groups[0], "position")["step"]
        out[f"particles/{self.groups[0]}/position/time"] = self._element(self.groups[0], "position")["time"]
        for name in self.observables():
            out[f"observables/{name}/value"] = self.file["observables"][name]["value"]
        return out


def _per_frame(ds: h5py.Dataset) -> bool:
    """Time-dependent: one row per frame (the writer makes the first axis unlimited)."""
    return bool(ds.maxshape) and ds.maxshape[0] is None


def _open_failure(exc: OSError) -> str:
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
