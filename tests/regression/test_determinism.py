"""Same scenario and seed -> identical results for any thread count; another seed differs."""

from pathlib import Path

import numba
import pytest

from sphcli.io.compare import compare_files
from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file

THESIS = Path(__file__).resolve().parents[2] / "scenarios" / "thesis.toml"
SHORT = [("simulation.steps", 150), ("simulation.output_every", 25)]


def run(tmp_path, name, threads, extra=()):
    loaded = load_scenario(THESIS, SHORT + list(extra))
    out = tmp_path / f"{name}.h5"
    res = run_to_file(loaded, out, threads=threads, xdmf=False)
    assert res.status == "completed"
    return out


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("extra", [[], [("simulation.precision", "float32")],
                                   [("ddr.viscosity_linear", 0.2), ("ddr.viscosity_quadratic", 0.1)]],
                         ids=["float64", "float32", "viscous"])
def test_one_and_two_threads_identical(tmp_path, extra):
    a = run(tmp_path, "t1", 1, extra)
    b = run(tmp_path, "t2", 2, extra)
    diffs = compare_files(a, b, exact=True)
    assert diffs and all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


def test_seed_controls_the_result(tmp_path):
    a = run(tmp_path, "a", 2)
    b = run(tmp_path, "b", 2)
    c = run(tmp_path, "c", 2, [("simulation.seed", 99)])
    assert all(d.ok for d in compare_files(a, b, exact=True))
    pos = {d.name: d for d in compare_files(a, c, exact=True)}
    assert not pos["particles/fluid/position/value"].ok
    assert pos["particles/fluid/position/value"].max_abs > 1e-3
