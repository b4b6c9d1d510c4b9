"""The dam-break sequence that segfaulted on a warm numba cache (sphcli/jit_cache.py
compile_callees_afresh): on an empty cache, the LagrangeBench dam break with continuity
density, then with summation density, then each again from the cache. Without the fix the
fourth run, summation loaded from the cache, called a null pointer (exit -11 / 139)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DAM = ROOT / "scenarios" / "datasets" / "lagrangebench" / "dam.toml"

pytestmark = pytest.mark.validate


def test_summation_after_continuity_loads_from_a_warm_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    for k, density in enumerate(["continuity", "summation"] * 2):
        out = tmp_path / f"run{k}.h5"
        proc = subprocess.run(
            [sys.executable, "-m", "sphcli", "run", str(DAM), "--set", "simulation.t_end=0.06",
             "--set", f'sph.density="{density}"', "--threads", "1", "-o", str(out),
             "--no-xdmf", "-q"], env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, (k, density, proc.returncode, proc.stderr[-2000:])
        assert out.exists()
