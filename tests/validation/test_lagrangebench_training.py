"""A real LagrangeBench training smoke test (`make validate`, issue 19): tiny sweeps of the
shipped dataset recipes made with the CLI, exported with `sphcli export --format
lagrangebench`, then trained for a few steps by LagrangeBench 0.2.0's own H5Dataset,
case_builder, GNS and Trainer (tests/validation/lb_smoke.py, run in LagrangeBench's venv).

LagrangeBench 0.2.0 needs Python <= 3.11.0 (sphcli needs >= 3.11), so it lives in its own
venv: $LB_VENV (default /tmp/lb-venv), Python 3.10 with
    pip install --no-deps lagrangebench==0.2.0
    pip install "jax[cpu]==0.4.29" "jaxlib==0.4.29" "jax-sph==0.0.3" "dm-haiku==0.0.12"
        "chex==0.1.86" "e3nn-jax==0.20.3" "jraph==0.0.6.dev0" "optax==0.1.7" "torch==2.3.1"
        h5py jmp matscipy omegaconf ott-jax pyvista wandb wget PyYAML cloudpickle
(about 6.4 GB). The tests are skipped, with the reason, when that venv is absent or cannot
import lagrangebench; everything else is a failure.
"""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
from pathlib import Path

import pytest

from tests.helpers import invoke

ROOT = Path(__file__).resolve().parents[2]
RECIPES = ROOT / "scenarios" / "datasets"
SMOKE = Path(__file__).with_name("lb_smoke.py")
LB_VENV = Path(os.environ.get("LB_VENV", "/tmp/lb-venv"))
LB_PYTHON = LB_VENV / "bin" / "python"
STEPS = 10


def lb_env() -> dict:
    """The environment for the LagrangeBench interpreter: nothing of this venv leaks in."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")}
    env.update(WANDB_MODE="disabled", JAX_PLATFORMS="cpu", OMP_NUM_THREADS="1")
    return env


@functools.lru_cache(maxsize=1)
def imports_lagrangebench() -> bool:
    """Evaluated lazily (skipif string condition): only when a test here is about to run."""
    try:
        r = subprocess.run([str(LB_PYTHON), "-c", "import lagrangebench"], env=lb_env(),
                           capture_output=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


pytestmark = [
    pytest.mark.validate,
    pytest.mark.skipif(not LB_PYTHON.exists(),
                       reason=f"no LagrangeBench venv: {LB_PYTHON} is missing (set LB_VENV; "
                              f"see this module's docstring to build one)"),
    pytest.mark.skipif("not imports_lagrangebench()",
                       reason=f"{LB_PYTHON} cannot `import lagrangebench` (a broken venv at "
                              f"LB_VENV={LB_VENV})"),
]


def sweep_and_export(tmp: Path, recipe: str, *sets: str):
    """`sphcli sweep RECIPE --seeds 4 --set ...` then `sphcli export --format lagrangebench`:
    (export result, the dataset folder or None)."""
    out = tmp / "sweep"
    args = ["sweep", RECIPES / recipe, "--seeds", 4, "-o", out, "--jobs", 1, "--threads", 1,
            "--no-contact-sheet", "-q"]
    for s in sets:
        args += ["--set", s]
    r = invoke(*args)
    assert r.exit_code == 0, f"sphcli sweep {recipe} failed:\n{r.output}"
    r = invoke("export", out, "--format", "lagrangebench", "-o", tmp / "lb")
    datasets = sorted((tmp / "lb").glob("2D_*")) if r.exit_code == 0 else []
    return r, (datasets[0] if datasets else None)


def smoke(dataset: Path, *args) -> tuple[dict, str]:
    """Run lb_smoke.py in the LagrangeBench venv: (its JSON report, its stderr tail)."""
    r = subprocess.run([str(LB_PYTHON), str(SMOKE), str(dataset), "--steps", str(STEPS), *args],
                       env=lb_env(), capture_output=True, text=True, timeout=1800)
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    tail = "\n".join(r.stderr.splitlines()[-15:])
    assert lines, f"lb_smoke.py printed nothing (exit {r.returncode}):\n{tail}"
    report = json.loads(lines[-1])
    report["exit"] = r.returncode
    print(json.dumps({k: report.get(k) for k in ("name", "splits", "losses", "valid", "graph",
                                                 "cell_grid", "seconds", "error")}))
    return report, tail


def assert_trained(report: dict, tail: str) -> None:
    assert not report["cell_grid"]["mismatch"], report["cell_grid"]  # see lb_smoke.cell_grid
    assert report["exit"] == 0 and report["ok"], (
        f"LagrangeBench training failed at {report.get('stage')}: {report.get('error')}\n{tail}")
    losses = report["losses"]
    assert len(losses) == STEPS, losses
    assert all(math.isfinite(x) and x >= 0 for x in losses), losses
    assert report["valid"] and all(math.isfinite(v) for v in report["valid"].values()), report
    assert report["has_force"]  # force.py found and loaded by H5Dataset


@pytest.fixture(scope="module")
def ddr_pool(tmp_path_factory) -> Path:
    """ddr_pool.toml, 20 steps with a frame every step (21 frames), 4 seeds: 256 fluid
    particles and the export's wall particles along the box and the step; the block starts
    on the floor, the step 5 to 9 units to its left, so the first sample has fluid at the
    walls. (The recipe's first 100 steps at its frame every 5 steps are the block's fall: a
    median 1.00 connectivity radii per frame, refused by the export; over the recipe's 1000
    steps 0.18.)"""
    r, ds = sweep_and_export(tmp_path_factory.mktemp("ddr_pool"), "ddr_pool.toml",
                             "simulation.steps=20", "simulation.output_every=1",
                             "fluid.0.region=[20.0,0.5,50.0,30.5]",
                             "randomize.fluid_offset.x=[0.0,2.0]",
                             "randomize.fluid_offset.y=[0.0,0.5]",
                             "obstacles.0.region=[2.0,0.0,12.0,12.0]",
                             "randomize.obstacle_offset.x=[0.0,1.0]")
    assert r.exit_code == 0 and ds is not None, f"sphcli export failed:\n{r.output}"
    return ds


@pytest.fixture(scope="module")
def wcsph(tmp_path_factory) -> Path:
    """wcsph_dam_break.toml at dx = 0.1 to t = 0.2 s (11 frames), 4 seeds, the column's
    scale held at 1 so every trajectory has the same particle count (walls included)."""
    r, ds = sweep_and_export(tmp_path_factory.mktemp("wcsph"), "wcsph_dam_break.toml",
                             "simulation.spacing=0.1", "simulation.t_end=0.2",
                             "randomize.fluid_scale=[1.0,1.0]")
    assert r.exit_code == 0 and ds is not None, f"sphcli export failed:\n{r.output}"
    return ds


@pytest.fixture(scope="module")
def wcsph_report(wcsph) -> tuple[dict, str]:
    return smoke(wcsph, "--batch-size", "2")


@pytest.fixture(scope="module")
def ddr_report(ddr_pool) -> tuple[dict, str]:
    return smoke(ddr_pool, "--batch-size", "1")


def test_lagrangebench_trains_on_the_ddr_pool_export(ddr_report):
    report, tail = ddr_report
    assert_trained(report, tail)
    assert report["name"] == "ddr2d"
    assert all(report["splits"][s]["types"] == [0, 1] for s in ("train", "valid", "test"))


def assert_whole_graph(report: dict) -> None:
    """The graph LagrangeBench's neighbour search (jax_md's free-space cell list, which
    covers [0, box) in each dimension) builds for the first training sample holds every
    pair within the connectivity radius, walls included."""
    g = report.get("graph")
    assert g, report.get("error")
    assert g["edges"] == g["edges_brute_force"], (
        f"LagrangeBench's graph misses {g['edges_brute_force'] - g['edges']} of "
        f"{g['edges_brute_force']} edges (self edges included) within the connectivity radius; "
        f"its cell list covers [0, box), the export's bounds are "
        f"{json.loads((Path(report['dataset']) / 'metadata.json').read_text())['bounds']}")
    assert not g["overflow"]


def test_lagrangebench_builds_the_whole_radius_graph_of_the_ddr_export(ddr_report):
    """...and the fluid at the walls and the step is connected to wall particles."""
    report, _ = ddr_report
    assert_whole_graph(report)
    assert report["graph"]["fluid_wall_edges"] > 0


def test_lagrangebench_trains_on_the_wcsph_dam_break_export(wcsph_report):
    report, tail = wcsph_report
    assert_trained(report, tail)
    assert report["name"] == "wcs2d"
    assert all(report["splits"][s]["types"] == [0, 1] for s in ("train", "valid", "test"))


def test_lagrangebench_builds_the_whole_radius_graph_of_the_wcsph_export(wcsph_report):
    """The export's positions start at 0 (shifted by the wall depth, as LagrangeBench's
    2D_DAM): before, the bounds started below 0 and 60 of 4974 wall-wall edges were missed
    (measured 2026-12-17)."""
    report, _ = wcsph_report
    assert_whole_graph(report)
    assert report["graph"]["fluid_wall_edges"] > 0


def test_the_wcsph_recipe_as_shipped_gives_a_dataset_lagrangebench_can_train(tmp_path):
    """The recipe as shipped randomises the column's size, so member particle counts differ:
    the export must either refuse that (exit 2, naming the particle counts) or give a dataset that
    LagrangeBench's Trainer batches (issue 19: "constant particle count within a dataset")."""
    r, ds = sweep_and_export(tmp_path, "wcsph_dam_break.toml",
                             "simulation.spacing=0.1", "simulation.t_end=0.2")
    if r.exit_code != 0:
        assert r.exit_code == 2 and "particle" in r.output.lower(), r.output
        return
    report, tail = smoke(ds, "--batch-size", "2", "--no-eval")
    assert report["exit"] == 0 and report["ok"], (
        f"exported {report['splits']['train']['particles']} particles per training trajectory; "
        f"LagrangeBench failed at {report.get('stage')}: {report.get('error')}")


@pytest.fixture(scope="module")
def tgv(tmp_path_factory) -> Path:
    """lagrangebench/tgv.toml (periodic in x and y), 1000 steps with a frame every 100 (11
    frames), 4 seeds, 50 relaxation steps: 2,500 fluid particles, no walls."""
    r, ds = sweep_and_export(tmp_path_factory.mktemp("tgv"), "lagrangebench/tgv.toml",
                             "simulation.steps=1000", "sph.relax_steps=50")
    assert r.exit_code == 0 and ds is not None, f"sphcli export failed:\n{r.output}"
    return ds


def test_lagrangebench_trains_on_the_periodic_tgv_export(tgv):
    """The metadata says periodic in both axes with the box as bounds, and LagrangeBench
    trains on it (its periodic displacement wraps by the bounds)."""
    meta = json.loads((tgv / "metadata.json").read_text())
    assert meta["periodic_boundary_conditions"] == [True, True]
    assert meta["bounds"] == [[0.0, 1.0], [0.0, 1.0]]
    assert meta["dt"] == pytest.approx(0.0004) and meta["write_every"] == 100
    report, tail = smoke(tgv, "--batch-size", "2")
    report["has_force"] = True  # no body force: no force.py (assert_trained asks for one)
    assert_trained(report, tail)
    assert all(report["splits"][s]["types"] == [0] for s in ("train", "valid", "test"))
