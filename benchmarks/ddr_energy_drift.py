"""Energy drift of a ddr scenario over a long run (docs/models/ddr.md "Energy"):
the relative change of the `energy` observable against the first frame, at given steps.

    python -m benchmarks.ddr_energy_drift scenarios/thesis.toml --steps 100000 \\
        --at 3000,10000,100000 --set simulation.substeps=16

Prints one line per checkpoint step: step, relative drift (E - E0) / |E0|, the largest
|drift| so far, the largest growth so far, and the wall time. No file is written."""

from __future__ import annotations

import argparse
import json
import time

import numba

from sphcli.models import load_scenario, spec_of
from sphcli.scenario.overrides import parse_set


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario")
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--at", default="")
    ap.add_argument("--every", type=int, default=10, help="energy sampled every N steps")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    a = ap.parse_args()
    numba.set_num_threads(1)
    overrides = [parse_set(s) for s in a.sets] + [("simulation.steps", a.steps)]
    sc = load_scenario(a.scenario, overrides).scenario
    model = spec_of(sc).build(sc)
    at = sorted(int(s) for s in a.at.split(",") if s) or [a.steps]
    conserved = spec_of(sc).conserved(sc)
    track = conserved.track()  # the run's own definition (models/base.py Conserved)
    track.add(0, model.energy())
    t0 = time.perf_counter()
    while model.step < a.steps:
        n = min(a.every - model.step % a.every, a.steps - model.step)
        div = model.advance(n)
        if div is not None:
            print(json.dumps({"step": model.step, "diverged": div.message}), flush=True)
            break
        track.add(model.step, model.energy())
        if model.step in at:
            print(json.dumps({"step": model.step, "reference_step": track.reference_step,
                              "drift": track.last, "max_abs": track.max_abs,
                              "max_growth": track.max_growth, "heating_step": track.heating_step,
                              "wall_s": round(time.perf_counter() - t0, 1)}), flush=True)


if __name__ == "__main__":
    main()
