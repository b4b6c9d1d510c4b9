"""The picture of one frame: the layout (a header band for the time label, the view
letterboxed, a legend strip on the right), the background (box, obstacles), particles as
anti-aliased discs, the colour bar with round ticks and the labels.

Regions never overlap: the view (the box, widened to hold static particles such as wcsph
wall layers that sit outside it) is letterboxed into the image minus the header band and
the legend strip, and after the particles are drawn the band and the strip are restored
from the static picture, so a particle that leaves the view is cut at its edge and never
covers the legend or the label.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sphcli.errors import InputError
from sphcli.render import colormaps, raster, text
from sphcli.render.options import (
    DEFAULT_SIZE,
    _title,
    check_size,
    parse_units,
    time_unit,
)

SURROUND = np.array([0.88, 0.88, 0.88])
DOMAIN_BG = np.array([1.0, 1.0, 1.0])
BOX_COLOR = np.array([0.10, 0.10, 0.10])
OBSTACLE_COLOR = np.array([0.45, 0.45, 0.45])
TEXT_COLOR = np.array([0.05, 0.05, 0.05])
LABEL_BOX = np.array([1.0, 1.0, 1.0])

# text is drawn only in images at least this large (a smaller one has no room for it)
TEXT_MIN_SIZE = (128, 96)
FONT_PX_640x480 = 14
MAX_TICKS = 6


def line_width(size) -> int:
    """Width of the box outline and the tick marks: 1 at 320x240, 2 at 640x480, 4 at 1280x960."""
    return max(1, int(min(int(size[0]) / 320, int(size[1]) / 240) + 0.5))


def font_px(size) -> int:
    """Font size of labels and ticks (14 px at 640x480, in proportion, at least
    text.MIN_PX); 0 (no text) in an image smaller than TEXT_MIN_SIZE."""
    w, h = int(size[0]), int(size[1])
    if w < TEXT_MIN_SIZE[0] or h < TEXT_MIN_SIZE[1]:
        return 0
    return max(text.MIN_PX, int(round(FONT_PX_640x480 * min(w / 640, h / 480))))


def _pad(px: int) -> int:
    return max(2, int(round(0.5 * px)))


@dataclass
class Layout:
    """Where things go in a width x height image (pixel coordinates, y down)."""

    width: int
    height: int
    scale: float            # pixels per world unit
    ox: float               # pixel x of world x = 0
    oy: float               # pixel y of world y = Ly (top edge of the box)
    domain: tuple[float, float]
    ts: int                 # line width (box outline, ticks)
    strip_x: int            # legend strip starts here (== width when there is none)
    top: int = 0            # header band (time label) above this row
    view: tuple[float, float, float, float] | None = None   # world x0, y0, x1, y1 shown

    @property
    def drawn(self) -> tuple[float, float, float, float]:
        """Drawn box rectangle (x0, y0, x1, y1) in pixels."""
        lx, ly = self.domain
        return self.ox, self.oy, self.ox + lx * self.scale, self.oy + ly * self.scale

    @property
    def view_rect(self) -> tuple[float, float, float, float]:
        """Pixel rectangle (x0, y0, x1, y1) of the world region kept in view."""
        vx0, vy0, vx1, vy1 = self.view or (0.0, 0.0, *self.domain)
        ly = self.domain[1]
        return (self.ox + vx0 * self.scale, self.oy + (ly - vy1) * self.scale,
                self.ox + vx1 * self.scale, self.oy + (ly - vy0) * self.scale)

    def to_pixel(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.ascontiguousarray(np.asarray(pos, dtype=np.float64).reshape(-1, 2))
        px = np.empty(pos.shape[0])
        py = np.empty(pos.shape[0])
        raster.world_to_pixel(pos, self.scale, self.ox, self.oy, self.domain[1], px, py)
        return px, py


def make_layout(size, domain_size, strip_width: int = 0, *, extent=None,
                top: int = 0) -> Layout:
    """Letterbox the view (the box [0, Lx] x [0, Ly], or `extent` = world (x0, y0, x1, y1)
    when given) into the image minus a right strip and a header band, keeping the aspect."""
    w, h = check_size(size)
    lx, ly = float(domain_size[0]), float(domain_size[1])
    if not (lx > 0 and ly > 0 and math.isfinite(lx) and math.isfinite(ly)):
        raise InputError(f"domain size {lx} x {ly}: must be positive")
    vx0, vy0, vx1, vy1 = (0.0, 0.0, lx, ly) if extent is None else map(float, extent)
    vw, vh = vx1 - vx0, vy1 - vy0
    aw = max(1, w - int(strip_width))
    top = min(int(top), h - 1)
    ah = max(1, h - top)
    s = min(aw / vw, ah / vh)
    left = (aw - vw * s) / 2.0
    upper = top + (ah - vh * s) / 2.0
    return Layout(width=w, height=h, scale=s, ox=left - vx0 * s, oy=upper - (ly - vy1) * s,
                  domain=(lx, ly), ts=line_width((w, h)), strip_x=aw, top=top,
                  view=None if extent is None else (vx0, vy0, vx1, vy1))


def view_extent(domain_size, extent, radius: float):
    """The world region to show: the box, widened to hold `extent` (x0, y0, x1, y1 of
    particle centres outside it, e.g. wall layers) plus a particle radius; None when the
    box alone holds everything."""
    if extent is None:
        return None
    lx, ly = float(domain_size[0]), float(domain_size[1])
    x0, y0, x1, y1 = (float(v) for v in extent)
    r = max(0.0, float(radius))
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        return None
    view = (min(0.0, x0 - r), min(0.0, y0 - r), max(lx, x1 + r), max(ly, y1 + r))
    return None if view == (0.0, 0.0, lx, ly) else view


def time_label(step, time, unit: str | None) -> list[str]:
    """Frame label candidates, longest first: "step 1709  t = 0.5 s"; with time in steps
    ("steps", screen units) and time == step just "step 1000"; unit None: the file does
    not say ("step 10 t=0.5")."""
    s = int(step)
    t = text._compact_exp(f"{float(time):.4g}")
    if unit is None:
        return [f"step {s}  t = {t}", f"step {s}", f"{s}"]
    if unit == "steps" and float(time) == float(s):
        return [f"step {s}", f"{s}"]
    return [f"step {s}  t = {t} {unit}", f"t = {t} {unit}", f"{t} {unit}"]


@dataclass
class _Colorbar:
    ticks: list[float]
    labels: list[str]
    title: str
    bar_w: int
    tick_len: int
    label_w: int
    title_w: int            # rotated title: its line height

    def width(self, pad: int) -> int:
        w = pad + self.bar_w + self.tick_len
        if self.label_w:
            w += max(2, pad // 2) + self.label_w
        if self.title_w:
            w += pad + self.title_w
        return w + pad


class Scene:
    """Static picture (background, box, obstacles, colour bar) + per-frame particles.

    `frame(step, time, layers)` with layers = [(positions [N, 2] world, colors [N, 3])]
    returns uint8 [H, W, 3]. `radius` is the particle radius in world units; `extent`
    (world x0, y0, x1, y1) the centres of particles outside the box to keep in view;
    `colorbar_title` may carry unit markup ("density [kg m^{-3}]"); `time_unit` is the
    unit of the time label ("s", "steps"; None: not known).
    """

    def __init__(self, *, size=DEFAULT_SIZE, domain_size, rectangles=None, circles=None,
                 radius: float, value_range=None, colorbar_title: str | None = None,
                 show_label: bool = True, show_box: bool = True, extent=None,
                 time_unit: str | None = None):
        w, h = check_size(size)
        self.size = (w, h)
        self.value_range = value_range
        self.show_label = show_label
        self.show_box = show_box
        self.time_unit = time_unit
        self.px = px = font_px(self.size)
        self.pad = pad = _pad(px)
        lh = text.line_height(px) if px else 0
        top = lh + pad if (show_label and px) else 0
        self.bar = None
        strip = 0
        self._span = self._full_span()
        if value_range is not None:
            self.bar = self._plan_colorbar(value_range, colorbar_title or "", self._span)
            strip = self.bar.width(pad)
        self.layout = lay = make_layout(self.size, domain_size, strip,
                                        extent=view_extent(domain_size, extent, radius),
                                        top=top)
        if self.bar is not None:
            self._align_colorbar(value_range, colorbar_title or "")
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
            px_, py_ = lay.to_pixel(np.array([[cx, cy]]))
            raster.splat_discs(base, px_, py_, float(cr) * s, OBSTACLE_COLOR.reshape(1, 3), 1.0)
        if self.bar is not None:
            self._draw_colorbar(base)
        self.base = base
        self._work = np.empty_like(base)
        self._out = np.empty((h, w, 3), dtype=np.uint8)

    # --- colour bar -------------------------------------------------------------------------
    def _full_span(self) -> tuple[int, int]:
        """Rows [by0, by1) the bar may take: the full height, less room for half a tick
        label at either end."""
        h = self.size[1]
        half = (text.line_height(self.px) + 1) // 2 if self.px else 0
        return self.pad + half, h - self.pad - half

    def _align_colorbar(self, value_range, title: str) -> None:
        """Shorten the bar to the rows of the view when that keeps at least half of it and
        its tick labels fit the strip planned for the full height."""
        f0, f1 = self._span
        _, vy0, _, vy1 = self.layout.view_rect
        a0, a1 = max(f0, int(math.ceil(vy0))), min(f1, int(math.floor(vy1)))
        if a1 - a0 < 0.5 * (f1 - f0) or (a0, a1) == (f0, f1):
            return
        plan = self._plan_colorbar(value_range, title, (a0, a1))
        if plan.width(self.pad) <= self.bar.width(self.pad):
            self.bar, self._span = plan, (a0, a1)

    def _plan_colorbar(self, value_range, title: str, span) -> _Colorbar:
        px = self.px
        w = self.size[0]
        lo, hi = float(value_range[0]), float(value_range[1])
        by0, by1 = span
        bar_h = max(1, by1 - by0)
        lw = line_width(self.size)
        if px:
            room = max(2, min(MAX_TICKS, int(bar_h // (2.2 * text.line_height(px))) + 1))
        else:
            room = max(2, min(MAX_TICKS, bar_h // 6 + 1))
        ticks = text.nice_ticks(lo, hi, room)
        labels = text.tick_labels(ticks) if px else []
        label_w = max((text.text_size(s, px)[0] for s in labels), default=0)
        title = text.fit_text(title, bar_h, px) if (px and title) else ""
        return _Colorbar(ticks=ticks, labels=labels, title=title,
                         bar_w=max(3 * lw, int(round(1.1 * px)) if px else w // 60),
                         tick_len=max(2, int(round(0.35 * px))) if px else 2,
                         label_w=label_w, title_w=text.line_height(px) if title else 0)

    def _draw_colorbar(self, img) -> None:
        bar, pad, px = self.bar, self.pad, self.px
        lw = self.layout.ts
        lo, hi = (float(v) for v in self.value_range)
        by0, by1 = self._span
        if by1 - by0 < 4:
            return
        bx0 = self.layout.strip_x + pad
        bx1 = bx0 + bar.bar_w
        n = self.lut.shape[0]
        for row in range(by0, by1):
            t = (by1 - 1 - row) / max(1, by1 - 1 - by0)
            raster.fill_rect(img, bx0, row, bx1, row + 1, self.lut[int(round(t * (n - 1)))], 1.0)
        raster.outline_rect(img, bx0 - 1, by0 - 1, bx1 + 1, by1 + 1, 1.0, BOX_COLOR, 1.0)
        lx = bx1 + bar.tick_len + max(2, pad // 2)
        mid = text.mid_height(px) if px else 0
        span = hi - lo
        for k, v in enumerate(bar.ticks):
            # value lo at the bottom edge of the bar, hi at its top edge
            y = by1 - (v - lo) / span * (by1 - by0) if span > 0 else 0.5 * (by0 + by1)
            raster.fill_rect(img, bx1, y - 0.5 * lw, bx1 + bar.tick_len, y + 0.5 * lw,
                             BOX_COLOR, 1.0)
            if bar.labels:
                mask = text.text_mask(bar.labels[k], px)
                text.draw(img, mask, lx, int(round(y - mid)), TEXT_COLOR)
        if bar.title:
            mask = text.text_mask(bar.title, px, rotate=True)
            tx = lx + bar.label_w + pad
            ty = int(round(0.5 * (by0 + by1) - 0.5 * mask.shape[0]))
            text.draw(img, mask, tx, ty, TEXT_COLOR)

    def colors_for(self, values: np.ndarray) -> np.ndarray:
        """Colour-map scalar values with the scene's fixed range."""
        lo, hi = self.value_range
        out = np.empty((values.shape[0], 3), dtype=np.float32)
        raster.map_scalar(np.ascontiguousarray(values, dtype=np.float64), float(lo), float(hi),
                          self.lut, np.asarray(colormaps.NAN_COLOR, dtype=np.float32), out)
        return out

    # --- frames -----------------------------------------------------------------------------
    def frame(self, step, time, layers) -> np.ndarray:
        img = self._work
        img[...] = self.base
        lay = self.layout
        for pos, colors in layers:
            px, py = lay.to_pixel(pos)
            raster.splat_discs(img, px, py, self.radius_px,
                               np.ascontiguousarray(colors, dtype=np.float32), 1.0)
        # the legend strip and the header band are never drawn over
        if lay.strip_x < lay.width:
            img[:, lay.strip_x:] = self.base[:, lay.strip_x:]
        if lay.top:
            img[:lay.top, :lay.strip_x] = self.base[:lay.top, :lay.strip_x]
        if self.show_box:
            x0, y0, x1, y1 = lay.drawn
            raster.outline_rect(img, x0, y0, x1, y1, float(lay.ts), BOX_COLOR, 1.0)
        if self.show_label and step is not None and self.px:
            self._draw_label(img, time_label(step, time, self.time_unit))
        raster.to_rgb8(img, self._out)
        return self._out.copy()

    def _draw_label(self, img, candidates: list[str]) -> None:
        """Draw the first candidate that fits in the header band (else the last, cut)."""
        px, pad = self.px, self.pad
        room = self.layout.strip_x - 2 * pad
        label = next((c for c in candidates if text.text_size(c, px)[0] <= room),
                     text.fit_text(candidates[-1], room, px))
        if label:
            y = (self.layout.top - text.line_height(px)) // 2
            text.draw(img, text.text_mask(label, px), pad, y, TEXT_COLOR)


def static_extent(traj, offsets=None):
    """World (x0, y0, x1, y1) of the particles of a trajectory's static groups (wcsph wall
    layers), over every displacement in `offsets` ([n_frames, 2], a moving tank's) when
    given; None when it has none."""
    boxes = []
    for g in traj.groups:
        if traj.is_static(g):
            p = traj.static_positions(g)
            if p is not None and p.size:
                boxes.append((*p.min(axis=0)[:2], *p.max(axis=0)[:2]))
    if not boxes:
        return None
    b = np.asarray(boxes, dtype=np.float64)
    lo, hi = np.zeros(2), np.zeros(2)
    if offsets is not None and len(offsets):
        lo, hi = np.minimum(offsets.min(axis=0), 0.0), np.maximum(offsets.max(axis=0), 0.0)
    return (float(b[:, 0].min() + lo[0]), float(b[:, 1].min() + lo[1]),
            float(b[:, 2].max() + hi[0]), float(b[:, 3].max() + hi[1]))


def trajectory_scene(traj, *, size, mode: str, field_name: str | None, value_range=None,
                     radius: float | None = None, show_label: bool = True,
                     static_offsets=None) -> Scene:
    """The scene of a trajectory file: its box and obstacles (drawn where they are at rest),
    its static particles kept in view (over their whole stroke with `static_offsets`), its
    units on the colour bar and the time label."""
    units = parse_units(traj.attrs.get("units"))
    r = traj.particle_radius if radius is None else float(radius)
    # the box and every static particle, plus a particle radius all round: discs touching
    # a wall and the outer wall layers are drawn whole, the box outline off the image edge
    lx, ly = traj.domain_size
    extent = static_extent(traj, static_offsets) or (0.0, 0.0, lx, ly)
    return Scene(size=size, domain_size=(lx, ly), rectangles=traj.rectangles,
                 circles=traj.circles, radius=r,
                 value_range=value_range if mode == "field" else None,
                 colorbar_title=_title(mode, field_name, units), show_label=show_label,
                 extent=extent, time_unit=time_unit(units))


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
