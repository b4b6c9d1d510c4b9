"""numba's on-disk cache between processes (sphcli/jit_cache.py
make_numba_cache_process_safe): two processes that save different specialisations of one
function at the same moment both keep their entry. Without the lock both read the empty
index, both take data file 1, and the second index write drops the first entry (or, with
other timings, points it at the other signature's code: the segfault seen with two test
workers)."""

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
def plus_one(x):
    return x + 1
"""
# Saves wait at a barrier until both processes are there, then read the index slowly: the
# window in which an unlocked save reads an index the other is about to rewrite.
SAVER = """
import os, sys, time
from numba.core import caching
from sphcli.jit_cache import make_numba_cache_process_safe
if sys.argv[2] == "locked":
    make_numba_cache_process_safe()
index_file = caching.IndexDataCacheFile
read_index, save = index_file._load_index, index_file.save

def slow_read(self):
    overloads = read_index(self)
    time.sleep(0.5)
    return overloads

def save_at_the_barrier(self, key, data):
    open(os.path.join(sys.argv[3], "ready-" + sys.argv[1]), "w").close()
    while len([n for n in os.listdir(sys.argv[3]) if n.startswith("ready-")]) < 2:
        time.sleep(0.01)
    index_file._load_index = slow_read
    return save(self, key, data)

index_file.save = save_at_the_barrier
import racefn
racefn.plus_one(1.5 if sys.argv[1] == "float" else 1)
"""
# explicit signatures: a plain call of plus_one(1) would reuse a loaded float64 overload
# (a safe conversion) without asking the cache
CHECK = """
import json, racefn
from numba.core import types
racefn.plus_one.compile((types.float64,))
racefn.plus_one.compile((types.int64,))
assert racefn.plus_one(1.5) == 2.5 and racefn.plus_one(1) == 2
print(json.dumps({"hits": sum(racefn.plus_one.stats.cache_hits.values()),
                  "misses": sum(racefn.plus_one.stats.cache_misses.values())}))
"""


def _race(tmp_path: Path, mode: str) -> dict:
    work = tmp_path / mode
    (work / "barrier").mkdir(parents=True)
    (work / "racefn.py").write_text(MODULE)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(work / "cache"),
           "PYTHONPATH": os.pathsep.join([str(work), str(ROOT)])}
    procs = [subprocess.Popen([sys.executable, "-c", SAVER, kind, mode, str(work / "barrier")],
                              env=env, cwd=work, stderr=subprocess.PIPE, text=True)
             for kind in ("float", "int")]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    out = subprocess.run([sys.executable, "-c", CHECK], env=env, cwd=work, text=True,
                         capture_output=True, timeout=120)
    if out.returncode != 0:  # the other signature's code ran: wrong value or a crash
        return {"failed": out.returncode}
    return json.loads(out.stdout)


def test_two_processes_saving_at_once_both_keep_their_entry(tmp_path):
    assert _race(tmp_path, "locked") == {"hits": 2, "misses": 0}


@pytest.mark.skipif(sys.platform == "win32", reason="the race needs POSIX timing")
def test_without_the_lock_one_entry_is_lost(tmp_path):
    """The control: the same interleaving without the lock loses an entry (or keeps one
    that points at the other signature's code), so the test above checks the lock and not
    a lucky timing."""
    outcome = _race(tmp_path, "unlocked")
    assert outcome == {"hits": 1, "misses": 1} or "failed" in outcome, outcome
