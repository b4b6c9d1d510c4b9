"""A tiny hand-made 3x5 bitmap font for frame labels and colour-bar ticks.

Lower-case letters are drawn as capitals; characters without a glyph become '?'.
`text_mask` returns a uint8 bitmap (1 = ink) with one blank column between glyphs,
drawn by `raster.blit_mask` at an integer scale.
"""

from __future__ import annotations

import numpy as np

GLYPH_W = 3
GLYPH_H = 5
ADVANCE = GLYPH_W + 1

_GLYPHS_SRC = {
    "0": ("###", "#.#", "#.#", "#.#", "###"),
    "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"),
    "3": ("###", "..#", ".##", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"),
    "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"),
    "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"),
    "9": ("###", "#.#", "###", "..#", "###"),
    "A": (".#.", "#.#", "###", "#.#", "#.#"),
    "B": ("##.", "#.#", "##.", "#.#", "##."),
    "C": (".##", "#..", "#..", "#..", ".##"),
    "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"),
    "F": ("###", "#..", "##.", "#..", "#.."),
    "G": (".##", "#..", "#.#", "#.#", ".##"),
    "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "I": ("###", ".#.", ".#.", ".#.", "###"),
    "J": ("..#", "..#", "..#", "#.#", ".#."),
    "K": ("#.#", "#.#", "##.", "#.#", "#.#"),
    "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "#.#", "#.#", "#.#"),
    "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": (".#.", "#.#", "#.#", "#.#", ".#."),
    "P": ("##.", "#.#", "##.", "#..", "#.."),
    "Q": (".#.", "#.#", "#.#", "###", ".##"),
    "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": (".##", "#..", ".#.", "..#", "##."),
    "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "U": ("#.#", "#.#", "#.#", "#.#", "###"),
    "V": ("#.#", "#.#", "#.#", "#.#", ".#."),
    "W": ("#.#", "#.#", "#.#", "###", "#.#"),
    "X": ("#.#", "#.#", ".#.", "#.#", "#.#"),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."),
    "Z": ("###", "..#", ".#.", "#..", "###"),
    " ": ("...", "...", "...", "...", "..."),
    ".": ("...", "...", "...", "...", ".#."),
    ",": ("...", "...", "...", ".#.", "#.."),
    ":": ("...", ".#.", "...", ".#.", "..."),
    "-": ("...", "...", "###", "...", "..."),
    "+": ("...", ".#.", "###", ".#.", "..."),
    "=": ("...", "###", "...", "###", "..."),
    "/": ("..#", "..#", ".#.", "#..", "#.."),
    "(": (".#.", "#..", "#..", "#..", ".#."),
    ")": (".#.", "..#", "..#", "..#", ".#."),
    "[": ("##.", "#..", "#..", "#..", "##."),
    "]": (".##", "..#", "..#", "..#", ".##"),
    "_": ("...", "...", "...", "...", "###"),
    "%": ("#.#", "..#", ".#.", "#..", "#.#"),
    "*": ("...", "#.#", ".#.", "#.#", "..."),
    "?": ("###", "..#", ".#.", "...", ".#."),
}

GLYPHS: dict[str, np.ndarray] = {
    ch: np.array([[1 if c == "#" else 0 for c in row] for row in rows], dtype=np.uint8)
    for ch, rows in _GLYPHS_SRC.items()
}


def text_mask(text: str) -> np.ndarray:
    """Bitmap uint8 [5, 4 * len(text) - 1] of `text` (empty text -> [5, 0])."""
    n = len(text)
    out = np.zeros((GLYPH_H, max(0, ADVANCE * n - 1)), dtype=np.uint8)
    for k, ch in enumerate(text):
        g = GLYPHS.get(ch.upper(), GLYPHS["?"])
        out[:, k * ADVANCE:k * ADVANCE + GLYPH_W] = g
    return out


def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of `text` drawn at `scale`."""
    return max(0, ADVANCE * len(text) - 1) * scale, GLYPH_H * scale


def fit_text(text: str, max_width: int, scale: int = 1) -> str:
    """`text` cut (with a trailing '.') so it fits in max_width pixels at `scale`."""
    if text_size(text, scale)[0] <= max_width:
        return text
    n = max(0, (max_width // scale + 1) // ADVANCE)
    return text[: max(0, n - 1)] + "." if n > 0 else ""


def format_value(v: float) -> str:
    """Short tick label: 3 significant digits, compact exponent (1.23e3, -4.5e-4)."""
    s = f"{v:.3g}"
    if "e" in s:
        mant, exp = s.split("e")
        sign = "-" if exp.startswith("-") else ""
        s = f"{mant}e{sign}{exp.lstrip('+-').lstrip('0') or '0'}"
    return s
