"""Text in frames: Pillow's scalable default font, anti-aliased, composited into float images.

The font is the one `PIL.ImageFont.load_default(size=...)` gives (Aileron Regular, bundled
inside Pillow >= 10.1 and drawn by FreeType: no font file ships with sphcli). It has the
printable ASCII characters only, so units are written in the H5MD/UDUNITS style with a
small markup for exponents: ``"kg m^{-3}"`` draws the "-3" as a raised, smaller
superscript (`unit_markup` turns "kg m-3" into that).

`text_mask(text, px)` is a float32 coverage mask [h, w] in [0, 1] whose height depends
only on the font size (`line_height`), so labels of one size line up; `draw` composites
it into an image (float32 [H, W, 3], clipped at the edges). Number formatting for ticks
and summaries (`format_value`, `nice_ticks`, `tick_labels`) lives here too.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import numpy as np

MIN_PX = 10             # smallest font size drawn (smaller is not legible)
SUP_SCALE = 0.72        # superscript size / text size
SUP_RAISE = 0.40        # superscript baseline above the text baseline, in text sizes

_SUP = re.compile(r"\^\{([^{}]*)\}")


@lru_cache(maxsize=32)
def font(px: int):
    """Pillow's default scalable font at `px` pixels (cached)."""
    from PIL import ImageFont

    return ImageFont.load_default(size=max(1, int(px)))


def runs(text: str) -> list[tuple[str, bool]]:
    """Split markup into (text, is_superscript) runs: "m s^{-1}" -> [("m s", F), ("-1", T)]."""
    out, pos = [], 0
    for m in _SUP.finditer(text):
        if m.start() > pos:
            out.append((text[pos:m.start()], False))
        if m.group(1):
            out.append((m.group(1), True))
        pos = m.end()
    if pos < len(text):
        out.append((text[pos:], False))
    return out


def plain(text: str) -> str:
    """Markup removed: "kg m^{-3}" -> "kg m-3"."""
    return _SUP.sub(lambda m: m.group(1), text)


def _sup_px(px: int) -> int:
    return max(6, int(round(SUP_SCALE * px)))


@lru_cache(maxsize=32)
def _metrics(px: int) -> tuple[int, int]:
    """(baseline y from the top of the line box, line height) for text of size px."""
    ascent, descent = font(px).getmetrics()
    sup_ascent = font(_sup_px(px)).getmetrics()[0]
    top = max(ascent, int(math.ceil(SUP_RAISE * px)) + sup_ascent)
    return top, top + descent


def line_height(px: int) -> int:
    """Height of the box every line of size `px` is drawn in."""
    return _metrics(px)[1]


@lru_cache(maxsize=32)
def mid_height(px: int) -> float:
    """Rows from the top of a line box to the middle of its digits (to centre a label on
    a tick)."""
    cap = -font(px).getbbox("0", anchor="ls")[1]
    return _metrics(px)[0] - 0.5 * cap


def _run_width(s: str, size: int) -> float:
    return float(font(size).getlength(s)) if s else 0.0


def text_size(text: str, px: int) -> tuple[int, int]:
    """(width, height) in pixels of `text` (markup allowed) at font size `px`."""
    w = sum(_run_width(s, _sup_px(px) if sup else px) for s, sup in runs(text))
    return int(math.ceil(w)), line_height(px)


@lru_cache(maxsize=512)
def _mask(text: str, px: int) -> np.ndarray:
    from PIL import Image, ImageDraw

    w, h = text_size(text, px)
    base, _ = _metrics(px)
    im = Image.new("L", (max(1, w + 1), h), 0)
    draw = ImageDraw.Draw(im)
    x = 0.0
    for s, sup in runs(text):
        size = _sup_px(px) if sup else px
        y = base - (int(round(SUP_RAISE * px)) if sup else 0)
        draw.text((x, y), s, font=font(size), fill=255, anchor="ls")
        x += _run_width(s, size)
    out = np.asarray(im, dtype=np.float32)[:, :max(0, w)] / 255.0
    out.setflags(write=False)
    return out


def text_mask(text: str, px: int, rotate: bool = False) -> np.ndarray:
    """Coverage float32 [line_height(px), width] of `text` (empty text: width 0);
    rotate=True turns it a quarter turn counter-clockwise (reads bottom to top)."""
    if not text:
        m = np.zeros((line_height(px), 0), dtype=np.float32)
    else:
        m = _mask(text, int(px))
    return np.rot90(m) if rotate else m


def draw(img: np.ndarray, mask: np.ndarray, x: int, y: int, color, alpha: float = 1.0) -> None:
    """Composite `color` through a coverage mask with its top-left corner at pixel (x, y)
    ("over": img += a (color - img)); clipped to the image."""
    h, w = img.shape[0], img.shape[1]
    mh, mw = mask.shape
    x, y = int(x), int(y)
    i0, j0 = max(0, y), max(0, x)
    i1, j1 = min(h, y + mh), min(w, x + mw)
    if i0 >= i1 or j0 >= j1:
        return
    a = mask[i0 - y:i1 - y, j0 - x:j1 - x, None] * np.float32(alpha)
    region = img[i0:i1, j0:j1]
    region += a * (np.asarray(color, dtype=np.float32) - region)


def fit_text(text: str, max_width: int, px: int) -> str:
    """`text` (markup dropped when cut) shortened with a trailing '.' to fit max_width."""
    if text_size(text, px)[0] <= max_width:
        return text
    s = plain(text)
    for n in range(len(s) - 1, 0, -1):
        cut = s[:n].rstrip() + "."
        if text_size(cut, px)[0] <= max_width:
            return cut
    return ""


# --- units -------------------------------------------------------------------------------
_POWER = re.compile(r"(?<=[A-Za-z])(-?\d+)\b")


def unit_markup(unit: str) -> str:
    """H5MD/UDUNITS unit text -> markup with superscript exponents: "kg m-3" ->
    "kg m^{-3}", "m s-1" -> "m s^{-1}", "m2" -> "m^{2}"."""
    return _POWER.sub(lambda m: "^{" + m.group(1) + "}", unit.strip())


def with_unit(name: str, unit: str | None) -> str:
    """Axis or colour-bar title: "pressure [Pa]"; no unit: the name alone."""
    name = name.replace("_", " ")
    return f"{name} [{unit_markup(unit)}]" if unit else name


# --- numbers -----------------------------------------------------------------------------
def _compact_exp(s: str) -> str:
    if "e" in s:
        mant, exp = s.split("e")
        sign = "-" if exp.startswith("-") else ""
        s = f"{mant}e{sign}{exp.lstrip('+-').lstrip('0') or '0'}"
    return s


def format_value(v: float) -> str:
    """Short number: 3 significant digits, compact exponent (1.23e3, -4.5e-4)."""
    return _compact_exp(f"{v:.3g}")


def nice_ticks(lo: float, hi: float, max_ticks: int = 6) -> list[float]:
    """Round tick values inside [lo, hi]: multiples of the smallest 1-2-5 step (1, 2, 5
    times a power of ten) that gives at most `max_ticks` of them (at least 2 unless the
    range is degenerate, where [lo, hi] is returned)."""
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo] if lo == hi and math.isfinite(lo) else []
    max_ticks = max(2, int(max_ticks))
    span = hi - lo
    raw = span / (max_ticks - 1)
    e = math.floor(math.log10(raw))
    eps = 1e-9 * span
    for k in range(e, e + 3):
        for m in (1, 2, 5):
            step = m * 10.0 ** k
            first = math.ceil((lo - eps) / step)
            last = math.floor((hi + eps) / step)
            count = last - first + 1
            if count <= max_ticks:
                if count < 2:
                    return [lo, hi]
                ticks = [i * step for i in range(first, last + 1)]
                return [0.0 if abs(t) < 1e-12 * step else t for t in ticks]
    return [lo, hi]  # pragma: no cover - the loop always finds a step


def tick_labels(ticks: list[float]) -> list[str]:
    """Labels with the same number of decimals for every tick (as many as the step needs):
    0, 0.5, 1 -> "0.0", "0.5", "1.0"; fixed notation for magnitudes in [1e-3, 1e5),
    else a shared-precision exponent form (2e5, 2.5e5)."""
    if not ticks:
        return []
    if len(ticks) == 1:
        return [format_value(ticks[0])]
    step = min(abs(b - a) for a, b in zip(ticks, ticks[1:])) or abs(ticks[0]) or 1.0
    k = math.floor(math.log10(step) + 1e-9)
    big = max(abs(t) for t in ticks)
    if big == 0 or 1e-3 <= big < 1e5:
        dec = max(0, -k)
        return [f"{t:.{dec}f}" for t in ticks]
    top = math.floor(math.log10(big))
    digits = max(0, top - k)
    return [_compact_exp(f"{t:.{digits}e}") if t != 0 else "0" for t in ticks]
