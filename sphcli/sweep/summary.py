"""End-state metrics of every member: summary.csv (and summary.parquet with pyarrow).

Measured from each member's file (the last committed frame; a diverged member's last
frame before the stop):

- kinetic_energy, mean_density, max_density, outside_box: the file's observables
  (kinetic energy per particle; outside_box counts particles outside the domain);
- mean_nn_distance: mean distance to the nearest other particle (search radius r);
- occupied_area: the area of the cells of a square grid of spacing r/2 (r = ddr.radius,
  or the wcsph kernel support)
  that hold at least one particle, the liquid's footprint;
- height_p98: the 98th percentile of particle heights y;
- ke_cv: std/mean of the kinetic energy over the second half of the frames (a settled
  liquid is near 0, a sloshing or gas-like one large);
- height_p98_mean, height_p98_std: mean and std of height_p98 over the second half of the
  frames (the height of a bouncing liquid, which one frame samples at a random phase, and
  its oscillation);
- energy_growth, energy_growth_max: for a model with a conserved observable
  (ModelSpec.conserved: the ddr energy), its relative growth (E - E_ref) / |E_ref| at the
  last frame and the largest over the run, E_ref as `run` prints it (blank otherwise); the
  member heated when energy_growth_max exceeds the model's heating limit.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from sphcli.errors import InputError
from sphcli.models import spec_of, validate_document
from sphcli.numerics.measures import height_percentile, mean_nearest_neighbour_distance
from sphcli.scenario.reading import parse_toml_text

METRICS = ("kinetic_energy", "mean_density", "max_density", "mean_nn_distance",
           "occupied_area", "height_p98", "outside_box", "ke_cv", "height_p98_mean",
           "height_p98_std", "energy_growth", "energy_growth_max")
SUMMARY_CSV = "summary.csv"
SUMMARY_PARQUET = "summary.parquet"


def occupied_area(x: np.ndarray, cell: float) -> float:
    """Area of the grid cells (spacing `cell`) that hold at least one particle."""
    if x.shape[0] == 0:
        return 0.0
    ij = np.floor(x / cell).astype(np.int64)
    return float(np.unique(ij, axis=0).shape[0] * cell * cell)


def _stored_scenario(scenario_toml: str):
    source = "parameters/scenario"
    return validate_document(parse_toml_text(scenario_toml, source), source).scenario


def search_radius(scenario_toml: str) -> float:
    """The model's interaction radius (ModelSpec.reach: ddr.radius, the wcsph kernel
    support), from a stored resolved scenario."""
    sc = _stored_scenario(scenario_toml)
    return spec_of(sc).reach(sc)


def energy_growth(tr) -> tuple[float, float]:
    """(growth at the last frame, largest growth) of the stored scenario's conserved
    observable over an open Trajectory's frames; NaN when the model declares none."""
    sc = _stored_scenario(tr.scenario_toml)
    conserved = spec_of(sc).conserved(sc)
    if conserved is None or conserved.observable not in tr.observables():
        return math.nan, math.nan
    track = conserved.track()
    for step, value in zip(tr.steps(), tr.observable(conserved.observable)[1]):
        track.add(int(step), float(value))
    if track.reference is None:
        return math.nan, math.nan
    return float(track.last), float(track.max_growth)


def member_metrics(path: str | Path, radius: float | None = None) -> dict:
    """End-state metrics of one trajectory file (see the module docstring)."""
    from sphcli.io.reader import Trajectory

    out = {k: math.nan for k in METRICS}
    with Trajectory(path) as tr:
        n = tr.n_frames
        if n == 0:
            return out
        if radius is None:
            radius = search_radius(tr.scenario_toml)
        x = tr.positions(-1)
        obs = tr.observables()
        for name in ("kinetic_energy", "mean_density", "max_density", "outside_box"):
            if name in obs:
                out[name] = float(tr.observable(name)[1][-1])
        out["mean_nn_distance"] = mean_nearest_neighbour_distance(x, radius)
        out["occupied_area"] = occupied_area(x, radius / 2)
        out["height_p98"] = height_percentile(x, 98.0)
        half = list(range(n // 2, n))
        if "kinetic_energy" in obs and len(half) >= 2:
            ke = np.asarray(tr.observable("kinetic_energy")[1][n // 2:n], dtype=np.float64)
            m = float(ke.mean())
            out["ke_cv"] = float(ke.std() / m) if m > 0 else math.nan
        if len(half) >= 2:
            heights = np.array([height_percentile(tr.positions(k), 98.0) for k in half])
            out["height_p98_mean"] = float(heights.mean())
            out["height_p98_std"] = float(heights.std())
        out["energy_growth"], out["energy_growth_max"] = energy_growth(tr)
    return out


def summary_rows(manifest, toml_by_id: dict[str, str]) -> list[dict]:
    """One row per member: id, series, varied parameters, seed, status, timings, metrics."""
    from sphcli.io.reader import Trajectory

    rows = []
    for r in manifest.rows.values():
        row = {"run_id": r["run_id"], "series": r["series"]}
        for k in manifest.param_keys:
            row[k] = r["params"].get(k, "")
        row.update(seed=r["seed"], status=r["status"], error=r["error"],
                   wall_time_s=math.nan, particle_steps_per_s=math.nan)
        row.update({k: math.nan for k in METRICS})
        path = manifest.out_dir / r["path"]
        if path.exists():
            radius = search_radius(toml_by_id[r["run_id"]])
            try:
                with Trajectory(path) as tr:
                    s = tr.summary
                row["wall_time_s"] = s.get("wall_time_s", math.nan)
                row["particle_steps_per_s"] = s.get("particle_steps_per_s", math.nan)
                row.update(member_metrics(path, radius))
            except InputError as exc:
                if not row["error"]:
                    row["error"] = str(exc).splitlines()[0]
        rows.append(row)
    return rows


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.9g}"
    if isinstance(v, (list, dict)):
        import json

        return json.dumps(v)
    return str(v)


def write_summary(out_dir: Path, rows: list[dict]) -> list[Path]:
    """summary.csv, and summary.parquet when pyarrow is importable. Returns the paths."""
    out_dir = Path(out_dir)
    cols = list(rows[0].keys()) if rows else ["run_id"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in rows:
        w.writerow([_fmt(row.get(c, "")) for c in cols])
    path = out_dir / SUMMARY_CSV
    path.write_text(buf.getvalue(), encoding="utf-8")
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = {c: [_parquet_value(row.get(c)) for row in rows] for c in cols}
    try:
        arrow = pa.table(table)
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # a column of mixed types: store as text
        arrow = pa.table({c: [_fmt(v) for v in vals] if _mixed(vals) else vals
                          for c, vals in table.items()})
    pq.write_table(arrow, out_dir / SUMMARY_PARQUET)
    written.append(out_dir / SUMMARY_PARQUET)
    return written


def _mixed(vals: list) -> bool:
    kinds = {type(v) for v in vals if v is not None}
    return len(kinds - {int, float}) > 0 and len(kinds) > 1


def _parquet_value(v):
    if isinstance(v, (list, dict)):
        import json

        return json.dumps(v)
    return v


def read_summary(path: str | Path) -> list[dict]:
    """summary.csv as dicts, numbers as floats where they parse."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        for k, v in row.items():
            if k in ("run_id", "series", "status", "error"):
                continue
            try:
                row[k] = float(v) if v != "" else math.nan
            except ValueError:
                pass
    return rows
