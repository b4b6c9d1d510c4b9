"""Semantic checks at the extremes: the representable range of each precision, and
obstacles that leave no room. The models' own magnitude checks use these (their specs'
`check_values`).

A value is accepted only if every quantity derived from it is finite where it is computed
(simulation.precision) and where it is stored (output.precision, for the fields written):
otherwise a run would write inf or NaN into its file, or fail with an overflow, instead of
running or stopping cleanly. The bounds are worst cases (ddr: a density of N, every
particle within the radius), so they only reject absurd values.
"""

from __future__ import annotations

import math
import sys

import numpy as np

FLOAT_MAX = {"float32": 3.4028234663852886e38, "float64": sys.float_info.max}


def fmt(v: float) -> str:
    return f"{v:.3g}"


def obstacle_errors(sc) -> list[tuple[str, str]]:
    """An obstacle that covers the whole box leaves the liquid nowhere to be."""
    w, h = sc.domain.size
    out = []
    for i, o in enumerate(sc.obstacles):
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            covers = x0 <= 0 and y0 <= 0 and x1 >= w and y1 >= h
        else:
            cx, cy = o.center
            covers = all(math.hypot(px - cx, py - cy) <= o.radius
                         for px in (0.0, w) for py in (0.0, h))
        if covers:
            out.append((f"obstacles.{i}", f"expected an obstacle that leaves room in the "
                        f"domain [0, 0, {w:g}, {h:g}], but it covers all of it"))
    return out


def where(compute: str, storage: str, stored: bool) -> str:
    if stored and FLOAT_MAX[storage] < FLOAT_MAX[compute]:
        return f"output.precision = \"{storage}\""
    return f"simulation.precision = \"{compute}\""


# --- what a run computes from the scenario: counts, grids, frames, speeds ---------------

# cells of a neighbour grid: grid.py budgets a few per particle, but a box far wider than
# tall (or the reverse) gets one row of cells as long as the box; this bounds it (8 bytes
# a cell: 640 MB, which the cost guard's memory estimate weighs as well)
MAX_CELLS = 80_000_000
MAX_FRAMES = 1_000_000_000  # frames a run may be asked to write (simulation.steps' bound)
INT64_SAFE = 2.0**62        # step and frame estimates are stored as int64


def grid_problem(key: str, ncx: int, ncy: int, what: str) -> list[tuple[str, str]]:
    """A neighbour grid of more than MAX_CELLS cells (`what` names the keys that size it)."""
    cells = ncx * ncy
    if cells <= MAX_CELLS:
        return []
    return [(key, f"expected a neighbour grid of at most {MAX_CELLS:.3g} cells ({what}), "
             f"got {ncx:.3g} x {ncy:.3g} cells")]


def position_problem(sc, extent: float, margin: float, margin_key: str,
                     margin_name: str) -> list[tuple[str, str]]:
    """Positions reach `extent` (the box and everything in it) plus `margin` (how far a
    particle may leave the box before the run stops, `margin_name`): they must fit the
    compute precision and the stored one (positions are always written)."""
    compute, storage = sc.simulation.precision, sc.output.precision
    lim = min(FLOAT_MAX[compute], FLOAT_MAX[storage])
    if extent + margin <= lim:  # NaN never gets here: the inputs are finite
        return []
    key = margin_key if margin > extent else "domain.size"
    return [(key, f"expected positions that fit {where(compute, storage, True)} (<= "
             f"{fmt(lim)}), got up to {fmt(extent)} (the box and what is in it) + "
             f"{fmt(margin)} ({margin_name})")]


def speed_problems(sc, speeds: list[tuple[str, float]], n: int,
                   energy_factor: float) -> list[tuple[str, str]]:
    """Initial speeds (key, largest |v| it gives) that overflow: the stored velocity field
    (output.precision, when written), the state in the compute precision, and the kinetic
    energy observable (float64: `energy_factor` x the sum over the n particles of
    |v|^2)."""
    compute, storage = sc.simulation.precision, sc.output.precision
    stored = "velocity" in sc.output.fields
    out = []
    for key, v in speeds:
        lim_v = FLOAT_MAX[compute]
        if stored:
            lim_v = min(lim_v, FLOAT_MAX[storage])
        lim_e = math.sqrt(FLOAT_MAX["float64"] / max(1.0, n * max(energy_factor, 1.0)))
        if not v <= lim_v:
            out.append((key, f"expected initial speeds that fit "
                        f"{where(compute, storage, stored)} (|v| <= {fmt(lim_v)}), got "
                        f"|v| up to {fmt(v)}"))
        elif not v <= lim_e:
            out.append((key, f"expected initial speeds whose kinetic energy fits float64 "
                        f"(|v| <= {fmt(lim_e)} for {n} particles), got |v| up to {fmt(v)}"))
    return out


def frame_value_problem(position, velocity, dtype) -> str | None:
    """Why a stored frame cannot start a run ("expected finite positions, particle 3 has
    [nan, 1]"): a position or velocity that is not finite, also once in the compute
    precision `dtype`; None when every value is."""
    for name, values in (("position", position), ("velocity", velocity)):
        a = np.asarray(values)
        with np.errstate(all="ignore"):
            ok = np.isfinite(a).reshape(len(a), -1).all(axis=1)
            ok &= np.isfinite(a.astype(dtype)).reshape(len(a), -1).all(axis=1)
        if not ok.all():
            k = int(np.nonzero(~ok)[0][0])
            shown = ", ".join(f"{float(v):.3g}" for v in np.asarray(a[k], np.float64).ravel())
            prec = np.dtype(dtype).name
            return (f"expected finite {name}s (in simulation.precision = \"{prec}\"), "
                    f"particle {k} has [{shown}]")
    return None
