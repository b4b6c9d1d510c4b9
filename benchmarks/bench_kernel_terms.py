"""What the cubic's and the quintic's tank terms cost (issue 16, params.KERNEL_TERMS): each
kernel at its defaults (level side-wall rows, artificial pressure 0.01, the lattice pressure
correction, alpha 0.2; the quintic at h = 1.3 dx) against the same without the artificial
pressure (the only term with a per-pair cost) and against the table's terms (their
defaults before), Wendland's defaults beside them, on the validation dam break at dx 0.02
(5000 particles) and a resting tank of about 2e4 particles; 1 thread, one process, the
variants interleaved, best of --repeats.

    python -m benchmarks.bench_kernel_terms [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
from pathlib import Path

import numba

from benchmarks.bench_wcsph_defaults import dam, tank, timing

PLAIN = [("sph.alpha", 0.1), ("sph.artificial_pressure", 0.0),
         ("sph.pressure_correction", "none"), ("sph.wall_rows", "lattice")]
VARIANTS = {
    "wendland, its defaults": [],
    "cubic, its defaults": [("sph.kernel", "cubic")],
    "cubic, its defaults without AP": [("sph.kernel", "cubic"), ("sph.artificial_pressure", 0.0)],
    "cubic, the table's terms": [("sph.kernel", "cubic")] + PLAIN,
    "quintic, its defaults (1.3 dx)": [("sph.kernel", "quintic")],
    "quintic, h = dx, the table's terms": [("sph.kernel", "quintic"), ("sph.h_factor", 1.0)] + PLAIN,
}


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    numba.set_num_threads(1)
    scenes = {"dam break dx 0.02": dam, "resting tank 2e4": tank}
    models = {(s, v): make(sets) for s, make in scenes.items() for v, sets in VARIANTS.items()}
    for m in models.values():  # compile, and leave the first (start-up) steps out
        timing(m, 5)
    best: dict = {k: (0.0, float("inf")) for k in models}
    for _ in range(a.repeats):  # interleaved
        for k, m in models.items():
            r, w = timing(m, max(10, int(a.steps * 5000 / m.n)))
            best[k] = (max(best[k][0], r), min(best[k][1], w))
    rows = []
    print(f"1 thread, best of {a.repeats} interleaved timings")
    print(f"{'scene':<20} {'variant':<36} {'particle-steps/s':>17} {'wall s / sim s':>15}")
    for s in scenes:
        for v in VARIANTS:
            r, w = best[(s, v)]
            rows.append({"scene": s, "variant": v, "particle_steps_per_s": r,
                         "wall_per_simulated_s": w})
            print(f"{s:<20} {v:<36} {r:>17.3e} {w:>15.1f}")
        ap_on = best[(s, "cubic, its defaults")][0]
        ap_off = best[(s, "cubic, its defaults without AP")][0]
        print(f"{s}: the artificial pressure's rate factor (cubic) {ap_off / ap_on:.3f}")
        rows.append({"scene": s, "artificial_pressure_factor": ap_off / ap_on})
    report = {"date": datetime.date.today().isoformat(), "machine": platform.node(),
              "repeats": a.repeats, "rows": rows}
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=2))
    return report


if __name__ == "__main__":
    main()
