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


def test_order_of_an_h2_ladder_from_consecutive_rungs():
    """u_h(t) = u(t) + C h^2 g(t): the errors against the finest member are
    C (h^2 - h_ref^2) |g|, whose plain slope over-estimates 2; Richardson from every three
    consecutive rungs recovers it (tests/unit/test_richardson.py has the order-0.6 case)."""
    t = np.linspace(0.0, 1.0, 51)
    hs = [1.0, 0.5, 0.25, 0.125, 0.0625]

    def sig(h):
        return t, (np.sin(3 * t) + 0.7 * h**2 * (1.0 + t))[:, None]

    rows = [{"run_id": f"r{h}", "params": {"simulation.spacing": h}, "status": "completed",
             "reference": h == hs[-1], "wall_time_s": 1.0 / h, "error": math.nan,
             "pareto": False} for h in hs]
    for r in rows:
        r["error"] = 0.0 if r["reference"] else distance(
            sig(r["params"]["simulation.spacing"]), sig(hs[-1]), "surge_front", (4.0, 3.0))
    sigs = {r["run_id"]: sig(r["params"]["simulation.spacing"]) for r in rows}
    (o,) = orders(rows, ["simulation.spacing"], sigs, "surge_front", (4.0, 3.0))
    assert o["points"] == 5 and len(o["richardson"]) == 3
    for tr in o["richardson"]:
        assert tr["order"] == pytest.approx(2.0, abs=1e-9)
    slope = fit_order(hs[:-1], [r["error"] for r in rows[:-1]])
    assert slope > 2.1  # the bias of measuring against the finest rung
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
     "--observable height: expected one of centroid_path, density_profile, energy, "
     "final_positions, kinetic_energy, max_density, mean_density, outside_box, surge_front"),
    (["--vary", "simulation.substeps=2,4", "--observable", "hydrostatic_error"],
     "--observable hydrostatic_error: expected one of centroid_path, density_profile, "
     "energy, final_positions, kinetic_energy, max_density, mean_density, outside_box, surge_front"),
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
                        "(vs the most accurate rung substeps=8 precision=float64 "
                        "(self-convergence)), cost = wall time")
    assert "Pareto-optimal settings (cheapest first):" in lines
    ref_line = [s for s in lines if s.startswith("  substeps=8 precision=float64: ")]
    assert len(ref_line) == 2  # its error, and its place on the Pareto front
    assert ref_line[0] == "  substeps=8 precision=float64: 0 (the reference)"
    assert "error 0 (the reference)" in ref_line[1]
    orders_ = [s for s in lines if s.startswith("observed order in simulation.substeps")]
    # substeps=1 diverges: one triple (2, 4, 8) at float32 and one at float64
    assert len(orders_) == 2 and all("(2, 4, 8; differences " in s for s in orders_)
    assert all("Richardson from three consecutive rungs: " in s for s in orders_)
    assert lines[-1] == (f"wrote {out / 'tradeoff.csv'}, {out / 'tradeoff.json'}, "
                         f"{out / 'tradeoff.png'}")
    rows = read_csv(out / "tradeoff.csv")
    assert list(rows[0]) == ["run_id", "simulation.substeps", "simulation.precision", "status",
                             "reference", "pareto", "n_particles", "steps_done",
                             "wall_time_s", "particle_steps_per_s", "model_bytes",
                             "bytes_per_particle", "error_density_profile_vs_most_accurate",
                             "message"]
    assert len(rows) == 8
    ref = [r for r in rows if r["reference"] == "true"]
    assert len(ref) == 1 and float(ref[0]["error_density_profile_vs_most_accurate"]) == 0.0
    for row in rows:
        assert int(row["n_particles"]) == 120
        if row["status"] == "completed":
            assert float(row["wall_time_s"]) > 0 and float(row["particle_steps_per_s"]) > 0
            assert 0.0 <= float(row["error_density_profile_vs_most_accurate"]) <= 1.0
        else:  # a diverged configuration has no error, and its reason
            assert row["status"] == "diverged" and row["error_density_profile_vs_most_accurate"] == ""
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
                                        "hydrostatic_error (vs the analytic hydrostatic "
                                        "profile rho0 |g| (H - y)), cost = wall time")
    rows = read_csv(out / "tradeoff.csv")
    errors = [float(x["error_hydrostatic_error_vs_analytic_profile"]) for x in rows]
    assert all(0 < e < 1 for e in errors) and errors[1] < errors[0]
    assert ("observed order in simulation.spacing (dx), Richardson from three consecutive "
            "rungs: n/a (2 usable rungs; 3 needed)") in r.output
    assert "log-log slope of the error vs the analytic hydrostatic profile" in r.output
    assert json.loads((out / "tradeoff.json").read_text())["reference"] == {
        "kind": "external", "what": "the analytic hydrostatic profile rho0 |g| (H - y)",
        "tag": "analytic_profile", "measure": "value"}


def test_dam_break_spacing_ladder_against_martin_moyce(tmp_path):
    """The dam break's leading edge is measured against the experiment (T = 3 is t = 0.68 s),
    every rung, no self-convergence reference; the order from the three rungs."""
    out = tmp_path / "t"
    r = invoke("tradeoff", DAM, "--vary", "simulation.spacing=0.1,0.07,0.05", "--set",
               "simulation.t_end=0.7", "-o", out, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    assert ("error on surge_front (vs Martin & Moyce 1952 (both columns)), cost = wall "
            "time") in r.output
    rows = read_csv(out / "tradeoff.csv")
    assert [int(x["n_particles"]) for x in rows] == [200, 392, 800]
    errors = [float(x["error_surge_front_vs_martin_moyce_1952"]) for x in rows]
    assert all(0 < e < 0.5 for e in errors)
    assert all(x["reference"] == "false" for x in rows)
    assert ("observed order in simulation.spacing (dx), Richardson from three consecutive "
            "rungs: ") in r.output
    doc = json.loads((out / "tradeoff.json").read_text())
    assert doc["reference"]["tag"] == "martin_moyce_1952"
    (o,) = doc["orders"]
    assert [t["values"] for t in o["richardson"]] == [[0.1, 0.07, 0.05]]


def test_dam_break_self_convergence_on_another_observable(tmp_path):
    out = tmp_path / "t"
    r = invoke("tradeoff", DAM, "--vary", "simulation.spacing=0.1,0.05", "--set",
               "simulation.t_end=0.2", "--observable", "centroid_path", "-o", out,
               "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    assert ("error on centroid_path (vs the most accurate rung spacing=0.05 "
            "(self-convergence))") in r.output
    rows = read_csv(out / "tradeoff.csv")
    assert float(rows[1]["error_centroid_path_vs_most_accurate"]) == 0.0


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
