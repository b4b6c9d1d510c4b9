"""Colour maps for the renderer.

Scalar fields are coloured with viridis (van der Walt and Smith, matplotlib's default map:
perceptually uniform, ordered in lightness, readable with colour-vision deficiencies and
in grey), taken from the `cmap` package (no dependencies; the same 256-entry table as
matplotlib) as a 256-entry LUT. Particle groups get a hand-picked categorical palette.

Colours are floats in [0, 1] (RGB); `to_uint8` converts them for tests and writers.
"""

from __future__ import annotations

import numpy as np

COLORMAP = "viridis"
LUT_SIZE = 256

# Default particle colour ("uniform" mode) and the categorical palette for groups
# (fluid first, then boundary/wall groups in name order). Hand-picked, distinct hues of
# similar weight; the second entry (used by the first boundary group) is a warm grey-brown
# so walls read as "solid" next to blue water.
WATER_BLUE = (0.16, 0.43, 0.78)
OTHER_GROUP_GREY = (0.55, 0.55, 0.55)
GROUP_PALETTE = np.array([
    WATER_BLUE,
    (0.62, 0.45, 0.32),
    (0.90, 0.50, 0.12),
    (0.25, 0.62, 0.28),
    (0.78, 0.22, 0.22),
    (0.55, 0.38, 0.72),
    (0.86, 0.45, 0.67),
    (0.65, 0.65, 0.20),
], dtype=np.float64)

NAN_COLOR = (0.5, 0.5, 0.5)

_LUTS: dict[tuple[str, int], np.ndarray] = {}


def build_lut(name: str = COLORMAP, n: int = LUT_SIZE) -> np.ndarray:
    """The named colour map (a `cmap` catalogue name) as float32 [n, 3] in [0, 1]."""
    from cmap import Colormap

    rgba = np.asarray(Colormap(name).lut(int(n)), dtype=np.float64)
    return np.ascontiguousarray(np.clip(rgba[:, :3], 0.0, 1.0), dtype=np.float32)


def lut(name: str = COLORMAP, n: int = LUT_SIZE) -> np.ndarray:
    """The colour map as float32 [n, 3] in [0, 1] (a copy; built once per process)."""
    key = (name, int(n))
    if key not in _LUTS:
        _LUTS[key] = build_lut(name, n)
    return _LUTS[key].copy()


def group_color(index: int) -> tuple[float, float, float]:
    """Categorical colour of the index-th particle group (cycles past the palette)."""
    return tuple(float(x) for x in GROUP_PALETTE[index % len(GROUP_PALETTE)])


def to_uint8(rgb) -> np.ndarray:
    """[..., 3] floats in [0, 1] -> uint8 (round half up)."""
    return np.clip(np.floor(np.asarray(rgb, dtype=np.float64) * 255.0 + 0.5), 0, 255).astype(np.uint8)
