"""Internal-flow throughput (issue 17): particle-steps/s of the LagrangeBench Taylor-Green
(scenarios/datasets/lagrangebench/tgv.toml) and reverse Poiseuille (validation set-up) scenes
beside the WCSPH resting tank of about 2e4 particles (benchmarks/bench_wcsph.py), 1 thread,
medians of repeated timings in the same run, and their ratio to the tank.

    python -m benchmarks.bench_periodic [--json out.json] [--repeats 5]
"""

from __future__ import annotations

import argparse
import datetime
import json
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
    "tgv (validation, transport velocity, h = 2 dx)": (
        ROOT / "scenarios/validation/taylor_green.toml", [("sph.relax_steps", 0)] + LONG),
    "rpf (validation, transport velocity, 3200)": (
        ROOT / "scenarios/validation/reverse_poiseuille.toml", LONG),
}


def rate(m: WCSPHModel, work: float) -> float:
    """Particle-steps/s of about `work` particle-steps (the steps the model really made)."""
    steps = max(2, int(work / m.n))
    s0 = m.step
    t0 = time.perf_counter()
    while m.step - s0 < steps:
        m.advance(steps - (m.step - s0))
    return m.n * (m.step - s0) / (time.perf_counter() - t0)


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    driver.set_threads(1)
    report = {"date": datetime.date.today().isoformat(), "cpu": platform.processor(),
              "threads": 1, "rows": []}
    models = {"tank (2e4, walls on 3 sides)": tank(20_000)}
    for name, (path, sets) in SCENES.items():
        models[name] = WCSPHModel(load_scenario(path, sets).scenario)
    for name, m in models.items():
        m.advance(1)
    rates = {name: [] for name in models}
    for _ in range(a.repeats):  # interleaved, so a busy machine slows all alike
        for name, m in models.items():
            rates[name].append(rate(m, 5e6))
    base = float(np.median(rates["tank (2e4, walls on 3 sides)"]))
    for name in models:
        r = float(np.median(rates[name]))
        row = {"scene": name, "n": models[name].n, "rate_1t": round(r),
               "ratio_to_tank": round(r / base, 3)}
        report["rows"].append(row)
        print(f"{name:<48} N = {row['n']:>6}: {r:.3g} particle-steps/s "
              f"({row['ratio_to_tank']:.2f} x the tank)")
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
