"""The cost estimator (`sphcli run --dry-run`) and the cost guard."""

from __future__ import annotations

import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphcli.cost.bench import model_bytes, pool_document
from sphcli.cost.estimate import (
    TIME_LIMIT_S,
    estimate,
    guard_problem,
    human_seconds,
    lattice_neighbours,
)
from sphcli.models import load_scenario, validate_document
from sphcli.numerics.measures import neighbour_counts
from sphcli.run import driver
from tests.helpers import invoke_caught as invoke

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
POOL = ROOT / "scenarios" / "pool_100k.toml"
TANK = ROOT / "scenarios" / "validation" / "hydrostatic.toml"
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"

# 1e6 particles, every one within everyone's radius
EVERYONE = """\
[simulation]
steps = 100

[domain]
size = [6240.0, 400.0]

[[fluid]]
region = [0.0, 0.0, 6200.0, 387.5]
spacing = 1.55

[ddr]
radius = 10000.0
"""




def test_lattice_neighbours():
    assert lattice_neighbours(1.0, 1.5) == 8          # the 3 x 3 ring
    assert lattice_neighbours(1.55, 6.0) == 44
    assert lattice_neighbours(1.0, 1.5, 3, 3) == pytest.approx(40 / 9)  # edges have fewer
    assert lattice_neighbours(1.0, 100.0, 10, 10) == 99  # everyone


@pytest.mark.parametrize("doc", [
    pool_document(3000), pool_document(3000, precision="float32"),
    {"simulation": {"steps": 1}, "fluid": [{"region": [10.0, 0.0, 40.0, 20.0], "spacing": 1.5}],
     "obstacles": [{"shape": "circle", "center": [70.0, 10.0], "radius": 5.0}],
     "interactions": [{"kind": "repel", "center": [50.0, 50.0], "radius": 10.0}]},
], ids=["float64", "float32", "obstacle_pointer"])
def test_memory_estimate_is_the_measured_model_arrays(doc):
    sc = validate_document(doc, "t").scenario
    est = estimate(sc, 1)
    model = driver.build_model(sc)
    assert est.n == model.n
    assert est.memory_bytes == model_bytes(model)


@pytest.mark.parametrize("path", [TANK, DAM], ids=["hydrostatic", "dam_break"])
def test_wcsph_memory_and_wall_particles(path):
    sc = load_scenario(path, [("simulation.spacing", 0.05)]).scenario
    est = estimate(sc, 1)
    model = driver.build_model(sc)
    assert (est.n, est.n_walls) == (model.n, model.n_walls)
    assert est.memory_bytes == model_bytes(model)


def test_neighbour_estimate_matches_the_initial_lattice():
    sc = validate_document(pool_document(3000), "t").scenario
    model = driver.build_model(sc)
    measured = neighbour_counts(model.frame([]).position, sc.ddr.radius).mean()
    assert estimate(sc, 1).neighbours == pytest.approx(measured, rel=0.02)


def test_dry_run_prints_the_estimate_and_runs_nothing(tmp_path):
    r = invoke("run", POOL, "--dry-run", "--threads", 1, "-o", tmp_path / "p.h5")
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0] == f"{POOL}: estimate (nothing run)"
    assert lines[1] == "  particles: 100000 (model ddr), 200 steps x 4 sub-steps"
    assert lines[2] == "  neighbours per particle: 41.1 (lattice spacing 1.55, radius 6)"
    assert lines[3] == ("  memory: 20.9 MB (209 bytes per particle, model arrays besides "
                        "output); peak about 259 MB resident (with the interpreter and "
                        "libraries, frame and writer copies)")
    assert lines[4].startswith("  time: ") and "at 1 thread" in lines[4]
    assert lines[5] == ("  disk: 21 frames x 100000 particles x 6 values = 50.4 MB "
                        "uncompressed, about 29.2 MB compressed, and up to 17.6 MB of "
                        "checkpoints")
    assert lines[6] == "  guard: ok"
    assert not (tmp_path / "p.h5").exists()


def test_dry_run_of_a_wcsph_case():
    r = invoke("run", DAM, "--dry-run", "--threads", 1)
    assert r.exit_code == 0, r.output
    # h = 2 dx, the wcsph default since 2026-12-18 (1.3 dx before: 1518 wall particles in
    # 3 layers, support 0.052): 4 wall layers
    assert "  particles: 5000 + 2032 wall particles (model wcsph), " in r.output
    assert "kernel support 0.08)" in r.output


def test_time_estimate_is_the_right_order_of_magnitude(tmp_path):
    sc = load_scenario(THESIS, [("simulation.steps", 300)]).scenario
    driver.set_threads(1)
    cpu0 = time.process_time()
    res = driver.run(sc, [])
    cpu = time.process_time() - cpu0
    # the stepping's wall time, or the whole run's CPU time when that is less: on a shared
    # machine at load 15 the wall time was 5x the estimate, the one thread's CPU time is
    # not slowed by the others (it includes set-up, so it is only ever the larger one alone)
    measured = min(res.extra["step_time"], cpu)
    est = estimate(sc, 1).seconds
    # a busy shared machine slows the run, never the estimate: more room on that side
    assert measured / 5 < est < measured * 3, (est, measured, res.extra["step_time"], cpu)


def test_guard_refuses_everyone_everyones_neighbour_at_a_million(tmp_path):
    src = tmp_path / "everyone.toml"
    src.write_text(EVERYONE)
    out = tmp_path / "e.h5"
    r = invoke("run", src, "-o", out, "--threads", 1)
    assert r.exit_code == 2 and not out.exists()
    assert r.output == (f"error: {src}: estimated cost too high (1000000 particles x 1e+06 "
                        f"neighbours x 100 steps x 1 sub-steps: time 4.21 days > 24 h at 1 "
                        f"thread); pass --no-guard to run it anyway\n")
    r = invoke("run", src, "--dry-run", "--threads", 1)
    assert r.exit_code == 0
    assert r.output.splitlines()[-1].startswith("  guard: refused - estimated cost too high")


def test_guard_memory_limit():
    sc = validate_document(tomllib.loads(EVERYONE), "t").scenario
    est = estimate(sc, 1)
    est.seconds_1 = 1.0
    assert guard_problem(est, ram=1e12) is None
    assert guard_problem(est, ram=1e8) == (
        "estimated cost too high (1000000 particles x 1e+06 neighbours x 100 steps x 1 "
        "sub-steps: peak memory 656 MB > 80% of 100 MB RAM); pass --no-guard to run it anyway")


def test_no_guard_lets_a_refused_scenario_through_to_the_run(tmp_path):
    # stiffness 1e4 with 500 particles: not absurd; the guard at a tiny limit is tested
    # above, here only that --no-guard skips it (the run diverges at step 1, quickly)
    src = tmp_path / "e.toml"
    src.write_text(EVERYONE.replace("radius = 10000.0", "radius = 10000.0\nstiffness = 1e4")
                   .replace("[0.0, 0.0, 6200.0, 387.5]", "[0.0, 0.0, 31.0, 31.0]"))
    r = invoke("run", src, "-o", tmp_path / "e.h5", "--no-guard", "-q", "--threads", 1)
    assert r.exit_code == 3 and r.output.startswith("diverged at step 1:")


def test_human_seconds():
    assert human_seconds(TIME_LIMIT_S) == "24 h"
    assert human_seconds(30) == "30 s" and human_seconds(90) == "1.5 min"
    assert human_seconds(np.inf) == "forever"


def test_sweep_members_pass_the_guard_before_anything_is_written(tmp_path):
    src = tmp_path / "everyone.toml"
    src.write_text(EVERYONE)
    out = tmp_path / "sw"
    r = invoke("sweep", src, "--vary", "ddr.stiffness=0.005,0.01", "-o", out, "--threads", 1)
    assert r.exit_code == 2 and not out.exists()
    assert r.output.startswith(f"error: {src} (stiffness=0.005): estimated cost too high (")
