"""Speed against accuracy, measured: a ladder of configurations run through the sweep
machinery, each one's cost and its error against the case's reference (`sphcli tradeoff`).

Cost, per configuration (from its trajectory file and scenario):
- wall_time_s: the run's wall time (stepping, frames and writing; the file's summary);
- particle_steps_per_s: particle-sub-steps per second of stepping;
- model_bytes / bytes_per_particle: the model's arrays (numpy, besides output), measured as
  `sphcli bench` measures them (sphcli/cost/estimate.py). Not the process's peak RSS: sweep
  workers are reused processes and their RSS high-water mark (ru_maxrss) also holds the
  ~150 MB of Python, numba and LLVM, so it cannot be attributed to one configuration.

Error, per configuration, on one observable (`--observable`):
- against the scene's external reference where it has one (`ModelSpec.external_reference`,
  declared by the model): an analytic solution (wcsph [reference] case = "hydrostatic": the
  file's hydrostatic_error at the last frame, the pressure profile's deviation from
  rho0 |g| (H - y)) or an experiment (case = "dam_break": the leading edge surge_front
  against Martin & Moyce 1952, both column sizes pooled: mean |Z_run - Z_exp| / Z_exp over
  T in [1, 3], no time shift; sphcli/studies/experiments.py);
- otherwise against the ladder's most accurate configuration only (self-convergence), which
  takes, for every varied knob, its most accurate value (`KNOBS`: the finest spacing, the
  most sub-steps, the smallest CFL factor or dt, float64). Observables (`OBSERVABLES`):
  density_profile, centroid_path, surge_front, final_positions (the same N only), or any
  observable the files hold (kinetic_energy, mean_density, ...) as a time series.
The table, the CSV column and the plot say which reference it is.

Positions cannot be compared across resolutions (different particles), so spacing ladders
compare profiles and paths; final_positions needs one particle count.

Convergence order, per resolution knob (the others held at each of their values), from
every three consecutive rungs h1 > h2 > h3 (Richardson): with e12, e23 the differences of
the observable between neighbouring rungs (`distance`; for an external reference of kind
"value", of the last frame's value), Q_h = Q + C h^p gives
|e12| / |e23| = (h1^p - h2^p) / (h2^p - h3^p), so p = log(|e12| / |e23|) / log(r) for a
constant refinement ratio r = h1 / h2 = h2 / h3 (solved numerically otherwise). It needs no
reference. Errors measured against the finest rung are not used for an order: the finest
rung's own error biases the slope (an exact order-0.6 ladder at dx 0.04, 0.02 against 0.01
has slope 1.33, an order-2 one 2.32). Against an external reference the log-log slope of the
error is also printed, labelled: an order against an exact solution (`exact`), not an
order against an experiment (the model's difference from it need not vanish with dx).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sphcli.errors import EXIT_FAILED, InputError, OutputError, SphcliError
from sphcli.models import REGISTRY, spec_of
from sphcli.models.base import ExternalReference, Knob


class ReferenceFailed(SphcliError):
    """The self-convergence reference did not complete: nothing to measure against (exit 1,
    as a failed batch member)."""

    exit_code = EXIT_FAILED


# the model-independent knobs; each model adds its own (ModelSpec.knobs)
KNOBS: dict[str, Knob] = {
    "simulation.spacing": Knob("min", float, "dx"),
    "simulation.precision": Knob("order", None, order=("float32", "float64")),
    "output.precision": Knob("order", None, order=("float32", "float64")),
    **REGISTRY.knobs(),
}

PROFILE_BINS = 40
OBSERVABLES = {
    "density_profile": "time-mean fraction of particles per height bin (40 bins over the box "
                       "height); error = total-variation distance to the reference's (0..1)",
    "centroid_path": "centre of mass per frame; error = RMS over the reference's frame times "
                     "of the distance to its path, / the box's larger side",
    "surge_front": "99th percentile of x per frame; error = RMS difference over the "
                   "reference's frame times, / the box width",
    "final_positions": "positions at the last frame (same particle count only); error = RMS "
                       "distance per particle, / the box's larger side",
}
FINEST_TAG = "most_accurate"  # CSV tag of the self-convergence reference


def default_observable(sc) -> str:
    return spec_of(sc).tradeoff_observable(sc)


def most_accurate(key: str, values: list) -> Any:
    knob = KNOBS[key]
    if knob.best == "min":
        return min(values)
    if knob.best == "max":
        return max(values)
    ranked = [v for v in knob.order if v in values]
    return ranked[-1] if ranked else values[-1]


# --- the plan -------------------------------------------------------------------------------

@dataclass
class Plan:
    source: str
    members: list                      # sweep Members
    keys: list[str]                    # varied keys, in --vary order
    observable: str
    analytic: bool                     # errors against an external reference (below)
    reference_id: str | None           # self-convergence reference member
    reference_params: dict = field(default_factory=dict)
    domain: tuple[float, float] = (1.0, 1.0)
    external: ExternalReference | None = None

    def reference_label(self, ref_label: str | None = None) -> str:
        """What the errors are measured against, for the table and the plot."""
        if self.external is not None:
            return f"vs {self.external.label}"
        return ("vs the most accurate rung" + (f" {ref_label}" if ref_label else "")
                + " (self-convergence)")

    @property
    def reference_tag(self) -> str:
        return self.external.tag if self.external is not None else FINEST_TAG


def plan(source: str | Path, sets=(), varies=(), observable: str | None = None) -> Plan:
    """Expand and validate the ladder; pick the reference. Nothing runs, nothing written."""
    from sphcli.scenario.reading import read_toml
    from sphcli.sweep import expand, load_spec
    from sphcli.sweep.expand import member_scenario

    varies = list(varies)
    if not varies:
        raise InputError("tradeoff: expected at least one --vary KEY=V1,V2,... (the ladder)")
    if "base" in read_toml(source):
        raise InputError(f"{source}: tradeoff takes a scenario, not a sweep file")
    keys = [k for k, _ in varies]
    spec = load_spec(source, list(sets), varies)
    members = expand(spec)
    first = member_scenario(members[0]).scenario
    obs = observable or default_observable(first)
    ext = spec_of(first).external_reference(first)
    external = ext if ext is not None and ext.observable == obs else None
    if external is None and obs not in OBSERVABLES:
        available = set(_file_observables(first))
        if obs not in available:
            names = sorted(set(OBSERVABLES) | available)
            raise InputError(f"--observable {obs}: expected one of {', '.join(names)}")
    ref_id, ref_params = None, {}
    if external is None:
        unknown = [k for k in keys if k not in KNOBS]
        if unknown:
            raise InputError(
                f"--vary {unknown[0]}: tradeoff cannot tell which value is the most accurate "
                f"(a self-convergence reference needs resolution knobs: {', '.join(KNOBS)}); "
                f"vary those, or use a case with an analytic reference")
        ref_params = {k: most_accurate(k, list(vals)) for k, vals in varies}
        ref = [m for m in members if all(m.params[k] == v for k, v in ref_params.items())]
        ref_id = ref[0].run_id
    if obs == "final_positions":
        from sphcli.cost.estimate import block_lattices

        counts = {sum(b.count for b in block_lattices(member_scenario(m).scenario))
                  for m in members}
        if len(counts) > 1:
            raise InputError(f"--observable final_positions: expected one particle count in "
                             f"every configuration, got {', '.join(map(str, sorted(counts)))} "
                             f"(particles cannot be compared across resolutions; use "
                             f"density_profile, centroid_path or surge_front)")
    return Plan(str(source), members, keys, obs, external is not None, ref_id, ref_params,
                tuple(first.domain.size), external)


def _file_observables(sc) -> list[str]:
    from sphcli.run.driver import observable_names

    return observable_names(sc)


def check_costs(p: Plan, threads: int | None = None, jobs: int = 1) -> None:
    """The cost guard for every configuration (raises estimate.CostError)."""
    from sphcli.cost.estimate import check_cost
    from sphcli.sweep import default_threads
    from sphcli.sweep.expand import member_scenario

    for m in p.members:
        check_cost(member_scenario(m).scenario, f"{p.source} ({m.label})",
                   threads or default_threads(jobs))


# --- measuring ------------------------------------------------------------------------------

def signature(path: str | Path, observable: str, domain: tuple[float, float],
              spacing: float | None = None) -> Any:
    """What a configuration's file says about `observable` (compared by `distance`).
    surge_front: the file's observable (the model's leading edge) when it holds one, else
    the leading edge of the connected bulk from the positions (sphcli/numerics/fronts.py,
    link 1.5 x `spacing`)."""
    from sphcli.io.reader import Trajectory

    with Trajectory(path) as tr:
        n = tr.n_frames
        t = np.asarray(tr.times(), dtype=np.float64)
        if n == 0:
            raise InputError(f"{tr.path}: the file holds no frames")
        if observable == "final_positions":
            return np.asarray(tr.positions(-1), dtype=np.float64)
        if observable == "density_profile":
            edges = np.linspace(0.0, domain[1], PROFILE_BINS + 1)
            acc = np.zeros(PROFILE_BINS)
            for k in range(n):
                y = np.clip(tr.positions(k)[:, 1], 0.0, domain[1])
                acc += np.histogram(y, bins=edges)[0] / max(1, len(y))
            return acc / n
        if observable == "centroid_path":
            c = np.array([np.asarray(tr.positions(k), np.float64).mean(axis=0)
                          for k in range(n)])
            return t, c
        if observable == "surge_front" and "surge_front" not in tr.observables():
            from sphcli.numerics.fronts import leading_edge

            f = np.array([leading_edge(np.asarray(tr.positions(k), np.float64), spacing)
                          for k in range(n)])
            return t, f[:, None]
        tt, v = tr.observable(observable)
        return np.asarray(tt, np.float64), np.asarray(v, np.float64)[:, None]


def external_error(sig, ext: ExternalReference) -> float:
    """A configuration's error against the scene's external reference (ExternalReference's
    kinds; the module docstring)."""
    t, v = sig
    if ext.kind == "value":
        return float(v[-1, 0])
    if ext.kind == "dam_break_front":
        from sphcli.studies.experiments import BOTH_COLUMNS, front_deviation

        a, g = ext.scales
        return front_deviation(t, v[:, 0], a, g)[BOTH_COLUMNS]["mean"]
    raise ValueError(f"unknown external reference kind {ext.kind!r}")


def _on_times(t_ref, t, v):
    """v(t) at the reference's frame times inside both runs' time span."""
    lo, hi = max(t_ref[0], t[0]), min(t_ref[-1], t[-1])
    keep = (t_ref >= lo - 1e-12) & (t_ref <= hi + 1e-12)
    tq = t_ref[keep]
    return keep, np.stack([np.interp(tq, t, v[:, j]) for j in range(v.shape[1])], axis=1)


def distance(sig, ref, observable: str, domain: tuple[float, float]) -> float:
    """The difference of a configuration's signature from another's (see OBSERVABLES);
    of two numbers, |sig - ref|."""
    if isinstance(sig, float):
        return abs(sig - ref)
    size = max(domain)
    if observable == "density_profile":
        return float(0.5 * np.abs(sig - ref).sum())
    if observable == "final_positions":
        return float(np.sqrt(np.mean(np.sum((sig - ref) ** 2, axis=1))) / size)
    (t_ref, v_ref), (t, v) = ref, sig
    keep, vq = _on_times(t_ref, t, v)
    if not np.any(keep):
        return math.nan
    diff = vq - v_ref[keep]
    rms = float(np.sqrt(np.mean(np.sum(diff ** 2, axis=1))))
    if observable == "centroid_path":
        return rms / size
    if observable == "surge_front":
        return rms / domain[0]
    scale = float(np.sqrt(np.mean(np.sum(v_ref[keep] ** 2, axis=1))))
    return rms / scale if scale > 0 else rms


# --- order of convergence and the Pareto front ---------------------------------------------

def fit_order(h, e) -> float:
    """The log-log least-squares slope p of error ~ h^p (for errors against an external
    reference; orders come from `richardson_order`)."""
    h = np.asarray(h, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    ok = np.isfinite(h) & np.isfinite(e) & (h > 0) & (e > 0)
    h, e = h[ok], e[ok]
    if len(h) < 2 or np.ptp(np.log(h)) == 0:
        return math.nan
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


def richardson_order(h1: float, h2: float, h3: float, e12: float, e23: float) -> float:
    """The order p of Q_h = Q + C h^p from three rungs h1 > h2 > h3 and the differences of Q
    between neighbours, e12 = |Q_h1 - Q_h2|, e23 = |Q_h2 - Q_h3|:
    e12 / e23 = (h1^p - h2^p) / (h2^p - h3^p), i.e. p = log(e12 / e23) / log(r) for a
    constant ratio r = h1 / h2 = h2 / h3 (negative: the differences grow, no convergence);
    for unequal ratios the root in (0, 20) by bisection (nan when there is none)."""
    if not (h1 > h2 > h3 > 0) or not (e12 > 0 and e23 > 0 and math.isfinite(e12 / e23)):
        return math.nan
    ratio = e12 / e23
    r1, r2 = h1 / h2, h2 / h3
    if abs(r1 - r2) <= 1e-9 * r1:
        return math.log(ratio) / math.log(r1)

    def f(p):
        return math.log((h1 ** p - h2 ** p) / (h2 ** p - h3 ** p)) - math.log(ratio)

    lo, hi = 1e-6, 20.0
    if f(lo) * f(hi) > 0:
        return math.nan
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(lo) * f(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def pareto(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats in both cost and error (lower is better)."""
    front = []
    for i, (c, e) in enumerate(points):
        if not (math.isfinite(c) and math.isfinite(e)):
            continue
        dominated = any(math.isfinite(c2) and math.isfinite(e2) and c2 <= c and e2 <= e
                        and (c2 < c or e2 < e) for j, (c2, e2) in enumerate(points) if j != i)
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def orders(rows: list[dict], keys: list[str], sigs: dict[str, Any], observable: str,
           domain: tuple[float, float], external: bool = False) -> list[dict]:
    """Observed convergence order per resolution knob and per setting of the other knobs:
    Richardson from every three consecutive rungs (`richardson_order`, the differences by
    `distance`); with an external reference also the log-log slope of its errors."""
    out = []
    for key in keys:
        knob = KNOBS.get(key)
        if knob is None or knob.step is None:
            continue
        others = [k for k in keys if k != key]
        groups: dict[tuple, list[dict]] = {}
        for r in rows:
            if r["status"] != "completed" or r["run_id"] not in sigs:
                continue
            groups.setdefault(tuple(_hashable(r["params"][k]) for k in others), []).append(r)
        for gkey, members in groups.items():
            at = dict(zip(others, gkey))
            members = sorted(members, key=lambda r: -knob.step(r["params"][key]))
            h = [knob.step(r["params"][key]) for r in members]
            triples = []
            for i in range(len(members) - 2):
                d12 = distance(sigs[members[i + 1]["run_id"]], sigs[members[i]["run_id"]],
                               observable, domain)
                d23 = distance(sigs[members[i + 2]["run_id"]],
                               sigs[members[i + 1]["run_id"]], observable, domain)
                triples.append({"values": [members[i + k]["params"][key] for k in range(3)],
                                "h": h[i:i + 3], "e12": d12, "e23": d23,
                                "order": richardson_order(*h[i:i + 3], d12, d23)})
            row = {"knob": key, "step": knob.step_name, "at": at, "points": len(members),
                   "richardson": triples, "slope_vs_external": None}
            if external:
                row["slope_vs_external"] = fit_order(h, [r["error"] for r in members])
            out.append(row)
    return out


def _hashable(v):
    return json.dumps(v) if isinstance(v, (list, dict)) else v


def label(params: dict) -> str:
    from sphcli.sweep.expand import format_value, short_names

    names = short_names(list(params))
    return " ".join(f"{names[k]}={format_value(v)}" for k, v in params.items())


# --- the whole command ---------------------------------------------------------------------

@dataclass
class Result:
    plan: Plan
    rows: list[dict]
    front: list[int]                  # indices into rows
    orders: list[dict]
    written: list[Path]
    interrupted: bool = False
    notes: list[str] = field(default_factory=list)


def measure(p: Plan, out_dir: Path, manifest) -> tuple[list[dict], dict[str, Any]]:
    """One row per configuration (settings, status, cost and error) and the signatures."""
    from sphcli.cost.estimate import block_lattices, model_memory, wall_count
    from sphcli.io.reader import Trajectory
    from sphcli.sweep.expand import member_scenario

    rows = []
    sigs: dict[str, Any] = {}
    for m in p.members:
        mrow = manifest.rows[m.run_id]
        sc = member_scenario(m).scenario
        n = sum(b.count for b in block_lattices(sc))
        nw = wall_count(sc)
        mem = model_memory(sc, n, nw)
        row = {"run_id": m.run_id, "label": label(m.params), "params": dict(m.params),
               "status": mrow["status"], "error_message": mrow["error"],
               "reference": m.run_id == p.reference_id, "n_particles": n,
               "steps_done": 0, "wall_time_s": math.nan, "particle_steps_per_s": math.nan,
               "model_bytes": mem, "bytes_per_particle": mem / max(1, n), "error": math.nan,
               "pareto": False}
        path = out_dir / mrow["path"]
        if path.exists():
            try:
                with Trajectory(path) as tr:
                    s = tr.summary
                row["wall_time_s"] = float(s.get("wall_time_s", math.nan))
                row["particle_steps_per_s"] = float(s.get("particle_steps_per_s", math.nan))
                row["steps_done"] = int(s.get("steps_done", 0))
                if row["status"] == "completed":
                    sigs[m.run_id] = signature(path, p.observable, p.domain,
                                               spec_of(sc).spacing(sc))
            except InputError as exc:
                row["status"] = "failed"
                row["error_message"] = str(exc).splitlines()[0]
        rows.append(row)
    if p.external is not None:
        for r in rows:
            if r["run_id"] in sigs:
                r["error"] = external_error(sigs[r["run_id"]], p.external)
    elif p.reference_id in sigs:
        ref = sigs[p.reference_id]
        for r in rows:
            if r["run_id"] in sigs:
                r["error"] = 0.0 if r["reference"] else distance(sigs[r["run_id"]], ref,
                                                                  p.observable, p.domain)
    return rows, sigs


def analyse(p: Plan, rows: list[dict], sigs: dict[str, Any] | None = None
            ) -> tuple[list[int], list[dict]]:
    """The Pareto front (wall time vs error; the self-convergence reference takes part with
    its error of zero by definition, so it is always on the front and hides every
    configuration that cost more) and the convergence orders (none without `sigs`)."""
    pts = [(r["wall_time_s"], r["error"]) if r["status"] == "completed"
           and (r["reference"] or r["error"] > 0) else (math.nan, math.nan) for r in rows]
    front = pareto(pts)
    for i in front:
        rows[i]["pareto"] = True
    sigs = sigs or {}
    if p.external is not None and p.external.kind == "value":
        # the quantity is the last frame's value (the error itself), not its history
        sigs = {k: float(v[1][-1, 0]) for k, v in sigs.items()}
    return front, orders(rows, p.keys, sigs, p.observable, p.domain,
                         p.external is not None)


def _writing(out_dir: Path, fn, *args, **kwargs):
    """fn(*args, **kwargs), with a failure to write the output folder (read-only, permission
    denied, a full disk) as one OutputError line instead of a traceback."""
    try:
        return fn(*args, **kwargs)
    except OSError as exc:
        raise OutputError(f"{out_dir}: cannot write ({exc.strerror or exc})") from None


def run(p: Plan, out_dir: str | Path, *, jobs: int = 1, threads: int | None = None,
        should_stop: Callable[[], bool] = lambda: False,
        on_start=None, on_result=None, note: Callable[[str], None] = lambda s: None) -> Result:
    """Run the ladder into `out_dir` (a sweep folder; re-running resumes), measure, write
    tradeoff.csv / tradeoff.json / tradeoff.png."""
    from sphcli.sweep import run_sweep

    out_dir = Path(out_dir)
    outcome = _writing(out_dir, run_sweep, p.members, out_dir, source=p.source,
                       description="sphcli tradeoff",
                       jobs=jobs, threads=threads, should_stop=should_stop,
                       on_start=on_start, on_result=on_result, note=note,
                       contact_sheet=False)
    if outcome.interrupted:
        return Result(p, [], [], [], [], interrupted=True)
    rows, sigs = measure(p, out_dir, outcome.manifest)
    notes = []
    if p.external is None:
        ref = next(r for r in rows if r["reference"])
        if ref["status"] != "completed":
            raise ReferenceFailed(f"tradeoff: the reference configuration {ref['label']} "
                             f"{ref['status']} ({ref['error_message'] or 'no file'}); "
                             f"nothing to measure the errors against")
    front, ords = analyse(p, rows, sigs)
    written = _writing(out_dir, write_outputs, p, rows, front, ords, out_dir, notes)
    return Result(p, rows, front, ords, written, notes=notes)


# --- outputs -------------------------------------------------------------------------------

def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


CSV_COLUMNS = ("run_id", "status", "reference", "pareto", "n_particles", "steps_done",
               "wall_time_s", "particle_steps_per_s", "model_bytes", "bytes_per_particle",
               "error", "error_message")


def csv_text(p: Plan, rows: list[dict]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run_id", *p.keys, *CSV_COLUMNS[1:10],
                f"error_{p.observable}_vs_{p.reference_tag}", "message"])
    for r in rows:
        w.writerow([r["run_id"], *[_fmt(r["params"][k]) for k in p.keys],
                    *[_fmt(r[c]) for c in CSV_COLUMNS[1:10]], _fmt(r["error"]),
                    r["error_message"]])
    return buf.getvalue()


def _json_safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_json_safe(x) for x in v]
    return v


def as_dict(p: Plan, rows: list[dict], front: list[int], ords: list[dict]) -> dict:
    from sphcli import __version__

    ref = next((r for r in rows if r["reference"]), None)
    return _json_safe({
        "sphcli_version": __version__, "source": p.source, "varied": p.keys,
        "observable": p.observable,
        "observable_meaning": OBSERVABLES.get(p.observable) or (
            "the file's observable over time; error = RMS difference / RMS of the reference"),
        "reference": ({"kind": "external", "what": p.external.label, "tag": p.external.tag,
                       "measure": p.external.kind}
                      if p.external is not None else
                      {"kind": "self-convergence", "run_id": ref["run_id"] if ref else None,
                       "settings": p.reference_params}),
        "orders_method": "Richardson from three consecutive rungs: p = log(|e12| / |e23|) / "
                         "log(r), e the differences of the observable between neighbouring "
                         "rungs",
        "cost": "wall_time_s (the run's wall time)",
        "configurations": rows,
        "pareto": [rows[i]["run_id"] for i in front],
        "orders": ords,
    })


def write_outputs(p: Plan, rows, front, ords, out_dir: Path, notes: list[str]) -> list[Path]:
    out_dir = Path(out_dir)
    csv_path = out_dir / "tradeoff.csv"
    json_path = out_dir / "tradeoff.json"
    csv_path.write_text(csv_text(p, rows), encoding="utf-8")
    json_path.write_text(json.dumps(as_dict(p, rows, front, ords), indent=2) + "\n",
                         encoding="utf-8")
    written = [csv_path, json_path]
    from sphcli.render.charts import tradeoff_chart

    png = out_dir / "tradeoff.png"
    try:
        ref = next((r for r in rows if r["reference"]), None)
        what = p.reference_label(ref["label"] if ref else None)
        tradeoff_chart(rows, front, png,
                       title=f"{Path(p.source).name}: {p.observable}, error {what}",
                       ylabel=f"error of {p.observable} {what}")
        written.append(png)
    except InputError as exc:
        notes.append(f"tradeoff.png skipped: {exc}")
    return written


def report_lines(res: Result) -> list[str]:
    """What the command prints: failures, every configuration's error (labelled with its
    reference), the Pareto-optimal settings, the orders."""
    p, rows = res.plan, res.rows
    ref = next((r for r in rows if r["reference"]), None)
    what = p.reference_label(ref["label"] if ref else None)
    lines = [f"{Path(p.source).name}: {len(rows)} configurations, error on {p.observable} "
             f"({what}), cost = wall time"]
    for r in rows:
        if r["status"] != "completed":
            lines.append(f"  {r['label']}: {r['status']}"
                         + (f" ({r['error_message']})" if r["error_message"] else ""))
    lines.append(f"error of each configuration {what}:")
    for r in rows:
        if r["status"] == "completed":
            e = "0 (the reference)" if r["reference"] else f"{r['error']:.4g}"
            lines.append(f"  {r['label']}: {e}")
    lines.append("Pareto-optimal settings (cheapest first):")
    for i in res.front:
        r = rows[i]
        error = "error 0 (the reference)" if r["reference"] else f"error {r['error']:.3g}"
        lines.append(f"  {r['label']}: {r['wall_time_s']:.3g} s, {error}, "
                     f"{r['particle_steps_per_s']:.3g} particle-steps/s, "
                     f"{r['bytes_per_particle']:.0f} bytes/particle")
    if not res.front:
        lines.append("  none (no configuration completed with a finite error)")
    for o in res.orders:
        at = " ".join(f"{k.split('.')[-1]}={v}" for k, v in o["at"].items())
        head = (f"observed order in {o['knob']} ({o['step']}){' at ' + at if at else ''}, "
                f"Richardson from three consecutive rungs: ")
        if not o["richardson"]:
            lines.append(head + f"n/a ({o['points']} usable rungs; 3 needed)")
        for tr in o["richardson"]:
            vals = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in tr["values"])
            order = f"{tr['order']:.2f}" if math.isfinite(tr["order"]) else "n/a"
            lines.append(head + f"{order} ({vals}; differences {tr['e12']:.3g}, "
                         f"{tr['e23']:.3g})")
        slope = o["slope_vs_external"]
        if slope is not None:
            meaning = ("the order against the exact solution" if p.external.exact else
                       "not an order: the model's difference from an experiment need not "
                       "vanish with the step")
            lines.append(f"log-log slope of the error {what} in {o['step']}"
                         f"{' at ' + at if at else ''}: "
                         + (f"{slope:.2f}" if math.isfinite(slope) else "n/a")
                         + f" ({o['points']} rungs; {meaning})")
    lines.extend(res.notes)
    lines.append("wrote " + ", ".join(str(w) for w in res.written))
    return lines
