"""The numba disk cache is hit: a second process does not recompile the kernels."""

import json
import os
import subprocess
import sys

PROBE = r"""
import json, time
t0 = time.perf_counter()
from sphcli.cost.bench import pool_document
from sphcli.models import validate_document
from sphcli.run.driver import build_model
from sphcli.models.ddr import kernels as K
for precision in ("float64", "float32"):
    m = build_model(validate_document(pool_document(300, precision=precision), "probe").scenario)
    m.advance(1)
print(json.dumps({"hits": sum(K.advance.stats.cache_hits.values()),
                  "misses": sum(K.advance.stats.cache_misses.values()),
                  "seconds": time.perf_counter() - t0}))
"""


def probe():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         env=dict(os.environ), check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_second_process_hits_the_cache():
    probe()  # fills the cache if this is the first process to use it
    second = probe()
    assert second["misses"] == 0 and second["hits"] == 2, second
