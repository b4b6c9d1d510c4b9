"""Internal-flow throughput (issue 17): particle-steps/s of the LagrangeBench Taylor-Green
and reverse Poiseuille set-ups (scenarios/datasets/lagrangebench/tgv.toml, rpf.toml), the
validation Taylor-Green, reverse Poiseuille and lid-driven cavity scenes, beside the WCSPH
resting tank at the default keys (benchmarks/bench_wcsph.py; 2e4 particles, and 2,500 as the
cavity), 1 thread. The scenes are timed interleaved (every repeat times each scene once, so a
busy machine slows all alike); the figure is the best of the repeats (the least disturbed),
the median is recorded beside it; ratio_to_tank is best / the 2e4 tank's best.

    python -m benchmarks.bench_periodic [--json out.json] [--repeats 3]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_wcsph import tank
from sphcli.models import load_scenario
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.run import driver

ROOT = Path(__file__).resolve().parents[1]
LONG = [("simulation.t_end", 1000.0), ("output.interval", 1000.0)]  # no landing steps
SCENES = {
    "tgv (LagrangeBench set-up, 2500)": (ROOT / "scenarios/datasets/lagrangebench/tgv.toml",
                                         [("sph.relax_steps", 0)]),
    "rpf (LagrangeBench set-up, 3200)": (ROOT / "scenarios/datasets/lagrangebench/rpf.toml",
                                         [("sph.relax_steps", 0)]),
    "cavity (validation, 2500 fluid, lid, laminar)": (
        ROOT / "scenarios/validation/cavity.toml", LONG),
    "tgv (validation, transport velocity, h = 2 dx)": (
        ROOT / "scenarios/validation/taylor_green.toml", [("sph.relax_steps", 0)] + LONG),
    "rpf (validation, transport velocity, 3200)": (
        ROOT / "scenarios/validation/reverse_poiseuille.toml", LONG),
}


def rate(m: WCSPHModel, work: float) -> tuple[float, float]:
    """(particle-steps per wall second, per CPU second of this process) of about `work`
    particle-steps (the steps the model really made). At one thread the CPU-time rate is
    what a quiet core would give; the wall rate falls with the machine's load."""
    steps = max(2, int(work / m.n))
    s0 = m.step
    t0, c0 = time.perf_counter(), time.process_time()
    while m.step - s0 < steps:
        m.advance(steps - (m.step - s0))
    done = m.n * (m.step - s0)
    return done / (time.perf_counter() - t0), done / (time.process_time() - c0)


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--work", type=float, default=5e6, help="particle-steps per timing")
    a = ap.parse_args()
    driver.set_threads(1)
    report = {"date": datetime.date.today().isoformat(), "cpu": platform.processor(),
              "threads": 1, "rows": []}
    models = {"tank (2e4, walls on 3 sides)": tank(20_000, t_end=1000.0),
              "tank (2500, walls on 3 sides)": tank(2_500, t_end=1000.0)}
    for name, (path, sets) in SCENES.items():
        models[name] = WCSPHModel(load_scenario(path, sets).scenario)
    for name, m in models.items():
        m.advance(1)
    rates = {name: [] for name in models}
    cpu = {name: [] for name in models}
    for _ in range(a.repeats):  # interleaved, so a busy machine slows all alike
        for name, m in models.items():
            w, c = rate(m, a.work)
            rates[name].append(w)
            cpu[name].append(c)
    tank_name = "tank (2e4, walls on 3 sides)"
    base, base_cpu = max(rates[tank_name]), max(cpu[tank_name])
    report["load_average"] = list(os.getloadavg())
    for name in models:
        r, c = max(rates[name]), max(cpu[name])
        row = {"scene": name, "n": models[name].n, "rate_1t": round(r),
               "rate_1t_median": round(float(np.median(rates[name]))),
               "ratio_to_tank": round(r / base, 3),
               "cpu_rate_1t": round(c), "cpu_ratio_to_tank": round(c / base_cpu, 3)}
        report["rows"].append(row)
        print(f"{name:<48} N = {row['n']:>6}: {r:.3g} particle-steps/s "
              f"({row['ratio_to_tank']:.2f} x the tank); per CPU second {c:.3g} "
              f"({row['cpu_ratio_to_tank']:.2f} x)")
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
