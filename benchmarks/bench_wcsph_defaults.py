"""What the 2026-12-18 WCSPH defaults cost (issue 16): the old defaults (summation density,
no density diffusion, h = 1.3 dx) against the new ones (continuity density, Antuono
delta-SPH 0.1, h = 2 dx for Wendland) on the validation dam break at dx 0.02 (5000
particles) and a resting tank of about 2e4 particles, 1 thread, in one process, the
variants interleaved, best of --repeats. Two figures: particle-steps/s (the cost of a step)
and wall seconds per simulated second (a step at h = 2 dx is longer: dt = cfl h / c0).

    python -m benchmarks.bench_wcsph_defaults [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import time
from pathlib import Path

import numba

from sphcli.models import load_scenario, validate_document
from sphcli.models.wcsph.model import WCSPHModel

ROOT = Path(__file__).resolve().parents[1]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
OLD = [("sph.density", "summation"), ("sph.delta", 0.0), ("sph.h_factor", 1.3)]
VARIANTS = {"old defaults (summation, h = 1.3 dx)": OLD, "new defaults": []}


def dam(sets) -> WCSPHModel:
    return WCSPHModel(load_scenario(DAM, [("simulation.t_end", 10.0)] + sets).scenario)


def tank(sets, n: int = 20000, dx: float = 0.01) -> WCSPHModel:
    nx = int(round((2 * n) ** 0.5))
    ny = max(1, n // nx)
    w, d = nx * dx, ny * dx
    doc = {"simulation": {"model": "wcsph", "spacing": dx, "t_end": 10.0},
           "domain": {"size": [w, 1.5 * d]}, "fluid": [{"region": [0.0, 0.0, w, d]}],
           "sph": {"walls": ["left", "right", "bottom"]}}
    return WCSPHModel(validate_document(doc, "bench", sets).scenario)


def timing(m: WCSPHModel, steps: int) -> tuple[float, float]:
    """(particle-steps/s, wall s per simulated s) of `steps` steps."""
    t_sim = m.time
    t0 = time.perf_counter()
    for _ in range(steps):
        if m.advance(1) is not None:
            raise SystemExit("benchmark scene diverged: timings would be meaningless")
    wall = time.perf_counter() - t0
    return m.n * steps / wall, wall / (m.time - t_sim)


SCENES = {"dam break dx 0.02": dam, "resting tank 2e4": tank}


def arguments(doc: str):
    ap = argparse.ArgumentParser(description=doc)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", default=None)
    return ap.parse_args()


def best_of_interleaved(variants: dict, repeats: int, steps: int, scenes=SCENES) -> dict:
    """{(scene, variant): (best particle-steps/s, best wall s per simulated s)} over
    `repeats` rounds, each round timing every model once (1 thread; about steps x 5000
    particle-steps per timing)."""
    numba.set_num_threads(1)
    models = {(s, v): make(sets) for s, make in scenes.items() for v, sets in variants.items()}
    for m in models.values():  # compile, and leave the first (start-up) steps out
        timing(m, 5)
    best: dict = {k: (0.0, float("inf")) for k in models}
    for _ in range(repeats):  # interleaved
        for k, m in models.items():
            r, w = timing(m, max(10, int(steps * 5000 / m.n)))
            best[k] = (max(best[k][0], r), min(best[k][1], w))
    width = max(map(len, variants)) + 2
    print(f"1 thread, best of {repeats} interleaved timings")
    print(f"{'scene':<20} {'variant':<{width}} {'particle-steps/s':>17} {'wall s / sim s':>15}")
    return best


def write_report(a, rows: list) -> dict:
    """The report (date, machine, repeats, rows), also written to --json if given."""
    report = {"date": datetime.date.today().isoformat(), "machine": platform.node(),
              "repeats": a.repeats, "rows": rows}
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=2))
    return report


def main() -> dict:
    a = arguments(__doc__.splitlines()[0])
    best = best_of_interleaved(VARIANTS, a.repeats, a.steps)
    rows = []
    for s in SCENES:
        base = best[(s, next(iter(VARIANTS)))]
        for v in VARIANTS:
            r, w = best[(s, v)]
            rows.append({"scene": s, "variant": v, "particle_steps_per_s": r,
                         "wall_per_simulated_s": w, "rate_vs_old": r / base[0],
                         "time_vs_old": w / base[1]})
            print(f"{s:<20} {v:<38} {r:>17.3e} {w:>15.1f}   rate {r / base[0]:.2f}x, "
                  f"time per sim s {w / base[1]:.2f}x")
    return write_report(a, rows)


if __name__ == "__main__":
    main()
