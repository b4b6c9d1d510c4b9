"""[randomize]: per-seed scenes, strict validation with the worst case, resolved scenarios
that do not draw again, the jitter stream untouched, and --seeds N giving N scenes."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphcli.errors import ScenarioError
from sphcli.io.compare import compare_files
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario, validate_document
from sphcli.run.runner import run_to_file
from sphcli.scenario.randomize import block_region
from sphcli.scenario.reading import dump_toml
from sphcli.sweep import expand, load_spec

ROOT = Path(__file__).resolve().parents[2]
SNAPSHOTS = ROOT / "tests" / "snapshots"
POOL = ROOT / "scenarios" / "datasets" / "ddr_pool.toml"

SCENE = """\
[simulation]
steps = 20
output_every = 10
seed = 3
substeps = 4

[domain]
size = [60.0, 40.0]

[[fluid]]
region = [20.0, 10.0, 35.0, 30.0]
count = 80
spacing = "rest"
jitter = 0.2

[ddr]
stiffness = 0.05
near_stiffness = 0.05

[[obstacles]]
shape = "rectangle"
region = [40.0, 0.0, 50.0, 5.0]

[[obstacles]]
shape = "circle"
center = [50.0, 25.0]
radius = 3.0

[randomize]
fluid_offset = { x = [-10.0, 10.0], y = [-5.0, 5.0] }
fluid_scale = [0.8, 1.2]
obstacle_offset = { x = [0.0, 5.0] }
velocity_amplitude = [0.1, 0.3]
"""


@pytest.fixture
def scene(tmp_path) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(SCENE)
    return p


def errors(path, *sets) -> list[str]:
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, list(sets))
    return exc.value.problems


def test_same_seed_same_scene_other_seed_other_scene(scene):
    a = load_scenario(scene).scenario
    b = load_scenario(scene).scenario
    c = load_scenario(scene, [("simulation.seed", 4)]).scenario
    assert a == b
    assert a.fluid[0].region != c.fluid[0].region
    assert a.obstacles[0].region != c.obstacles[0].region
    assert a.obstacles[1].center != c.obstacles[1].center
    assert a.fluid[0].velocity != c.fluid[0].velocity
    assert a.randomize.applied_seed == 3 and c.randomize.applied_seed == 4


def test_draws_stay_in_their_ranges(scene):
    base = tomllib.loads(SCENE)
    x0, y0, x1, y1 = base["fluid"][0]["region"]
    for seed in range(30):
        sc = load_scenario(scene, [("simulation.seed", seed)]).scenario
        rx0, ry0, rx1, ry1 = sc.fluid[0].region
        scale = (rx1 - rx0) / (x1 - x0)
        assert 0.8 <= scale <= 1.2 and abs((ry1 - ry0) / (y1 - y0) - scale) < 1e-12
        dx = 0.5 * (rx0 + rx1) - 0.5 * (x0 + x1)
        assert -10 <= dx <= 10 and -5 <= ry0 - y0 <= 5
        assert 0.1 <= float(np.hypot(*sc.fluid[0].velocity)) <= 0.3
        ox = sc.obstacles[0].region[0] - 40.0
        assert 0 <= ox <= 5 and sc.obstacles[0].region[1] == 0.0
        assert sc.obstacles[1].center[1] == 25.0 and 0 <= sc.obstacles[1].center[0] - 50.0 <= 5


def test_one_range_does_not_move_the_draws_of_another(scene):
    a = load_scenario(scene).scenario
    b = load_scenario(scene, [("randomize.velocity_amplitude", [0.2, 0.2])]).scenario
    assert a.fluid[0].region == b.fluid[0].region and a.obstacles == b.obstacles
    assert a.fluid[0].velocity != b.fluid[0].velocity


def test_scale_one_and_no_shift_is_the_region_bit_for_bit():
    region = [0.1, 0.7, 13.3, 9.9]
    assert block_region(region, 1.0, 0.0, 0.0) == region


def test_resolved_scenario_is_concrete_and_round_trips(scene):
    loaded = load_scenario(scene)
    again = validate_document(tomllib.loads(loaded.toml), "resolved")
    assert again.scenario == loaded.scenario and dump_toml(again.scenario) == loaded.toml
    assert again.scenario.fluid[0].region != tomllib.loads(SCENE)["fluid"][0]["region"]
    doc = tomllib.loads(loaded.toml)
    doc["simulation"]["seed"] = 9
    with pytest.raises(ScenarioError) as exc:
        validate_document(doc, "resolved.toml")
    assert exc.value.problems == [
        "resolved.toml: randomize.applied_seed: expected simulation.seed (9) = the seed this "
        "resolved scene was drawn for, got 3; start from the scenario with the [randomize] "
        "ranges to draw another seed"]


def test_range_and_type_errors_name_file_and_key(scene):
    assert errors(scene, ("randomize.fluid_scale", [1.2, 0.8])) == [
        f"{scene}: randomize.fluid_scale: expected [lo, hi] with lo <= hi, got [1.2, 0.8] "
        f"(set by --set)"]
    assert errors(scene, ("randomize.fluid_scale", [0.0, 1.0])) == [
        f"{scene}: randomize.fluid_scale: expected scales > 0, got lo = 0 (set by --set)"]
    assert errors(scene, ("randomize.velocity_amplitude", [-1.0, 1.0])) == [
        f"{scene}: randomize.velocity_amplitude: expected amplitudes >= 0, got lo = -1 "
        f"(set by --set)"]
    assert errors(scene, ("randomize.fluid_offset.z", [0.0, 1.0])) == [
        f"{scene}: randomize.fluid_offset.z: unknown key (set by --set)"]
    assert errors(scene, ("randomize.fluid_scale", [1.0])) == [
        f"{scene}: randomize.fluid_scale: expected at least 2 items, got 1 (set by --set)"]
    assert errors(scene, ("randomize.velocity_angle", "any")) == [
        f"{scene}: randomize.velocity_angle: expected an array, got \"any\" (set by --set)"]


def test_worst_case_checked_at_load_time(scene):
    assert errors(scene, ("randomize.fluid_offset.x", [-30.0, 0.0])) == [
        f"{scene}: randomize.fluid_offset: expected every drawn fluid block inside the domain "
        f"[0, 0, 60, 40], but fluid.0 can reach [-11.5, 5, 36.5, 39]; narrow fluid_offset / "
        f"fluid_scale or move fluid.0.region (set by --set)"]
    assert errors(scene, ("randomize.fluid_scale", [0.5, 1.0])) == [
        f"{scene}: randomize.fluid_scale: expected a smallest scale at which fluid.0 still holds "
        f"its 80 particles, got 0.5 (the region then holds 5 x 6 at spacing 1.443) (set by --set)"]
    assert errors(scene, ("randomize.obstacle_offset.x", [0.0, 15.0])) == [
        f"{scene}: randomize.obstacle_offset: expected every drawn obstacle inside the domain "
        f"[0, 0, 60, 40], but obstacles.{j} can reach {reach} (set by --set)"
        for j, reach in ((0, "[40, 0, 65, 5]"), (1, "[47, 22, 68, 28]"))]
    assert errors(scene, ("randomize.obstacle_offset.y", [0.0, 10.0])) == [
        f"{scene}: randomize: expected drawn fluid blocks clear of the obstacles, but fluid.0 "
        f"(can reach [8.5, 5, 46.5, 39]) and obstacles.0 (can reach [40, 0, 55, 15]) can "
        f"overlap; narrow the offsets (set by --set)"]


def test_randomised_geometry_is_written_into_the_output_file(scene, tmp_path):
    loaded = load_scenario(scene)
    out = tmp_path / "r.h5"
    assert run_to_file(loaded, out, threads=1, xdmf=False).status == "completed"
    with Trajectory(out) as tr:
        stored = tomllib.loads(tr.scenario_toml)
        x = tr.positions(0)
        rects = tr.rectangles
    assert stored["fluid"][0]["region"] == loaded.scenario.fluid[0].region
    assert stored["randomize"]["applied_seed"] == 3
    x0, y0, x1, y1 = loaded.scenario.fluid[0].region
    assert x[:, 0].min() >= x0 and x[:, 0].max() <= x1 and x[:, 1].min() >= y0
    assert rects[0].tolist() == loaded.scenario.obstacles[0].region


def test_jitter_stream_unchanged_snapshot_bit_identical(tmp_path):
    """A [randomize] table that draws nothing new leaves the regression snapshot's run
    bitwise as stored (the geometry stream is not the jitter stream)."""
    doc = tomllib.loads((SNAPSHOTS / "ddr_small.toml").read_text())
    doc["randomize"] = {"fluid_scale": [1.0, 1.0], "velocity_amplitude": [0.0, 0.0]}
    loaded = validate_document(doc, "ddr_small.toml")
    assert loaded.scenario.fluid[0].region == doc["fluid"][0]["region"]
    out = tmp_path / "fresh.h5"
    assert run_to_file(loaded, out, threads=2, xdmf=False).status == "completed"
    diffs = compare_files(out, SNAPSHOTS / "ddr_small.h5", rtol=0.0, atol=0.0)
    assert diffs and all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


def test_sweep_seeds_give_distinct_scenes(scene):
    members = expand(load_spec(scene, seeds=6))
    assert [m.seed for m in members] == [3, 4, 5, 6, 7, 8]
    regions = {tuple(tomllib.loads(m.toml)["fluid"][0]["region"]) for m in members}
    assert len(regions) == 6 and len({m.run_id for m in members}) == 6
    again = expand(load_spec(scene, seeds=6))
    assert [m.toml for m in again] == [m.toml for m in members]


def test_shipped_dataset_pool_is_valid_for_every_seed_and_runs(tmp_path):
    regions = set()
    for seed in range(1, 41):
        sc = load_scenario(POOL, [("simulation.seed", seed)]).scenario
        x0, y0, x1, y1 = sc.fluid[0].region
        assert 0 <= x0 < x1 <= 120 and 0 <= y0 < y1 <= 80 and sc.fluid[0].count == 256
        regions.add((x0, y0, x1, y1))
    assert len(regions) == 40
    out = tmp_path / "pool.h5"
    loaded = load_scenario(POOL, [("simulation.steps", 3)])
    assert run_to_file(loaded, out, threads=1, xdmf=False).status == "completed"
