"""`sphcli stability`: axis grammar, integer axes, each cell's rest lattice, the
classification rules, and small maps end to end (ddr and wcsph)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from sphcli.models import load_scenario, spec_of
from sphcli.run import driver
from sphcli.studies.stability import axis_values, classify, parse_axis, plan
from sphcli.sweep.expand import member_scenario
from tests.helpers import invoke_caught as invoke

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"







def test_axis_values():
    assert parse_axis("ddr.stiffness=0.001:1:log:4", "--x") == ("ddr.stiffness", 0.001, 1.0,
                                                                True, 4)
    assert axis_values(0.001, 1.0, True, 4, False, "") == (0.001, 0.01, 0.1, 1.0)
    assert axis_values(1, 8, False, 8, True, "") == (1, 2, 3, 4, 5, 6, 7, 8)
    assert axis_values(1, 16, True, 5, True, "") == (1, 2, 4, 8, 16)


@pytest.mark.parametrize("x,message", [
    ("ddr.stiffness=0.001:1:log", "--x ddr.stiffness=0.001:1:log: expected KEY=LO:HI:log|lin:N, "
                                  "e.g. ddr.stiffness=0.001:1:log:8"),
    ("ddr.stiffness=0:1:log:4", "--x ddr.stiffness=0:1:log:4: expected LO > 0 on a log axis"),
    ("ddr.stiffness=1:0.1:lin:4", "--x ddr.stiffness=1:0.1:lin:4: expected LO < HI"),
    ("ddr.stiffness=0.1:1:geo:4", "--x ddr.stiffness=0.1:1:geo:4: expected the scale log or "
                                  "lin, got \"geo\""),
    ("ddr.stiffness=0.1:1:lin:x", "--x ddr.stiffness=0.1:1:lin:x: expected an integer number "
                                  "of cells N, got \"x\""),
    ("ddr.stiffness=0.1:1:lin:500", "--x ddr.stiffness=0.1:1:lin:500: expected 1 to 100 "
                                    "cells, got 500"),
    ("simulation.substeps=1:4:lin:8", "--x simulation.substeps=1:4:lin:8: an integer key; the 8 "
                                      "cells round to repeated values (1, 1, 2, 2, 3, 3, 4, 4); "
                                      "use fewer cells or a wider range"),
    ("ddr.stiffness", "--x ddr.stiffness: expected KEY=VALUE"),
])
def test_bad_axes_are_one_line_and_exit_2(tiny, tmp_path, x, message):
    r = invoke("stability", tiny, "--x", x, "--y", "ddr.gravity=0.001:0.01:log:2", "-o",
               tmp_path / "s")
    assert r.exit_code == 2, r.output
    assert r.output == f"error: {message}\n"
    assert not (tmp_path / "s").exists()


def test_a_bad_cell_value_names_the_key(tiny, tmp_path):
    r = invoke("stability", tiny, "--x", "ddr.stiffness=-1:1:lin:2", "--y",
               "ddr.gravity=0.001:0.01:log:2", "-o", tmp_path / "s")
    assert r.exit_code == 2
    assert r.output == f"error: {tiny}: ddr.stiffness: expected >= 0, got -1.0 (set by --vary)\n"


def test_each_cell_starts_at_its_own_rest_lattice():
    p = plan(THESIS, "ddr.stiffness=0.001:0.05:log:2", "ddr.gravity=0.00981:0.01:lin:2",
             steps=10)
    by_k = {}
    for m in p.members:
        sc = member_scenario(m).scenario
        by_k[sc.ddr.stiffness] = driver.build_model(sc).frame([]).position
    base = driver.build_model(load_scenario(THESIS).scenario).frame([]).position
    # the base's parameters give the base's particles (region fitted to its lattice)
    assert np.allclose(by_k[0.05], base, atol=1e-9)
    # k = 0.001 does not fit 500 particles into thesis.toml's region at its rest spacing
    # (3.19); its cell keeps the 21 x 24 lattice shape instead
    low = by_k[0.001]
    assert low.shape == (500, 2)
    gaps = np.diff(np.unique(np.round(low[:, 0], 9)))
    assert gaps.min() == pytest.approx(3.187, abs=1e-3)


def metrics(**kw):
    m = {"steps_done": 400, "frames": 41, "ke_cv": 0.05, "height_std": 0.3, "spread": 1.0,
         "density_ratio": 0.8, "leak_fraction": 0.0, "divergence": ""}
    m.update(kw)
    return m


@pytest.mark.parametrize("status,kw,wcsph,expected", [
    ("completed", {}, False, ("stable", "no criterion exceeded")),
    ("diverged", {"divergence": "displacement"}, False, ("diverged", "stopped: displacement")),
    ("diverged", {"divergence": "outside the box"}, False,
     ("leaked", "stopped: a particle more than r outside the box")),
    ("completed", {"leak_fraction": 0.02}, False,
     ("leaked", "0.02 of the particles > 0.5 r past a wall")),
    ("completed", {"leak_fraction": 0.005}, False, ("stable", "no criterion exceeded")),
    ("completed", {"leak_fraction": 0.005}, True, ("leaked", "leaks 0.005 of the particles")),
    ("completed", {"ke_cv": 0.8}, False, ("oscillating", "ke_cv 0.8 > 0.5")),
    ("completed", {"height_std": 2.5}, False, ("oscillating", "height_std 2.5 > 1")),
    ("completed", {"spread": 3.5}, False, ("oscillating", "spread 3.5 > 2 (gas-like)")),
    ("completed", {"density_ratio": 0.1}, False,
     ("oscillating", "density_ratio 0.1 < 0.5 (gas-like)")),
    ("completed", {"density_ratio": math.nan}, True, ("stable", "no criterion exceeded")),
    ("failed", {}, False, ("failed", "the run failed")),
])
def test_classification(status, kw, wcsph, expected):
    sc = load_scenario(DAM if wcsph else THESIS).scenario
    facts = spec_of(sc).stability_facts(sc)
    assert classify(status, metrics(**kw), facts) == expected


@pytest.mark.parametrize("status,kw,expected", [
    ("completed", {"energy_growth": 0.25}, ("heating", "energy_growth 0.25 > ddr.heating_limit 0.1")),
    ("completed", {"energy_growth": 0.09}, ("stable", "no criterion exceeded")),
    ("completed", {"energy_growth": -0.4}, ("stable", "no criterion exceeded")),  # viscous loss
    ("diverged", {"divergence": "heating"}, ("heating", "stopped: heating")),
    # a leak is reported before heating, heating before oscillation
    ("completed", {"energy_growth": 0.25, "leak_fraction": 0.02},
     ("leaked", "0.02 of the particles > 0.5 r past a wall")),
    ("completed", {"energy_growth": 0.25, "ke_cv": 0.8},
     ("heating", "energy_growth 0.25 > ddr.heating_limit 0.1")),
])
def test_heating_classification(status, kw, expected):
    sc = load_scenario(THESIS).scenario
    spec = spec_of(sc)
    assert classify(status, metrics(**kw), spec.stability_facts(sc), spec.conserved(sc)) \
        == expected


def test_no_heating_class_without_a_conserved_observable():
    """wcsph declares no conserved quantity: energy_growth is never a criterion."""
    sc = load_scenario(DAM).scenario
    spec = spec_of(sc)
    assert spec.conserved(sc) is None
    assert classify("completed", metrics(energy_growth=5.0), spec.stability_facts(sc),
                    spec.conserved(sc))[0] == "stable"


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_ddr_map_end_to_end(tiny, tmp_path):
    out = tmp_path / "s"
    r = invoke("stability", tiny, "--x", "ddr.stiffness=0.05:5:log:2", "--y",
               "ddr.gravity=0.00981:1:log:2", "-o", out, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0].startswith("tiny.toml: 2 x 2 cells (ddr.stiffness x ddr.gravity): ")
    assert lines[-1] == f"wrote {out / 'stability.csv'}, {out / 'stability.png'}"
    rows = read_csv(out / "stability.csv")
    assert list(rows[0])[:4] == ["ddr.stiffness", "ddr.gravity", "class", "reason"]
    cells = {(float(x["ddr.stiffness"]), float(x["ddr.gravity"])): x["class"] for x in rows}
    assert cells == {(0.05, 0.00981): "stable", (5.0, 0.00981): "diverged",
                     (0.05, 1.0): "leaked", (5.0, 1.0): "diverged"}
    assert (out / "stability.png").stat().st_size > 10_000
    assert (out / "manifest.json").exists()


def test_wcsph_map(tmp_path):
    out = tmp_path / "s"
    r = invoke("stability", DAM, "--x", "sph.cfl=0.25:10:log:2", "--y", "sph.alpha=0.1:0.1:lin:1",
               "--set", "simulation.spacing=0.1", "--set", "simulation.t_end=0.1", "-o", out,
               "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    rows = read_csv(out / "stability.csv")
    assert [(x["sph.cfl"], x["class"]) for x in rows] == [("0.25", "stable"),
                                                           ("10", "diverged")]
    assert r.output.splitlines()[0] == ("dam_break.toml: 2 x 1 cells (sph.cfl x sph.alpha): "
                                        "stable liquid 1, diverged 1")
