"""Colour maps for the renderer.

`CONTROL_POINTS` is a perceptually ordered dark-purple -> blue -> teal -> green -> yellow
map (in the spirit of viridis, but derived here, see `derive_control_points`): a path in
CIELAB whose lightness L* rises linearly from 18 to 92 while the hue angle turns from 325
to 105 degrees, with the chroma held at 90 % of the largest in-gamut sRGB chroma (smoothed
so the colour does not jump where the gamut narrows, capped at 80). The nine points are
taken at equal CIE76 arc length along the path, so neighbouring points are equally far
apart perceptually; the 256-entry LUT interpolates linearly between them in sRGB.

Colours are floats in [0, 1] (RGB); `to_uint8` converts them for tests and writers.
"""

from __future__ import annotations

import numpy as np

# sRGB, rounded output of derive_control_points(9) (tests check they agree).
CONTROL_POINTS = np.array([
    [0.308, 0.040, 0.334],
    [0.244, 0.125, 0.569],
    [0.108, 0.261, 0.567],
    [0.123, 0.402, 0.563],
    [0.172, 0.608, 0.635],
    [0.209, 0.762, 0.604],
    [0.264, 0.852, 0.466],
    [0.600, 0.911, 0.315],
    [0.926, 0.942, 0.268],
], dtype=np.float64)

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


def build_lut(control_points: np.ndarray = CONTROL_POINTS, n: int = LUT_SIZE) -> np.ndarray:
    """Linear interpolation of control points (evenly spaced over [0, 1]) to an [n, 3] LUT."""
    cp = np.asarray(control_points, dtype=np.float64)
    xs = np.linspace(0.0, 1.0, cp.shape[0])
    t = np.linspace(0.0, 1.0, n)
    lut = np.stack([np.interp(t, xs, cp[:, c]) for c in range(3)], axis=-1)
    return lut.astype(np.float32)


_LUT = build_lut()


def lut() -> np.ndarray:
    """The default 256-entry colour map as float32 [256, 3] in [0, 1] (a copy)."""
    return _LUT.copy()


def group_color(index: int) -> tuple[float, float, float]:
    """Categorical colour of the index-th particle group (cycles past the palette)."""
    return tuple(float(x) for x in GROUP_PALETTE[index % len(GROUP_PALETTE)])


def to_uint8(rgb) -> np.ndarray:
    """[..., 3] floats in [0, 1] -> uint8 (round half up)."""
    return np.clip(np.floor(np.asarray(rgb, dtype=np.float64) * 255.0 + 0.5), 0, 255).astype(np.uint8)


# --- derivation (documentation and tests; not used at render time) ----------------------
_WHITE_D65 = np.array([0.95047, 1.0, 1.08883])
_XYZ_TO_LINEAR_RGB = np.array([[3.2404542, -1.5371385, -0.4985314],
                               [-0.9692660, 1.8760108, 0.0415560],
                               [0.0556434, -0.2040259, 1.0572252]])


def lab_to_linear_rgb(lab: np.ndarray) -> np.ndarray:
    """CIELAB (D65) -> linear sRGB (may fall outside [0, 1] when out of gamut)."""
    lab = np.asarray(lab, dtype=np.float64)
    fy = (lab[..., 0] + 16.0) / 116.0
    fx = fy + lab[..., 1] / 500.0
    fz = fy - lab[..., 2] / 200.0
    d = 6.0 / 29.0

    def finv(f):
        return np.where(f > d, f ** 3, 3 * d * d * (f - 4.0 / 29.0))

    xyz = np.stack([finv(fx), finv(fy), finv(fz)], axis=-1) * _WHITE_D65
    return xyz @ _XYZ_TO_LINEAR_RGB.T


def linear_to_srgb(lin: np.ndarray) -> np.ndarray:
    lin = np.clip(lin, 0.0, 1.0)
    return np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)


def srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """sRGB in [0, 1] -> CIELAB (D65)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = lin @ np.linalg.inv(_XYZ_TO_LINEAR_RGB).T / _WHITE_D65
    d = 6.0 / 29.0
    f = np.where(xyz > d ** 3, np.cbrt(xyz), xyz / (3 * d * d) + 4.0 / 29.0)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], axis=-1)


def _max_chroma(lightness: float, hue: float) -> float:
    lo, hi = 0.0, 150.0
    for _ in range(40):
        c = 0.5 * (lo + hi)
        lin = lab_to_linear_rgb(np.array([lightness, c * np.cos(hue), c * np.sin(hue)]))
        if np.all((lin >= 0.0) & (lin <= 1.0)):
            lo = c
        else:
            hi = c
    return lo


def derive_control_points(n: int = 9, l_range=(18.0, 92.0), hue_deg=(325.0, 105.0),
                          chroma_fraction: float = 0.9, chroma_cap: float = 80.0,
                          samples: int = 401) -> np.ndarray:
    """Recompute the control points (see the module docstring); returns sRGB [n, 3]."""
    t = np.linspace(0.0, 1.0, samples)
    light = l_range[0] + (l_range[1] - l_range[0]) * t
    hue = np.deg2rad(hue_deg[0] + (hue_deg[1] - hue_deg[0]) * t)
    cmax = np.array([_max_chroma(a, b) for a, b in zip(light, hue)])
    chroma = np.minimum(chroma_fraction * cmax, chroma_cap)
    kernel = np.exp(-0.5 * (np.arange(-40, 41) / 15.0) ** 2)
    kernel /= kernel.sum()
    chroma = np.convolve(np.pad(chroma, 40, mode="edge"), kernel, mode="valid")
    chroma = np.minimum(chroma, chroma_fraction * cmax)
    lab = np.stack([light, chroma * np.cos(hue), chroma * np.sin(hue)], axis=-1)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(lab, axis=0), axis=1))]
    ts = np.interp(np.linspace(0.0, arc[-1], n), arc, t)
    # evaluate L*, hue and chroma at the sample points (interpolating a*, b* would cut
    # the arc)
    li = np.interp(ts, t, light)
    hi = np.deg2rad(hue_deg[0] + (hue_deg[1] - hue_deg[0]) * ts)
    ci = np.interp(ts, t, chroma)
    pts = np.stack([li, ci * np.cos(hi), ci * np.sin(hi)], axis=-1)
    return linear_to_srgb(lab_to_linear_rgb(pts))
