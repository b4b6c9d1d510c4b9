"""Charts of studies: the speed/accuracy trade-off (error vs cost, log-log, Pareto front) and
stability maps (classes over a parameter plane).

matplotlib is optional (``pip install 'sphcli[plot]'``, in the dev extras); it is imported
inside each function through its object API with the Agg canvas, as in plot.py. Without
it these functions raise InputError (the callers then skip the PNG and say so).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from sphcli.errors import InputError


def _figure(size):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise InputError("needs matplotlib (pip install 'sphcli[plot]')") from None
    fig = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig, out: Path) -> Path:
    """Write a figure as PNG via a temporary name and an atomic rename; one-line error."""
    out = Path(out)
    tmp = out.with_name(f".{out.stem}.partial-{os.getpid()}.png")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(tmp, format="png")
        os.replace(tmp, out)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise InputError(f"{out}: cannot write output ({exc.strerror or exc})") from None
    return out


def tradeoff_chart(rows: list[dict], front: list[int], out_png, *, title: str = "",
                   ylabel: str = "error") -> Path:
    """Error vs wall time, log-log: every configuration labelled, the Pareto front joined
    and ringed; the self-convergence reference (error 0) as a star on the bottom edge;
    diverged or failed configurations listed under the plot."""
    fig = _figure((7.5, 5.2))
    ax = fig.subplots()
    ok = [i for i, r in enumerate(rows) if r["status"] == "completed" and not r["reference"]
          and math.isfinite(r["error"]) and r["error"] > 0 and r["wall_time_s"] > 0]
    ref = [i for i, r in enumerate(rows) if r["reference"] and r["status"] == "completed"]
    if ok:
        x = np.array([rows[i]["wall_time_s"] for i in ok])
        y = np.array([rows[i]["error"] for i in ok])
        ax.scatter(x, y, s=36, color="#2a6ec7", zorder=3, label="configuration")
        for i, xv, yv in zip(ok, x, y):
            ax.annotate(rows[i]["label"], (xv, yv), textcoords="offset points", xytext=(5, 4),
                        fontsize=7)
        fx = [rows[i]["wall_time_s"] for i in front if not rows[i]["reference"]]
        fy = [rows[i]["error"] for i in front if not rows[i]["reference"]]
        if fx:
            ax.plot(fx, fy, "-", color="#d95f02", lw=1.4, zorder=2, label="Pareto front")
            ax.scatter(fx, fy, s=120, facecolors="none", edgecolors="#d95f02", lw=1.6,
                       zorder=4)
        ax.set_xscale("log")
        ax.set_yscale("log")
        on_floor = ax.get_xaxis_transform()  # x in data, y in axes fraction
        for i in ref:
            rx = rows[i]["wall_time_s"]
            ax.scatter([rx], [0.0], marker="*", s=160, color="#1b9e77", zorder=5,
                       transform=on_floor, clip_on=False,
                       label="reference (error 0 by definition, on the axis)")
            ax.annotate(rows[i]["label"], (rx, 0.0), xycoords=on_floor,
                        textcoords="offset points", xytext=(6, 6), fontsize=7)
            if i in front:
                ax.scatter([rx], [0.0], s=260, facecolors="none", edgecolors="#d95f02",
                           lw=1.6, zorder=5, transform=on_floor, clip_on=False)
        if ref:
            ax.set_ylim(y.min() / 2.5, y.max() * 2.0)
            ax.set_xlim(min(x.min(), *(rows[i]["wall_time_s"] for i in ref)) / 1.3,
                        max(x.max(), *(rows[i]["wall_time_s"] for i in ref)) * 1.6)
    else:
        ax.text(0.5, 0.5, "no configuration with a finite, non-zero error",
                ha="center", va="center", transform=ax.transAxes)
    bad = [r for r in rows if r["status"] != "completed"]
    notes = []
    if bad:
        import textwrap

        text = "not shown: " + "; ".join(f"{r['label']} ({r['status']})" for r in bad)
        notes = textwrap.wrap(text, 150)
        if len(notes) > 3:
            notes = notes[:3]
            notes[-1] += " ..."
        fig.text(0.01, 0.01, "\n".join(notes), fontsize=7, color="#a00")
    ax.set_xlabel("cost: wall time per run [s]")
    ax.set_ylabel(ylabel, fontsize=9)  # says which reference (the study labels it)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.25)
    if ok:
        ax.legend(fontsize=8, loc="best")
    fig.tight_layout(rect=(0, 0.03 * len(notes) + (0.01 if notes else 0), 1, 1))
    return save_png(fig, out_png)


def _edges(values: list[float], log: bool) -> np.ndarray:
    """Cell edges around sorted centre values (geometric midpoints on a log axis)."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 1:
        return np.array([v[0] / 1.5, v[0] * 1.5]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    if log:
        lv = np.log(v)
        mid = 0.5 * (lv[1:] + lv[:-1])
        return np.exp(np.concatenate([[2 * lv[0] - mid[0]], mid, [2 * lv[-1] - mid[-1]]]))
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def stability_chart(xs: list[float], ys: list[float], classes: list[list[str]],
                    palette: dict[str, str], out_png, *, x_label: str, y_label: str,
                    x_log: bool, y_log: bool, title: str = "",
                    names: dict[str, str] | None = None) -> Path:
    """A coloured map: classes[j][i] is the class of the cell (xs[i], ys[j])."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig = _figure((7.2, 5.6))
    ax = fig.subplots()
    order = list(palette)
    idx = np.array([[order.index(c) for c in row] for row in classes], dtype=float)
    cmap = ListedColormap([palette[c] for c in order])
    ax.pcolormesh(_edges(xs, x_log), _edges(ys, y_log), idx, cmap=cmap, vmin=-0.5,
                  vmax=len(order) - 0.5, edgecolors="white", linewidth=0.5)
    if x_log:
        ax.set_xscale("log")
    if y_log:
        ax.set_yscale("log")
    # ticks at the cell centres, labelled with the cell values (no crowded minor labels)
    from matplotlib.ticker import NullLocator

    for axis, values in ((ax.xaxis, xs), (ax.yaxis, ys)):
        axis.set_minor_locator(NullLocator())
        axis.set_ticks(list(values), [f"{v:.3g}" for v in values])
    ax.tick_params(axis="x", labelrotation=45 if len(xs) > 6 else 0, labelsize=8)
    ax.tick_params(axis="y", labelsize=8)
    ax.set_xlabel(x_label + (" (log)" if x_log else ""))
    ax.set_ylabel(y_label + (" (log)" if y_log else ""))
    ax.set_title(title, fontsize=10)
    counts = {c: sum(row.count(c) for row in classes) for c in order}
    names = names or {}
    handles = [Patch(color=palette[c], label=f"{names.get(c, c)} ({counts[c]})")
               for c in order if counts[c]]
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0)
    fig.tight_layout()
    return save_png(fig, out_png)
