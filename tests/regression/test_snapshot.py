"""Snapshot regression: the stored small run, compared through the same library code as
`sphcli compare`. Tolerances: rtol 1e-9, atol 1e-9 (positions are O(10), stored as float64;
run-to-run on one machine is bitwise equal, the slack only absorbs a different libm).
A change of one model constant by 1e-6 (relative) must break it."""

from pathlib import Path

import pytest

from sphcli.io.compare import compare_files
from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file

HERE = Path(__file__).resolve().parents[1] / "snapshots"
SCENARIO = HERE / "ddr_small.toml"
SNAPSHOT = HERE / "ddr_small.h5"
RTOL = ATOL = 1e-9


def fresh(tmp_path, overrides=()):
    out = tmp_path / "fresh.h5"
    res = run_to_file(load_scenario(SCENARIO, overrides), out, threads=2, xdmf=False)
    assert res.status == "completed"
    return out


def test_matches_stored_snapshot(tmp_path):
    diffs = compare_files(fresh(tmp_path), SNAPSHOT, rtol=RTOL, atol=ATOL)
    names = {d.name for d in diffs}
    assert "particles/fluid/position/value" in names and "observables/kinetic_energy/value" in names
    assert "observables/energy/value" in names  # the conserved observable is compared too
    assert all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


@pytest.mark.parametrize("key", ["ddr.stiffness", "ddr.near_stiffness", "ddr.gravity",
                                 "ddr.viscosity_linear", "ddr.obstacle_response"])
def test_a_1e6_change_of_a_constant_breaks_it(tmp_path, key):
    sc = load_scenario(SCENARIO).scenario
    section, name = key.split(".")
    value = getattr(getattr(sc, section), name) * (1 + 1e-6)
    diffs = compare_files(fresh(tmp_path, [(key, value)]), SNAPSHOT, rtol=RTOL, atol=ATOL)
    bad = [d for d in diffs if not d.ok]
    assert any(d.name == "particles/fluid/position/value" for d in bad), [d.line() for d in diffs]
