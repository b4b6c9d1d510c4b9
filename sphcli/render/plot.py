"""Observables vs time (kinetic energy, density, ...) as stacked subplots, one panel per
observable and one line per trajectory file (several runs overlaid, with a legend).

matplotlib is an optional dependency (``pip install 'sphcli[plot]'``); it is imported
inside the functions, through its object API with the Agg canvas (no pyplot, no global
backend switch). Axis labels carry the units the files record (/parameters "units"): the
time in s, or in steps for a model in screen units; an observable gets a unit when the
file names one for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sphcli.errors import InputError
from sphcli.io.reader import Trajectory
from sphcli.render.options import parse_units, time_unit
from sphcli.render.text import with_unit

LINE_COLORS = ("#2a6ec7", "#d95f02", "#1b9e77", "#7570b3", "#e7298a", "#66a61e", "#e6ab02",
               "#a6761d", "#666666", "#17becf")


@dataclass
class Run:
    """What one file contributes to the plot."""

    path: Path
    label: str
    model: str
    status: str
    time_unit: str | None
    units: dict[str, str] | None
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def _labels(paths: list[Path]) -> list[str]:
    """Legend labels: file names, with parent folders added until they differ."""
    parts = [p.resolve().parts for p in paths]
    for depth in range(1, max(len(p) for p in parts) + 1):
        labels = ["/".join(p[-depth:]) for p in parts]
        if len(set(labels)) == len(labels):
            return labels
    return [str(p) for p in paths]


def read_runs(paths, names: list[str] | None = None) -> tuple[list[Run], list[str]]:
    """The observables of every file (all, or those in `names`: each file must have every
    one) -> (runs, observable names in plot order: the union, sorted)."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("plot: no trajectory files given")
    runs = []
    for path, label in zip(paths, _labels(paths)):
        with Trajectory(path) as traj:
            available = traj.observables()
            if names:
                unknown = [n for n in names if n not in available]
                if unknown:
                    raise InputError(f"{traj.path}: no observable '{unknown[0]}' "
                                     f"(has: {', '.join(available) or 'none'})")
                chosen = list(names)
            else:
                chosen = available
            units = parse_units(traj.attrs.get("units"))
            run = Run(path=traj.path, label=label, model=traj.model, status=traj.status,
                      time_unit=time_unit(units), units=units)
            for n in chosen:
                t, v = traj.observable(n)
                run.series[n] = (np.asarray(t, dtype=float), np.asarray(v, dtype=float))
            runs.append(run)
    if names:
        order = list(dict.fromkeys(names))
    else:
        order = sorted(set().union(*(r.series for r in runs)))
    if not order:
        what = runs[0].path if len(runs) == 1 else "plot"
        raise InputError(f"{what}: no observables to plot")
    tu = {r.time_unit for r in runs if r.time_unit is not None}
    if len(tu) > 1:
        detail = ", ".join(f"{r.label}: {r.time_unit}" for r in runs if r.time_unit)
        raise InputError(f"plot: the files measure time in different units ({detail}); "
                         "plot them separately")
    return runs, order


def _unit(runs: list[Run], name: str) -> str | None:
    units = {r.units.get(name) for r in runs if r.units and name in r.series}
    units.discard(None)
    return units.pop() if len(units) == 1 else None


def _tex(label: str) -> str:
    """Unit markup ("m s^{-1}") as matplotlib mathtext superscripts."""
    import re

    return re.sub(r"\^\{([^{}]*)\}", lambda m: f"$^{{{m.group(1)}}}$", label)


def observables_figure(runs: list[Run], order: list[str], dpi: int = 100):
    """The figure: one panel per observable (shared time axis), one line per run."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise InputError("plot needs matplotlib (pip install 'sphcli[plot]')") from None
    legend_rows = 0 if len(runs) == 1 else -(-len(runs) // 3)
    height = 1.0 + 1.6 * len(order) + 0.22 * legend_rows
    fig = Figure(figsize=(7.0, height), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(order), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, order):
        for k, run in enumerate(runs):
            if name not in run.series:
                continue
            t, v = run.series[name]
            ax.plot(t, v, lw=1.2, color=LINE_COLORS[k % len(LINE_COLORS)], label=run.label)
        ax.set_ylabel(_tex(with_unit(name, _unit(runs, name))), fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    tu = next((r.time_unit for r in runs if r.time_unit is not None), None)
    axes[-1].set_xlabel(_tex(with_unit("time", tu)))
    if len(runs) == 1:
        r = runs[0]
        axes[0].set_title(f"{r.path.name} ({r.model}, {r.status})", fontsize=10)
    else:
        models = ", ".join(sorted({r.model for r in runs}))
        axes[0].set_title(f"{len(runs)} runs ({models})", fontsize=10)
        handles = [ax_line for ax_line in (_first_line(axes, r.label) for r in runs)
                   if ax_line is not None]
        fig.legend(handles, [h.get_label() for h in handles], loc="upper center",
                   bbox_to_anchor=(0.5, 1.0), ncols=min(3, len(runs)), fontsize=8,
                   frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.22 * legend_rows / height))
    return fig


def _first_line(axes, label: str):
    """The first line drawn for a run (its legend entry)."""
    for ax in axes:
        for line in ax.get_lines():
            if line.get_label() == label:
                return line
    return None


def plot_observables(paths, out_png, force: bool = False, names: list[str] | None = None,
                     dpi: int = 100) -> Path:
    """Plot the observables of one trajectory file or several (overlaid, one line per
    file) vs time into `out_png`; `names` picks observables (default: all)."""
    try:
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401
    except ImportError:
        raise InputError("plot needs matplotlib (pip install 'sphcli[plot]')") from None
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out = Path(out_png)
    if out.suffix.lower() != ".png":
        raise InputError(f"{out}: plot writes PNG; use a .png suffix")
    if out.is_dir():
        raise InputError(f"{out}: is a directory (give a file name)")
    if out.exists() and not force:
        raise InputError(f"{out}: output exists; pass --force to overwrite it")
    runs, order = read_runs(paths, names)
    fig = observables_figure(runs, order, dpi=dpi)
    from sphcli.render.charts import save_png

    return save_png(fig, out)

