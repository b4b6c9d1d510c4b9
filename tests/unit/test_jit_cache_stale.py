"""numba stamps a cached kernel with its own file only, yet inlines jitted callees from
other files; sphcli keys its entries on all its compiled sources (sphcli/jit_cache.py
key_cache_on_compiled_sources). A kernel whose callee in another file changed must not
load its old machine code, and a kernel whose sources did not change must still load from
the cache. Both modes run against the same edit, so the test shows the stale load it
prevents."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CALLEE = """
from numba import njit


@njit(inline="always")
def shift(x):
    return x + {offset}
"""
CALLER = """
from numba import njit

from pkg.callee import shift


@njit(cache=True)
def f(x):
    return shift(x)
"""
RUN = """
import sys
from sphcli.jit_cache import key_cache_on_compiled_sources
if sys.argv[1] == "keyed":
    key_cache_on_compiled_sources(sys.argv[2])
from pkg.caller import f
print(f(1.0))
"""


def run(tmp_path, mode) -> tuple[float, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / f"cache-{mode}"),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)]), "NUMBA_DEBUG_CACHE": "1"}
    r = subprocess.run([sys.executable, str(tmp_path / "run.py"), mode, str(tmp_path / "pkg")],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    return float(lines[-1]), r.stdout


@pytest.mark.parametrize("mode", ["keyed", "numba's own"])
def test_an_edited_callee_in_another_file_is_recompiled(tmp_path, mode):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "caller.py").write_text(CALLER)
    (tmp_path / "run.py").write_text(RUN)
    callee = tmp_path / "pkg" / "callee.py"
    callee.write_text(CALLEE.format(offset=1.0))
    value, _ = run(tmp_path, mode)
    assert value == 2.0
    callee.write_text(CALLEE.format(offset=100.0))  # caller.py untouched
    value, _ = run(tmp_path, mode)
    if mode == "keyed":
        assert value == 101.0
        again, log = run(tmp_path, mode)  # nothing changed since: loaded, not compiled
        assert again == 101.0 and "data loaded" in log
    else:  # what sphcli's keying prevents: the old machine code, silently
        assert value == 2.0
