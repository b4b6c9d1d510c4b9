"""The trade across solvers (issue 18 point 5): a `sphcli tradeoff` ladder that varies the
model, every rung measured against the same external reference (Martin & Moyce 1952 for the
dam break), one Pareto front; and a `sphcli stability` map over DFSPH's own keys. Small
runs (dx 0.1) of the shipped dam break; the documented figures come from make-sized runs
(docs/studies.md)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from tests.helpers import invoke_caught as invoke

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_ladder_across_models_is_measured_against_one_reference(tmp_path):
    """wcsph and dfsph at two spacings to t = 0.7 s (T = 3): four rungs, each one's
    leading edge against the experiment (none is a self-convergence reference), a front
    over all four, and an order per model (the other varied key held)."""
    out = tmp_path / "t"
    r = invoke("tradeoff", DAM, "--vary", "simulation.model=wcsph,dfsph", "--vary",
               "simulation.spacing=0.1,0.07", "--set", "simulation.t_end=0.7", "-o", out,
               "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    assert ("4 configurations, error on surge_front (vs Martin & Moyce 1952 (both columns))"
            in r.output)
    rows = read_csv(out / "tradeoff.csv")
    assert [(x["simulation.model"], x["simulation.spacing"]) for x in rows] == [
        ("wcsph", "0.1"), ("wcsph", "0.07"), ("dfsph", "0.1"), ("dfsph", "0.07")]
    assert [x["status"] for x in rows] == ["completed"] * 4
    errors = [float(x["error_surge_front_vs_martin_moyce_1952"]) for x in rows]
    assert all(0 < e < 0.5 for e in errors), errors
    assert all(x["reference"] == "false" for x in rows)
    assert any(x["pareto"] == "true" for x in rows)
    doc = json.loads((out / "tradeoff.json").read_text())
    assert doc["reference"]["tag"] == "martin_moyce_1952"
    assert sorted(o["at"]["simulation.model"] for o in doc["orders"]) == ["dfsph", "wcsph"]


def test_dfsph_stability_map_over_tolerance_and_time_step(tmp_path):
    """dfsph.tolerance x a fixed dfsph.dt: 2 ms holds the dam break at dx 0.1 for 0.3 s,
    0.15 s moves particles more than h in one step (diverged) at either tolerance. Frames
    every 0.15 s: a step ends on each output time, which would cap the fixed dt. (A fixed
    dt on an axis needs the cfl check to accept the resolved member's default cfl.)"""
    out = tmp_path / "s"
    r = invoke("stability", DAM, "--set", "simulation.model=dfsph", "--x",
               "dfsph.tolerance=0.0005:0.005:log:2", "--y", "dfsph.dt=0.002:0.15:log:2",
               "--set", "simulation.spacing=0.1", "--set", "simulation.t_end=0.3", "--set",
               "output.interval=0.15", "-o", out, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    rows = read_csv(out / "stability.csv")
    got = {(x["dfsph.tolerance"], x["dfsph.dt"]): (x["class"], x["status"]) for x in rows}
    # 2 ms completes (a dam break in three frames is classed by the height criterion as
    # oscillating: the flow is transient, not unstable); 0.15 s stops on the displacement
    for tol in ("0.0005", "0.005"):
        assert got[(tol, "0.002")][1] == "completed", got
        assert got[(tol, "0.15")] == ("diverged", "diverged"), got
    assert r.output.splitlines()[0].startswith("dam_break.toml: 2 x 2 cells (dfsph.tolerance x "
                                               "dfsph.dt): ")
    assert r.output.splitlines()[0].endswith("diverged 2")
