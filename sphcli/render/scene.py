"""The picture of one frame: the layout (domain letterboxed, a colour-bar strip), the
background (box, obstacles), particles as anti-aliased discs and the labels."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sphcli.errors import InputError
from sphcli.render import colormaps, raster, text
from sphcli.render.options import (
    DEFAULT_SIZE,
    check_size,
)

SURROUND = np.array([0.88, 0.88, 0.88])
DOMAIN_BG = np.array([1.0, 1.0, 1.0])
BOX_COLOR = np.array([0.10, 0.10, 0.10])
OBSTACLE_COLOR = np.array([0.45, 0.45, 0.45])
TEXT_COLOR = np.array([0.05, 0.05, 0.05])
LABEL_BOX = np.array([1.0, 1.0, 1.0])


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
