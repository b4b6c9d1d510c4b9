"""numba's on-disk cache and fresh compiles (sphcli/jit_cache.py compile_callees_afresh):
a kernel compiled afresh compiles its jitted callees too instead of linking the code of
callees loaded from the cache, which another process compiled. Such a library segfaulted
when loaded later (the dam-break sequence in tests/validation/test_jit_cache_links.py);
here the mechanism, on two small functions."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODULE = """
from numba import njit


@njit(cache=True)
def leaf(x):
    return 2 * x + 1


@njit(cache=True)
def top(x):
    return leaf(x) + leaf(x + 1)
"""
# argv[1]: the function to call; argv[2]: "fresh" installs compile_callees_afresh
CALL = """
import json, sys
if sys.argv[2] == "fresh":
    from sphcli.jit_cache import compile_callees_afresh
    compile_callees_afresh()
import linkfn
value = getattr(linkfn, sys.argv[1])(3)
print(json.dumps({"value": int(value),
                  "leaf_hits": sum(linkfn.leaf.stats.cache_hits.values()),
                  "top_hits": sum(linkfn.top.stats.cache_hits.values())}))
"""


def _calls(tmp_path: Path, mode: str) -> list[dict]:
    work = tmp_path / mode
    work.mkdir()
    (work / "linkfn.py").write_text(MODULE)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(work / "cache"),
           "PYTHONPATH": os.pathsep.join([str(work), str(ROOT)])}
    results = []
    for name in ("leaf", "top", "top"):  # leaf cached first, then top compiled, then loaded
        out = subprocess.run([sys.executable, "-c", CALL, name, mode], env=env, cwd=work,
                             text=True, capture_output=True, timeout=300)
        assert out.returncode == 0, out.stderr
        results.append(json.loads(out.stdout))
    return results


@pytest.mark.parametrize("mode", ["fresh", "numba"])
def test_a_fresh_compile_does_not_link_callees_from_the_cache(tmp_path, mode):
    first, compiled, loaded = _calls(tmp_path, mode)
    assert first["value"] == 7 and compiled["value"] == 16 == loaded["value"]
    assert loaded["top_hits"] == 1  # the kernel itself is cached and loaded as before
    if mode == "fresh":
        assert compiled["leaf_hits"] == 0  # compiled afresh with top
    else:  # numba's own behaviour, which the fix changes: leaf's cached code linked
        assert compiled["leaf_hits"] == 1
