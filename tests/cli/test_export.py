"""`sphcli export`: every dataset is read back exactly as its loader reads it
(LagrangeBench's H5Dataset with h5py, GNS's load_npz_data with numpy), statistics are
recomputed here the way the published generator does, and every refusal is one line, exit 2,
with nothing written."""

from __future__ import annotations

import importlib.util
import json
import shutil
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.export import Statistics, parse_split, seed_counts, split_by_seed
from sphcli.io.reader import Trajectory
from sphcli.sweep import expand, load_spec, read_manifest, run_sweep
from tests.helpers import invoke

# 60 particles, 40 steps, a frame every 10 steps: 5 frames, a few ms per member.
TINY = """\
[simulation]
steps = 40
output_every = 10
seed = 1
substeps = 2

[domain]
size = [40.0, 30.0]

[[fluid]]
region = [12.0, 10.0, 26.0, 24.0]
count = 60
spacing = "rest"
jitter = 0.2

[ddr]
stiffness = 0.02
near_stiffness = 0.04

[[obstacles]]
shape = "rectangle"
region = [28.0, 0.0, 34.0, 4.0]

[randomize]
fluid_offset = { x = [-6.0, 2.0], y = [-4.0, 4.0] }
fluid_scale = [0.9, 1.1]
obstacle_offset = { x = [-2.0, 2.0] }
velocity_amplitude = [0.0, 0.2]

[output]
fields = ["velocity"]
"""

# eight seeds, and a ninth member that diverges at once (k = 50)
SWEEP = """\
base = "tiny.toml"
description = "export test pool"

[[series]]
name = "pool"
vary = { "simulation.seed" = [1, 2, 3, 4, 5, 6, 7, 8] }

[[series]]
name = "bad"
vary = { "ddr.stiffness" = [50.0] }
set = { "simulation.seed" = 9 }
"""
GRAVITY = 0.00981
SPLITS = ("train", "valid", "test")




@pytest.fixture(scope="module")
def pool(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("pool")
    (d / "tiny.toml").write_text(TINY)
    (d / "sweep.toml").write_text(SWEEP)
    spec = load_spec(d / "sweep.toml")
    out = d / "sweep"
    outcome = run_sweep(expand(spec), out, source=spec.source, description=spec.description,
                        threads=1, contact_sheet=False)
    assert [r["status"] for r in outcome.failed] == ["diverged"]
    return out


@pytest.fixture
def sweep_copy(pool, tmp_path) -> Path:
    dst = tmp_path / "sweep"
    shutil.copytree(pool, dst)
    return dst


def members(sweep: Path) -> list[dict]:
    return read_manifest(sweep)["members"]


def usable(sweep: Path) -> list[dict]:
    return sorted((m for m in members(sweep) if m["status"] == "completed"),
                  key=lambda m: (m["seed"], m["run_id"]))


def diverged(sweep: Path) -> dict:
    return next(m for m in members(sweep) if m["status"] != "completed")


def member_positions(sweep: Path, row: dict) -> np.ndarray:
    with Trajectory(sweep / row["path"]) as tr:
        return np.stack([tr.positions(k) for k in range(tr.n_frames)]).astype(np.float32)


def published_statistics(trajectories) -> dict:
    """The LagrangeBench generator's two passes: per-trajectory means averaged; then the
    per-trajectory mean squared deviation from that mean, averaged, square-rooted."""
    vel_means, acc_means = [], []
    for r in trajectories:
        v = np.diff(r.astype(np.float64), axis=0)
        vel_means.append(v.mean((0, 1)))
        acc_means.append(np.diff(v, axis=0).mean((0, 1)))
    vm, am = np.mean(vel_means, 0), np.mean(acc_means, 0)
    vel_sq, acc_sq = [], []
    for r in trajectories:
        v = np.diff(r.astype(np.float64), axis=0)
        vel_sq.append(np.square(v - vm).mean((0, 1)))
        acc_sq.append(np.square(np.diff(v, axis=0) - am).mean((0, 1)))
    vs, as_ = np.sqrt(np.mean(vel_sq, 0)), np.sqrt(np.mean(acc_sq, 0))
    vs, as_ = np.where(vs < 1e-7, 1, vs), np.where(as_ < 1e-7, 1, as_)
    return {"vel_mean": vm, "vel_std": vs, "acc_mean": am, "acc_std": as_}


def read_lagrangebench_split(path: Path):
    """As lagrangebench.data.H5Dataset: keys in file order, the sequence length from
    "00000/position", then (position, particle_type) per trajectory."""
    with h5py.File(path, "r") as f:
        keys = list(f.keys())
        sequence_length = f["00000/position"].shape[0]
        trajs = [(f[k]["position"][:], f[k]["particle_type"][:], f[k]["position"]) for k in keys]
        info = [(ds.dtype, ds.compression) for _, _, ds in trajs]
        trajs = [(p, t) for p, t, _ in trajs]
    return keys, sequence_length, trajs, info


def test_lagrangebench_export_reads_back_as_the_loader_does(pool, tmp_path):
    r = invoke("export", pool, "--format", "lagrangebench", "-o", tmp_path / "ds")
    assert r.exit_code == 0, r.output
    bad = diverged(pool)
    assert r.stderr.splitlines() == [
        f"excluded {bad['run_id']} (seed 9, diverged): {bad['error']}"]
    good = usable(pool)
    n = 60
    name = f"2D_DDR_{n}_5every10"
    assert r.stdout.startswith(f"wrote lagrangebench dataset {tmp_path / 'ds' / name}: train 4, "
                               f"valid 2, test 2 trajectories of 5 frames, 60 particles, ")
    assert r.stdout.rstrip().endswith("MB; 1 excluded")
    ds = tmp_path / "ds" / name
    assert sorted(p.name for p in ds.iterdir()) == ["README.md", "force.py", "metadata.json",
                                                    "test.h5", "train.h5", "valid.h5"]
    meta = json.loads((ds / "metadata.json").read_text())
    for key in ("dim", "dt", "write_every", "dx", "bounds", "periodic_boundary_conditions",
                "default_connectivity_radius", "num_particles_max", "vel_mean", "vel_std",
                "acc_mean", "acc_std", "case", "solver", "t_end", "viscosity",
                "g_ext_magnitude", "sequence_length_train", "sequence_length_test",
                "num_trajs_train", "num_trajs_test"):
        assert key in meta, key
    assert meta["dim"] == 2 and meta["dt"] == 1.0 and meta["write_every"] == 10
    assert meta["case"] == "DDR" and meta["num_particles_max"] == n
    assert meta["periodic_boundary_conditions"] == [False, False]
    assert meta["bounds"] == [[-6.0, 46.0], [-6.0, 36.0]]  # box plus one radius
    assert meta["sequence_length_train"] == 4 and meta["num_trajs_train"] == 4
    assert meta["excluded_members"] == [bad["run_id"]]
    from sphcli.models import load_scenario
    from sphcli.models.ddr.spec import nominal_spacing

    dx = nominal_spacing(load_scenario(pool / good[0]["scenario"]).scenario)
    assert meta["dx"] == pytest.approx(dx, rel=1e-12)
    assert meta["default_connectivity_radius"] == pytest.approx(1.45 * dx, rel=1e-2)
    by_split = {"train": good[:4], "valid": good[4:6], "test": good[6:]}
    everything = []
    for split in SPLITS:
        keys, seq_len, trajs, info = read_lagrangebench_split(ds / f"{split}.h5")
        assert keys == [f"{i:05d}" for i in range(len(by_split[split]))]
        assert seq_len == 5
        for (pos, ptype), (dtype, comp), row in zip(trajs, info, by_split[split]):
            assert pos.dtype == np.float32 and dtype == np.float32 and comp == "gzip"
            assert pos.shape == (5, n, 2) and ptype.dtype == np.int64 and ptype.shape == (n,)
            assert np.all(ptype == 0)
            np.testing.assert_array_equal(pos, member_positions(pool, row))
            (lo_x, hi_x), (lo_y, hi_y) = meta["bounds"]
            assert pos[..., 0].min() >= lo_x and pos[..., 0].max() <= hi_x
            assert pos[..., 1].min() >= lo_y and pos[..., 1].max() <= hi_y
            everything.append(pos[:, ptype == 0])
    expected = published_statistics(everything)
    for key, value in expected.items():
        np.testing.assert_allclose(meta[key], value, rtol=0, atol=1e-6)
    spec = importlib.util.spec_from_file_location("force_module", ds / "force.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    force = np.asarray(module.force_fn(np.array([10.0, 5.0])))
    assert force.shape == (2,) and force.tolist() == pytest.approx([0.0, -GRAVITY])
    card = (ds / "README.md").read_text()
    assert bad["run_id"] in card and "| train | 4 | 5 | 60 | 1-4 |" in card
    assert "fluid_scale = [0.9, 1.1]" in card  # the generating scenario with its ranges
    assert "export test pool" in card and "vel_std" in card


def test_gns_export_loads_with_allow_pickle(pool, tmp_path):
    out = tmp_path / "gns"
    r = invoke("export", pool, "--format", "gns", "-o", out, "-q")
    assert r.exit_code == 0 and r.stdout == ""
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "metadata.json", "test.npz",
                                                     "train.npz", "valid.npz"]
    meta = json.loads((out / "metadata.json").read_text())
    for key in ("bounds", "sequence_length", "default_connectivity_radius", "dim", "dt",
                "vel_mean", "vel_std", "acc_mean", "acc_std"):
        assert key in meta, key
    assert meta["dt"] == 10.0 and meta["sequence_length"] == 4 and meta["dim"] == 2
    good = usable(pool)
    by_split = {"train": good[:4], "valid": good[4:6], "test": good[6:]}
    everything = []
    for split in SPLITS:
        with np.load(out / f"{split}.npz", allow_pickle=True) as f:   # gns load_npz_data
            data = f["gns_data"]
        assert data.dtype == object and len(data) == len(by_split[split])
        for (positions, ptype), row in zip(data, by_split[split]):
            assert positions.dtype == np.float32 and positions.shape == (5, 60, 2)
            assert ptype.shape == (60,) and np.all(ptype == 5)
            np.testing.assert_array_equal(positions, member_positions(pool, row))
            everything.append(positions)
    assert data[0][0].shape[-1] == 2  # the loader's dimension
    expected = published_statistics(everything)
    for key, value in expected.items():
        np.testing.assert_allclose(meta[key], value, rtol=0, atol=1e-6)


def add_walls(path: Path, walls: np.ndarray) -> None:
    """What a solver with boundary particles writes: a time-independent wall group."""
    with h5py.File(path, "a") as f:
        g = f.create_group("particles/walls")
        box = g.create_group("box")
        box.attrs["dimension"] = np.int32(3)
        box.attrs["boundary"] = np.array([b"none"] * 3, dtype="S4")
        w3 = np.zeros((walls.shape[0], 3), np.float32)
        w3[:, :2] = walls
        g.create_dataset("position", data=w3)


def test_wall_particles_are_kinematic_and_repeat_every_frame(sweep_copy, tmp_path):
    walls = np.stack([np.linspace(-2.0, 42.0, 23), np.full(23, -8.0)], axis=1)
    for row in usable(sweep_copy):
        add_walls(sweep_copy / row["path"], walls)
    r = invoke("export", sweep_copy, "--format", "lagrangebench", "-o", tmp_path / "lb")
    assert r.exit_code == 0, r.output
    ds = tmp_path / "lb" / "2D_DDR_83_5every10"
    meta = json.loads((ds / "metadata.json").read_text())
    assert meta["num_particles_max"] == 83
    assert meta["bounds"] == [[-6.0, 46.0], [-8.0, 36.0]]  # the walls lie below the margin
    keys, _, trajs, _ = read_lagrangebench_split(ds / "train.h5")
    pos, ptype = trajs[0]
    assert pos.shape == (5, 83, 2)
    assert ptype.tolist() == [0] * 60 + [1] * 23
    for t in range(5):
        np.testing.assert_array_equal(pos[t, 60:], walls.astype(np.float32))
    fluid_only = [tr[0][:, tr[1] == 0] for split in SPLITS
                  for tr in read_lagrangebench_split(ds / f"{split}.h5")[2]]
    expected = published_statistics(fluid_only)
    for key, value in expected.items():
        np.testing.assert_allclose(meta[key], value, rtol=0, atol=1e-6)
    r = invoke("export", sweep_copy, "--format", "gns", "-o", tmp_path / "gns", "-q")
    assert r.exit_code == 0, r.output
    with np.load(tmp_path / "gns" / "train.npz", allow_pickle=True) as f:
        positions, ptype = f["gns_data"][0]
    assert ptype.tolist() == [5] * 60 + [3] * 23 and positions.shape == (5, 83, 2)


def test_unequal_lengths_in_a_split_are_refused(sweep_copy, tmp_path):
    rows = usable(sweep_copy)
    with h5py.File(sweep_copy / rows[1]["path"], "a") as f:
        f["parameters"].attrs["frames_committed"] = np.int64(4)
    r = invoke("export", sweep_copy, "--format", "lagrangebench", "-o", tmp_path / "ds")
    assert r.exit_code == 2
    assert r.stderr == (f"error: train: trajectories of one split need equal lengths, got "
                        f"[4, 5] frames ({rows[0]['run_id']}: 5, {rows[1]['run_id']}: 4, "
                        f"{rows[2]['run_id']}: 5, {rows[3]['run_id']}: 5)\n")
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize("value,what", [(np.nan, "non-finite"), (1e6, "outside")])
def test_nan_and_out_of_bounds_are_refused_naming_the_member(sweep_copy, tmp_path, value, what):
    row = usable(sweep_copy)[5]
    path = sweep_copy / row["path"]
    with h5py.File(path, "a") as f:
        f["particles/fluid/position/value"][3, 7, 0] = value
    r = invoke("export", sweep_copy, "--format", "gns", "-o", tmp_path / "gns")
    assert r.exit_code == 2
    if what == "non-finite":
        assert r.stderr == (f"error: {path}: {row['run_id']}: non-finite position of particle 7 "
                            f"in frame 3; refusing to export it\n")
    else:
        assert r.stderr.startswith(f"error: {path}: {row['run_id']}: particle 7 at (1e+06, ")
        assert r.stderr.endswith(" in frame 3 is outside the bounds [[-6, 46], [-6, 36]] (box "
                                 "plus wall margin); refusing to export it\n")
    assert not (tmp_path / "gns").exists() and list(tmp_path.iterdir()) == [sweep_copy]


def test_existing_output_is_refused_without_force_and_nothing_is_destroyed(pool, tmp_path):
    out = tmp_path / "gns"
    assert invoke("export", pool, "--format", "gns", "-o", out, "-q").exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    r = invoke("export", pool, "--format", "gns", "-o", out, "--split", "1:1:1")
    assert r.exit_code == 2
    assert r.stderr.splitlines()[-1] == f"error: {out}: output exists; pass --force to replace it"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    r = invoke("export", pool, "--format", "gns", "-o", out, "--split", "1:1:1", "--force", "-q")
    assert r.exit_code == 0
    assert json.loads((out / "metadata.json").read_text())["num_trajs_train"] == 3
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    r = invoke("export", pool, "--format", "gns", "-o", other, "--force")
    assert r.exit_code == 2
    assert r.stderr.splitlines()[-1] == (
        f"error: {other}: exists and is not an sphcli dataset (no dataset card); --force "
        f"replaces only sphcli exports, choose another -o")
    assert [p.name for p in other.iterdir()] == ["notes.txt"]


def test_bad_arguments_exit_2_one_line(pool, tmp_path):
    r = invoke("export", pool, "--format", "gns", "-o", tmp_path / "x", "--split", "2:1")
    assert r.exit_code == 2 and r.stderr == (
        "error: --split 2:1: expected three positive integers TRAIN:VALID:TEST, such as 2:1:1\n")
    r = invoke("export", pool, "--format", "lagrangebench", "-o", tmp_path / "x", "--case", "dd")
    assert r.exit_code == 2 and r.stderr.endswith(
        "error: --case dd: expected three capital letters (LagrangeBench infers the case from "
        "the folder name 2D_<CASE>_...)\n")
    r = invoke("export", tmp_path, "--format", "gns", "-o", tmp_path / "x")
    assert r.exit_code == 2 and r.stderr == (
        f"error: {tmp_path}: not a sweep folder (no manifest.json); export reads the folder "
        f"written by sphcli sweep -o\n")
    r = invoke("export", pool, "--format", "npz", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "Invalid value for '--format'" in r.stderr
    assert not (tmp_path / "x").exists()
    (tmp_path / "file").write_text("x")
    r = invoke("export", pool, "--format", "gns", "-o", tmp_path / "file" / "x")
    assert r.exit_code == 2 and r.stderr.splitlines()[-1] == (
        f"error: {tmp_path / 'file' / 'x'}: cannot write output (File exists)")


def test_splits_by_sorted_seed_in_ratio():
    assert seed_counts(40, (2, 1, 1)) == [20, 10, 10]
    assert seed_counts(8, (2, 1, 1)) == [4, 2, 2]
    assert seed_counts(6, (2, 1, 1)) == [3, 2, 1]
    assert seed_counts(3, (8, 1, 1)) == [1, 1, 1]
    assert seed_counts(10, (8, 1, 1)) == [8, 1, 1]
    assert parse_split(" 3 : 1 : 1 ") == (3, 1, 1)
    with pytest.raises(InputError, match="expected three positive integers"):
        parse_split("2:0:1")

    class M:
        def __init__(self, seed, run_id):
            self.seed, self.run_id = seed, run_id

    ms = [M(s, f"r{s}{v}") for s in (7, 3, 5, 1, 9, 11) for v in "ab"]
    got = split_by_seed(ms, (2, 1, 1))
    assert {k: sorted({m.seed for m in v}) for k, v in got.items()} == {
        "train": [1, 3, 5], "valid": [7, 9], "test": [11]}
    assert [m.run_id for m in got["valid"]] == ["r7a", "r7b", "r9a", "r9b"]
    with pytest.raises(InputError, match="needs at least 3 distinct seeds"):
        split_by_seed(ms[:4], (2, 1, 1))


def test_statistics_of_a_resting_pool_use_std_one():
    s = Statistics()
    rest = np.tile(np.array([[1.0, 2.0], [3.0, 4.0]], np.float32), (5, 1, 1))
    s.add(rest)
    out = s.result()
    assert out == {"vel_mean": [0.0, 0.0], "vel_std": [1.0, 1.0], "acc_mean": [0.0, 0.0],
                   "acc_std": [1.0, 1.0]}


def test_member_scenarios_in_the_sweep_hold_the_drawn_scenes(pool):
    regions = {tuple(tomllib.loads((pool / m["scenario"]).read_text())["fluid"][0]["region"])
               for m in members(pool) if m["series"] == "pool"}
    assert len(regions) == 8


def test_wcsph_sweep_exports_with_its_wall_particles(tmp_path):
    """A real WCSPH sweep (the shipped dataset scenario, coarsened): wall particles from the
    file's particles/walls group are type 1 after the fluid, static in every frame; the
    adaptive step gives dt = the frame interval with write_every = 1; force.py has SI g."""
    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "datasets" / "wcsph_dam_break.toml"
    spec = load_spec(scenario, sets=[("simulation.spacing", 0.1), ("simulation.t_end", 0.06)],
                     seeds=3)
    out = tmp_path / "sweep"
    outcome = run_sweep(expand(spec), out, source=spec.source, threads=1, contact_sheet=False)
    assert not outcome.failed
    r = invoke("export", out, "--format", "lagrangebench", "-o", tmp_path / "lb", "--split", "1:1:1")
    assert r.exit_code == 0, r.output
    (ds,) = (tmp_path / "lb").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    assert ds.name.startswith("2D_WCS_") and ds.name.endswith("_4every1")
    assert meta["dt"] == pytest.approx(0.02) and meta["write_every"] == 1
    assert meta["dx"] == pytest.approx(0.1, rel=1e-12)
    rows = sorted(usable(out), key=lambda m: m["seed"])
    with Trajectory(out / rows[0]["path"]) as tr:
        n_fluid, n_walls = tr.n_particles("fluid"), tr.n_particles("walls")
        walls = tr.positions(0, "walls")
    _, length, trajs, _ = read_lagrangebench_split(ds / "train.h5")
    pos, ptype = trajs[0]
    assert length == 4 and pos.shape == (4, n_fluid + n_walls, 2)
    assert ptype.tolist() == [0] * n_fluid + [1] * n_walls
    for t in range(4):
        np.testing.assert_array_equal(pos[t, n_fluid:], walls.astype(np.float32))
    lo, hi = np.array(meta["bounds"]).T
    assert np.all(pos >= lo) and np.all(pos <= hi)
    spec_force = importlib.util.spec_from_file_location("force", ds / "force.py")
    force = importlib.util.module_from_spec(spec_force)
    spec_force.loader.exec_module(force)
    np.testing.assert_allclose(np.asarray(force.force_fn(np.zeros(2))), [0.0, -9.81])


def test_lagrangebench_refuses_members_of_different_particle_counts(tmp_path):
    """A numeric spacing with a drawn block size gives every seed its own count: its
    Trainer cannot stack such trajectories, so the export says so (GNS takes them)."""
    scene = tmp_path / "counts.toml"
    scene.write_text(TINY.replace('count = 60\nspacing = "rest"', "spacing = 2.0")
                     .replace("fluid_scale = [0.9, 1.1]", "fluid_scale = [0.7, 1.0]"))
    sweep = tmp_path / "sweep"
    r = invoke("sweep", scene, "--seeds", 4, "-o", sweep, "--jobs", 1, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    counts = set()
    for row in read_manifest(sweep)["members"]:
        with h5py.File(sweep / row["path"], "r") as f:
            counts.add(f["particles/fluid/position/value"].shape[1])
    assert len(counts) > 1
    r = invoke("export", sweep, "--format", "lagrangebench", "-o", tmp_path / "ds")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {sweep}: members hold {min(counts)} to {max(counts)} "
                        "particles; a LagrangeBench dataset needs one particle count (its "
                        "Trainer stacks trajectories): keep the count per seed (randomize."
                        "fluid_scale = [1.0, 1.0], or count with spacing = \"rest\" for the "
                        "thesis model), or export --format gns\n")
    assert not (tmp_path / "ds").exists()
    r = invoke("export", sweep, "--format", "gns", "-o", tmp_path / "gns")
    assert r.exit_code == 0, r.output
