"""Published experiments of the 2:1 dam break that validation runs are compared with.

Both in the non-dimensional form of Martin & Moyce: Z = x / a against T = t sqrt(2 g / a),
a the column's width, x the front's distance from the back wall, for a column of height
n^2 a with n^2 = 2 (T = n t sqrt(g / a)). The points are the digitisations distributed with
PySPH (pysph/examples/db_exp_data.py, BSD licence; values are facts, the code here is ours):

- Martin & Moyce 1952, "An experimental study of the collapse of liquid columns on a rigid
  horizontal plane", Phil. Trans. R. Soc. A 244, 312-324 (doi:10.1098/rsta.1952.0007),
  figure 3, n^2 = 2, the two column sizes a = 2.25 in and a = 1.125 in (PySPH's mm_data_2
  and mm_data_1);
- Koshizuka & Oka 1996, "Moving-particle semi-implicit method for fragmentation of
  incompressible fluid", Nucl. Sci. Eng. 123, 421-434, their experiment of the 2:1 column
  (PySPH's ko_data, "z/L vs t sqrt(2 g / L)", L the column width).

Only Z <= 4 is kept (the validation tank is 4a wide, so the run's front stops at the far
wall). No digitisation of the residual column height of these experiments was found in
the sources searched (2026-12-17), so the column height is measured (observable
column_height) but not compared with an experiment.

The gate-release delay. A real gate takes time to clear the column, so an experiment's
front lags an instantaneous release by a roughly constant time. The comparison is reported
(a) with no shift and (b), separately, with one constant shift T0: the run is read at
T - T0. T0 = RELEASE_SHIFT was fitted once (2026-12-17) and is never refitted per run: the
T0 minimising the mean over the three series of the mean |Z_run(T - T0) - Z_exp| / Z_exp
over T in [1, 3], for the sphcli WCSPH run of scenarios/validation/dam_break.toml at
dx = 0.01 on main f96ab64 (leading-edge front), searched on a 0.001 grid over [0, 0.5].
"""

from __future__ import annotations

import numpy as np

# (T, Z) points, Z <= 4
MARTIN_MOYCE_1952 = {
    "Martin & Moyce 1952, a = 2.25 in": np.array([
        [0.832, 1.217], [1.219, 1.474], [1.997, 2.292], [2.547, 2.995]]),
    "Martin & Moyce 1952, a = 1.125 in": np.array([
        [0.849, 1.245], [1.212, 1.443], [1.602, 1.884], [2.283, 2.689], [2.950, 3.728]]),
}
KOSHIZUKA_OKA_1996 = {
    "Koshizuka & Oka 1996": np.array([
        [0.0, 1.000], [0.381, 1.111], [0.769, 1.252], [1.153, 1.505], [1.537, 1.892],
        [1.935, 2.241], [2.323, 2.615], [2.719, 3.003], [3.096, 3.624]]),
}
FRONT_SERIES = {**MARTIN_MOYCE_1952, **KOSHIZUKA_OKA_1996}

WINDOW = (1.0, 3.0)        # the T range compared (after the start, before the far wall)
RELEASE_SHIFT = 0.183      # T0 (0.054 s at a = 1 m), fitted once: see the module docstring
BOTH_COLUMNS = "Martin & Moyce 1952, both columns"  # the two sizes' points pooled


def nondimensional(t, front, a: float, g: float) -> tuple[np.ndarray, np.ndarray]:
    """(T, Z) of a run: T = t sqrt(2 g / a), Z = front / a."""
    return (np.asarray(t, np.float64) * np.sqrt(2.0 * g / a),
            np.asarray(front, np.float64) / a)


def front_deviation(t, front, a: float, g: float, shift: float = 0.0,
                    window: tuple[float, float] = WINDOW) -> dict[str, dict]:
    """Per series, the run's front against the experiment over the experiment's points with
    T in `window`: the run's Z read at T - shift (linear interpolation between frames) and
    the relative deviation d = (Z_run - Z_exp) / Z_exp. Returns, per series, T, Z_exp,
    Z_run, d, mean |d| and max |d| (nan when no point lies in the window and the run),
    and BOTH_COLUMNS: the two Martin & Moyce series' points pooled."""
    big_t, z = nondimensional(t, front, a, g)
    out = {}
    for name, pts in FRONT_SERIES.items():
        tq = pts[:, 0] - shift
        inside = ((pts[:, 0] >= window[0] - 1e-12) & (pts[:, 0] <= window[1] + 1e-12)
                  & (tq >= big_t[0]) & (tq <= big_t[-1]))
        z_run = np.interp(tq[inside], big_t, z)
        z_exp = pts[inside, 1]
        d = (z_run - z_exp) / z_exp
        out[name] = {"T": pts[inside, 0], "Z_exp": z_exp, "Z_run": z_run, "d": d,
                     "mean": float(np.mean(np.abs(d))) if d.size else float("nan"),
                     "max": float(np.max(np.abs(d))) if d.size else float("nan")}
    mm = [out[name] for name in MARTIN_MOYCE_1952]
    d = np.concatenate([r["d"] for r in mm])
    out[BOTH_COLUMNS] = {k: np.concatenate([r[k] for r in mm]) for k in ("T", "Z_exp", "Z_run")}
    out[BOTH_COLUMNS].update(d=d, mean=float(np.mean(np.abs(d))) if d.size else float("nan"),
                             max=float(np.max(np.abs(d))) if d.size else float("nan"))
    return out


def honest_comparison(t, front, a: float, g: float,
                      shift: float | None = None) -> dict[str, dict[str, dict]]:
    """The front against every experiment, {"no shift": ..., "shift T0 = ...": ...}: the
    same measure (mean and max of |Z_run - Z_exp| / Z_exp over T in [1, 3]) with no time
    shift and with the one documented shift (RELEASE_SHIFT unless given)."""
    s = RELEASE_SHIFT if shift is None else float(shift)
    return {"no shift": front_deviation(t, front, a, g, 0.0),
            f"shift T0 = {s:.3f}": front_deviation(t, front, a, g, s)}


def fit_release_shift(t, front, a: float, g: float,
                      grid=np.arange(0.0, 0.5005, 0.001)) -> float:
    """The T0 of the module docstring for one run: argmin over `grid` of the mean over the
    series of their mean |d|. Used once, to set RELEASE_SHIFT; kept to show how."""
    cost = []
    for s in grid:
        dev = front_deviation(t, front, a, g, float(s))
        cost.append(np.nanmean([dev[name]["mean"] for name in FRONT_SERIES]))
    return float(grid[int(np.nanargmin(cost))])


def comparison_lines(comp: dict[str, dict[str, dict]]) -> list[str]:
    """One line per (shift, series): mean and max relative deviation, in %."""
    lines = []
    for label, series in comp.items():
        for name, r in series.items():
            lines.append(f"front vs {name} ({label}, T in [1, 3], {len(r['d'])} points): "
                         f"mean |dZ|/Z {100 * r['mean']:.1f} %, max {100 * r['max']:.1f} %, "
                         f"signed dZ/Z {np.array2string(100 * r['d'], precision=1)} %")
    return lines
