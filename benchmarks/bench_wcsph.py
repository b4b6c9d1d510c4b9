"""WCSPH throughput: particle-steps/s of a resting tank at about 2e4 and 1e5 particles with
1 and 2 threads, the time of each pass at 1e5, and wall time per simulated second of the
dam break (scenarios/validation/dam_break.toml) at the default cfl (0.3, PySPH's) and at
0.25. Medians of repeated timings; the thread ratio is measured in the same run.

    python -m benchmarks.bench_wcsph [--json out.json] [--repeats 5] [--dam-spacing 0.02]
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from sphcli.models import load_scenario, validate_document
from sphcli.models.wcsph import kernels as K
from sphcli.models.wcsph.model import WCSPHModel
from sphcli.run import driver

ROOT = Path(__file__).resolve().parents[1]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
SPACING = 0.01


def tank(n: int, kernel: str = "wendland", t_end: float = 1.0, **sph) -> WCSPHModel:
    """A tank of about n fluid particles, twice as wide as deep, walls on three sides."""
    nx = int(round(math.sqrt(2 * n)))
    ny = max(1, n // nx)
    w, d = nx * SPACING, ny * SPACING
    doc = {"simulation": {"model": "wcsph", "spacing": SPACING, "t_end": t_end},
           "domain": {"size": [w, 1.5 * d]},
           "fluid": [{"region": [0.0, 0.0, w, d]}],
           "sph": {"kernel": kernel, "walls": ["left", "right", "bottom"], **sph}}
    return WCSPHModel(validate_document(doc, "bench").scenario)


def rate(model: WCSPHModel, repeats: int, work: float = 2e7) -> float:
    steps = max(2, int(work / model.n))
    model.advance(1)
    rates = []
    for _ in range(repeats):
        s0 = model.step
        t0 = time.perf_counter()
        model.advance(steps)  # stops early at an output time or the end: count what ran
        rates.append(model.n * (model.step - s0) / (time.perf_counter() - t0))
    return statistics.median(rates)


def pass_times(model: WCSPHModel, repeats: int) -> dict:
    """Median seconds of each pass of one step (sort, density, wall pressure, forces, rest)."""
    m = model
    ncx, ncy, reach = (int(v) for v in m.grid_i)
    out: dict[str, list[float]] = {k: [] for k in ("sort", "density", "wall_pressure",
                                                   "forces", "kicks_dt")}
    for _ in range(repeats):
        t0 = time.perf_counter()
        K.sort_state(m.x, m.v, m.ids, m.inv_cell, ncx, ncy, m.keys, m.order, m.cell_start,
                     m.x_tmp, m.v_tmp, m.ids_tmp)
        t1 = time.perf_counter()
        K.fill_lanes(m.x, m.v, m.lanes)
        K.density_call(m.kid, m.lanes, m.wlanes, m.prm, m.inv_cell, ncx, ncy, reach, m.cell_start,
                  m.wall_start, m.rho, m.press, m.p_over_rho2, m.periodic)
        t2 = time.perf_counter()
        gx, gy = m.prm[K.P_GX], m.prm[K.P_GY]
        K.wall_pressure_call(m.kid, m.xw, m.x, m.v, m.rho, m.press, m.prm, gx, gy, m.inv_cell, ncx,
                        ncy, reach, m.cell_start, m.wall_rho, m.wall_p_over_rho2, m.wlanes,
                        m.noslip, m.periodic)
        t3 = time.perf_counter()
        K.forces_call(m.kid, m.lanes, m.wlanes, m.prm, gx, gy, m.inv_cell, ncx, ncy, reach,
                 m.cell_start, m.wall_start, m.viscous,
                 m.laminar, m.wallv, m.noslip, m.periodic, m.body, m.transport, m.a,
                 m.tensile)
        t4 = time.perf_counter()
        K.kick(m.v, m.a, 0.0)
        K.next_dt(m.v, m.a, m.prm, m.chunk_out)
        t5 = time.perf_counter()
        for k, v in zip(out, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
            out[k].append(v)
    return {k: statistics.median(v) for k, v in out.items()}


def dam_break(spacing: float, t_end: float, threads: int, cfl: float | None = None,
              repeats: int = 3) -> dict:
    """Wall time per simulated second of the dam break (median of `repeats` runs); `cfl`
    overrides the scenario's sph.cfl (the default 0.3 is also PySPH's)."""
    driver.set_threads(threads)
    sets = [("simulation.spacing", spacing), ("simulation.t_end", t_end)]
    if cfl is not None:
        sets.append(("sph.cfl", cfl))
    sc = load_scenario(DAM, sets).scenario
    walls = []
    for _ in range(repeats):
        m = WCSPHModel(sc)
        m.advance(1)
        t0 = time.perf_counter()
        while not m.done():
            m.advance(10**9)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    return {"spacing": spacing, "cfl": sc.sph.cfl, "threads": threads, "fluid": m.n,
            "walls": m.n_walls, "steps": m.step, "simulated_s": m.time,
            "wall_s": round(wall, 3), "wall_per_simulated_s": round(wall / m.time, 3),
            "particle_steps_per_s": round(m.n * m.step / wall)}


CAVITY = ROOT / "scenarios" / "validation" / "cavity.toml"


def walls_rates(repeats: int) -> dict:
    """Moving and no-slip walls at 1 thread, in one run: the lid-driven cavity
    (scenarios/validation/cavity.toml, 2,500 fluid particles: laminar viscosity, no-slip
    walls, a lid velocity) against the resting tank of the same particle count (the default
    keys: summation density, artificial viscosity; static free-slip walls, the wall terms
    compiled out), and that tank with its walls given a velocity (sph.wall_velocity on the
    bottom: the wall-velocity path on)."""
    driver.set_threads(1)
    long = 1e4  # s: no run reaches its end within the timed steps
    cav = WCSPHModel(load_scenario(CAVITY, [("simulation.t_end", long),
                                            ("output.interval", long)]).scenario)
    still = tank(2500, t_end=long)
    lid = tank(2500, t_end=long, wall_velocity={"bottom": [1e-9, 0.0]})
    # interleaved, so a change of the machine's load falls on all three alike
    runs = {"cavity_1t": [], "tank_1t": [], "tank_wall_velocity_1t": []}
    for _ in range(repeats):
        for key, m in (("cavity_1t", cav), ("tank_1t", still), ("tank_wall_velocity_1t", lid)):
            runs[key].append(rate(m, 1))
    out = {"n": cav.n, **{k: round(statistics.median(v)) for k, v in runs.items()}}
    out["cavity_over_tank"] = round(out["cavity_1t"] / out["tank_1t"], 3)
    out["wall_velocity_over_static"] = round(out["tank_wall_velocity_1t"] / out["tank_1t"], 3)
    return out


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dam-spacing", type=float, default=0.02)
    ap.add_argument("--dam-time", type=float, default=0.3)
    a = ap.parse_args()
    cores = numba.config.NUMBA_NUM_THREADS
    report = {"date": datetime.date.today().isoformat(), "cpu": platform.processor(),
              "cores": cores, "rows": []}
    for n in (20_000, 100_000):
        m = tank(n)
        row = {"n": m.n, "walls": m.n_walls}
        for threads in sorted({1, cores}):
            driver.set_threads(threads)
            row[f"rate_{threads}t"] = round(rate(m, a.repeats))
        row["thread_ratio"] = round(row[f"rate_{cores}t"] / row["rate_1t"], 2)
        print(f"N = {m.n:>7} (+{m.n_walls} wall):  " + "  ".join(
            f"{t} thr {row[f'rate_{t}t']:.3g}/s" for t in sorted({1, cores}))
              + f"  ratio {row['thread_ratio']}")
        report["rows"].append(row)
    driver.set_threads(cores)
    m = tank(100_000)
    m.advance(1)
    passes = pass_times(m, a.repeats)
    total = sum(passes.values())
    report["passes_1e5"] = {k: round(v * 1e3, 3) for k, v in passes.items()}
    print("passes at 1e5 (ms): " + ", ".join(f"{k} {v * 1e3:.2f} ({v / total:.0%})"
                                             for k, v in passes.items()))
    kernels = {}
    for kernel in ("wendland", "cubic", "gaussian", "poly6_spiky"):
        km = tank(20_000, kernel)
        driver.set_threads(cores)
        kernels[kernel] = round(rate(km, a.repeats))
    report["kernels_2e4"] = kernels
    print("kernels at 2e4: " + ", ".join(f"{k} {v:.3g}/s" for k, v in kernels.items()))
    report["dam_break"] = [dam_break(a.dam_spacing, a.dam_time, t, cfl)
                           for cfl in (None, 0.25) for t in sorted({1, cores})]
    for d in report["dam_break"]:
        print(f"dam break dx = {d['spacing']}, cfl {d['cfl']}, {d['threads']} thr: "
              f"{d['fluid']} fluid + {d['walls']} wall, "
              f"{d['steps']} steps to t = {d['simulated_s']:.2f} s in {d['wall_s']} s -> "
              f"{d['wall_per_simulated_s']} s per simulated s "
              f"({d['particle_steps_per_s']:.3g} particle-steps/s)")
    w = report["walls"] = walls_rates(a.repeats)
    print(f"walls, N = {w['n']}, 1 thr: cavity {w['cavity_1t']:.3g}/s, tank "
          f"{w['tank_1t']:.3g}/s (cavity / tank {w['cavity_over_tank']}); tank with a wall "
          f"velocity {w['tank_wall_velocity_1t']:.3g}/s ({w['wall_velocity_over_static']} of "
          f"static)")
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
