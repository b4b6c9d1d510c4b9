"""Render options: sizes, colour ranges, which field colours the particles, the output
path and format (shared by file, live and sheet rendering)."""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import numpy as np

from sphcli.errors import InputError
from sphcli.render.text import with_unit
from sphcli.render.writer import FORMATS, has_ffmpeg

DEFAULT_SIZE = (640, 480)
GIF_MAX_FRAMES = 300
MIN_SIZE = 16
MAX_SIZE = 8192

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


# --- units --------------------------------------------------------------------------------
SCREEN_TIME_UNIT = "steps"


def parse_units(text) -> dict[str, str] | None:
    """The /parameters "units" text of a trajectory (io/h5md.py writes "time: s, position:
    m, velocity: m s-1, ...", or "screen units: ..." for a model without physical units) ->
    {quantity: H5MD unit}; {} for screen units (time in steps); None when not recorded."""
    if text is None:
        return None
    s = str(text).strip()
    if not s:
        return None
    if s.lower().startswith("screen units"):
        return {}
    out = {}
    for part in s.split(","):
        key, sep, unit = part.partition(":")
        if sep and key.strip() and unit.strip():
            out[key.strip()] = unit.strip()
    return out or None


def field_unit(name: str | None, units: dict[str, str] | None) -> str | None:
    """Unit of a per-particle field (speed: the velocity's), None when unknown or screen."""
    if not units or not name:
        return None
    return units.get("velocity" if name == "speed" else name)


def time_unit(units: dict[str, str] | None) -> str | None:
    """"s" etc. from the units, "steps" for screen units, None when the file does not say."""
    if units is None:
        return None
    if not units:
        return SCREEN_TIME_UNIT
    return units.get("time")


# --- layout and scene ---------------------------------------------------------------------
def _title(mode: str, name: str | None, units: dict[str, str] | None = None) -> str | None:
    """Colour-bar title: the field and its unit ("pressure [Pa]"), markup as in text.py."""
    return with_unit(name, field_unit(name, units)) if mode == "field" else None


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
