"""`sphcli bench`: throughput of the thesis model at several sizes and thread counts,
neighbours per particle, memory per particle and compile time (cold and cached).

Machines are shared and noisy: each figure is the median of repeated timings, and thread
scaling is reported as a ratio measured in the same run.
"""

from __future__ import annotations

import datetime
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from sphcli.errors import EXIT_FAILED, SphcliError
from sphcli.models import REGISTRY, spec_of, validate_document
from sphcli.scenario import bundled
from sphcli.scenario.schema import MAX_PARTICLES

# `sphcli bench --sizes/--threads` bounds: a one-particle pool falls to the floor and
# diverges (measured), a scene is at most MAX_PARTICLES; threads beyond the cores are
# clamped by driver.set_threads, 1024 only refuses nonsense
MIN_SIZE, MAX_SIZE = 2, MAX_PARTICLES
MAX_THREADS = 1024


class BenchError(SphcliError):
    """A benchmark that could not be measured (its pool diverged): exit 1, one line."""

    exit_code = EXIT_FAILED


def bench_spec():
    """The benchmarked model: the default model (the first registered)."""
    return REGISTRY.specs()[0]


def pool_document(n: int, substeps: int = 1, precision: str = "float64") -> dict:
    """The benchmarked model's resting scene of about n particles
    (ModelSpec.benchmark_document)."""
    return bench_spec().benchmark_document(n, substeps, precision)


def model_bytes(model) -> int:
    return sum(v.nbytes for v in vars(model).values() if isinstance(v, np.ndarray))


def time_model(n: int, threads: int, repeats: int, target_work: float = 2e7,
               precision: str = "float64") -> dict:
    from sphcli.numerics.measures import neighbour_counts
    from sphcli.run import driver

    driver.set_threads(threads)
    sc = validate_document(pool_document(n, precision=precision), "bench").scenario
    model = driver.build_model(sc)
    model.advance(1)
    steps = max(2, int(target_work / model.n))
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        div = model.advance(steps)
        dt = time.perf_counter() - t0
        if div is not None:
            raise BenchError(f"bench: the pool of {model.n} particles diverged "
                             f"({div.message.splitlines()[0]})")
        rates.append(model.n * steps / dt)
    nbr = neighbour_counts(model.frame([]).position, spec_of(sc).reach(sc))
    return {"n": model.n, "threads": threads, "precision": precision,
            "particle_steps_per_s": statistics.median(rates), "repeats": repeats,
            "steps_per_repeat": steps, "neighbours_per_particle": float(nbr.mean()),
            "bytes_per_particle": model_bytes(model) / model.n}


_PROBE = """
import time; t0 = time.perf_counter()
from sphcli.cost.bench import pool_document
from sphcli.models import validate_document
from sphcli.run.driver import build_model
m = build_model(validate_document(pool_document(500), "probe").scenario)
m.advance(1)
print(time.perf_counter() - t0)
"""


def compile_times() -> dict:
    """Import + first step in a fresh process: with an empty cache, then with it warm."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = {}
        for label in ("cold", "cached"):
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                                 text=True, check=True)
            out[f"{label}_process_s"] = time.perf_counter() - t0
            out[f"{label}_to_first_step_s"] = float(res.stdout.strip().splitlines()[-1])
        return out


def small_scene_rate(repeats: int = 5) -> dict:
    """The thesis scenario (500 particles, 4 sub-steps) in sub-steps per second with the
    default thread count, including the per-call Python overhead of a run."""

    from sphcli.models import load_scenario
    from sphcli.run import driver

    path = bundled.resolve("thesis")
    sc = load_scenario(path, [("simulation.steps", 500)]).scenario
    threads = driver.set_threads(None)
    rates = []
    for _ in range(repeats):
        res = driver.run(sc, [])
        rates.append(res.steps_done * sc.simulation.substeps / res.extra["step_time"])
    return {"n": 500, "threads": threads, "substeps_per_s": statistics.median(rates)}


def output_cost(n: int = 100_000, steps: int = 40, repeats: int = 11) -> dict:
    """The 1e5 pool with a frame written every 10th step vs. no output, interleaved runs.

    Two measures: the difference of the median wall times (what a user sees, but on a
    shared machine the noise of two ~1 s runs is +-10 %), and the time spent inside the
    output path itself - frame extraction (model.frame) plus the writer (H5MDWriter.write:
    copy, compression, flushes) - over the whole run, timed in the same runs."""
    import shutil

    from sphcli.io.h5md import H5MDWriter
    from sphcli.run import driver
    from sphcli.run.runner import run_to_file
    from sphcli.scenario.loader import LoadedScenario

    doc = pool_document(n)
    doc["simulation"].update({"steps": steps, "output_every": 10})
    loaded = validate_document(doc, "bench")
    tmp = tempfile.mkdtemp()
    with_out, without, inside = [], [], []
    spent = [0.0]

    def timed(fn):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - t0
        return wrapper

    model_cls = type(driver.build_model(loaded.scenario))
    originals = (H5MDWriter.write, model_cls.frame)
    try:
        for k in range(repeats):
            t0 = time.perf_counter()
            driver.run(loaded.scenario, [])
            without.append(time.perf_counter() - t0)
            H5MDWriter.write, model_cls.frame = timed(originals[0]), timed(originals[1])
            spent[0] = 0.0
            t0 = time.perf_counter()
            run_to_file(LoadedScenario(loaded.scenario, "bench"), f"{tmp}/o{k}.h5", xdmf=False)
            wall = time.perf_counter() - t0
            H5MDWriter.write, model_cls.frame = originals
            with_out.append(wall)
            inside.append(spent[0] / wall)
    finally:
        H5MDWriter.write, model_cls.frame = originals
        shutil.rmtree(tmp)
    a, b = statistics.median(with_out), statistics.median(without)
    return {"n": n, "steps": steps, "output_every": 10, "repeats": repeats,
            "with_output_s": a, "without_s": b, "output_fraction": (a - b) / a,
            "inside_output_fraction": statistics.median(inside)}


def float32_deviation(steps: int = 200) -> dict:
    """float32 vs float64 on the thesis scenario: position difference after `steps`."""

    from sphcli.models import load_scenario
    from sphcli.run import driver

    path = bundled.resolve("thesis")
    out = {}
    for prec in ("float64", "float32"):
        m = driver.build_model(load_scenario(path, [("simulation.precision", prec)]).scenario)
        m.advance(steps)
        out[prec] = m.frame(["density"])
    dx = np.linalg.norm(out["float32"].position - out["float64"].position, axis=1)
    return {"steps": steps, "max_position_diff": float(dx.max()),
            "median_position_diff": float(np.median(dx)),
            "mean_density_float64": out["float64"].observables["mean_density"],
            "mean_density_float32": out["float32"].observables["mean_density"]}


def run_bench(sizes: list[int], threads: list[int], quick: bool = False, echo=print) -> dict:
    repeats = 3 if quick else 5
    rows = []
    echo(f"{'N':>9} {'threads':>7} {'particle-steps/s':>17} {'neighbours':>10} {'bytes/particle':>14}")
    for n in sizes:
        for t in threads:
            r = time_model(n, t, repeats, target_work=5e6 if quick else 2e7)
            rows.append(r)
            echo(f"{r['n']:>9} {t:>7} {r['particle_steps_per_s']:>17.3g} "
                 f"{r['neighbours_per_particle']:>10.1f} {r['bytes_per_particle']:>14.0f}")
    by = {(r["n"], r["threads"]): r["particle_steps_per_s"] for r in rows}
    scaling = {}
    if len(threads) > 1:
        lo, hi = min(threads), max(threads)
        for r in rows:
            if r["threads"] == hi and (r["n"], lo) in by:
                scaling[str(r["n"])] = by[(r["n"], hi)] / by[(r["n"], lo)]
        echo("thread scaling " + ", ".join(f"N={k}: {v:.2f}x" for k, v in scaling.items()))
    prec_rows = []
    for prec in ("float64", "float32"):
        prec_rows.append(time_model(100_000 if not quick else 10_000, max(threads), repeats,
                                    target_work=5e6 if quick else 2e7, precision=prec))
    ratio32 = prec_rows[1]["particle_steps_per_s"] / prec_rows[0]["particle_steps_per_s"]
    echo(f"precision at N={prec_rows[0]['n']}: float64 {prec_rows[0]['particle_steps_per_s']:.3g}, "
         f"float32 {prec_rows[1]['particle_steps_per_s']:.3g} particle-steps/s ({ratio32:.2f}x)")
    dev = float32_deviation(50 if quick else 200)
    echo(f"float32 vs float64, thesis scenario after {dev['steps']} steps: max position "
         f"difference {dev['max_position_diff']:.3g} (median {dev['median_position_diff']:.3g}); "
         f"mean density {dev['mean_density_float64']:.4f} vs {dev['mean_density_float32']:.4f}")
    small = small_scene_rate(3 if quick else 5)
    echo(f"thesis scene (500 particles, {small['threads']} thread): "
         f"{small['substeps_per_s']:.0f} sub-steps/s")
    oc = output_cost(10_000 if quick else 100_000)
    echo(f"output every 10th frame at N={oc['n']}: {100 * oc['output_fraction']:.1f} % of the run "
         f"(median wall times, {oc['repeats']} interleaved runs each); time inside frame "
         f"extraction and writer: {100 * oc['inside_output_fraction']:.1f} % of the run")
    ct = compile_times()
    echo(f"compile: cold {ct['cold_to_first_step_s']:.1f} s to first step "
         f"(process {ct['cold_process_s']:.1f} s); cached {ct['cached_to_first_step_s']:.2f} s "
         f"(process {ct['cached_process_s']:.2f} s)")
    return {"date": datetime.date.today().isoformat(), "machine": platform.machine(),
            "cpu_count": os.cpu_count(), "rows": rows, "thread_scaling": scaling,
            "precision": prec_rows, "float32_over_float64": ratio32, "float32_deviation": dev,
            "small_scene": small, "output_cost": oc, "compile": ct}


_RSS_LAUNCHER = """
import os, subprocess, sys
p = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
_, status, usage = os.wait4(p.pid, 0)
print(os.waitstatus_to_exitcode(status), usage.ru_maxrss)
"""


def peak_rss(argv: list[str], env: dict | None = None, timeout: float = 600.0) -> tuple[int, int]:
    """(exit code, peak resident set size in bytes) of a command run to its end in a fresh
    process: the kernel's ru_maxrss of that child (os.wait4), what `sphcli run` really
    holds at its peak (interpreter, numpy, numba and its compiled code, h5py, the model,
    frame copies, writer and compression buffers). The command is started by a small
    launcher process: a child's ru_maxrss starts from the RSS of the process it was forked
    from, which must not be this (maybe large) one."""
    res = subprocess.run([sys.executable, "-c", _RSS_LAUNCHER, *argv], env=env,
                         capture_output=True, text=True, timeout=timeout, check=True)
    code, kb = res.stdout.split()
    return int(code), int(kb) * 1024  # Linux: ru_maxrss in kilobytes
