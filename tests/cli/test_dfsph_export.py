"""A DFSPH sweep exports like WCSPH's (issue 18 point 6): `sweep` of the shipped dataset
scene, then `export --format lagrangebench`; the metadata and the dataset card name the
solver and its tolerance."""

import json

import h5py
import pytest

from tests.helpers import ROOT

SCENE = ROOT / "scenarios" / "datasets" / "dfsph_dam_break.toml"


def test_dfsph_sweep_exports_a_lagrangebench_dataset_naming_the_solver(cli, tmp_path):
    sweep = tmp_path / "sweep"
    r = cli("sweep", SCENE, "--set", "simulation.t_end=0.1", "--seeds", 3, "-o", sweep,
            "--jobs", 1, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    manifest = json.loads((sweep / "manifest.json").read_text())
    assert [m["status"] for m in manifest["members"]] == ["completed"] * 3
    r = cli("export", sweep, "--format", "lagrangebench", "-o", tmp_path / "ds", "--case",
            "DFS")
    assert r.exit_code == 0, r.output
    (ds,) = (tmp_path / "ds").iterdir()
    meta = json.loads((ds / "metadata.json").read_text())
    assert meta["solver"].startswith("sphcli dfsph: divergence-free SPH")
    assert "tolerance 0.0001" in meta["solver"] and meta["dx"] == pytest.approx(0.05)
    assert "sphcli dfsph" in (ds / "README.md").read_text()
    with h5py.File(ds / "train.h5", "r") as f:
        (traj,) = f.keys()
        assert f[f"{traj}/position"].shape[0] == 6  # frames at t = 0, 0.02, ..., 0.1
