"""The `figures` fixture of the validation tests (tests/validation/figures.py)."""

from __future__ import annotations

import pytest

from tests.validation import figures as _figures

_RUNS: dict[str, dict] = {}


@pytest.fixture
def figures(request):
    """figures(name, value, unit="", target="") records a measured figure of this test."""
    entry = _RUNS.setdefault(request.node.nodeid, {"figures": [], "outcome": "not finished"})

    def record(name: str, value: float, unit: str = "", target: str = "") -> None:
        entry["figures"].append({"name": name, "value": float(value), "unit": unit,
                                 "target": target})
    return record


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    entry = _RUNS.get(item.nodeid)
    if entry is None or report.when != "call":
        return
    if hasattr(report, "wasxfail"):
        entry["outcome"] = "xfailed" if report.skipped else "xpassed"
    else:
        entry["outcome"] = report.outcome
    # Merged as the test finishes: an interrupted run keeps the rows it finished.
    _figures.merge(_figures.FIGURES, {item.nodeid: {**entry, **_figures.stamp()}})
