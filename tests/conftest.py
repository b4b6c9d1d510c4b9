import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# One numba cache inside the build tree for every test process (make test sets it too).
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / "build" / "numba_cache"))

import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402


def run_cli(*args):
    """Invoke the sphcli CLI in-process (click's CliRunner); arguments may be paths."""
    from sphcli.cli import main

    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture
def cli():
    """The CLI invoke helper: `cli("run", path, "-o", out)` -> click Result."""
    return run_cli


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
