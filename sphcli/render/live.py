"""`FrameRenderer`: frames pushed as a simulation produces them (`sphcli run --render`)."""

from __future__ import annotations

import math

import numpy as np

from sphcli.render.file import (
    RenderResult,
    _check_common,
)
from sphcli.render.options import (
    DEFAULT_SIZE,
    GIF_MAX_FRAMES,
    _finite_minmax,
    _title,
    _widen,
    check_size,
    field_values,
    note,
    ordinal,
    resolve_color_by,
    resolve_output,
    time_unit,
)
from sphcli.render.scene import (
    Scene,
    _Painter,
)
from sphcli.render.writer import CloseOrAbort, open_sink


class FrameRenderer(CloseOrAbort):
    """Streaming renderer fed frame by frame (``sphcli run --render``).

    out/fmt as for `render_file`. `color_by` is checked against `fields` (the names the
    caller will pass) if given, else at the first `add`. Field colouring needs a fixed
    range: pass `value_range` (--range or a model-natural range); if None, the first
    frame's min/max is used for the whole animation.

    GIF keeps frames in memory: with `expected_frames` known the renderer keeps every
    ceil(expected / 300)-th frame (a note says so); without it, it keeps at most 300
    frames by dropping every other kept frame whenever the limit is passed (even spacing,
    stride doubling). `every` (>= 1) skips frames for all formats.

    `units` ({quantity: H5MD unit} as the model declares them, {} for screen units; None:
    not known) label the colour bar and the time; `extent` (world x0, y0, x1, y1) holds the
    centres of particles outside the box to keep in view (e.g. static wall layers passed
    through `groups`).
    """

    def __init__(self, out, *, domain_size, rectangles=None, circles=None,
                 particle_radius: float, color_by: str = "uniform", value_range=None,
                 size=DEFAULT_SIZE, fps: float = 20, force: bool = False,
                 fmt: str | None = None, every: int | None = None,
                 expected_frames: int | None = None, fields: list[str] | None = None,
                 max_gif_frames: int = GIF_MAX_FRAMES, units: dict | None = None,
                 extent=None):
        self.size = check_size(size)
        _check_common(fps, every, particle_radius)
        self.kind, self.out = resolve_output(out, fmt)
        self.color_by = color_by
        self._mode = None
        self._field = None
        if fields is not None:
            self._mode, self._field = resolve_color_by(color_by, list(fields), str(self.out))
        self.value_range = (None if value_range is None
                            else _widen(float(value_range[0]), float(value_range[1])))
        self.units = None if units is None else dict(units)
        # as for a file: the box (and `extent`) plus a particle radius all round
        lx, ly = (float(v) for v in domain_size)
        self._scene_args = dict(size=self.size, domain_size=(lx, ly), rectangles=rectangles,
                                circles=circles, radius=float(particle_radius),
                                extent=(0.0, 0.0, lx, ly) if extent is None else extent,
                                time_unit=time_unit(self.units))
        self.every = 1 if every is None else int(every)
        self.max_gif_frames = int(max_gif_frames)
        self._buffered = False
        if (self.kind == "gif" and every is None and expected_frames is not None
                and expected_frames > max_gif_frames):
            self.every = math.ceil(expected_frames / max_gif_frames)
            note(f"{expected_frames} frames; rendering every {ordinal(self.every)} (GIF keeps "
                 "all frames in memory; --every overrides)")
        elif self.kind == "gif" and every is None and expected_frames is None:
            self._buffered = True
        self._stride = 1
        self._buffer: list[np.ndarray] = []
        self._offered = 0
        self._seen = 0
        self._scene: Scene | None = None
        self._painter: _Painter | None = None
        self.sink = open_sink(self.out, self.kind, fps=fps, force=force)
        self.result: RenderResult | None = None

    def _setup(self, fields: dict) -> None:
        names = [k for k in fields if k != "position"] + ["position"]
        if self._mode is None:
            self._mode, self._field = resolve_color_by(self.color_by, names, str(self.out))
        if self._mode == "field" and self.value_range is None:
            mm = _finite_minmax(field_values(self._field, fields.__getitem__))
            self.value_range = (0.0, 1.0) if mm is None else _widen(*mm)
        self._scene = Scene(**self._scene_args,
                            value_range=self.value_range if self._mode == "field" else None,
                            colorbar_title=_title(self._mode, self._field, self.units))
        self._painter = _Painter(self._mode, self._field, ["fluid"])

    def add(self, step: int, time: float, position: np.ndarray,
            fields: dict[str, np.ndarray] | None = None,
            groups: dict[str, np.ndarray] | None = None) -> None:
        """One frame: fluid positions [N, 2] and per-particle fields; `groups` optionally
        maps further particle groups (e.g. "walls") to their positions [M, 2]."""
        fields = dict(fields or {})
        fields.setdefault("position", position)
        index = self._seen
        self._seen += 1
        if index % self.every:
            return
        if self._scene is None:
            try:
                self._setup(fields)
            except BaseException:
                self.sink.abort()
                raise
        offered = self._offered
        self._offered += 1
        if self._buffered and offered % self._stride:
            return
        values = None
        if self._mode == "field":
            values = field_values(self._field, fields.__getitem__)
        data = [("fluid", np.asarray(position), values)]
        if groups:
            self._painter.groups = ["fluid"] + sorted(groups)
            data += [(g, np.asarray(p), None) for g, p in sorted(groups.items())]
        img = self._scene.frame(step, time, self._painter.layers(self._scene, data))
        if self._buffered:
            self._buffer.append(img)
            if len(self._buffer) > self.max_gif_frames:
                self._buffer = self._buffer[::2]
                self._stride *= 2
        else:
            self.sink.append(img)

    def close(self) -> RenderResult:
        """Write everything out (GIF/PNG are encoded here) and return what was written."""
        if self.result is not None:
            return self.result
        try:
            for img in self._buffer:
                self.sink.append(img)
            self._buffer = []
            self.sink.close()
        except BaseException:
            self.sink.abort()
            raise
        self.result = RenderResult(out=self.out, format=self.kind, frames=self.sink.frames,
                                   files=list(self.sink.files), size=self.size,
                                   value_range=self.value_range if self._mode == "field" else None,
                                   every=self.every * self._stride)
        return self.result

    def abort(self) -> None:
        """Drop the output (e.g. the run failed); nothing is left under the target name."""
        self._buffer = []
        self.sink.abort()


# --- last frames and contact sheets --------------------------------------------------------
