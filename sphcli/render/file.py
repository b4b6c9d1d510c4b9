"""`render_file`: a trajectory file -> GIF / MP4 / one PNG / a directory of PNGs, streaming
one frame at a time (a first pass finds the colour range)."""

from __future__ import annotations

import math
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sphcli.errors import InputError, SphcliError
from sphcli.io.reader import Trajectory
from sphcli.render import text
from sphcli.render.options import (
    DEFAULT_SIZE,
    GIF_MAX_FRAMES,
    _finite_minmax,
    _widen,
    check_size,
    field_values,
    note,
    ordinal,
    resolve_color_by,
    resolve_output,
)
from sphcli.render.scene import (
    _Painter,
    trajectory_scene,
)
from sphcli.render.writer import open_sink


@dataclass
class RenderResult:
    """What `render_file` / `FrameRenderer.close` wrote."""

    out: Path
    format: str                     # png, png-dir, gif, mp4
    frames: int                     # frames written
    files: list[Path] = field(default_factory=list)
    size: tuple[int, int] = DEFAULT_SIZE
    value_range: tuple[float, float] | None = None
    every: int = 1

    def summary(self) -> str:
        what = f"{self.frames} frame{'s' if self.frames != 1 else ''}"
        rng = ""
        if self.value_range is not None:
            rng = (f", range {text.format_value(self.value_range[0])}.."
                   f"{text.format_value(self.value_range[1])}")
        return f"wrote {self.out} ({what}, {self.size[0]}x{self.size[1]}{rng})"


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    disable = (not enabled) or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    return tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, disable=disable,
                leave=False)


def _check_common(fps, every, radius):
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError(f"fps {fps}: must be positive")
    if every is not None and int(every) < 1:
        raise InputError(f"every {every}: must be at least 1")
    if radius is not None and not (radius > 0 and math.isfinite(radius)):
        raise InputError(f"radius {radius}: must be positive")


def _group_fields(traj: Trajectory) -> tuple[list[str], dict[str, list[str]]]:
    per = {g: traj.fields(g) for g in traj.groups}
    union = sorted(set().union(*per.values()))
    return union, per


def _primary(groups: list[str]) -> str:
    return "fluid" if "fluid" in groups else groups[0]


def static_offsets(traj: Trajectory) -> np.ndarray | None:
    """[n_frames, 2] the displacement of the file's static particles at every frame when
    they move rigidly with their container (a moving tank: the model's
    ExportFacts.wall_offsets observables), else None. A file of an unregistered model, or
    without the observables, keeps its static particles where they are."""
    from sphcli.models import REGISTRY, spec_of, validate_document

    if traj.model not in REGISTRY.names():
        return None
    try:
        sc = validate_document(tomllib.loads(traj.scenario_toml),
                               f"{traj.path} parameters/scenario").scenario
    except (tomllib.TOMLDecodeError, SphcliError):
        return None
    names = spec_of(sc).export_facts(sc).wall_offsets
    if names is None:
        return None
    try:
        return traj.per_frame_columns(names)
    except InputError:  # a damaged or foreign file: its walls are drawn where they are
        return None


def _read_frame(traj: Trajectory, k: int, groups, per_fields, field_name, offsets=None):
    """[(group, positions, colour values or None)] of frame k; static groups displaced by
    offsets[k] (static_offsets) when given."""
    data = []
    for g in groups:
        pos = traj.positions(k, g)
        if offsets is not None and traj.is_static(g):
            pos = np.array(pos, np.float64, copy=True)
            pos[:, :2] += offsets[k]
        values = None
        need = "velocity" if field_name == "speed" else field_name
        if field_name is not None and need in per_fields[g]:
            values = field_values(field_name, lambda f, g=g: traj.read(f, k, g))
        data.append((g, pos, values))
    return data


def _colouring(traj, color_by: str):
    """Frames, particle groups, fields per group and the resolved colour mode of a file
    (a file without frames is an error)."""
    n = traj.n_frames
    if n == 0:
        raise InputError(f"{traj.path}: the file holds no frames")
    fields, per_fields = _group_fields(traj)
    mode, field_name = resolve_color_by(color_by, fields, str(traj.path))
    return n, traj.groups, per_fields, mode, field_name


def render_file(path, out, *, fmt: str | None = None, frame: int | None = None,
                every: int | None = None, color_by: str = "uniform", size=DEFAULT_SIZE,
                fps: float = 20, value_range=None, radius: float | None = None,
                force: bool = False, progress: bool = True) -> RenderResult:
    """Render a trajectory file, one frame in memory at a time.

    out: .gif (animated, loops forever), .mp4 (needs imageio-ffmpeg), .png (one frame:
    `frame`, default the last), or a directory with fmt="png" (frame_00000.png, ...).
    frame: a single frame index (negative counts from the end). every: render every
    n-th frame; for GIF the default keeps at most 300 frames (a note says so).
    value_range: (lo, hi) fixed colour range; default min/max over the rendered frames.
    radius: particle radius in world units (default: the file's particle_radius).
    """
    size = check_size(size)
    _check_common(fps, every, radius)
    if value_range is not None:
        value_range = _widen(float(value_range[0]), float(value_range[1]))
    kind, out = resolve_output(out, fmt)
    with Trajectory(path) as traj:
        n, groups, per_fields, mode, field_name = _colouring(traj, color_by)
        step_by = 1 if every is None else int(every)
        if frame is not None:
            frames = [traj.frame_index(int(frame))]
        elif kind == "png":
            frames = [n - 1]
            if n > 1:
                note(f"{out} holds one frame; rendering the last (frame {n - 1}); use "
                     "--frame N, or a directory with --format png for every frame")
        else:
            if kind == "gif" and every is None and n > GIF_MAX_FRAMES:
                step_by = math.ceil(n / GIF_MAX_FRAMES)
                note(f"{n} frames; rendering every {ordinal(step_by)} (GIF keeps all frames "
                     "in memory; --every overrides)")
            frames = list(range(0, n, step_by))
        sink = open_sink(out, kind, fps=fps, force=force)
        try:
            if mode == "field" and value_range is None:
                value_range = _scan_range(traj, frames, groups, per_fields, field_name,
                                          progress)
            offsets = static_offsets(traj)
            scene = trajectory_scene(traj, size=size, mode=mode, field_name=field_name,
                                     value_range=value_range, radius=radius,
                                     static_offsets=offsets)
            painter = _Painter(mode, field_name, groups)
            steps = traj.steps()
            times = traj.times()
            with _progress(len(frames), progress, "render") as bar:
                for k in frames:
                    data = _read_frame(traj, k, groups, per_fields, field_name, offsets)
                    sink.append(scene.frame(int(steps[k]), float(times[k]),
                                            painter.layers(scene, data)))
                    bar.update(1)
            sink.close()
        except BaseException:
            sink.abort()
            raise
    return RenderResult(out=out, format=kind, frames=sink.frames, files=list(sink.files),
                        size=size, value_range=value_range if mode == "field" else None,
                        every=step_by if frame is None else 1)


def _scan_range(traj, frames, groups, per_fields, field_name, progress):
    """First streaming pass: min/max of the colour field over the frames to render."""
    lo, hi = math.inf, -math.inf
    need = "velocity" if field_name == "speed" else field_name
    with _progress(len(frames), progress, "range") as bar:
        for k in frames:
            for g in groups:
                if need in per_fields[g]:
                    mm = _finite_minmax(field_values(field_name,
                                                     lambda f, g=g: traj.read(f, k, g)))
                    if mm is not None:
                        lo, hi = min(lo, mm[0]), max(hi, mm[1])
            bar.update(1)
    if lo > hi:
        return 0.0, 1.0
    return _widen(lo, hi)
