""""Pay only for what you declare": the 1e5 pool with and without obstacle, pointer and
near pressure, against a bench-only kernel with those terms removed from the source
(benchmarks/stripped_kernels.py). Median of >= 15 interleaved runs each.

    python benchmarks/bench_terms.py [--n 100000] [--runs 15] [--json out.json]
"""

import argparse
import json
import statistics
import time

import numba

from sphcli.cost.bench import pool_document
from sphcli.models import validate_document
from sphcli.models.ddr.model import DDRModel

try:
    from benchmarks.stripped_kernels import advance_model_minimal
except ModuleNotFoundError:  # run as a script from benchmarks/
    from stripped_kernels import advance_model_minimal


def scene(n: int, **extra) -> DDRModel:
    doc = pool_document(n, substeps=2)
    # no viscosity, no near pressure; rho0 below the lattice density keeps P > 0 (a stable,
    # expanding pool; with kn = 0 and P < 0 the pool clumps and diverges)
    doc["ddr"] = {"stiffness": 0.01, "near_stiffness": 0.0, "rest_density": 4.0}
    doc.update(extra.pop("top", {}))
    doc["ddr"].update(extra)
    return DDRModel(validate_document(doc, "bench").scenario)


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    numba.set_num_threads(a.threads)
    w = pool_document(a.n)["domain"]["size"]
    far = [w[0] - 10.0, w[1] - 10.0]  # declared but touching no particle: pure overhead
    variants = {
        "stripped kernel (no near, no viscosity, no external pass)": (scene(a.n), True),
        "scene without near / viscosity / obstacle / pointer": (scene(a.n), False),
        "+ near pressure (kn = 0.04)": (scene(a.n, near_stiffness=0.04), False),
        "+ viscosity": (scene(a.n, viscosity_linear=0.1, viscosity_quadratic=0.05), False),
        "+ obstacle": (scene(a.n, top={"obstacles": [{"shape": "rectangle",
                                                       "region": [far[0] - 5, far[1] - 5, *far]}]}), False),
        "+ pointer": (scene(a.n, top={"interactions": [{"kind": "attract", "center": far,
                                                        "radius": 3.0}]}), False),
    }
    def step(m, stripped, n):
        if stripped:
            ok = advance_model_minimal(m, n) == n
        else:
            ok = m.advance(n) is None
        if not ok:
            raise SystemExit(f"benchmark scene diverged ({m.scenario.ddr}): timings would be meaningless")

    for m, stripped in variants.values():  # compile and settle the first step
        step(m, stripped, 1)
    times = {k: [] for k in variants}
    for _ in range(a.runs):  # interleaved
        for name, (m, stripped) in variants.items():
            t0 = time.perf_counter()
            step(m, stripped, a.steps)
            times[name].append(time.perf_counter() - t0)
    base = statistics.median(times[next(iter(variants))])
    rows = []
    print(f"N = {a.n}, {a.threads} threads, {a.runs} interleaved runs of {a.steps} steps")
    print(f"{'variant':<60} {'median s':>9} {'vs stripped':>12}")
    for name, ts in times.items():
        med = statistics.median(ts)
        rows.append({"variant": name, "median_s": med, "ratio_to_stripped": med / base,
                     "particle_steps_per_s": a.n * a.steps / med})
        print(f"{name:<60} {med:>9.4f} {med / base:>11.3f}x")
    report = {"n": a.n, "threads": a.threads, "runs": a.runs, "steps": a.steps, "rows": rows}
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(report, fh, indent=2)
    return report


if __name__ == "__main__":
    main()
