"""numba's on-disk cache and fresh compiles (sphcli/jit_cache.py
never_save_code_linked_from_the_cache): a kernel compiled afresh that linked a callee
loaded from the cache, code another process compiled, is used but not saved. Such a
library segfaulted when loaded later (the dam-break sequence in
tests/validation/test_jit_cache_links.py); here the mechanism, on two small functions."""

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
# argv[1]: the function to call; argv[2]: "guarded" installs the guard
CALL = """
import json, sys
if sys.argv[2] == "guarded":
    from sphcli.jit_cache import never_save_code_linked_from_the_cache
    never_save_code_linked_from_the_cache()
import linkfn
value = getattr(linkfn, sys.argv[1])(3)
print(json.dumps({"value": int(value),
                  "leaf_hits": sum(linkfn.leaf.stats.cache_hits.values()),
                  "top_hits": sum(linkfn.top.stats.cache_hits.values())}))
"""


def _calls(tmp_path: Path, mode: str, names) -> list[dict]:
    work = tmp_path / mode
    work.mkdir()
    (work / "linkfn.py").write_text(MODULE)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(work / "cache"),
           "PYTHONPATH": os.pathsep.join([str(work), str(ROOT)])}
    results = []
    for name in names:  # one process each
        out = subprocess.run([sys.executable, "-c", CALL, name, mode], env=env, cwd=work,
                             text=True, capture_output=True, timeout=300)
        assert out.returncode == 0, out.stderr
        results.append(json.loads(out.stdout))
    return results


@pytest.mark.parametrize("mode", ["guarded", "numba"])
def test_a_kernel_linking_a_cached_callee_is_not_saved(tmp_path, mode):
    # leaf cached first; top then compiled with leaf's cached code; then top again
    first, linked, again = _calls(tmp_path, mode, ["leaf", "top", "top"])
    assert first["value"] == 7 and linked["value"] == 16 == again["value"]
    assert linked["leaf_hits"] == 1  # the cached callee was linked
    if mode == "guarded":
        assert again["top_hits"] == 0  # not saved: linked again from leaf's entry
        assert again["leaf_hits"] == 1
    else:  # numba's own behaviour, which the guard changes: saved and loaded
        assert again["top_hits"] == 1


def test_a_kernel_compiled_with_its_callees_is_still_saved(tmp_path):
    compiled, loaded = _calls(tmp_path, "guarded", ["top", "top"])
    assert compiled["value"] == 16 == loaded["value"]
    assert compiled["top_hits"] == 0 and loaded["top_hits"] == 1
