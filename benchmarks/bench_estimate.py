"""The rate table of sphcli/cost/estimate.py, measured: seconds per particle-(sub-)step against
neighbours per particle at 1 thread, fitted as t0 + t1 x neighbours; then the estimator's
time and memory against measured runs of a few scenes.

    python -m benchmarks.bench_estimate [--json out.json] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from sphcli.cost.bench import model_bytes, pool_document
from sphcli.cost.estimate import estimate
from sphcli.models import validate_document
from sphcli.run import driver


def _rate(model, repeats: int, work: float) -> float:
    steps = max(2, int(work / (model.n * model.substeps)))
    model.advance(1)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        div = model.advance(steps)
        times.append(time.perf_counter() - t0)
        if div is not None:
            raise RuntimeError(div.message)
    return statistics.median(times) / (model.n * model.substeps * steps)


def ddr_points(repeats: int) -> list[dict]:
    out = []
    for radius in (6.0, 9.0, 12.0):
        doc = pool_document(20_000)
        doc["ddr"] = {"radius": radius, "stiffness": 1e-4, "near_stiffness": 2e-4,
                      "rest_density": 10.0 * (radius / 6.0) ** 2}
        sc = validate_document(doc, "bench").scenario
        model = driver.build_model(sc)
        est = estimate(sc, 1)
        out.append({"model": "ddr", "radius": radius, "neighbours": est.neighbours,
                    "s_per_particle_step": _rate(model, repeats, 4e6)})
    return out


def wcsph_points(repeats: int) -> list[dict]:
    from benchmarks.bench_wcsph import tank

    out = []
    for kernel in ("wendland", "gaussian"):
        model = tank(20_000, kernel)
        est = estimate(model.scenario, 1)
        out.append({"model": "wcsph", "kernel": kernel, "neighbours": est.neighbours,
                    "s_per_particle_step": _rate(model, repeats, 2e6)})
    return out


def fit(points: list[dict]) -> dict:
    x = np.array([p["neighbours"] for p in points])
    y = np.array([p["s_per_particle_step"] for p in points])
    t1, t0 = np.polyfit(x, y, 1)
    return {"t0": float(t0), "t1": float(t1)}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    driver.set_threads(1)
    report = {"date": time.strftime("%Y-%m-%d")}
    for name, points in (("ddr", ddr_points(args.repeats)), ("wcsph", wcsph_points(args.repeats))):
        for p in points:
            print(f"{name}: {p['neighbours']:.1f} neighbours: {p['s_per_particle_step']:.3g} "
                  f"s per particle-step")
        report[name] = {"points": points, "fit": fit(points)}
        print(f"{name}: t0 = {report[name]['fit']['t0']:.3g} s, t1 = "
              f"{report[name]['fit']['t1']:.3g} s per neighbour")
    sc = validate_document(pool_document(100_000), "bench").scenario
    model = driver.build_model(sc)
    est = estimate(sc, 1)
    report["memory_1e5"] = {"estimated": est.memory_bytes, "measured": model_bytes(model)}
    print(f"memory of the 1e5 bench pool: estimated {est.memory_bytes:.0f} B, measured "
          f"{model_bytes(model)} B")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)


if __name__ == "__main__":
    main()
