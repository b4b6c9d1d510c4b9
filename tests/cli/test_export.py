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

# 60 particles, 8 steps, a frame every 2 steps: 5 frames, a few ms per member; the fluid
# moves a median of about 0.1 connectivity radii per frame (at output_every = 10 it was
# 1.38, which the export refuses: test_sparse_frames_are_refused_naming_the_figure).
TINY = """\
[simulation]
steps = 8
output_every = 2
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


def member_positions(sweep: Path, row: dict, offset=(0.0, 0.0)) -> np.ndarray:
    """The member's fluid positions plus the export's offset, rounded once to float32."""
    with Trajectory(sweep / row["path"]) as tr:
        pos = np.stack([tr.positions(k) for k in range(tr.n_frames)]).astype(np.float64)
    return (pos + np.asarray(offset)).astype(np.float32)


def member_scenario(sweep: Path, row: dict):
    from sphcli.models import load_scenario

    return load_scenario(sweep / row["scenario"]).scenario


def ddr_walls(sweep: Path, row: dict, meta: dict) -> np.ndarray:
    """The thesis model's export wall particles of a member (the spec's function, at the
    dataset's dx and connectivity radius), as exported (plus the offset, float32)."""
    from sphcli.models.ddr.spec import export_wall_particles

    w = export_wall_particles(member_scenario(sweep, row), meta["dx"],
                              meta["default_connectivity_radius"])
    return (w + np.asarray(meta["position_offset"])).astype(np.float32)


def surface_distance(sc, xy: np.ndarray) -> np.ndarray:
    """Signed distance of points [..., 2] (simulation coordinates) to the nearest wall or
    obstacle surface of a ddr scene: positive on the fluid side, negative inside a wall."""
    w, h = sc.domain.size
    x, y = xy[..., 0], xy[..., 1]
    d = np.minimum.reduce([x, w - x, y, h - y])
    for o in sc.obstacles:
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            qx = np.maximum.reduce([x0 - x, np.zeros_like(x), x - x1])
            qy = np.maximum.reduce([y0 - y, np.zeros_like(y), y - y1])
            sd = np.where((qx > 0) | (qy > 0), np.hypot(qx, qy),
                          -np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y]))
        else:
            sd = np.hypot(x - o.center[0], y - o.center[1]) - o.radius
        d = np.minimum(d, sd)
    return d


def wall_visibility(sweep: Path, rows: list[dict], trajs, meta: dict) -> tuple[int, int]:
    """(fluid particle-frames within R of a wall or obstacle surface, of those the ones with
    a wall particle within R), R the connectivity radius, over exported trajectories."""
    r = meta["default_connectivity_radius"]
    near = seen = 0
    for row, (pos, ptype) in zip(rows, trajs):
        fluid = pos[:, ptype == ptype[0]].astype(np.float64)
        walls = pos[0, ptype != ptype[0]].astype(np.float64)
        within = surface_distance(member_scenario(sweep, row),
                                  fluid - np.asarray(meta["position_offset"])) <= r
        d2 = ((fluid[:, :, None, :] - walls[None, None]) ** 2).sum(-1).min(-1)
        near += int(within.sum())
        seen += int((within & (d2 <= r * r)).sum())
    return near, seen


def check_metadata(meta: dict, trajs: list, fmt: str) -> None:
    """Every key of metadata.json against the exported arrays (issue 19: metadata
    consistent with the data). trajs: every (positions, particle_type) of every split."""
    ids = meta["particle_type_ids"]
    assert ids == ({"fluid": 0, "wall": 1} if fmt == "lagrangebench" else {"fluid": 5, "wall": 3})
    lo, hi = np.array(meta["bounds"], np.float64).T
    assert lo.tolist() == [0.0, 0.0]  # LagrangeBench's cell list covers [0, upper)
    fluid_all, walls_n = [], set()
    for pos, ptype in trajs:
        assert pos.dtype == np.float32 and pos.ndim == 3 and pos.shape[2] == meta["dim"] == 2
        assert np.isfinite(pos).all() and (pos >= lo).all() and (pos < hi).all()
        assert set(np.unique(ptype).tolist()) <= set(ids.values())
        n_fluid = int((ptype == ids["fluid"]).sum())
        assert (ptype[:n_fluid] == ids["fluid"]).all()  # fluid first, then the walls
        if n_fluid < len(ptype):
            walls = pos[:, n_fluid:]
            assert (walls == walls[:1]).all()  # static: the same in every frame
        walls_n.add(len(ptype) - n_fluid)
        fluid_all.append(pos[:, :n_fluid])
    assert meta["num_particles_max"] == max(p.shape[1] for p, _ in trajs)
    assert meta["num_wall_particles"] == (walls_n.pop() if len(walls_n) == 1 else sorted(walls_n))
    (fx0, fx1), (fy0, fy1) = meta["fluid_box"]
    assert [fx0, fy0] == meta["position_offset"]
    assert lo[0] <= fx0 < fx1 <= hi[0] and lo[1] <= fy0 < fy1 <= hi[1]
    expected = published_statistics(fluid_all)
    for key, value in expected.items():
        np.testing.assert_allclose(meta[key], value, rtol=0, atol=1e-6)
    steps = np.concatenate([np.linalg.norm(np.diff(f.astype(np.float64), axis=0), axis=2).ravel()
                            for f in fluid_all]) / meta["default_connectivity_radius"]
    fd = meta["frame_displacement"]
    assert fd["median"] == pytest.approx(np.median(steps), rel=5e-3)
    assert fd["p90"] == pytest.approx(np.percentile(steps, 90), rel=5e-3)
    assert fd["limit"] == 0.5 and fd["unit"] == "default_connectivity_radius"
    if fmt == "lagrangebench":
        assert meta["sequence_length_train"] == min(p.shape[0] for p, _ in trajs) - 1
        assert "frames are dt x write_every apart" in meta["units"]
    else:
        assert meta["sequence_length"] == min(p.shape[0] for p, _ in trajs) - 1
        assert "dt is the time between frames" in meta["units"]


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
    (ds,) = (tmp_path / "ds").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    n_walls = meta["num_wall_particles"]
    n = 60 + n_walls
    assert ds.name == f"2D_DDR_{n}_5every2"
    assert r.stdout.startswith(f"wrote lagrangebench dataset {ds}: train 4, valid 2, test 2 "
                               f"trajectories of 5 frames, {n} particles, ")
    assert r.stdout.rstrip().endswith("MB; 1 excluded")
    assert sorted(p.name for p in ds.iterdir()) == ["README.md", "force.py", "metadata.json",
                                                    "test.h5", "train.h5", "valid.h5"]
    for key in ("dim", "dt", "write_every", "dx", "bounds", "periodic_boundary_conditions",
                "default_connectivity_radius", "num_particles_max", "vel_mean", "vel_std",
                "acc_mean", "acc_std", "case", "solver", "t_end", "viscosity",
                "g_ext_magnitude", "sequence_length_train", "sequence_length_test",
                "num_trajs_train", "num_trajs_test"):
        assert key in meta, key
    assert meta["dim"] == 2 and meta["dt"] == 1.0 and meta["write_every"] == 2
    assert meta["case"] == "DDR" and meta["num_particles_max"] == n
    assert meta["periodic_boundary_conditions"] == [False, False]
    # the box [40, 30] plus one radius (6) on every side, shifted to start at 0
    assert meta["bounds"] == [[0.0, 52.0], [0.0, 42.0]]
    assert meta["position_offset"] == [6.0, 6.0]
    assert meta["fluid_box"] == [[6.0, 46.0], [6.0, 36.0]]
    assert meta["sequence_length_train"] == 4 and meta["num_trajs_train"] == 4
    assert meta["excluded_members"] == [bad["run_id"]]
    from sphcli.models.ddr.spec import nominal_spacing

    dx = nominal_spacing(member_scenario(pool, good[0]))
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
            assert ptype.tolist() == [0] * 60 + [1] * n_walls
            np.testing.assert_array_equal(pos[:, :60], member_positions(pool, row, [6.0, 6.0]))
            for t in range(5):
                np.testing.assert_array_equal(pos[t, 60:], ddr_walls(pool, row, meta))
        everything += trajs
    check_metadata(meta, everything, "lagrangebench")
    spec = importlib.util.spec_from_file_location("force_module", ds / "force.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    force = np.asarray(module.force_fn(np.array([10.0, 5.0])))
    assert force.shape == (2,) and force.tolist() == pytest.approx([0.0, -GRAVITY])
    card = (ds / "README.md").read_text()
    assert bad["run_id"] in card and f"| train | 4 | 5 | {n} | 1-4 |" in card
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
    assert meta["dt"] == 2.0 and meta["sequence_length"] == 4 and meta["dim"] == 2
    n_walls = meta["num_wall_particles"]
    good = usable(pool)
    by_split = {"train": good[:4], "valid": good[4:6], "test": good[6:]}
    everything = []
    for split in SPLITS:
        with np.load(out / f"{split}.npz", allow_pickle=True) as f:   # gns load_npz_data
            data = f["gns_data"]
        assert data.dtype == object and len(data) == len(by_split[split])
        for (positions, ptype), row in zip(data, by_split[split]):
            assert positions.dtype == np.float32 and positions.shape == (5, 60 + n_walls, 2)
            assert ptype.tolist() == [5] * 60 + [3] * n_walls
            np.testing.assert_array_equal(positions[:, :60],
                                          member_positions(pool, row, meta["position_offset"]))
            np.testing.assert_array_equal(positions[0, 60:], ddr_walls(pool, row, meta))
            everything.append((positions, ptype))
    assert data[0][0].shape[-1] == 2  # the loader's dimension
    check_metadata(meta, everything, "gns")


def test_ddr_walls_and_obstacles_are_wall_particles_the_fluid_sees(pool, tmp_path):
    """The thesis model's penalty walls and its obstacle (moved per seed) become wall
    particles: a layer on every surface and layers as deep as the connectivity radius R.
    Of the fluid particle-frames within R of a wall or obstacle surface, the share with a
    wall particle within R (before: none, the export held fluid only)."""
    r = invoke("export", pool, "--format", "lagrangebench", "-o", tmp_path / "ds", "-q")
    assert r.exit_code == 0, r.output
    (ds,) = (tmp_path / "ds").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    good = usable(pool)
    rows = {"train": good[:4], "valid": good[4:6], "test": good[6:]}
    obstacle_x = set()
    for split in SPLITS:
        _, _, trajs, _ = read_lagrangebench_split(ds / f"{split}.h5")
        for row, (pos, ptype) in zip(rows[split], trajs):
            sc = member_scenario(pool, row)
            walls = pos[0, ptype == 1].astype(np.float64) - 6.0
            d = surface_distance(sc, walls)
            assert d.max() <= 1e-4  # on a surface or inside a wall / the obstacle
            assert d.min() >= -meta["default_connectivity_radius"] - 1e-4  # at most R deep
            x0, y0, x1, y1 = sc.obstacles[0].region
            on_top = walls[(np.abs(walls[:, 1] - y1) < 1e-4) & (walls[:, 0] >= x0 - 1e-4)
                           & (walls[:, 0] <= x1 + 1e-4)]
            assert len(on_top) >= round((x1 - x0) / meta["dx"])  # the step's top is sampled
            obstacle_x.add(round(x0, 6))
            for side in (walls[:, 0], 40.0 - walls[:, 0], walls[:, 1], 30.0 - walls[:, 1]):
                assert (np.abs(side) < 1e-4).sum() >= round(30.0 / meta["dx"])  # every side
    assert len(obstacle_x) == 8  # the step stands elsewhere in every seed


def test_fluid_at_a_wall_or_obstacle_has_wall_particles_within_the_radius(tmp_path):
    """Of the fluid particle-frames within the connectivity radius R of a wall or obstacle
    surface (signed distance <= R), the share with a wall particle within R: a block
    resting on the floor and the left wall, R/2 from a step (before: 0, fluid only)."""
    scene = tmp_path / "corner.toml"
    scene.write_text(TINY.replace("region = [12.0, 10.0, 26.0, 24.0]",
                                  "region = [1.0, 0.5, 15.0, 14.5]")
                     .replace("region = [28.0, 0.0, 34.0, 4.0]", "region = [17.5, 0.0, 23.5, 4.0]")
                     .replace("fluid_offset = { x = [-6.0, 2.0], y = [-4.0, 4.0] }",
                              "fluid_offset = { x = [0.0, 0.5], y = [0.0, 0.5] }")
                     .replace("obstacle_offset = { x = [-2.0, 2.0] }",
                              "obstacle_offset = { x = [0.0, 0.5] }"))
    sweep = tmp_path / "sweep"
    r = invoke("sweep", scene, "--seeds", 3, "-o", sweep, "--jobs", 1, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    r = invoke("export", sweep, "--format", "lagrangebench", "-o", tmp_path / "ds", "-q")
    assert r.exit_code == 0, r.output
    (ds,) = (tmp_path / "ds").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    good = usable(sweep)
    rows = dict(zip(SPLITS, ([g] for g in good)))
    near = seen = 0
    for split in SPLITS:
        _, _, trajs, _ = read_lagrangebench_split(ds / f"{split}.h5")
        a, b = wall_visibility(sweep, rows[split], trajs, meta)
        near, seen = near + a, seen + b
    n_frames = 3 * 5 * 60
    assert near > 0.1 * n_frames  # the scene puts the fluid at the walls (135 of 900)
    assert seen / near >= 0.95, (near, seen)  # 131 of 135 measured
    print(f"wall visibility: {seen} of {near} fluid particle-frames within R of a surface")


def test_sparse_frames_are_refused_naming_the_figure(tmp_path):
    """A frame every 10 steps of the tiny pool: the fluid moves a median of more than 0.5
    connectivity radii per frame; refused (exit 2, one line, nothing written) unless
    --allow-sparse-frames, and then the figure is in the metadata and the card."""
    scene = tmp_path / "sparse.toml"
    scene.write_text(TINY.replace("steps = 8\noutput_every = 2", "steps = 40\noutput_every = 10"))
    sweep = tmp_path / "sweep"
    r = invoke("sweep", scene, "--seeds", 3, "-o", sweep, "--jobs", 1, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    r = invoke("export", sweep, "--format", "lagrangebench", "-o", tmp_path / "ds")
    assert r.exit_code == 2 and len(r.stderr.splitlines()) == 1
    line = r.stderr
    assert line.startswith(f"error: {sweep}: fluid particles move a median ")
    median = float(line.split("a median ")[1].split()[0])
    assert median > 0.5
    assert "connectivity radii per frame (p90 " in line and line.endswith(
        "a learned simulator cannot follow them from frame to frame; write frames closer "
        "together (simulation.output_every or output.interval) or pass --allow-sparse-frames\n")
    assert not (tmp_path / "ds").exists()
    r = invoke("export", sweep, "--format", "gns", "-o", tmp_path / "gns", "--split", "1:1:1",
               "--allow-sparse-frames", "-q")
    assert r.exit_code == 0, r.output
    meta = json.loads((tmp_path / "gns" / "metadata.json").read_text())
    assert meta["frame_displacement"]["median"] == pytest.approx(median, abs=0.006)
    assert f"median {meta['frame_displacement']['median']:g} connectivity radii" in (
        tmp_path / "gns" / "README.md").read_text()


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
    """A solver's own wall particles (the file's particles/walls) are exported as they are,
    after the fluid, the same in every frame; the export adds none of its own then; the
    bounds hold them with half a spacing to spare and start at 0."""
    walls = np.stack([np.linspace(-2.0, 42.0, 23), np.full(23, -8.0)], axis=1)
    for row in usable(sweep_copy):
        add_walls(sweep_copy / row["path"], walls)
    r = invoke("export", sweep_copy, "--format", "lagrangebench", "-o", tmp_path / "lb")
    assert r.exit_code == 0, r.output
    ds = tmp_path / "lb" / "2D_DDR_83_5every2"
    meta = json.loads((ds / "metadata.json").read_text())
    assert meta["num_particles_max"] == 83 and meta["num_wall_particles"] == 23
    assert meta["wall_particles"] == "the solver's own boundary particles (particles/walls)"
    half = meta["dx"] / 2  # the walls lie below the margin (6): y from -8 - dx/2
    assert meta["position_offset"] == [6.0, pytest.approx(8.0 + half)]
    assert meta["bounds"] == [[0.0, 52.0], [0.0, pytest.approx(44.0 + half)]]
    keys, _, trajs, _ = read_lagrangebench_split(ds / "train.h5")
    pos, ptype = trajs[0]
    assert pos.shape == (5, 83, 2)
    assert ptype.tolist() == [0] * 60 + [1] * 23
    shifted = (walls + np.asarray(meta["position_offset"])).astype(np.float32)
    for t in range(5):
        np.testing.assert_array_equal(pos[t, 60:], shifted)
    check_metadata(meta, [tr for split in SPLITS
                          for tr in read_lagrangebench_split(ds / f"{split}.h5")[2]],
                   "lagrangebench")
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
    # the outer wall layer 2.5 dx behind the box sides: shifted by 3 dx, bounds from 0 to
    # the box plus 6 dx (LagrangeBench's 2D_DAM: [0, L + 6 dx] with its walls 3 dx deep)
    assert meta["position_offset"] == [pytest.approx(0.3), pytest.approx(0.3)]
    assert np.allclose(meta["bounds"], [[0.0, 4.6], [0.0, 4.6]])
    assert meta["wall_particles"] == "the solver's own boundary particles (particles/walls)"
    for t in range(4):
        np.testing.assert_array_equal(
            pos[t, n_fluid:], (walls + np.asarray(meta["position_offset"])).astype(np.float32))
    check_metadata(meta, [tr for split in SPLITS
                          for tr in read_lagrangebench_split(ds / f"{split}.h5")[2]],
                   "lagrangebench")
    spec_force = importlib.util.spec_from_file_location("force", ds / "force.py")
    force = importlib.util.module_from_spec(spec_force)
    spec_force.loader.exec_module(force)
    np.testing.assert_allclose(np.asarray(force.force_fn(np.zeros(2))), [0.0, -9.81])


def test_walls_of_a_moving_tank_move_in_every_frame(tmp_path):
    """The sloshing tank (sph.wall_motion, coarsened): its walls are exported where they
    are at each frame, d(t) = A sin(2 pi f t) from where they start, as moving walls (type
    2), and the bounds hold them at both ends of the stroke."""
    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "validation" / "sloshing.toml"
    spec = load_spec(scenario, sets=[("simulation.spacing", 0.05), ("simulation.t_end", 0.5)],
                     seeds=3)
    out = tmp_path / "sweep"
    assert not run_sweep(expand(spec), out, source=spec.source, threads=1,
                         contact_sheet=False).failed
    r = invoke("export", out, "--format", "lagrangebench", "-o", tmp_path / "lb",
               "--split", "1:1:1")
    assert r.exit_code == 0, r.output
    (ds,) = (tmp_path / "lb").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    rows = sorted(usable(out), key=lambda m: m["seed"])
    with Trajectory(out / rows[0]["path"]) as tr:
        n_fluid, n_walls = tr.n_particles("fluid"), tr.n_particles("walls")
        walls = tr.positions(0, "walls")[:, :2]
        times = tr.times()
    _, length, trajs, _ = read_lagrangebench_split(ds / "train.h5")
    pos, ptype = trajs[0]
    assert length == len(times) == 11 and pos.shape == (11, n_fluid + n_walls, 2)
    assert ptype.tolist() == [0] * n_fluid + [2] * n_walls
    stroke = 0.02 * np.sin(2 * np.pi * 0.6 * times)  # the scene's A and f
    assert np.ptp(stroke) > 0.019  # the frames span a quarter period: 0 to A
    offset = np.asarray(meta["position_offset"])
    for t in range(length):
        np.testing.assert_allclose(pos[t, n_fluid:], walls + offset + [stroke[t], 0.0],
                                   atol=1e-6)
    bounds = np.asarray(meta["bounds"])
    assert np.all(pos[..., 0] >= bounds[0, 0]) and np.all(pos[..., 0] <= bounds[0, 1])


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
    r = invoke("export", sweep, "--format", "gns", "-o", tmp_path / "gns")
    assert r.exit_code == 0, r.output
    walls = json.loads((tmp_path / "gns" / "metadata.json").read_text())["num_wall_particles"]
    assert isinstance(walls, int) and walls > 0  # the same walls and step in every seed
    r = invoke("export", sweep, "--format", "lagrangebench", "-o", tmp_path / "ds")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {sweep}: members hold {min(counts) + walls} to "
                        f"{max(counts) + walls} "
                        "particles; a LagrangeBench dataset needs one particle count (its "
                        "Trainer stacks trajectories): keep the count per seed (randomize."
                        "fluid_scale = [1.0, 1.0], or count with spacing = \"rest\" for the "
                        "thesis model), or export --format gns\n")
    assert not (tmp_path / "ds").exists()


def test_upper_bounds_are_safe_for_lagrangebench_cell_grid():
    """jax_md (LagrangeBench's neighbour search) casts the box to float32, lays out
    floor(box / R) cells and sizes their capacity on floor(box / size) recounted cells: for
    ddr_pool's 132 with R = 2.09 that recount is 62 of 63 and LagrangeBench reallocated its
    neighbour list forever in the validation rollout. The export raises such an upper
    bound to the nearest safe decimal and leaves safe ones alone."""
    from sphcli.export.api import _cell_grid_safe

    def recount(box, r):
        b, r = np.float32(box), np.float32(r)
        cells = np.floor(b / r)
        return int(cells), int(np.floor(b / (b / cells)))

    assert recount(132.0, 2.09) == (63, 62)  # the case LagrangeBench looped on
    assert _cell_grid_safe(132.0, 2.09) == 132.0003
    assert recount(132.0003, 2.09) == (63, 63)
    for box, r in ((92.0, 2.09), (4.3, 0.0725), (4.6, 0.145), (52.0, 2.25)):
        assert _cell_grid_safe(box, r) == box and recount(box, r)[0] == recount(box, r)[1]
    for box in np.linspace(10.0, 500.0, 97):
        safe = _cell_grid_safe(float(box), 2.09)
        assert box <= safe < box + 0.1 and recount(safe, 2.09)[0] == recount(safe, 2.09)[1]
