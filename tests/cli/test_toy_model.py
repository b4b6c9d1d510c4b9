"""A third model is one package plus one registry line: the ballistic test model
(tests/toy_model.py) is registered here and driven through every command end to end, with
no file under sphcli/ naming it."""

import json
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def test_no_sphcli_file_names_the_toy_model():
    hits = [p for p in (ROOT / "sphcli").rglob("*.py") if "ballistic" in p.read_text()]
    assert hits == []


def test_every_command_runs_the_toy_model(toy_model, cli, tmp_path):
    scene = tmp_path / "toy.toml"
    scene.write_text(toy_model.SCENARIO)

    r = cli("run", scene, "--dry-run")
    assert r.exit_code == 0, r.output
    assert "particles: 16 (model ballistic), 60 steps x 1 sub-steps" in r.output

    out = tmp_path / "toy.h5"
    r = cli("run", scene, "-o", out, "--threads", 1, "-q", "--render", tmp_path / "live.gif")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "live.gif").stat().st_size > 0
    with h5py.File(out, "r") as f:
        assert f["parameters"].attrs["model"] == "ballistic"
        y = f["particles/fluid/position/value"][:, :, 1]
        assert y.shape == (7, 16)
    # the model's physics arrived in the file: free fall from y0 until the floor
    t = 0.01 * np.arange(7)
    y0 = 0.5 + 0.025
    assert abs(y[3, 0] - (y0 - 0.5 * 9.81 * t[3] ** 2)) < 2e-3

    r = cli("inspect", out)
    assert r.exit_code == 0 and "model ballistic" in r.output, r.output

    r = cli("render", out, "-o", tmp_path / "toy.png", "--frame", -1, "--color-by", "speed")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "toy.png").stat().st_size > 0

    sweep = tmp_path / "sweep"
    r = cli("sweep", scene, "--seeds", 4, "-o", sweep, "--jobs", 1, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    manifest = json.loads((sweep / "manifest.json").read_text())
    assert [m["status"] for m in manifest["members"]] == ["completed"] * 4

    r = cli("export", sweep, "--format", "lagrangebench", "-o", tmp_path / "ds", "--case",
            "BAL")
    assert r.exit_code == 0, r.output
    (ds,) = (tmp_path / "ds").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    assert meta["solver"] == "test model: ballistic particles" and meta["dx"] == 0.05
    with h5py.File(ds / "train.h5", "r") as f:
        assert f["00000/position"].shape == (7, 16, 2)


def test_the_toy_model_keys_belong_to_it(toy_model, cli, tmp_path):
    scene = tmp_path / "ddr.toml"
    scene.write_text("[ballistic]\ngravity = 1.0\n\n[[fluid]]\nregion = [0.0, 0.0, 10.0, 10.0]\n"
                     "spacing = 1.0\n")
    r = cli("run", scene, "--dry-run")
    assert r.exit_code == 2
    assert r.output == (f"error: {scene}: ballistic: expected no [ballistic] with "
                        "simulation.model = \"ddr\" (it belongs to model \"ballistic\")\n")
