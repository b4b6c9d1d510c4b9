"""Observables vs time (kinetic energy, density, ...) as stacked subplots.

matplotlib is an optional dependency (``pip install 'sphcli[plot]'``); it is imported
inside the function, through its object API with the Agg canvas (no pyplot, no global
backend switch).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphcli.errors import InputError
from sphcli.io.reader import Trajectory


def plot_observables(path, out_png, force: bool = False, names: list[str] | None = None,
                     dpi: int = 100) -> Path:
    """Plot every observable of `path` (or those in `names`) vs time into `out_png`."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise InputError("plot needs matplotlib (pip install 'sphcli[plot]')") from None
    out = Path(out_png)
    if out.suffix.lower() != ".png":
        raise InputError(f"{out}: plot writes PNG; use a .png suffix")
    if out.is_dir():
        raise InputError(f"{out}: is a directory (give a file name)")
    if out.exists() and not force:
        raise InputError(f"{out}: output exists; pass --force to overwrite it")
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
        if not chosen:
            raise InputError(f"{traj.path}: no observables to plot")
        series = [(n, *traj.observable(n)) for n in chosen]
        title = f"{traj.path.name} ({traj.model}, {traj.status})"
    fig = Figure(figsize=(7.0, 1.0 + 1.6 * len(series)), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, t, v) in zip(axes, series):
        t = np.asarray(t, dtype=float)
        v = np.asarray(v, dtype=float)
        ax.plot(t, v, lw=1.2, color="#2a6ec7")
        ax.set_ylabel(name.replace("_", " "), fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    axes[-1].set_xlabel("time")
    axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    from sphcli.render.charts import save_png

    return save_png(fig, out)
