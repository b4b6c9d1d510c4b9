"""Rendering library functions (the CLI commands in sphcli/cli/render_cmds.py are thin
wrappers over these).

* `render_file`      a trajectory file -> GIF / MP4 / one PNG / a directory of PNGs,
                     streaming one frame at a time from the file.
* `FrameRenderer`    push frames as a simulation produces them (``sphcli run --render``).
* `render_last_frame`, `contact_sheet`   small last frames and a labelled grid of them.

Picture: the domain [0, Lx] x [0, Ly] (y up) is letterboxed into the image keeping the
aspect ratio (with a colour-bar strip on the right when colouring by a field), drawn
white on a light-grey surround, with obstacles in grey, the box outline in near-black,
particles as anti-aliased discs (`raster.splat_discs`), and a "step N t=T" label.

Colour modes (`color_by`): "uniform" (fluid water blue, other groups grey), "group"
(categorical palette per particle group), "speed" (|velocity|), or any per-particle
field of the file (vector fields -> magnitude). Field colouring uses one fixed range for
the whole animation: min/max over the rendered frames (a first streaming pass), unless
`value_range` is given. Groups that lack the field are drawn grey.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sphcli.errors import InputError, SphcliError
from sphcli.io.reader import Trajectory
from sphcli.render import colormaps, raster, text
from sphcli.render.writer import FORMATS, CloseOrAbort, PngSink, has_ffmpeg, open_sink

DEFAULT_SIZE = (640, 480)
GIF_MAX_FRAMES = 300
MIN_SIZE = 16
MAX_SIZE = 8192

SURROUND = np.array([0.88, 0.88, 0.88])
DOMAIN_BG = np.array([1.0, 1.0, 1.0])
BOX_COLOR = np.array([0.10, 0.10, 0.10])
OBSTACLE_COLOR = np.array([0.45, 0.45, 0.45])
TEXT_COLOR = np.array([0.05, 0.05, 0.05])
LABEL_BOX = np.array([1.0, 1.0, 1.0])


def note(message: str) -> None:
    """One informational line on stderr."""
    print(f"note: {message}", file=sys.stderr, flush=True)


# --- small parsers shared with the CLI ----------------------------------------------------
def parse_size(value: str) -> tuple[int, int]:
    """'640x480' -> (640, 480); ValueError with a one-line reason otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(value))
    if not m:
        raise ValueError(f"expected WIDTHxHEIGHT in pixels (e.g. 640x480), got '{value}'")
    w, h = int(m.group(1)), int(m.group(2))
    check_size((w, h))
    return w, h


def check_size(size) -> tuple[int, int]:
    w, h = (int(size[0]), int(size[1]))
    if not (MIN_SIZE <= w <= MAX_SIZE and MIN_SIZE <= h <= MAX_SIZE):
        raise ValueError(f"width and height must be between {MIN_SIZE} and {MAX_SIZE} "
                         f"pixels, got {w}x{h}")
    return w, h


def parse_range(value: str) -> tuple[float, float]:
    """'lo,hi' -> (lo, hi) with lo < hi, both finite; ValueError otherwise."""
    parts = str(value).split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"expected LO,HI (two numbers), got '{value}'") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"expected finite LO < HI, got '{value}'")
    return lo, hi


def ordinal(n: int) -> str:
    if 10 <= n % 100 <= 20:
        suffix = "th"
    else:
        suffix = {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


# --- colour modes -------------------------------------------------------------------------
def color_choices(fields: list[str]) -> list[str]:
    extra = ["speed"] if "velocity" in fields else []
    return ["uniform", "group"] + extra + sorted(fields)


def resolve_color_by(color_by: str, fields: list[str], where: str) -> tuple[str, str | None]:
    """-> ("uniform" | "group" | "field", field name or None). InputError if unknown."""
    name = (color_by or "uniform").strip()
    if name in ("uniform", "group"):
        return name, None
    if name == "speed" and "velocity" in fields:
        return "field", "speed"
    if name in fields:
        return "field", name
    raise InputError(f"{where}: unknown field '{name}' for --color-by "
                     f"(available: {', '.join(color_choices(fields))})")


def field_values(name: str, get) -> np.ndarray:
    """Per-particle scalar for a field: `get(field) -> array`; vectors -> magnitude,
    "speed" -> |velocity|."""
    a = np.asarray(get("velocity" if name == "speed" else name), dtype=np.float64)
    if a.ndim == 2:
        a = np.sqrt(np.sum(a * a, axis=1))
    return np.ascontiguousarray(a.reshape(-1))


def _finite_minmax(v: np.ndarray):
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    return float(v.min()), float(v.max())


def _widen(lo: float, hi: float) -> tuple[float, float]:
    if hi > lo:
        return lo, hi
    pad = max(abs(lo) * 1e-6, 1e-12)
    return lo - pad, hi + pad


# --- layout and scene ---------------------------------------------------------------------
def text_scale(size) -> int:
    """Integer scale of the 3x5 font: 1 at 320x240, 2 at 640x480, 4 at 1280x960."""
    return max(1, int(min(int(size[0]) / 320, int(size[1]) / 240) + 0.5))


@dataclass
class Layout:
    """Where things go in a width x height image (pixel coordinates, y down)."""

    width: int
    height: int
    scale: float            # pixels per world unit
    ox: float               # pixel x of world x = 0
    oy: float               # pixel y of world y = Ly (top edge of the drawn domain)
    domain: tuple[float, float]
    ts: int                 # font scale
    strip_x: int            # colour-bar strip starts here (== width when there is none)

    @property
    def drawn(self) -> tuple[float, float, float, float]:
        """Drawn domain rectangle (x0, y0, x1, y1) in pixels."""
        lx, ly = self.domain
        return self.ox, self.oy, self.ox + lx * self.scale, self.oy + ly * self.scale

    def to_pixel(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.ascontiguousarray(np.asarray(pos, dtype=np.float64).reshape(-1, 2))
        px = np.empty(pos.shape[0])
        py = np.empty(pos.shape[0])
        raster.world_to_pixel(pos, self.scale, self.ox, self.oy, self.domain[1], px, py)
        return px, py


def make_layout(size, domain_size, strip_width: int = 0) -> Layout:
    """Letterbox the domain into the image minus a right strip, keeping the aspect."""
    w, h = check_size(size)
    lx, ly = float(domain_size[0]), float(domain_size[1])
    if not (lx > 0 and ly > 0 and math.isfinite(lx) and math.isfinite(ly)):
        raise InputError(f"domain size {lx} x {ly}: must be positive")
    aw = max(1, w - strip_width)
    s = min(aw / lx, h / ly)
    return Layout(width=w, height=h, scale=s, ox=(aw - lx * s) / 2.0, oy=(h - ly * s) / 2.0,
                  domain=(lx, ly), ts=text_scale((w, h)), strip_x=aw)


def colorbar_strip_width(size, labels: list[str], title: str = "") -> int:
    """Width of the right-hand strip: bar + tick labels, widened for the title while the
    strip stays within a quarter of the image (a longer title is cut)."""
    ts = text_scale(size)
    pad = 2 * ts
    bar = max(3 * ts, int(size[0]) // 80)
    width = pad + bar + pad + max(text.text_size(s, ts)[0] for s in labels) + pad
    want = pad + text.text_size(title, ts)[0] + pad
    return max(width, min(want, int(size[0]) // 4))


class Scene:
    """Static picture (background, domain, obstacles, colour bar) + per-frame particles.

    `frame(step, time, layers)` with layers = [(positions [N, 2] world, colors [N, 3])]
    returns uint8 [H, W, 3]. `radius` is the particle radius in world units.
    """

    def __init__(self, *, size=DEFAULT_SIZE, domain_size, rectangles=None, circles=None,
                 radius: float, value_range=None, colorbar_title: str | None = None,
                 show_label: bool = True, show_box: bool = True):
        w, h = check_size(size)
        self.size = (w, h)
        self.value_range = value_range
        self.show_label = show_label
        self.show_box = show_box
        labels = None
        if value_range is not None:
            labels = [text.format_value(value_range[0]), text.format_value(value_range[1])]
        strip = colorbar_strip_width(self.size, labels, colorbar_title or "") if labels else 0
        self.layout = lay = make_layout(self.size, domain_size, strip)
        self.radius_px = float(radius) * lay.scale
        self.lut = colormaps.lut()
        base = np.empty((h, w, 3), dtype=np.float32)
        raster.fill_background(base, SURROUND)
        x0, y0, x1, y1 = lay.drawn
        raster.fill_rect(base, x0, y0, x1, y1, DOMAIN_BG, 1.0)
        ly = lay.domain[1]
        s = lay.scale
        for rx0, ry0, rx1, ry1 in np.asarray(rectangles if rectangles is not None
                                             else np.zeros((0, 4)), dtype=float).reshape(-1, 4):
            raster.fill_rect(base, lay.ox + min(rx0, rx1) * s, lay.oy + (ly - max(ry0, ry1)) * s,
                             lay.ox + max(rx0, rx1) * s, lay.oy + (ly - min(ry0, ry1)) * s,
                             OBSTACLE_COLOR, 1.0)
        circ = np.asarray(circles if circles is not None else np.zeros((0, 3)),
                          dtype=float).reshape(-1, 3)
        for cx, cy, cr in circ:
            px, py = lay.to_pixel(np.array([[cx, cy]]))
            raster.splat_discs(base, px, py, float(cr) * s, OBSTACLE_COLOR.reshape(1, 3), 1.0)
        if labels:
            self._draw_colorbar(base, labels, colorbar_title or "")
        self.base = base
        self._work = np.empty_like(base)
        self._out = np.empty((h, w, 3), dtype=np.uint8)

    def _draw_colorbar(self, img, labels, title) -> None:
        lay = self.layout
        ts = lay.ts
        pad = 2 * ts
        w, h = self.size
        bar_w = max(3 * ts, w // 80)
        bx0 = lay.strip_x + pad
        bx1 = bx0 + bar_w
        gh = text.GLYPH_H * ts
        title = text.fit_text(title, w - bx0 - pad, ts)
        if title:
            raster.blit_mask(img, text.text_mask(title), bx0, pad, ts, TEXT_COLOR, 1.0)
        by0 = pad + (gh + pad if title else 0) + gh // 2 + 1
        by1 = h - pad - gh // 2 - 1
        if by1 - by0 < 4:
            return
        n = self.lut.shape[0]
        for row in range(by0, by1):
            t = (by1 - 1 - row) / max(1, by1 - 1 - by0)
            raster.fill_rect(img, bx0, row, bx1, row + 1, self.lut[int(round(t * (n - 1)))], 1.0)
        raster.outline_rect(img, bx0 - 1, by0 - 1, bx1 + 1, by1 + 1, 1.0, BOX_COLOR, 1.0)
        lo_s, hi_s = labels
        tx = bx1 + pad
        raster.blit_mask(img, text.text_mask(hi_s), tx, by0 - gh // 2, ts, TEXT_COLOR, 1.0)
        raster.blit_mask(img, text.text_mask(lo_s), tx, by1 - 1 - gh // 2, ts, TEXT_COLOR, 1.0)

    def colors_for(self, values: np.ndarray) -> np.ndarray:
        """Colour-map scalar values with the scene's fixed range."""
        lo, hi = self.value_range
        out = np.empty((values.shape[0], 3), dtype=np.float32)
        raster.map_scalar(np.ascontiguousarray(values, dtype=np.float64), float(lo), float(hi),
                          self.lut, np.asarray(colormaps.NAN_COLOR, dtype=np.float32), out)
        return out

    def frame(self, step, time, layers) -> np.ndarray:
        img = self._work
        img[...] = self.base
        lay = self.layout
        for pos, colors in layers:
            px, py = lay.to_pixel(pos)
            raster.splat_discs(img, px, py, self.radius_px,
                               np.ascontiguousarray(colors, dtype=np.float32), 1.0)
        if self.show_box:
            x0, y0, x1, y1 = lay.drawn
            raster.outline_rect(img, x0, y0, x1, y1, float(lay.ts), BOX_COLOR, 1.0)
        if self.show_label and step is not None:
            self._draw_label(img, [f"step {int(step)} t={float(time):.4g}", f"step {int(step)}",
                                   f"{int(step)}"])
        raster.to_rgb8(img, self._out)
        return self._out.copy()

    def _draw_label(self, img, candidates: list[str]) -> None:
        """Draw the first candidate that fits left of the colour-bar strip (else cut)."""
        ts = self.layout.ts
        pad = 2 * ts
        room = self.layout.strip_x - 2 * pad
        label = next((c for c in candidates if text.text_size(c, ts)[0] <= room),
                     text.fit_text(candidates[-1], room, ts))
        tw, th = text.text_size(label, ts)
        raster.fill_rect(img, ts, ts, pad + tw + ts, pad + th + ts, LABEL_BOX, 0.8)
        raster.blit_mask(img, text.text_mask(label), pad, pad, ts, TEXT_COLOR, 1.0)


def _uniform_colors(n: int, color) -> np.ndarray:
    return np.tile(np.asarray(color, dtype=np.float32), (n, 1))


class _Painter:
    """Turns per-group data into scene layers for a colour mode."""

    def __init__(self, mode: str, field_name: str | None, groups: list[str]):
        self.mode = mode
        self.field = field_name
        self.groups = list(groups)

    def layers(self, scene: Scene, data: list[tuple[str, np.ndarray, np.ndarray | None]]):
        """data: [(group, positions, field values or None)]; fluid drawn last (on top)."""
        ordered = sorted(data, key=lambda d: d[0] == "fluid")
        out = []
        for name, pos, values in ordered:
            n = pos.shape[0]
            if self.mode == "group":
                idx = self.groups.index(name) if name in self.groups else len(self.groups)
                colors = _uniform_colors(n, colormaps.group_color(idx))
            elif self.mode == "field" and values is not None:
                colors = scene.colors_for(values)
            elif name == "fluid" and self.mode == "uniform":
                colors = _uniform_colors(n, colormaps.WATER_BLUE)
            else:
                colors = _uniform_colors(n, colormaps.OTHER_GROUP_GREY)
            out.append((pos, colors))
        return out


def _title(mode: str, name: str | None) -> str | None:
    return name if mode == "field" else None


# --- output resolution --------------------------------------------------------------------
def resolve_output(out, fmt: str | None) -> tuple[str, Path]:
    """-> (kind, path) with kind in png / png-dir / gif / mp4."""
    raw = str(out)
    path = Path(out)
    suffix = path.suffix.lower().lstrip(".")
    if fmt is not None:
        fmt = fmt.lower()
        if fmt not in FORMATS:
            raise InputError(f"{path}: unknown --format '{fmt}' (use png, gif or mp4)")
    looks_dir = raw.endswith(("/", "\\")) or path.is_dir()
    if fmt is None:
        if looks_dir:
            return "png-dir", path
        if suffix in FORMATS:
            fmt = suffix
        else:
            raise InputError(f"{path}: cannot tell the output format from the name; use a "
                             ".gif, .png or .mp4 suffix, or --format png for a directory "
                             "of frames")
    if fmt == "mp4" and not has_ffmpeg():
        raise InputError("mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg)")
    if fmt == "png":
        if suffix == "png" and not looks_dir:
            return "png", path
        if suffix in FORMATS:
            raise InputError(f"{path}: suffix .{suffix} does not match --format png")
        return "png-dir", path
    if looks_dir:
        raise InputError(f"{path}: is a directory; --format {fmt} writes one file")
    if suffix in FORMATS and suffix != fmt:
        raise InputError(f"{path}: suffix .{suffix} does not match --format {fmt}")
    return fmt, path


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


def _read_frame(traj: Trajectory, k: int, groups, per_fields, field_name):
    data = []
    for g in groups:
        pos = traj.positions(k, g)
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
            scene = Scene(size=size, domain_size=traj.domain_size, rectangles=traj.rectangles,
                          circles=traj.circles,
                          radius=traj.particle_radius if radius is None else radius,
                          value_range=value_range if mode == "field" else None,
                          colorbar_title=_title(mode, field_name))
            painter = _Painter(mode, field_name, groups)
            steps = traj.steps()
            times = traj.times()
            with _progress(len(frames), progress, "render") as bar:
                for k in frames:
                    data = _read_frame(traj, k, groups, per_fields, field_name)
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
    """

    def __init__(self, out, *, domain_size, rectangles=None, circles=None,
                 particle_radius: float, color_by: str = "uniform", value_range=None,
                 size=DEFAULT_SIZE, fps: float = 20, force: bool = False,
                 fmt: str | None = None, every: int | None = None,
                 expected_frames: int | None = None, fields: list[str] | None = None,
                 max_gif_frames: int = GIF_MAX_FRAMES):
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
        self._scene_args = dict(size=self.size, domain_size=domain_size, rectangles=rectangles,
                                circles=circles, radius=float(particle_radius))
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
                            colorbar_title=_title(self._mode, self._field))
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
def render_last_frame_array(path, size=(320, 240), *, color_by: str = "uniform",
                            show_label: bool = True) -> np.ndarray:
    """The last frame of a trajectory as uint8 [H, W, 3] (field range from that frame)."""
    size = check_size(size)
    with Trajectory(path) as traj:
        n, groups, per_fields, mode, field_name = _colouring(traj, color_by)
        k = n - 1
        data = _read_frame(traj, k, groups, per_fields, field_name)
        vr = None
        if mode == "field":
            allv = [d[2] for d in data if d[2] is not None]
            mm = _finite_minmax(np.concatenate(allv)) if allv else None
            vr = (0.0, 1.0) if mm is None else _widen(*mm)
        scene = Scene(size=size, domain_size=traj.domain_size, rectangles=traj.rectangles,
                      circles=traj.circles, radius=traj.particle_radius, value_range=vr,
                      colorbar_title=_title(mode, field_name), show_label=show_label)
        return scene.frame(int(traj.steps()[k]), float(traj.times()[k]),
                           _Painter(mode, field_name, groups).layers(scene, data))


def render_last_frame(path, out_png, size=(320, 240), *, color_by: str = "uniform",
                      force: bool = False) -> Path:
    """Render the last frame of `path` into the PNG `out_png`."""
    sink = PngSink(out_png, force=force)
    try:
        sink.append(render_last_frame_array(path, size, color_by=color_by))
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return sink.path


def contact_sheet(paths: list, labels: list[str], out_png, tile=(200, 150), *,
                  columns: int | None = None, color_by: str = "uniform",
                  force: bool = False) -> Path:
    """A labelled grid of last frames (one tile per path, label above each picture).

    A member that cannot be read (diverged before its first frame, missing, ...) gets a
    "no data" tile and a note on stderr instead of failing the whole sheet.
    """
    paths = list(paths)
    labels = [str(x) for x in labels]
    if len(paths) != len(labels):
        raise InputError(f"{out_png}: {len(paths)} files but {len(labels)} labels")
    if not paths:
        raise InputError(f"{out_png}: no files for the contact sheet")
    tw, th = int(tile[0]), int(tile[1])
    ts = text_scale((tw, th))
    strip = text.GLYPH_H * ts + 4 * ts
    check_size((tw, th - strip))
    cols = columns or math.ceil(math.sqrt(len(paths)))
    rows = math.ceil(len(paths) / cols)
    gap = 2 * ts
    sheet = np.empty((rows * th + (rows + 1) * gap, cols * tw + (cols + 1) * gap, 3),
                     dtype=np.float32)
    raster.fill_background(sheet, np.array([0.75, 0.75, 0.75]))
    sink = PngSink(out_png, force=force)
    try:
        for idx, (p, label) in enumerate(zip(paths, labels)):
            r, c = divmod(idx, cols)
            x = gap + c * (tw + gap)
            y = gap + r * (th + gap)
            raster.fill_rect(sheet, x, y, x + tw, y + strip, np.array([1.0, 1.0, 1.0]), 1.0)
            raster.blit_mask(sheet, text.text_mask(text.fit_text(label, tw - 4 * ts, ts)),
                             x + 2 * ts, y + 2 * ts, ts, TEXT_COLOR, 1.0)
            try:
                img = render_last_frame_array(p, (tw, th - strip), color_by=color_by)
                sheet[y + strip:y + th, x:x + tw] = img.astype(np.float32) / 255.0
            except SphcliError as exc:
                note(f"{str(exc).splitlines()[0]} (contact sheet tile left empty)")
                raster.fill_rect(sheet, x, y + strip, x + tw, y + th, SURROUND, 1.0)
                msg = "no data"
                mw, mh = text.text_size(msg, ts)
                raster.blit_mask(sheet, text.text_mask(msg), x + (tw - mw) // 2,
                                 y + strip + (th - strip - mh) // 2, ts, TEXT_COLOR, 1.0)
        out = np.empty(sheet.shape, dtype=np.uint8)
        raster.to_rgb8(sheet, out)
        sink.append(out)
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return sink.path
