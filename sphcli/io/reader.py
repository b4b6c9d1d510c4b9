"""Reading sphcli trajectory files (see h5md.py for the layout).

Every failure to read a file that is not ours, is truncated or misses datasets is an
`InputError` with a one-line message naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from sphcli.errors import InputError


class Trajectory:
    """Read-only view of an sphcli H5MD file. Use as a context manager."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise InputError(f"{self.path}: no such file")
        try:
            # no HDF5 file lock: reading a file that a run is still appending to is allowed
            # (readers trust only `frames_committed` frames, flushed before the counter)
            self.file = h5py.File(self.path, "r", locking=False)
        except OSError:
            raise InputError(f"{self.path}: not an HDF5 file (or truncated/corrupt)") from None
        try:
            self._check()
        except InputError:
            self.file.close()
            raise

    def _check(self) -> None:
        f = self.file
        if "h5md" not in f:
            raise InputError(f"{self.path}: not an H5MD file (no /h5md group)")
        if "particles" not in f or len(f["particles"]) == 0:
            raise InputError(f"{self.path}: no particle groups (missing /particles)")
        for name in self.groups:
            grp = f["particles"][name]
            # time-dependent (position/value), or a time-independent dataset (wall particles)
            if "position/value" not in grp and not isinstance(grp.get("position"), h5py.Dataset):
                raise InputError(f"{self.path}: missing dataset particles/{name}/position/value")
        if "parameters" not in f:
            raise InputError(f"{self.path}: not an sphcli file (missing /parameters)")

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
        return {k: _plain(v) for k, v in self.file["parameters"].attrs.items()}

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
        return int(self._element(group, "position")["value"].shape[1])

    @property
    def n_frames(self) -> int:
        """Frames safe to read: the committed count (a killed run may have more allocated)."""
        ds = self._element(self.groups[0], "position")
        n = ds["value"].shape[0]
        committed = self.attrs.get("frames_committed")
        return min(n, int(committed)) if committed is not None else n

    def _element(self, group: str, name: str):
        try:
            return self.file["particles"][group][name]
        except KeyError:
            raise InputError(f"{self.path}: missing dataset particles/{group}/{name}") from None

    def fields(self, group: str = "fluid") -> list[str]:
        g = self.file["particles"][group]
        return sorted(k for k in g.keys() if isinstance(g[k], h5py.Group) and "value" in g[k])

    def steps(self) -> np.ndarray:
        return self._element(self.groups[0], "position")["step"][: self.n_frames]

    def times(self) -> np.ndarray:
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
        ds = self.file["particles"][group][name]["value"]
        data = ds[k]
        return np.asarray(data[:, :2] if ds.ndim == 3 else data)

    def positions(self, frame: int, group: str = "fluid") -> np.ndarray:
        return self.read("position", frame, group)

    def observables(self) -> list[str]:
        return sorted(self.file.get("observables", {}).keys())

    def observable(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(time, value) of an observable over the committed frames."""
        if name not in self.observables():
            raise InputError(f"{self.path}: no observable '{name}'")
        g = self.file["observables"][name]
        n = min(self.n_frames, g["value"].shape[0])
        return g["time"][:n], g["value"][:n]

    def datasets(self) -> dict[str, h5py.Dataset]:
        """Every time-dependent value dataset by path (for compare)."""
        out: dict[str, h5py.Dataset] = {}
        for group in self.groups:
            for name in self.fields(group):
                el = self.file["particles"][group][name]
                out[f"particles/{group}/{name}/value"] = el["value"]
        out[f"particles/{self.groups[0]}/position/step"] = self._element(self.groups[0], "position")["step"]
        out[f"particles/{self.groups[0]}/position/time"] = self._element(self.groups[0], "position")["time"]
        for name in self.observables():
            out[f"observables/{name}/value"] = self.file["observables"][name]["value"]
        return out


def _plain(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v
