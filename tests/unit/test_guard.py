"""The cost guard (sphcli/cost/estimate.py): estimates against measured runs where that is
cheap (wall particles' step time, steps and frames of a tiny output interval, the peak
RSS of real processes), and the refusals (disk, resume, sweep sizes, bench options), each
one line with exit 2."""

from __future__ import annotations

import collections
import importlib
import math
import sys
import time
import tomllib

import pytest
import tomli_w

import sphcli.cost.estimate as estimate_module
from sphcli.cost.bench import model_bytes, peak_rss, pool_document
from sphcli.cost.estimate import estimate, resume_estimate
from sphcli.models import validate_document
from sphcli.run import driver
from sphcli.run.runner import run_to_file
from tests.helpers import invoke_caught as invoke
from tests.helpers import write_tiny

Usage = collections.namedtuple("Usage", "total used free")
expand_module = importlib.import_module("sphcli.sweep.expand")  # (the attribute is the function)


def wcsph_doc(width, height, dx, t_end=10.0, steps=None, interval=1.0, fluid=0.2):
    doc = {"simulation": {"model": "wcsph", "spacing": dx, "t_end": t_end},
           "domain": {"size": [width, height]},
           "fluid": [{"region": [0.0, 0.0, fluid, fluid]}],
           "output": {"interval": interval},
           # the terms these estimates were measured with (the defaults until 2026-12-18:
           # summation density, h = 1.3 dx; at h = 2 dx the strip's fluid is no longer a
           # fiftieth of a step)
           "sph": {"density": "summation", "h_factor": 1.3}}
    if steps is not None:
        doc["simulation"]["steps"] = steps
    return doc


@pytest.fixture
def one_mb_free(monkeypatch):
    """The output's file system with 1 MB free."""
    monkeypatch.setattr(estimate_module.shutil, "disk_usage",
                        lambda path: Usage(10**12, 10**12 - 10**6, 10**6))


@pytest.fixture
def plenty_free(monkeypatch):
    """The output's file system with 1 PB free."""
    monkeypatch.setattr(estimate_module.shutil, "disk_usage",
                        lambda path: Usage(10**15, 0, 10**15))


@pytest.fixture
def validations(monkeypatch):
    """How many member scenarios the sweep expansion validates."""
    calls = []
    real = expand_module.validate_document

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(expand_module, "validate_document", counted)
    return calls


# --- estimates against measurements -------------------------------------------------------

def test_wall_particles_count_in_the_time_estimate():
    """400 fluid particles in a 200 m strip lined with 1.2e5 wall particles: the walls'
    pressure extrapolation and the grid's sort are nearly all of a step (the fluid alone
    would be estimated at a fiftieth of it)."""
    sc = validate_document(wcsph_doc(200.0, 0.4, 0.01), "strip").scenario
    est = estimate(sc, 1)
    driver.set_threads(1)
    model = driver.build_model(sc)
    assert (est.n, est.n_walls) == (model.n, model.n_walls)
    assert est.n == 400 and est.n_walls > 120_000
    assert est.memory_bytes == model_bytes(model)
    model.advance(2)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        model.advance(20)
        times.append((time.perf_counter() - t0) / 20)
    measured = min(times)
    per_step = est.seconds_1 / est.steps
    fluid_only = per_step - est.step_seconds
    assert fluid_only < per_step / 20
    # a busy shared machine slows the run, never the estimate: more room on that side
    assert measured / 5 < per_step < measured * 2, (per_step, measured)


@pytest.mark.parametrize("per_interval", [0.25, 2.5])
def test_a_tiny_output_interval_takes_a_step_per_frame(per_interval):
    """The step is shortened to land on every output time: an interval of a quarter dt is
    one step (and one frame), 2.5 dt three steps; the estimate counts them."""
    from sphcli.models.wcsph.spec import time_step

    doc = wcsph_doc(1.0, 1.3, 0.1, fluid=1.0)
    dt = time_step(validate_document(doc, "t").scenario)
    doc["simulation"]["t_end"] = 60 * per_interval * dt
    doc["output"]["interval"] = per_interval * dt
    sc = validate_document(doc, "tank").scenario
    est = estimate(sc, 1)
    driver.set_threads(1)
    res = driver.run(sc, [])
    assert res.status == "completed"
    assert est.frames == res.frames == 61
    assert est.steps == math.ceil(per_interval) * 60
    assert abs(est.steps - res.steps_done) <= 0.1 * res.steps_done, (est.steps, res.steps_done)
    values = est.values_per_particle
    assert est.disk_bytes == pytest.approx(61 * est.n * values * 4 + est.n_walls * 3 * 4)


def _rss_case(tmp_path, name, doc):
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(doc))
    code, rss = peak_rss([sys.executable, "-m", "sphcli", "run", str(path), "-o",
                          str(tmp_path / f"{name}.h5"), "--threads", "1", "-q", "--no-xdmf"])
    assert code == 0
    return estimate(validate_document(doc, name).scenario, 1).peak_bytes, rss


def test_peak_memory_is_the_measured_peak_rss(tmp_path):
    """ru_maxrss of real runs (a fresh process each): a tiny pool (what a run holds besides
    the scene), a 2e5-particle pool and 6e5 wcsph wall particles."""
    pool = pool_document(200_000)
    pool["simulation"].update(steps=2, output_every=1)
    tiny = pool_document(100)
    tiny["simulation"].update(steps=2, output_every=1)
    walls = wcsph_doc(1000.0, 0.4, 0.01, steps=2)
    # compile both variants first: a process that compiles holds ~20-50 MB more (LLVM), and
    # whether a case compiles would depend on what ran before it
    _rss_case(tmp_path, "warm_ddr", tiny)
    _rss_case(tmp_path, "warm_wcsph", wcsph_doc(2.0, 0.4, 0.01, steps=2))
    est0, rss0 = _rss_case(tmp_path, "tiny", tiny)
    for name, doc in (("pool", pool), ("walls", walls)):
        est, rss = _rss_case(tmp_path, name, doc)
        assert 0.85 < est / rss < 1.3, (name, est, rss)
        # what the scene adds to a run: machine-independent
        assert (est - est0) == pytest.approx(rss - rss0, rel=0.2), (name, est, rss, rss0)
    assert 0.8 < est0 / rss0 < 1.3


# --- refusals -----------------------------------------------------------------------------

def test_disk_is_guarded_against_the_free_space_of_the_output(tmp_path, one_mb_free):
    src = write_tiny(tmp_path)
    out = tmp_path / "t.h5"
    r = invoke("run", src, "-o", out, "--threads", 1)
    assert r.exit_code == 2 and not out.exists()
    assert r.output == (f"error: {src}: estimated cost too high (120 particles x 31.7 "
                        f"neighbours x 60 steps x 4 sub-steps: disk 1.04 MB (output with "
                        f"margin, checkpoints) > 1 MB free at {tmp_path}); pass --no-guard "
                        f"to run it anyway\n")
    r = invoke("run", src, "-o", out, "--dry-run", "--threads", 1)
    assert r.exit_code == 0 and r.output.splitlines()[-1].startswith(
        "  guard: refused - estimated cost too high (120 particles x 31.7 neighbours x 60 "
        "steps x 4 sub-steps: disk 1.04 MB")
    r = invoke("run", src, "-o", out, "--no-guard", "-q", "--threads", 1)
    assert r.exit_code == 0 and out.exists()


def test_disk_of_a_study_is_guarded_as_a_whole(tmp_path, one_mb_free):
    src = write_tiny(tmp_path)
    out = tmp_path / "trade"
    r = invoke("tradeoff", src, "--vary", "simulation.substeps=1,2", "-o", out, "--threads", 1)
    assert r.exit_code == 2 and not out.exists()
    assert r.output == (f"error: {src}: estimated cost of the sweep too high (2 members: "
                        f"disk 2.08 MB (output with margin, checkpoints) > 1 MB free at "
                        f"{tmp_path}); pass --no-guard to run it anyway\n")


def _interrupted(tmp_path, steps: int):
    """A tiny pool of `steps` steps stopped at step 20 (its checkpoint saved)."""
    src = write_tiny(tmp_path)
    src.write_text(src.read_text().replace("steps = 60", f"steps = {steps}"))
    loaded = validate_document(tomllib.loads(src.read_text()), str(src))
    out = tmp_path / "stopped.h5"
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 2

    driver.set_threads(1)
    res = run_to_file(loaded, out, threads=1, should_stop=stop, xdmf=False)
    assert res.status == "interrupted" and res.steps_done == 20
    return out


def test_resume_is_guarded_on_the_rest_of_the_run(tmp_path, plenty_free):
    out = _interrupted(tmp_path, 1_000_000_000)
    est = resume_estimate(out, 1)
    assert (est.start_step, est.steps) == (20, 1_000_000_000 - 20)
    r = invoke("resume", out, "--threads", 1)
    assert r.exit_code == 2
    assert r.output == (f"error: {out}: resuming at step 20: estimated cost too high (120 "
                        f"particles x 31.7 neighbours x 1e+09 steps x 4 sub-steps: time 5.49 "
                        f"days > 24 h at 1 thread); pass --no-guard to run it anyway\n")


def test_resume_guard_refuses_and_no_guard_resumes(tmp_path, monkeypatch):
    out = _interrupted(tmp_path, 60)
    est = resume_estimate(out, 1)
    assert (est.start_step, est.steps) == (20, 40)
    monkeypatch.setattr(estimate_module, "physical_memory", lambda: 1e8)
    r = invoke("resume", out, "--threads", 1, "-q")
    assert r.exit_code == 2
    assert r.output == (f"error: {out}: resuming at step 20: estimated cost too high (120 "
                        f"particles x 31.7 neighbours x 40 steps x 4 sub-steps: peak memory "
                        f"215 MB > 80% of 100 MB RAM); pass --no-guard to run it anyway\n")
    r = invoke("resume", out, "--threads", 1, "-q", "--no-guard")
    assert r.exit_code == 0, r.output
    assert resume_estimate(out, 1) is None  # complete: nothing left to guard


def test_sweep_size_is_refused_before_any_member_is_validated(tmp_path, validations):
    src = write_tiny(tmp_path)
    r = invoke("sweep", src, "--seeds", 1_000_000, "--dry-run")
    assert (r.exit_code, r.output) == (2, "error: --seeds 1000000: expected 1..100000\n")
    values = ",".join(f"{0.001 * (i + 1):g}" for i in range(400))
    r = invoke("sweep", src, "--vary", f"ddr.stiffness={values}", "--vary",
               f"ddr.gravity={values}", "--dry-run")
    assert (r.exit_code, r.output) == (
        2, "error: --vary: 160000 members; at most 100000 allowed\n")
    r = invoke("sweep", src, "--vary", f"ddr.stiffness={values}", "--seeds", 300, "--dry-run")
    assert (r.exit_code, r.output) == (
        2, "error: --vary: 120000 members (400 points x 300 seeds); at most 100000 allowed\n")
    assert validations == []


def test_sweep_totals_are_estimated_from_one_member(tmp_path, validations, plenty_free):
    """20,000 seeds of a 100,000-step member (10,000 frames each): refused on its total
    time after validating one member, not 20,000."""
    src = write_tiny(tmp_path)
    args = ["sweep", src, "--seeds", 20_000, "--set", "simulation.steps=100000", "--dry-run",
            "-o", tmp_path / "sw"]
    r = invoke(*args, "--threads", 1)
    assert (r.exit_code, r.output) == (
        2, f"error: {src}: estimated cost of the sweep too high (20000 members: time 11 days "
           f"> 24 h at 1 member at once); pass --no-guard to run it anyway\n")
    r = invoke(*args, "--threads", 1, "--jobs", 2)
    assert (r.exit_code, r.output) == (
        2, f"error: {src}: estimated cost of the sweep too high (20000 members: time 5.49 days "
           f"> 24 h at 2 members at once); pass --no-guard to run it anyway\n")
    assert len(validations) <= 4  # the sampled member (expand, then its estimate), twice


def test_sweep_disk_total_from_one_member(tmp_path, validations, one_mb_free):
    src = write_tiny(tmp_path)
    r = invoke("sweep", src, "--seeds", 50_000, "--dry-run", "-o", tmp_path / "sw",
               "--threads", 1)
    assert (r.exit_code, r.output) == (
        2, f"error: {src}: estimated cost of the sweep too high (50000 members: disk 52.1 GB "
           f"(output with margin, checkpoints) > 1 MB free at {tmp_path}); pass --no-guard "
           f"to run it anyway\n")
    assert len(validations) <= 2


@pytest.mark.parametrize("option, value, message", [
    ("--sizes", "-5", "--sizes -5: expected comma-separated particle counts from 2 to "
                      "20000000, got -5"),
    ("--sizes", "1000,0", "--sizes 1000,0: expected comma-separated particle counts from 2 "
                          "to 20000000, got 0"),
    ("--sizes", "1.5", "--sizes 1.5: expected comma-separated particle counts from 2 to "
                       "20000000, got 1.5"),
    ("--sizes", "1e400", "--sizes 1e400: expected comma-separated particle counts from 2 to "
                         "20000000, got 1e400"),
    ("--sizes", "nan", "--sizes nan: expected comma-separated particle counts from 2 to "
                       "20000000, got nan"),
    ("--sizes", "1e9", "--sizes 1e9: expected comma-separated particle counts from 2 to "
                       "20000000, got 1e9"),
    ("--sizes", ",", "--sizes ',': expected comma-separated particle counts, got none"),
    ("--threads", "0", "--threads 0: expected comma-separated thread counts from 1 to 1024, "
                       "got 0"),
    ("--threads", "1,x", "--threads 1,x: expected comma-separated thread counts from 1 to "
                         "1024, got x"),
])
def test_bench_refuses_bad_sizes_and_threads(option, value, message):
    r = invoke("bench", option, value)
    assert (r.exit_code, r.output) == (2, f"error: {message}\n")
