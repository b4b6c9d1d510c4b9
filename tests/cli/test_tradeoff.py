"""`sphcli tradeoff`: the order fit on synthetic ladders, the Pareto front, the reference
choice, error paths with exact messages, and small real ladders end to end."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sphcli.cli import main
from sphcli.studies.tradeoff import (
    Plan,
    analyse,
    distance,
    fit_order,
    most_accurate,
    orders,
    pareto,
)
from tests.helpers import invoke_caught as invoke

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"
TANK = ROOT / "scenarios" / "validation" / "hydrostatic.toml"







# --- the order fit -------------------------------------------------------------------------

def test_order_of_a_synthetic_h2_ladder():
    h = np.array([0.1, 0.05, 0.025, 0.0125])
    assert fit_order(h, 3.0 * h**2) == pytest.approx(2.0, abs=1e-9)
    noisy = 3.0 * h**2 * np.array([1.05, 0.96, 1.04, 0.97])  # +-5 % measurement noise
    assert abs(fit_order(h, noisy) - 2.0) < 0.1


def test_order_against_a_self_convergence_reference_of_an_h2_ladder():
    """u_h(t) = u(t) + C h^2 g(t): the errors against the finest member are
    C (h^2 - h_ref^2) |g|; the reference-corrected fit recovers 2, the plain slope does not."""
    t = np.linspace(0.0, 1.0, 51)
    hs = [1.0, 0.5, 0.25, 0.125, 0.0625]

    def sig(h):
        return t, (np.sin(3 * t) + 0.7 * h**2 * (1.0 + t))[:, None]

    rows = [{"params": {"simulation.spacing": h}, "status": "completed",
             "reference": h == hs[-1], "wall_time_s": 1.0 / h, "error": math.nan,
             "pareto": False} for h in hs]
    for r in rows:
        r["error"] = 0.0 if r["reference"] else distance(
            sig(r["params"]["simulation.spacing"]), sig(hs[-1]), "surge_front", (4.0, 3.0))
    (o,) = orders(rows, ["simulation.spacing"], analytic=False,
                  reference_params={"simulation.spacing": hs[-1]})
    assert o["points"] == 4
    assert abs(o["order_vs_reference"] - 2.0) < 0.1
    assert o["order"] > 2.1  # the bias the corrected fit removes
    p = Plan("s.toml", [], ["simulation.spacing"], "surge_front", False, "ref",
             {"simulation.spacing": hs[-1]})
    front, _ = analyse(p, rows)
    assert [rows[i]["params"]["simulation.spacing"] for i in front] == hs  # cost 1/h


def test_order_needs_two_points():
    assert math.isnan(fit_order([0.1], [0.01]))
    assert math.isnan(fit_order([0.1, 0.1], [0.01, 0.02]))


def test_pareto_front():
    pts = [(1.0, 0.5), (2.0, 0.1), (3.0, 0.2), (4.0, 0.01), (0.5, math.inf), (2.0, 0.1001)]
    assert pareto(pts) == [0, 1, 3]


def test_most_accurate_per_knob():
    assert most_accurate("simulation.spacing", [0.04, 0.01, 0.02]) == 0.01
    assert most_accurate("simulation.substeps", [1, 8, 2]) == 8
    assert most_accurate("simulation.precision", ["float64", "float32"]) == "float64"
    assert most_accurate("sph.cfl", [0.5, 0.1]) == 0.1


# --- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize("args,message", [
    ([], "tradeoff: expected at least one --vary KEY=V1,V2,... (the ladder)"),
    (["--vary", "ddr.stiffness=0.05,0.1"],
     "--vary ddr.stiffness: tradeoff cannot tell which value is the most accurate (a "
     "self-convergence reference needs resolution knobs: simulation.spacing, "
     "simulation.precision, output.precision, simulation.substeps, sph.cfl, sph.dt, "
     "dfsph.tolerance, dfsph.cfl); vary those, or use a case with an analytic reference"),
    (["--vary", "simulation.substeps=2,4", "--observable", "height"],
     "--observable height: expected one of centroid_path, density_profile, final_positions, "
     "kinetic_energy, max_density, mean_density, outside_box, surge_front"),
    (["--vary", "simulation.substeps=2,4", "--observable", "hydrostatic_error"],
     "--observable hydrostatic_error: an analytic reference of the [reference] case = "
     "\"hydrostatic\"; {src} has no [reference]"),
    (["--vary", "simulation.substeps=0,4"],
     "{src}: simulation.substeps: expected >= 1, got 0 (set by --vary)"),
])
def test_bad_input_is_one_line_and_exit_2(tiny, tmp_path, args, message):
    r = invoke("tradeoff", tiny, *args, "-o", tmp_path / "t")
    assert r.exit_code == 2, r.output
    assert r.output == f"error: {message.format(src=tiny)}\n"
    assert not (tmp_path / "t").exists()


def test_final_positions_need_one_particle_count(tmp_path):
    r = invoke("tradeoff", DAM, "--vary", "simulation.spacing=0.1,0.05", "--observable",
               "final_positions", "-o", tmp_path / "t")
    assert r.exit_code == 2
    assert r.output == ("error: --observable final_positions: expected one particle count in "
                        "every configuration, got 200, 800 (particles cannot be compared "
                        "across resolutions; use density_profile, centroid_path or "
                        "surge_front)\n")


def test_the_cost_guard_applies_to_every_configuration(tiny, tmp_path):
    r = invoke("tradeoff", tiny, "--vary", "simulation.substeps=1,2", "--set",
               "ddr.radius=1e4", "--set", "fluid.0.region=[0.0,0.0,40.0,40.0]",
               "--set", "simulation.steps=100000000", "-o", tmp_path / "t", "--threads", 1)
    assert r.exit_code == 2
    assert r.output.startswith(f"error: {tiny} (substeps=1): estimated cost too high (")
    assert not (tmp_path / "t").exists()


# --- end to end -------------------------------------------------------------------------

def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_ddr_ladder_end_to_end_and_resume(tiny, tmp_path):
    out = tmp_path / "t"
    args = ["tradeoff", tiny, "--vary", "simulation.substeps=1,2,4,8", "--vary",
            "simulation.precision=float32,float64", "-o", out, "--threads", 1, "-q"]
    r = invoke(*args)
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0] == ("tiny.toml: 8 configurations, error on density_profile "
                        "(self-convergence against substeps=8 precision=float64), "
                        "cost = wall time")
    assert "Pareto-optimal settings (cheapest first):" in lines
    ref_line = [s for s in lines if s.startswith("  substeps=8 precision=float64: ")]
    assert len(ref_line) == 1 and "error 0 (the reference)" in ref_line[0]
    orders_ = [s for s in lines if s.startswith("observed order in simulation.substeps")]
    assert len(orders_) == 2  # at float32 and at float64
    assert lines[-1] == (f"wrote {out / 'tradeoff.csv'}, {out / 'tradeoff.json'}, "
                         f"{out / 'tradeoff.png'}")
    rows = read_csv(out / "tradeoff.csv")
    assert list(rows[0]) == ["run_id", "simulation.substeps", "simulation.precision", "status",
                             "reference", "pareto", "n_particles", "steps_done",
                             "wall_time_s", "particle_steps_per_s", "model_bytes",
                             "bytes_per_particle", "error_density_profile", "message"]
    assert len(rows) == 8
    ref = [r for r in rows if r["reference"] == "true"]
    assert len(ref) == 1 and float(ref[0]["error_density_profile"]) == 0.0
    for row in rows:
        assert int(row["n_particles"]) == 120
        if row["status"] == "completed":
            assert float(row["wall_time_s"]) > 0 and float(row["particle_steps_per_s"]) > 0
            assert 0.0 <= float(row["error_density_profile"]) <= 1.0
        else:  # a diverged configuration has no error, and its reason
            assert row["status"] == "diverged" and row["error_density_profile"] == ""
            assert row["message"].startswith("diverged at step ")
    f32 = [r for r in rows if r["simulation.precision"] == "float32"]
    f64 = [r for r in rows if r["simulation.precision"] == "float64"]
    assert float(f32[0]["bytes_per_particle"]) < float(f64[0]["bytes_per_particle"])
    doc = json.loads((out / "tradeoff.json").read_text())
    assert doc["reference"]["kind"] == "self-convergence"
    assert doc["reference"]["settings"] == {"simulation.substeps": 8,
                                            "simulation.precision": "float64"}
    assert sorted(doc["pareto"]) == sorted(x["run_id"] for x in rows if x["pareto"] == "true")
    assert doc["pareto"]
    assert (out / "tradeoff.png").stat().st_size > 10_000
    assert (out / "manifest.json").exists()  # a sweep folder: resumable
    again = invoke(*args)  # completed members are reused (diverged ones run again)
    assert again.exit_code == 0

    def done(rs):
        return [x for x in rs if x["status"] == "completed"]

    assert done(read_csv(out / "tradeoff.csv")) == done(rows)


def test_hydrostatic_has_an_analytic_reference(tmp_path):
    out = tmp_path / "t"
    r = invoke("tradeoff", TANK, "--vary", "simulation.spacing=0.1,0.05", "--set",
               "simulation.t_end=0.4", "-o", out, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[0] == ("hydrostatic.toml: 2 configurations, error on "
                                        "hydrostatic_error (analytic reference), cost = "
                                        "wall time")
    rows = read_csv(out / "tradeoff.csv")
    errors = [float(x["error_hydrostatic_error"]) for x in rows]
    assert all(0 < e < 1 for e in errors) and errors[1] < errors[0]
    assert "observed order in simulation.spacing (dx): " in r.output
    assert json.loads((out / "tradeoff.json").read_text())["reference"] == {
        "kind": "analytic", "case": "hydrostatic"}


def test_dam_break_spacing_ladder_on_the_surge_front(tmp_path):
    out = tmp_path / "t"
    r = invoke("tradeoff", DAM, "--vary", "simulation.spacing=0.1,0.07,0.05", "--set",
               "simulation.t_end=0.2", "-o", out, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    assert "error on surge_front (self-convergence against spacing=0.05)" in r.output
    rows = read_csv(out / "tradeoff.csv")
    assert [int(x["n_particles"]) for x in rows] == [200, 392, 800]
    assert all(float(x["error_surge_front"]) > 0 for x in rows[:2])
    assert float(rows[2]["error_surge_front"]) == 0.0


@pytest.mark.validate
def test_the_issue_thesis_ladder(tmp_path):
    """The issue's first command at full size (8 configurations x 3000 steps)."""
    out = tmp_path / "trade_ddr"
    r = invoke("tradeoff", THESIS, "--vary", "simulation.substeps=1,2,4,8", "--vary",
               "simulation.precision=float32,float64", "-o", out, "--jobs", 2)
    assert r.exit_code == 0, r.output
    rows = read_csv(out / "tradeoff.csv")
    assert {x["status"] for x in rows if x["simulation.substeps"] == "1"} == {"diverged"}
    assert any(x["pareto"] == "true" for x in rows)


def test_a_diverged_reference_is_exit_1(tiny, tmp_path):
    r = invoke("tradeoff", tiny, "--vary", "simulation.substeps=1,2", "--set",
               "ddr.stiffness=5.0", "-o", tmp_path / "t", "--threads", 1, "-q")
    assert r.exit_code == 1
    assert r.output.startswith("error: tradeoff: the reference configuration substeps=2 "
                               "diverged (diverged at step ")
    assert r.output.endswith("; nothing to measure the errors against\n")


def test_every_command_is_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    missing = [n for n in main.commands if f"sphcli {n} " not in readme]
    assert not missing
