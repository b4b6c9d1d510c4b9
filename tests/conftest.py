import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# One numba cache inside the build tree for every test process (make test sets it too).
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / "build" / "numba_cache"))
# OpenMP threads that sleep when idle: numba's omp layer (libgomp) spins by default, and two
# xdist workers with two threads each on two cores spend half their CPU spinning (warm
# cache, tests/physics/test_wcsph.py + test_naive_oracles.py + test_io.py at -n 2: 104 / 105 s
# spinning, 50.3 / 50.5 s passive, 2026-12-18). Read by libgomp when it loads, so set here,
# before any test imports numba's parallel code; subprocesses inherit it. Results do not
# depend on it (they do not depend on the thread count).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pytest  # noqa: E402

from tests.helpers import invoke, write_tiny  # noqa: E402


@pytest.fixture
def cli():
    """The CLI invoke helper: `cli("run", path, "-o", out)` -> click Result."""
    return invoke


@pytest.fixture
def tiny(tmp_path) -> Path:
    """tests/helpers.py TINY_DDR written to tmp_path/tiny.toml (a frame every 10 steps)."""
    return write_tiny(tmp_path)


@pytest.fixture
def toy_model():
    """The ballistic test model (tests/toy_model.py), registered for the test only."""
    from sphcli.models import REGISTRY
    from tests import toy_model

    REGISTRY.register(toy_model.SPEC)
    try:
        yield toy_model
    finally:
        REGISTRY.unregister(toy_model.SPEC.name)
