"""Physics: WCSPH particle shifting (sph.shifting = "fickian") keeps the reduced tank at
rest, and its files are the same bytes with 1 and 2 threads."""

import os
import subprocess
import sys

import h5py
import numpy as np
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.models import load_scenario
from sphcli.models.wcsph.model import WCSPHModel
from tests.physics.test_wcsph import ROOT, TANK_AT_REST, run_model


def test_reduced_tank_at_rest_holds_still_with_shifting():
    """tank_at_rest.toml with sph.shifting = "fickian" at dx = 0.05 (400 particles) for 3 s:
    the same bounds as without shifting (kinetic energy at most 2x its running minimum from
    2 s, drift below 0.2 dx from 2 s to 3 s, per-row pressure error below 1 %). Measured
    2026-12-18: 1.50x, 0.038 dx, 0.19 % (without shifting 1.23x, 0.033 dx, 0.27 %; with the
    tensile weight R = 0.2 of Lind / Sun: 1.24x, 0.30 dx, 1.02 %, so this test can fail)."""
    dx = 0.05
    sc = load_scenario(TANK_AT_REST, [("simulation.spacing", dx), ("simulation.t_end", 3.0),
                                      ("sph.shifting", "fickian")]).scenario
    result, frames = run_model(WCSPHModel(sc))
    assert result.status == "completed"
    t = np.array([f.time for f in frames])
    ke = np.array([f.observables["kinetic_energy"] for f in frames])
    after = t >= 2.0 - 1e-9
    assert np.max(ke[after] / np.minimum.accumulate(ke[after])) <= 2.0
    x2 = frames[int(np.argmin(np.abs(t - 2.0)))].position
    drift = np.max(np.hypot(*(frames[-1].position - x2).T)) / dx
    assert drift < 0.2, drift
    row = frames[-1].observables["hydrostatic_error"]
    assert row < 0.01, row
    assert all(f.observables["leaks"] == 0 for f in frames)


def test_shifted_files_are_bit_identical_with_one_and_two_threads(tmp_path):
    """The reduced tank with shifting for 0.2 s in two processes, NUMBA_NUM_THREADS = 1 and
    2: the same position and observable bytes."""
    sets = ["--set", "simulation.spacing=0.05", "--set", "simulation.t_end=0.2",
            "--set", "output.interval=0.05", "--set", "output.precision=float64",
            "--set", 'sph.shifting="fickian"', "--set", "sph.gravity_ramp=0"]
    out = {}
    for threads in (1, 2):
        path = tmp_path / f"t{threads}.h5"
        env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": str(threads)}
        r = subprocess.run([sys.executable, "-m", "sphcli", "run", str(TANK_AT_REST), "-o",
                            str(path), "--threads", str(threads), "-q", *sets], env=env,
                           cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        with h5py.File(path, "r") as f:
            pos = f["particles/fluid/position/value"][...]
            ke = f["observables/kinetic_energy/value"][...]
        out[threads] = (pos, ke)
    (p1, k1), (p2, k2) = out[1], out[2]
    assert p1.shape[0] == 5 and p1.tobytes() == p2.tobytes()
    assert k1.tobytes() == k2.tobytes() and k1[-1] > 0


def test_shifting_coefficients_need_shifting():
    r = CliRunner().invoke(main, ["validate", str(TANK_AT_REST), "--set",
                                  "sph.shifting_coefficient=2"])
    assert r.exit_code == 2, r.output
    assert r.output == (f"error: {TANK_AT_REST}: sph.shifting_coefficient: expected "
                        "sph.shifting = \"fickian\" with sph.shifting_coefficient set, got "
                        "shifting = \"none\" (set by --set)\n")
