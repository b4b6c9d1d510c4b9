"""The figures `make validate` measures, kept for the docs (issue 16: the README/docs
tables regenerated from make validate output).

A validation test takes the `figures` fixture (tests/validation/conftest.py) and records what
it measured before it asserts: `figures("drift", 0.144, "dx", "< 0.2")`. As each test finishes,
its figures replace that test's earlier ones in
build/validate/figures.json, with its outcome, the commit and the date; tests that did not
run keep theirs (a partial `make validate -k ...` updates only its own rows).
`python -m tests.validation.report --update docs/validation.md` (run by `make validate`)
writes them as the table between the markers in docs/validation.md."""

from __future__ import annotations

import datetime
import fcntl
import json
import os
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
    """The file's tests with those of `runs` replaced (or added); written back.

    Under an exclusive lock and by an atomic rename, so that the workers of `pytest -n 2`
    (or two validate runs) merging at the same moment both keep their rows."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            table = json.loads(path.read_text())
        except (OSError, ValueError):
            table = {}
        table.update(runs)
        scratch = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        scratch.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
        os.replace(scratch, path)
    return table


def stamp() -> dict:
    return {"commit": commit(), "date": datetime.date.today().isoformat()}
