"""Where a model breaks: a 2D parameter plane swept through the sweep machinery, each cell
classified from measured criteria (`sphcli stability`).

Classes, first match wins (thresholds below, in one place):

- diverged: the run stopped on a divergence criterion other than "outside the box"
  (a non-finite position, a displacement above r/2 (ddr) or h (wcsph) in one (sub-)step);
- leaked: particles went through the walls or obstacles: the ddr run stopped because a
  particle was more than r outside the box, or the model's leak fraction exceeded its limit
  (the spec's StabilityFacts: ddr, more than 1 % of the particles deeper than r/2 past a
  wall or inside an obstacle at some frame; wcsph, a non-zero `leaks` observable: fluid
  centres deeper than dx/2 into a wall or an obstacle);
- heating: the model's conserved observable (spec.conserved: ddr, the energy) grew by more
  than its limit (ddr.heating_limit, default 0.10) relative to its reference frame at some
  frame (`energy_growth`), or the run was stopped for it (ddr.on_heating = "stop"): the
  time step is too coarse for the scene, even if the liquid still looks like one;
- oscillating / gas-like: over the second half of the frames, the kinetic energy's std/mean
  (ke_cv) exceeds KE_CV_MAX, or the 98th-percentile height's std exceeds HEIGHT_STD_MAX x r
  (ddr) / the kernel support (wcsph), or the liquid does not hold together: its footprint
  (`spread` = occupied area / (N s^2), s the initial lattice spacing, cells of r/2 as in the
  sweep summary) exceeds SPREAD_MAX, or (ddr) its mean density is below
  GAS_DENSITY_RATIO x rho0;
- stable liquid: none of these.

Every measured criterion is written to stability.csv, one row per cell, so another cut can
be made from the same runs.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sphcli.errors import InputError, OutputError
from sphcli.models import scenario_type, spec_of

# --- classification thresholds (dimensionless) ----------------------------------------------
KE_CV_MAX = 0.5           # std / mean of the kinetic energy, second half of the frames
HEIGHT_STD_MAX = 1.0      # std of the 98 % height, second half, x r (ddr) or support (wcsph):
                          # the thesis reference measures 0.1-0.6 r over steps 200-400 (the
                          # column settling, chaotic), rho0 <= 3 bounces at 1.7-2.8 r
SPREAD_MAX = 2.0          # occupied area / (N s^2)
GAS_DENSITY_RATIO = 0.5   # ddr: mean density / rho0 below this = does not condense

CLASSES = {  # name -> (legend label, colour)
    "stable": ("stable liquid", "#1b9e77"),
    "oscillating": ("oscillating / gas-like", "#e6ab02"),
    "heating": ("heating (energy growth)", "#e7298a"),
    "leaked": ("leaked", "#7570b3"),
    "diverged": ("diverged", "#d95f02"),
    "failed": ("failed", "#666666"),
}

_AXIS = re.compile(r"^(?P<lo>[^:]+):(?P<hi>[^:]+):(?P<scale>[a-z]+):(?P<n>[^:]+)$")
MAX_CELLS_PER_AXIS = 100


@dataclass(frozen=True)
class Axis:
    key: str
    values: tuple
    log: bool
    text: str  # as given, for messages


def parse_axis(text: str, option: str) -> tuple[str, float, float, bool, int]:
    """`KEY=LO:HI:log|lin:N` -> (key, lo, hi, log, n)."""
    from sphcli.scenario.overrides import split_key_value

    key, spec = split_key_value(text, option)
    where = f"{option} {text}"
    m = _AXIS.match(spec.strip())
    if not m:
        raise InputError(f"{where}: expected KEY=LO:HI:log|lin:N, e.g. "
                         f"ddr.stiffness=0.001:1:log:8")
    try:
        lo, hi = float(m["lo"]), float(m["hi"])
    except ValueError:
        raise InputError(f"{where}: expected numbers LO and HI") from None
    if m["scale"] not in ("log", "lin"):
        raise InputError(f"{where}: expected the scale log or lin, got \"{m['scale']}\"")
    try:
        n = int(m["n"])
    except ValueError:
        raise InputError(f"{where}: expected an integer number of cells N, got "
                         f"\"{m['n']}\"") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{where}: expected finite LO and HI")
    if not 1 <= n <= MAX_CELLS_PER_AXIS:
        raise InputError(f"{where}: expected 1 to {MAX_CELLS_PER_AXIS} cells, got {n}")
    if n > 1 and not hi > lo:
        raise InputError(f"{where}: expected LO < HI")
    log = m["scale"] == "log"
    if log and lo <= 0:
        raise InputError(f"{where}: expected LO > 0 on a log axis")
    return key, lo, hi, log, n


def axis_values(lo: float, hi: float, log: bool, n: int, integer: bool, where: str) -> tuple:
    if n == 1:
        vals = np.array([lo])
    else:
        vals = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
    if integer:
        ints = [int(round(v)) for v in vals]
        if len(set(ints)) != len(ints):
            raise InputError(f"{where}: an integer key; the {n} cells round to repeated "
                             f"values ({', '.join(map(str, ints))}); use fewer cells or "
                             f"a wider range")
        return tuple(ints)
    return tuple(float(f"{v:.6g}") for v in vals)


def _resolved_value(source, sets, key: str) -> Any:
    """The base scenario's resolved value at a dotted key (None where it has none)."""
    from sphcli.models import load_scenario

    doc = load_scenario(source, sets).scenario.model_dump(mode="python")
    node: Any = doc
    for part in key.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def make_axis(text: str, option: str, source, sets) -> Axis:
    key, lo, hi, log, n = parse_axis(text, option)
    base = _resolved_value(source, sets, key)
    integer = isinstance(base, int) and not isinstance(base, bool)
    return Axis(key, axis_values(lo, hi, log, n, integer, f"{option} {text}"), log, text)


# --- the plan ---------------------------------------------------------------------------

@dataclass
class Plan:
    source: str
    x: Axis
    y: Axis
    members: list
    cell_of: dict  # run_id -> (i, j)
    length: str = ""  # how long each cell runs, for the chart's title


def plan(source, x: str, y: str, sets=(), steps: int | None = None) -> Plan:
    import copy

    from sphcli.scenario.overrides import apply_override
    from sphcli.scenario.reading import read_toml
    from sphcli.sweep import Series, expand, load_spec

    if "base" in read_toml(source):
        raise InputError(f"{source}: stability takes a scenario, not a sweep file")
    sets = list(sets)
    if steps is not None:
        sets.append(("simulation.steps", steps))
    ax = make_axis(x, "--x", source, sets)
    ay = make_axis(y, "--y", source, sets)
    if ax.key == ay.key:
        raise InputError(f"--x {x} / --y {y}: expected two different keys")
    spec = load_spec(source, sets, [])
    base = copy.deepcopy(spec.base_doc)
    for st in spec.sets:
        apply_override(base, st.key, copy.deepcopy(st.value))
    blocks = _rest_blocks(base)
    spec.series = []
    for yv in ay.values:  # one series per cell: each its own rest lattice
        for xv in ax.values:
            point = {ax.key: xv, ay.key: yv}
            spec.series.append(Series(name="", axes=[(ax.key, [xv]), (ay.key, [yv])],
                                      sets=cell_lattice(spec.base_doc, blocks, point,
                                                        spec.sets)))
    members = expand(spec)
    cells = {}
    for m in members:
        cells[m.run_id] = (ax.values.index(m.params[ax.key]), ay.values.index(m.params[ay.key]))
    from sphcli.sweep.expand import member_scenario

    first = member_scenario(members[0]).scenario
    length = spec_of(first).length_text(first)
    return Plan(str(source), ax, ay, members, cells, length)


LATTICE_ORIGIN = "stability (the cell's rest lattice)"


def _rest_blocks(doc: dict) -> list[tuple[int, int, int, float, float]]:
    """(block, columns, rows, bottom-centre x, bottom y) of the blocks of a raw scenario
    document that start at the model's rest spacing (for a model that has one)."""
    from pydantic import ValidationError

    from sphcli.scenario.geometry import lattice_shape

    try:
        sc = scenario_type().model_validate(doc)
    except ValidationError:
        return []  # the sweep's validation reports it
    s = spec_of(sc).rest_lattice(sc)
    if s is None:
        return []
    out = []
    for i, b in enumerate(sc.fluid):
        if b.spacing != "rest":
            continue
        x0, y0, x1, y1 = b.region
        nx, ny = lattice_shape(b.region, s)
        if nx < 1 or ny < 1:
            return []
        if b.count is not None:
            nx = min(nx, b.count)
            ny = math.ceil(b.count / nx)
        out.append((i, nx, ny, x0 + 0.5 * (x1 - x0), y0))
    return out


def cell_lattice(base: dict, blocks: list, point: dict, sets) -> list[Any]:
    """Settings that start a cell at its own rest lattice with the base's lattice shape.

    A block with spacing = "rest" takes the zero-pressure spacing of the cell's [ddr]
    parameters; with the base's region, varying the stiffness or the rest density could
    leave the block too small for its count (thesis.toml's 500 particles do not fit
    [20, 0, 51, 100] at k = 0.001). So each cell keeps the base block's columns x rows and
    bottom centre, and its region follows its rest spacing (the liquid at rest, whatever the
    parameters: no initial collapse or explosion)."""
    import copy

    from sphcli.scenario.overrides import apply_override
    from sphcli.sweep import Setting

    doc = copy.deepcopy(base)
    try:
        for st in list(sets) + [Setting(k, v, "") for k, v in point.items()]:
            apply_override(doc, st.key, copy.deepcopy(st.value))
        sc = scenario_type().model_validate(doc)
    except Exception:
        return []  # the sweep's validation reports it
    s = spec_of(sc).rest_lattice(sc)
    out = []
    for i, nx, ny, cx, y0 in blocks:
        region = [cx - 0.5 * nx * s, y0, cx + 0.5 * nx * s, y0 + ny * s]
        out.append(Setting(f"fluid.{i}.region", region, LATTICE_ORIGIN))
    return out


def check_costs(p: Plan, threads: int | None = None, jobs: int = 1) -> None:
    from sphcli.cost.estimate import check_cost
    from sphcli.sweep import default_threads
    from sphcli.sweep.expand import member_scenario

    for m in p.members:
        check_cost(member_scenario(m).scenario, f"{p.source} ({m.label})",
                   threads or default_threads(jobs))


# --- measuring and classifying ------------------------------------------------------------

EMPTY_METRICS = {"steps_done": 0, "frames": 0, "ke_cv": math.nan, "height_std": math.nan,
                 "spread": math.nan, "density_ratio": math.nan, "leak_fraction": math.nan,
                 "energy_growth": math.nan, "divergence": ""}


def cell_metrics(path: Path, sc) -> dict:
    """The measured criteria of one cell's file (see the module docstring)."""
    from sphcli.io.reader import Trajectory
    from sphcli.numerics.measures import height_percentile
    from sphcli.sweep.summary import energy_growth, occupied_area

    spec = spec_of(sc)
    facts = spec.stability_facts(sc)
    length = facts.length
    blocks = spec.lattices(sc)
    n0 = sum(b.count for b in blocks)
    s = blocks[0].spacing
    out = dict(EMPTY_METRICS)
    conserved = spec.conserved(sc)
    with Trajectory(path) as tr:
        n = tr.n_frames
        out["frames"] = n
        out["steps_done"] = int(tr.steps()[-1]) if n else 0
        div = tr.divergence
        if div:
            out["divergence"] = str(div.get("criterion", ""))
        if n == 0:
            return out
        half = list(range(n // 2, n))
        if conserved is not None:
            out["energy_growth"] = energy_growth(tr)[1]
        ke = np.asarray(tr.observable("kinetic_energy")[1][n // 2:], np.float64)
        if len(ke) >= 2 and ke.mean() > 0:
            out["ke_cv"] = float(ke.std() / ke.mean())
        elif len(ke) >= 2:
            out["ke_cv"] = 0.0
        heights = [height_percentile(tr.positions(k), 98.0) for k in half]
        out["height_std"] = float(np.std(heights)) / length if len(heights) >= 2 else 0.0
        xl = tr.positions(-1)
        out["spread"] = occupied_area(xl, length / 2) / (max(1, len(xl)) * s * s)
        out["leak_fraction"] = facts.leak_fraction(tr, sc, n0)
        rho0 = facts.rest_density
        if rho0 is not None and rho0 > 0:
            md = np.asarray(tr.observable("mean_density")[1][n // 2:], np.float64)
            out["density_ratio"] = float(md.mean() / rho0)
    return out


def classify(status: str, m: dict, facts, conserved=None) -> tuple[str, str]:
    """(class, the criterion that decided it); `facts`: the model's StabilityFacts,
    `conserved`: its Conserved criterion (None: no heating test)."""
    if status == "failed":
        return "failed", "the run failed"
    if status == "diverged":
        if m["divergence"] == "outside the box":
            return "leaked", "stopped: a particle more than r outside the box"
        if m["divergence"] == "heating":
            return "heating", "stopped: heating"
        return "diverged", f"stopped: {m['divergence'] or 'divergence'}"
    lf = m["leak_fraction"]
    if lf > facts.leak_limit:
        return "leaked", facts.leak_reason.format(lf=lf)
    growth = m.get("energy_growth", math.nan)
    if conserved is not None and growth > conserved.limit:
        return "heating", (f"energy_growth {growth:.3g} > {conserved.limit_key} "
                           f"{conserved.limit:g}")
    if m["ke_cv"] > KE_CV_MAX:
        return "oscillating", f"ke_cv {m['ke_cv']:.3g} > {KE_CV_MAX:g}"
    if m["height_std"] > HEIGHT_STD_MAX:
        return "oscillating", f"height_std {m['height_std']:.3g} > {HEIGHT_STD_MAX:g}"
    if m["spread"] > SPREAD_MAX:
        return "oscillating", f"spread {m['spread']:.3g} > {SPREAD_MAX:g} (gas-like)"
    if facts.rest_density is not None and m["density_ratio"] < GAS_DENSITY_RATIO:
        return "oscillating", (f"density_ratio {m['density_ratio']:.3g} < "
                               f"{GAS_DENSITY_RATIO:g} (gas-like)")
    return "stable", "no criterion exceeded"


@dataclass
class Result:
    plan: Plan
    rows: list[dict]
    written: list[Path]
    interrupted: bool = False
    notes: list | None = None

    def counts(self) -> dict[str, int]:
        out = {c: 0 for c in CLASSES}
        for r in self.rows:
            out[r["class"]] += 1
        return {c: k for c, k in out.items() if k}


def measure(p: Plan, out_dir: Path, manifest) -> list[dict]:
    from sphcli.sweep.expand import member_scenario

    rows = []
    for m in p.members:
        mrow = manifest.rows[m.run_id]
        sc = member_scenario(m).scenario
        i, j = p.cell_of[m.run_id]
        path = out_dir / mrow["path"]
        status = mrow["status"]
        if path.exists() and status in ("completed", "diverged"):
            try:
                metrics = cell_metrics(path, sc)
            except InputError as exc:
                status, metrics = "failed", {"error": str(exc).splitlines()[0]}
        else:
            status, metrics = "failed", {}
        base = dict(EMPTY_METRICS)
        base.update({k: v for k, v in metrics.items() if k in base})
        cls, reason = classify(status, base, spec_of(sc).stability_facts(sc),
                               spec_of(sc).conserved(sc))
        rows.append({"i": i, "j": j, p.x.key: m.params[p.x.key], p.y.key: m.params[p.y.key],
                     "class": cls, "reason": reason, "status": status, **base,
                     "message": mrow["error"], "run_id": m.run_id})
    rows.sort(key=lambda r: (r["j"], r["i"]))
    return rows


def _writing(out_dir: Path, fn, *args, **kwargs):
    """fn(*args, **kwargs), with a failure to write the output folder (read-only, permission
    denied, a full disk) as one OutputError line instead of a traceback."""
    try:
        return fn(*args, **kwargs)
    except OSError as exc:
        raise OutputError(f"{out_dir}: cannot write ({exc.strerror or exc})") from None


def run(p: Plan, out_dir, *, jobs: int = 1, threads: int | None = None,
        should_stop: Callable[[], bool] = lambda: False, on_start=None, on_result=None,
        note: Callable[[str], None] = lambda s: None) -> Result:
    from sphcli.sweep import run_sweep

    out_dir = Path(out_dir)
    outcome = _writing(out_dir, run_sweep, p.members, out_dir, source=p.source,
                       description="sphcli stability",
                       jobs=jobs, threads=threads, should_stop=should_stop,
                       on_start=on_start, on_result=on_result, note=note,
                       contact_sheet=False)
    if outcome.interrupted:
        return Result(p, [], [], interrupted=True)
    rows = measure(p, out_dir, outcome.manifest)
    notes: list[str] = []
    written = _writing(out_dir, write_outputs, p, rows, out_dir, notes)
    return Result(p, rows, written, notes=notes)


COLUMNS = ("class", "reason", "status", "steps_done", "frames", "ke_cv", "height_std",
           "spread", "density_ratio", "leak_fraction", "energy_growth", "divergence",
           "message", "run_id")


def csv_text(p: Plan, rows: list[dict]) -> str:
    import csv
    import io

    def fmt(v):
        if isinstance(v, float):
            return "" if math.isnan(v) else f"{v:.6g}"
        return str(v)

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([p.x.key, p.y.key, *COLUMNS])
    for r in rows:
        w.writerow([fmt(r[p.x.key]), fmt(r[p.y.key]), *[fmt(r[c]) for c in COLUMNS]])
    return buf.getvalue()


def write_outputs(p: Plan, rows: list[dict], out_dir: Path, notes: list[str]) -> list[Path]:
    from sphcli.render.charts import stability_chart

    csv_path = out_dir / "stability.csv"
    csv_path.write_text(csv_text(p, rows), encoding="utf-8")
    written = [csv_path]
    grid = [["failed"] * len(p.x.values) for _ in p.y.values]
    for r in rows:
        grid[r["j"]][r["i"]] = r["class"]
    try:
        written.append(stability_chart(
            list(p.x.values), list(p.y.values), grid, {c: v[1] for c, v in CLASSES.items()},
            out_dir / "stability.png", x_label=p.x.key, y_label=p.y.key, x_log=p.x.log,
            y_log=p.y.log, title=f"{Path(p.source).name}: stability ({p.length})",
            names={c: v[0] for c, v in CLASSES.items()}))
    except InputError as exc:
        notes.append(f"stability.png skipped: {exc}")
    return written


def report_lines(res: Result) -> list[str]:
    p = res.plan
    counts = res.counts()
    lines = [f"{Path(p.source).name}: {len(p.x.values)} x {len(p.y.values)} cells "
             f"({p.x.key} x {p.y.key}): "
             + ", ".join(f"{CLASSES[c][0]} {k}" for c, k in counts.items())]
    lines.extend(res.notes or [])
    lines.append("wrote " + ", ".join(str(w) for w in res.written))
    return lines
