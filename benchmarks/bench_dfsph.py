"""DFSPH against WCSPH on the dam break (scenarios/validation/dam_break.toml, the same file
with simulation.model = "dfsph"), dx 0.02 to t = 1 s, in the same run, one thread:

- wall seconds per simulated second (stepping only: each model is compiled and warmed up
  on a 1-step run first; frames every 0.02 s are built but not written);
- the density error each reaches, one definition for both, on the frames' summation
  density: compression c_i = max(rho_i / rho0 - 1, 0), its mean over the fluid (averaged
  over the frames after t = 0, and its largest frame value) and its largest particle value;
- the time steps (mean dt = simulated time / steps) and their ratio; DFSPH's density and
  divergence iterations per step;
- where a DFSPH step's time goes, timed on the final state of its run (median of 50 calls
  each): the neighbourhood (sort, pair list with rho, A_i and the rate), the non-pressure
  accelerations, one solver iteration (kick + rate/update), and the step they add up to
  at the run's iteration counts (2 warm-start kicks and rates included).

    python -m benchmarks.bench_dfsph [--json out.json] [--spacing 0.02] [--t-end 1.0]
                                     [--repeats 3]

Timings on a shared machine are noisy: each model runs --repeats times (alternating), and
the figure is the median run by wall time (the runs are listed in the JSON).
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from sphcli.models import load_scenario
from sphcli.models.registry import build_model
from sphcli.run import driver

ROOT = Path(__file__).resolve().parents[1]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"


class Stats:
    """Per-frame compression of the summation density, and the solver's counters."""

    def __init__(self, rho0: float):
        self.rho0 = rho0
        self.mean, self.max, self.iters_d, self.iters_v = [], [], [], []

    def on_frame(self, fr):
        if fr.time > 0:
            c = np.maximum(fr.fields["density"] / self.rho0 - 1.0, 0.0)
            self.mean.append(float(c.mean()))
            self.max.append(float(c.max()))
            if "density_iterations" in fr.observables:
                self.iters_d.append(fr.observables["density_iterations"])
                self.iters_v.append(fr.observables["divergence_iterations"])

    def on_progress(self, *a):
        pass


def _median_time(fn, calls: int = 50) -> float:
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def breakdown(m) -> dict:
    """Seconds per call of a DFSPH step's parts on the model's current state (copies of
    the state, so the model is not advanced)."""
    from sphcli.models.dfsph import kernels as K

    v = m.v.copy()
    beta = np.zeros(m.n)
    db = np.full(m.n, 1e-6)
    drho = np.zeros(m.n)
    dt = float(m.clock[1]) or 1e-3

    def iteration():
        K.pressure_kick(dt, m.prm, m.nbr, m.gxs, m.gys, m.n_fluid, m.gw, db, beta, v)
        K._error(v, m.prm, m.nbr, m.gxs, m.gys, m.n_fluid, m.gw, True, m.rho, drho, m.afac,
                 beta, dt, True, False, 0.5, 0.0, db.copy(), m.block_err)

    def accelerations():
        K.accelerations(m.x, m.xw, v, m.rho, m.beta_d, m.beta_v, m.prm, m.nbr, m.gxs, m.gys,
                        m.count, m.n_fluid, m.a.copy(), m.viscous)

    out = {"neighbourhood_s": _median_time(m._neighbourhood),
           "accelerations_s": _median_time(accelerations),
           "iteration_s": _median_time(iteration),
           "pairs_per_particle": float(m.count.mean())}
    return out


def one(model: str, spacing: float, t_end: float, tolerance: float | None = None,
        h_factor: float | None = None, cfl: float | None = None) -> dict:
    sets = [("simulation.model", model), ("simulation.spacing", spacing),
            ("simulation.t_end", t_end), ("output.fields", ["density"])]
    if tolerance is not None:
        sets.append(("dfsph.tolerance", tolerance))
    if h_factor is not None:
        sets.append(("sph.h_factor", h_factor))
    if cfl is not None:
        sets.append(("dfsph.cfl", cfl))
    sc = load_scenario(DAM, sets).scenario
    warm = load_scenario(DAM, sets + [("simulation.steps", 1)]).scenario
    driver.run(warm, [], model=build_model(warm))  # compile
    m = build_model(sc)
    st = Stats(sc.sph.rest_density)
    t0 = time.perf_counter()
    res = driver.run(sc, [st], model=m)
    wall = time.perf_counter() - t0
    out = {"model": model, "tolerance": tolerance, "cfl": cfl, "h_factor": sc.sph.h_factor, "status": res.status, "particles": m.n, "steps": m.step,
           "simulated_s": m.time, "wall_s": wall, "wall_per_simulated_s": wall / m.time,
           "mean_dt_s": m.time / max(1, m.step),
           "compression_mean_over_frames": statistics.fmean(st.mean),
           "compression_mean_worst_frame": max(st.mean),
           "compression_max_particle": max(st.max)}
    if st.iters_d:
        out["density_iterations_per_step"] = statistics.fmean(st.iters_d)
        out["divergence_iterations_per_step"] = statistics.fmean(st.iters_v)
        b = breakdown(m)
        iters = out["density_iterations_per_step"] + out["divergence_iterations_per_step"] + 2
        b["step_from_parts_s"] = (b["neighbourhood_s"] + b["accelerations_s"]
                                  + iters * b["iteration_s"])
        b["step_measured_s"] = wall / max(1, m.step)
        out["breakdown"] = b
    return out


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tolerances", default="0.0001,0.0005",
                    help="dfsph.tolerance values, each run as its own dfsph configuration "
                         "(the first is the default); TOL@CFL also sets dfsph.cfl")
    ap.add_argument("--dfsph-h-factor", type=float, default=1.3,
                    help="sph.h_factor of the dfsph runs (wcsph runs at its default, Wendland "
                         "2.0): dfsph at h = 2 dx diverges in the dam break (docs/models/dfsph.md)")
    a = ap.parse_args()
    driver.set_threads(1)
    configs = [("wcsph", "wcsph", None, None)]
    for item in a.tolerances.split(","):
        tol, _, cfl = item.partition("@")
        name = f"dfsph tolerance {float(tol):g}" + (f" cfl {float(cfl):g}" if cfl else "")
        configs.append((name, "dfsph", float(tol), float(cfl) if cfl else None))
    runs = {name: [] for name, *_ in configs}
    for _ in range(a.repeats):  # alternating, so a change in the machine's load hits all
        for name, model, tol, cfl in configs:
            runs[name].append(one(model, a.spacing, a.t_end, tol,
                                  a.dfsph_h_factor if model == "dfsph" else None, cfl))
    best = {m: sorted(r, key=lambda x: x["wall_per_simulated_s"])[len(r) // 2]
            for m, r in runs.items()}
    w = best["wcsph"]
    summary = {}
    for name, *_ in configs[1:]:
        d = best[name]
        summary[name] = {
            "speedup_wall_per_simulated_s": w["wall_per_simulated_s"]
            / d["wall_per_simulated_s"],
            "dt_ratio": d["mean_dt_s"] / w["mean_dt_s"],
            "incompressibility_ratio_mean": w["compression_mean_over_frames"]
            / max(1e-300, d["compression_mean_over_frames"]),
            "incompressibility_ratio_max_particle": w["compression_max_particle"]
            / max(1e-300, d["compression_max_particle"])}
    report = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(),
              "machine": platform.node(), "threads": 1, "spacing": a.spacing,
              "t_end": a.t_end, "dfsph_h_factor": a.dfsph_h_factor, "statistic": f"median of {a.repeats} runs by wall time",
              "runs": runs, "summary": summary}
    for m in runs:
        r = best[m]
        if r["status"] != "completed":
            print(f"{m}: {r['status']} at t = {r['simulated_s']:.3g} s")
        extra = (f", {r['density_iterations_per_step']:.2f} density + "
                 f"{r['divergence_iterations_per_step']:.2f} divergence iterations/step"
                 if "density_iterations_per_step" in r else "")
        print(f"{m}: {r['particles']} particles, {r['steps']} steps, mean dt "
              f"{r['mean_dt_s']:.3g} s, {r['wall_per_simulated_s']:.3g} wall s per simulated "
              f"s, compression mean {r['compression_mean_over_frames']:.3g} (worst frame "
              f"{r['compression_mean_worst_frame']:.3g}), max particle "
              f"{r['compression_max_particle']:.3g}{extra}")
    for name, *_ in configs[1:]:
        b = best[name]["breakdown"]
        sm = summary[name]
        print(f"{name}: step {1e3 * b['step_measured_s']:.2f} ms: neighbourhood "
              f"{1e3 * b['neighbourhood_s']:.2f} ms, accelerations "
              f"{1e3 * b['accelerations_s']:.2f} ms, one iteration "
              f"{1e3 * b['iteration_s']:.3f} ms ({b['pairs_per_particle']:.1f} pairs per "
              f"particle); the parts add up to {1e3 * b['step_from_parts_s']:.2f} ms")
        print(f"{name} / wcsph: {sm['speedup_wall_per_simulated_s']:.2f}x faster per "
              f"simulated second, dt ratio {sm['dt_ratio']:.1f}, mean compression "
              f"{sm['incompressibility_ratio_mean']:.1f}x lower, max particle compression "
              f"{sm['incompressibility_ratio_max_particle']:.1f}x lower (1 thread, median of "
              f"{a.repeats} runs)")
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=1))
    return report


if __name__ == "__main__":
    main()
