"""The figures `make validate` measures, kept for the docs (issue 16: the README/docs
tables regenerated from make validate output).

A validation test takes the `figures` fixture (tests/validation/conftest.py) and records what
it measured before it asserts: `figures("drift", 0.144, "dx", "< 0.2")`. At the end of the
session the figures of every test that ran replace that test's earlier ones in
build/validate/figures.json, with its outcome, the commit and the date; tests that did not
run keep theirs (a partial `make validate -k ...` updates only its own rows).
`python -m tests.validation.report --update docs/validation.md` (run by `make validate`)
writes them as the table between the markers in docs/validation.md."""

from __future__ import annotations

import datetime
import json
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIGURES = ROOT / "build" / "validate" / "figures.json"


def commit() -> str:
    """The checked-out commit (short), with "+dirty" when the tree has changes."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                              capture_output=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, text=True, capture_output=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head or "unknown") + ("+dirty" if dirty.strip() else "")


def merge(path: Path, runs: dict[str, dict]) -> dict[str, dict]:
    """The file's tests with those of `runs` replaced (or added); written back."""
    try:
        table = json.loads(path.read_text())
    except (OSError, ValueError):
        table = {}
    table.update(runs)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    return table


def stamp() -> dict:
    return {"commit": commit(), "date": datetime.date.today().isoformat()}
