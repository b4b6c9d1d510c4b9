"""Numba raster kernels: pure functions over plain arrays, every constant an argument.

Conventions shared by all kernels:

* An image is a float32 array ``img[H, W, 3]`` of linear-blend RGB values in [0, 1];
  kernels composite into it in place ("over" operator: ``img += a * (colour - img)``).
* Pixel coordinates are continuous with y pointing down: pixel (row i, column j) is the
  unit square ``[j, j + 1] x [i, i + 1]`` and its centre is ``(j + 0.5, i + 0.5)``.
  World -> pixel mapping (letterbox, y up) is done by `world_to_pixel`.
* Anti-aliasing is the exact area of the shape inside each pixel (analytic coverage),
  so a disc's total coverage equals pi r^2 (up to rounding) whatever its sub-pixel
  position, and a disc clipped by the image edge loses exactly the clipped area.
* Splatting is serial in particle order, so the output is deterministic (later
  particles are drawn over earlier ones).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sphcli.jit_cache import make_numba_cache_process_safe

make_numba_cache_process_safe()  # before any kernel loads or saves (jit_cache.py)


@njit(cache=True)
def _quarter_integral(u, r):
    """Integral of sqrt(r^2 - t^2) for t in [0, u], with 0 <= u <= r."""
    if u >= r:
        return 0.25 * math.pi * r * r
    return 0.5 * (u * math.sqrt(r * r - u * u) + r * r * math.asin(u / r))


@njit(cache=True)
def _cumulative(x, s_abs_x, c, xc, s_xc, r):
    """G(x, c) = integral over t in [0, x] of min(c, sqrt(r^2 - t^2)), for c >= 0.

    `s_abs_x` is _quarter_integral(|x|, r) (x already clipped to [-r, r]); `xc` is
    sqrt(r^2 - c^2) (0 when c >= r) and `s_xc` its quarter integral.
    """
    ax = abs(x)
    if c >= r:
        v = s_abs_x
    elif ax <= xc:
        v = c * ax
    else:
        v = c * xc + s_abs_x - s_xc
    return v if x >= 0.0 else -v


@njit(cache=True)
def disc_rect_area(cx, cy, r, x0, y0, x1, y1):
    """Exact area of the disc (centre cx, cy; radius r) inside [x0, x1] x [y0, y1].

    With Q(x, y) = sign(y) G(x, |y|) (see `_cumulative`), the area is the "CDF"
    difference Q(x1, y1) - Q(x0, y1) - Q(x1, y0) + Q(x0, y0) in disc-centred coordinates.
    """
    if r <= 0.0:
        return 0.0
    xs = (min(max(x0 - cx, -r), r), min(max(x1 - cx, -r), r))
    ys = (y0 - cy, y1 - cy)
    total = 0.0
    for iy in range(2):
        y = ys[iy]
        c = abs(y)
        if c < r:
            xc = math.sqrt(r * r - c * c)
        else:
            xc = 0.0
        s_xc = _quarter_integral(xc, r)
        sy = 1.0 if y >= 0.0 else -1.0
        for ix in range(2):
            x = xs[ix]
            g = _cumulative(x, _quarter_integral(abs(x), r), c, xc, s_xc, r)
            sign = 1.0 if ix == iy else -1.0
            total += sign * sy * g
    return total


@njit(cache=True)
def splat_discs(img, px, py, radius, colors, alpha):
    """Composite anti-aliased discs of one pixel radius into `img` (in place).

    img: float32 [H, W, 3]; px, py: float64 [N] disc centres in pixel coordinates;
    radius: disc radius in pixels; colors: float32/64 [N, 3] in [0, 1];
    alpha: opacity in [0, 1] applied on top of the coverage.
    Non-finite centres are skipped. Per particle the work is O(bbox) pixel updates plus
    O(bbox width + height) transcendental evaluations (the cumulative area function is
    evaluated on the grid of pixel corners and shared by neighbouring pixels).
    """
    h, w = img.shape[0], img.shape[1]
    r = radius
    if r <= 0.0 or alpha <= 0.0:
        return
    m = int(math.ceil(2.0 * r)) + 3
    xe = np.empty(m + 1)      # clipped column edges relative to the centre
    se = np.empty(m + 1)      # quarter integrals of |xe|
    qa = np.empty(m + 1)      # Q on the previous row edge
    qb = np.empty(m + 1)      # Q on the current row edge
    for k in range(px.shape[0]):
        cx = px[k]
        cy = py[k]
        if not (math.isfinite(cx) and math.isfinite(cy)):
            continue
        j0 = max(0, int(math.floor(cx - r)))
        j1 = min(w - 1, int(math.floor(cx + r)))
        i0 = max(0, int(math.floor(cy - r)))
        i1 = min(h - 1, int(math.floor(cy + r)))
        if j0 > j1 or i0 > i1:
            continue
        nx = j1 - j0 + 1
        for e in range(nx + 1):
            x = min(max(j0 + e - cx, -r), r)
            xe[e] = x
            se[e] = _quarter_integral(abs(x), r)
        col0 = colors[k, 0]
        col1 = colors[k, 1]
        col2 = colors[k, 2]
        for i in range(i0, i1 + 2):
            y = i - cy
            c = abs(y)
            xc = math.sqrt(r * r - c * c) if c < r else 0.0
            s_xc = _quarter_integral(xc, r)
            sy = 1.0 if y >= 0.0 else -1.0
            for e in range(nx + 1):
                qb[e] = sy * _cumulative(xe[e], se[e], c, xc, s_xc, r)
            if i > i0:
                row = i - 1
                for e in range(nx):
                    cov = qb[e + 1] - qb[e] - qa[e + 1] + qa[e]
                    if cov <= 1e-9:
                        continue
                    if cov > 1.0:
                        cov = 1.0
                    a = cov * alpha
                    j = j0 + e
                    img[row, j, 0] += a * (col0 - img[row, j, 0])
                    img[row, j, 1] += a * (col1 - img[row, j, 1])
                    img[row, j, 2] += a * (col2 - img[row, j, 2])
            for e in range(nx + 1):
                qa[e] = qb[e]


@njit(cache=True)
def fill_rect(img, x0, y0, x1, y1, color, alpha):
    """Composite an axis-aligned rectangle [x0, x1] x [y0, y1] (pixel coordinates, y down)
    with exact per-pixel coverage. color: [3] in [0, 1]."""
    h, w = img.shape[0], img.shape[1]
    if x1 <= x0 or y1 <= y0 or alpha <= 0.0:
        return
    j0 = max(0, int(math.floor(x0)))
    j1 = min(w - 1, int(math.ceil(x1)) - 1)
    i0 = max(0, int(math.floor(y0)))
    i1 = min(h - 1, int(math.ceil(y1)) - 1)
    for i in range(i0, i1 + 1):
        cy = min(y1, i + 1.0) - max(y0, float(i))
        if cy <= 0.0:
            continue
        for j in range(j0, j1 + 1):
            cx = min(x1, j + 1.0) - max(x0, float(j))
            if cx <= 0.0:
                continue
            a = cx * cy * alpha
            for ch in range(3):
                img[i, j, ch] += a * (color[ch] - img[i, j, ch])


@njit(cache=True)
def outline_rect(img, x0, y0, x1, y1, width, color, alpha):
    """Outline of [x0, x1] x [y0, y1] drawn as four strips `width` pixels wide, inside."""
    wd = min(width, 0.5 * (x1 - x0), 0.5 * (y1 - y0))
    fill_rect(img, x0, y0, x1, y0 + wd, color, alpha)
    fill_rect(img, x0, y1 - wd, x1, y1, color, alpha)
    fill_rect(img, x0, y0 + wd, x0 + wd, y1 - wd, color, alpha)
    fill_rect(img, x1 - wd, y0 + wd, x1, y1 - wd, color, alpha)


@njit(cache=True)
def fill_background(img, color):
    """Set every pixel to `color` ([3] in [0, 1])."""
    for i in range(img.shape[0]):
        for j in range(img.shape[1]):
            for ch in range(3):
                img[i, j, ch] = color[ch]


@njit(cache=True)
def blit_mask(img, mask, x, y, scale, color, alpha):
    """Draw a binary bitmap (uint8 [h, w], nonzero = ink) with its top-left corner at
    integer pixel (x, y), each bitmap pixel a scale x scale block; clipped to the image."""
    h, w = img.shape[0], img.shape[1]
    for r in range(mask.shape[0]):
        for c in range(mask.shape[1]):
            if mask[r, c] == 0:
                continue
            for di in range(scale):
                i = y + r * scale + di
                if i < 0 or i >= h:
                    continue
                for dj in range(scale):
                    j = x + c * scale + dj
                    if j < 0 or j >= w:
                        continue
                    for ch in range(3):
                        img[i, j, ch] += alpha * (color[ch] - img[i, j, ch])


@njit(cache=True)
def map_scalar(values, lo, hi, lut, nan_color, out):
    """Colour-map values [N] into out [N, 3]: lo -> lut[0], hi -> lut[-1], clipped
    beyond; nearest LUT entry; non-finite values get nan_color."""
    n = lut.shape[0]
    span = hi - lo
    inv = (n - 1) / span if span > 0.0 else 0.0
    for k in range(values.shape[0]):
        v = values[k]
        if not math.isfinite(v):
            for ch in range(3):
                out[k, ch] = nan_color[ch]
            continue
        t = (v - lo) * inv
        if span <= 0.0:
            t = 0.5 * (n - 1)
        idx = int(t + 0.5) if t > 0.0 else 0
        if idx > n - 1:
            idx = n - 1
        for ch in range(3):
            out[k, ch] = lut[idx, ch]


@njit(cache=True)
def world_to_pixel(pos, scale, ox, oy, height_world, px, py):
    """World [N, 2] (y up, domain origin at 0) -> pixel centres px, py [N] (y down):
    px = ox + x * scale, py = oy + (height_world - y) * scale."""
    for k in range(pos.shape[0]):
        px[k] = ox + pos[k, 0] * scale
        py[k] = oy + (height_world - pos[k, 1]) * scale


@njit(cache=True)
def to_rgb8(img, out):
    """float [H, W, 3] in [0, 1] -> uint8 out [H, W, 3] (rounded, clipped)."""
    for i in range(img.shape[0]):
        for j in range(img.shape[1]):
            for ch in range(3):
                v = img[i, j, ch] * 255.0 + 0.5
                if v < 0.0:
                    v = 0.0
                elif v > 255.0:
                    v = 255.0
                out[i, j, ch] = np.uint8(int(v))
