import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# One numba cache inside the build tree for every test process (make test sets it too).
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / "build" / "numba_cache"))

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
