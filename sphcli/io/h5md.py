"""H5MD 1.1 trajectory files (de Buyl, Colberg, Hoefling, CPC 185 (2014) 1546).

Layout written by sphcli (2D data stored with z = 0 so MDAnalysis can read it)::

    /h5md                       attrs version=[1,1]; author/name; creator/name,version
    /particles/fluid/box        attrs dimension=3, boundary=["none","none","none"]
    /particles/fluid/position   step [F] int64, time [F] float64, value [F, N, 3]
    /particles/fluid/velocity   same step/time (hard links), value [F, N, 3]
    /particles/fluid/<field>    density, pressure, ... value [F, N]
    /particles/walls/position   wcsph only: static boundary particles [Nw, 3] (a
                                time-independent H5MD element), with its own box
    /observables/<name>         step, time, value [F]
    /parameters                 attrs: scenario (resolved TOML), model, seed, threads,
                                versions, cpu, git_commit, status, completed,
                                frames_committed, domain_size, particle_radius, ...
    /parameters/geometry        attrs rectangles [M, 4], circles [K, 3]
    /parameters/divergence      attrs step, criterion, message; dataset particle_ids

Every frame is appended to all time-dependent datasets, then `frames_committed` is
updated and the file flushed, so readers trust at most `frames_committed` frames.
Particles are written in id order.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from sphcli.errors import InputError

H5MD_VERSION = (1, 1)
FLUID_GROUP = "fluid"
VECTOR_FIELDS = ("position", "velocity", "displacement")

# Units per model, recorded as text in /parameters/units. Datasets carry no H5MD `unit`
# attribute: MDAnalysis's H5MD reader rejects units it does not know even with
# convert_units=False - the thesis model's time in steps, and "m" for the SI model (it knows
# only Angstrom/nm/pm/fm lengths) - and the files must stay readable by it.
DDR_UNITS: dict[str, str] = {}


@dataclass
class Frame:
    """One output frame, particles in id order."""

    step: int
    time: float
    position: np.ndarray  # [N, 2]
    fields: dict[str, np.ndarray]  # name -> [N] or [N, 2]
    observables: dict[str, float]


@dataclass
class RunInfo:
    """Metadata written into /parameters."""

    model: str
    scenario_toml: str
    seed: int
    threads: int
    domain_size: tuple[float, float]
    particle_radius: float
    rectangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    extra: dict = field(default_factory=dict)


def _make_box(grp) -> None:
    box = grp.create_group("box")
    box.attrs["dimension"] = np.int32(3)
    box.attrs["boundary"] = np.array([b"none"] * 3, dtype="S4")


def _vec3(a: np.ndarray, dtype) -> np.ndarray:
    out = np.zeros((a.shape[0], 3), dtype=dtype)
    out[:, :2] = a
    return out


class H5MDWriter:
    """Appends frames to an H5MD file, flushing after each frame."""

    def __init__(self, path: str | os.PathLike, info: RunInfo, n_particles: int,
                 fields: list[str], observables: list[str], precision: str = "float32",
                 compression: str = "gzip", compression_level: int = 4,
                 units: dict[str, str] | None = None,
                 static_groups: dict[str, np.ndarray] | None = None, force: bool = False):
        self.path = Path(path)
        if self.path.exists() and not force:
            raise InputError(f"{self.path}: output exists; pass --force to overwrite it")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.file = h5py.File(self.path, "w")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write output ({exc.strerror or exc})") from None
        self.n = n_particles
        self.dtype = np.dtype(precision)
        self.units = dict(DDR_UNITS if units is None else units)
        self._comp = {} if compression == "none" else (
            {"compression": "gzip", "compression_opts": compression_level}
            if compression == "gzip" else {"compression": compression})
        self.frames = 0
        f = self.file
        h5 = f.create_group("h5md")
        h5.attrs["version"] = np.array(H5MD_VERSION, dtype=np.int32)
        h5.create_group("author").attrs["name"] = os.environ.get("USER", "sphcli user")
        creator = h5.create_group("creator")
        from sphcli import __version__
        creator.attrs["name"] = "sphcli"
        creator.attrs["version"] = __version__

        grp = f.create_group(f"particles/{FLUID_GROUP}")
        _make_box(grp)
        for name, pos in (static_groups or {}).items():
            g = f.create_group(f"particles/{name}")
            _make_box(g)
            g.create_dataset("position", data=_vec3(pos, self.dtype))
        self._step = None
        self._time = None
        self._elements: dict[str, h5py.Dataset] = {}
        for name in ["position"] + [x for x in fields if x != "position"]:
            self._make_element(grp, name, vector=name in VECTOR_FIELDS)
        obs = f.create_group("observables")
        self._observables: dict[str, h5py.Dataset] = {}
        for name in observables:
            g = obs.create_group(name)
            g["step"] = self._step
            g["time"] = self._time
            self._observables[name] = g.create_dataset(
                "value", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
        self._write_parameters(info)
        f.flush()

    def _make_element(self, grp, name: str, vector: bool) -> None:
        g = grp.create_group(name)
        if self._step is None:
            self._step = g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64,
                                          chunks=(256,))
            self._time = g.create_dataset("time", shape=(0,), maxshape=(None,),
                                          dtype=np.float64, chunks=(256,))
        else:
            g["step"] = self._step
            g["time"] = self._time
        shape = (0, self.n, 3) if vector else (0, self.n)
        ds = g.create_dataset("value", shape=shape, maxshape=(None,) + shape[1:],
                              dtype=self.dtype, chunks=(1,) + shape[1:], shuffle=bool(self._comp),
                              **self._comp)
        self._elements[name] = ds

    def _write_parameters(self, info: RunInfo) -> None:
        import platform
        import sys

        import numba

        from sphcli import __version__

        p = self.file.create_group("parameters")
        a = p.attrs
        a["model"] = info.model
        a["scenario"] = info.scenario_toml
        a["seed"] = np.int64(info.seed)
        a["threads"] = np.int32(info.threads)
        a["domain_size"] = np.asarray(info.domain_size, dtype=np.float64)
        a["particle_radius"] = float(info.particle_radius)
        a["sphcli_version"] = __version__
        a["numba_version"] = numba.__version__
        a["numpy_version"] = np.__version__
        a["h5py_version"] = h5py.__version__
        a["hdf5_version"] = h5py.version.hdf5_version
        a["python_version"] = sys.version.split()[0]
        a["cpu"] = _cpu_name() or platform.processor() or platform.machine()
        a["git_commit"] = _git_commit()
        a["units"] = ("screen units: length as in the scenario, time in steps" if not self.units
                      else ", ".join(f"{k}: {v}" for k, v in self.units.items()))
        a["status"] = "running"
        a["completed"] = False
        a["frames_committed"] = np.int64(0)
        for k, v in info.extra.items():
            a[k] = v
        geo = p.create_group("geometry")
        geo.attrs["rectangles"] = np.asarray(info.rectangles, dtype=np.float64).reshape(-1, 4)
        geo.attrs["circles"] = np.asarray(info.circles, dtype=np.float64).reshape(-1, 3)

    def write(self, frame: Frame) -> None:
        k = self.frames
        self._step.resize((k + 1,))
        self._time.resize((k + 1,))
        self._step[k] = frame.step
        self._time[k] = frame.time
        pos = self._elements["position"]
        pos.resize((k + 1,) + pos.shape[1:])
        pos[k] = _vec3(frame.position, self.dtype)
        for name, ds in self._elements.items():
            if name == "position":
                continue
            data = frame.fields[name]
            ds.resize((k + 1,) + ds.shape[1:])
            ds[k] = _vec3(data, self.dtype) if ds.ndim == 3 else data.astype(self.dtype)
        for name, ds in self._observables.items():
            ds.resize((k + 1,))
            ds[k] = frame.observables[name]
        self.frames = k + 1
        self.file["parameters"].attrs["frames_committed"] = np.int64(self.frames)
        self.file.flush()

    def finish(self, status: str, divergence: dict | None = None, summary: dict | None = None):
        """Record the outcome ("completed", "diverged", "interrupted") and close."""
        p = self.file["parameters"]
        p.attrs["status"] = status
        p.attrs["completed"] = status == "completed"
        if summary:
            p.attrs["summary"] = json.dumps(summary)
        if divergence is not None:
            g = p.create_group("divergence")
            for key in ("step", "criterion", "message", "value", "limit"):
                g.attrs[key] = divergence[key]
            g.create_dataset("particle_ids", data=np.asarray(divergence["particle_ids"],
                                                             dtype=np.int64))
        self.file.flush()
        self.file.close()

    def close(self) -> None:
        if self.file.id.valid:
            self.file.close()


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def _git_commit() -> str:
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
