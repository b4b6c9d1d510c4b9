"""Fuzz targets: one input -> every command that takes it, with the property every command
keeps on any input: an exit code it documents, no traceback, an error of one line per
problem. Shared by the bounded property tests (test_fuzz.py, in `make test`), the long fuzz
run (`make fuzz`, fuzz.py) and the replay of the saved failures (tests/corpus/).

An input is plain data (JSON-able), so a failing case can be stored and replayed:
- scenario: {"text": TOML text}: validate; if valid, run --dry-run, then a short run;
- set:      {"sets": ["KEY=VALUE", ...]}: validate and run --dry-run of thesis.toml with them;
- h5:       {"cuts": [offset or -1], "flips": [[offset, byte], ...]}: a small trajectory
            with its bytes cut and flipped, through inspect, render, compare, repair,
            resume and run --from.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

from click.testing import CliRunner

from sphcli.cli import main

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "corpus"
THESIS = ROOT / "scenarios" / "thesis.toml"
SMALL_RUN = 3  # steps of the short run of a valid fuzzed scenario
MAX_PARTICLE_STEPS = 2e5  # a valid scenario is run only when this cheap (estimate)


class Broken(AssertionError):
    """A command broke the property on an input."""


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=True)


def _short(text: str, n: int = 300) -> str:
    return text if len(text) <= n else f"{text[:n // 2]}...{text[-n // 2:]}"


def check(result, args, allowed=(0, 2)) -> None:
    """Exit code allowed, no exception escaped, stderr/stdout error lines one per problem."""
    what = _short(" ".join(map(str, args)))
    exc = result.exception
    if exc is not None and not isinstance(exc, SystemExit):
        raise Broken(f"{what}: {type(exc).__name__}: {_short(str(exc))}") from exc
    if result.exit_code not in allowed:
        raise Broken(f"{what}: exit {result.exit_code}: {_short(result.output)}")
    if "Traceback" in result.output:
        raise Broken(f"{what}: a traceback in the output")
    if result.exit_code == 2:
        errors = [ln for ln in result.output.splitlines() if ln.strip()]
        if not errors or not all(ln.startswith(("error: ", "Error: ", "Usage: ", "Try "))
                                 for ln in errors if not ln.startswith("  ")):
            raise Broken(f"{what}: exit 2 without one-line errors: {_short(result.output)!r}")


def scenario(case: dict, tmp: Path) -> None:
    path = tmp / "fuzz.toml"
    path.write_bytes(case["text"].encode("utf-8", "surrogateescape"))
    r = invoke("validate", path)
    check(r, ["validate", path])
    if r.exit_code != 0:
        return
    r = invoke("run", path, "--dry-run")
    check(r, ["run", path, "--dry-run"])
    if r.exit_code != 0 or not _cheap(path):
        return
    out = tmp / "fuzz.h5"
    args = ["run", path, "-o", out, "--force", "-q", "--threads", 1, "--no-xdmf", "--steps",
            SMALL_RUN]
    check(invoke(*args), args, allowed=(0, 2, 3))


def _cheap(path: Path) -> bool:
    from sphcli.cost.estimate import estimate
    from sphcli.models import load_scenario

    try:
        est = estimate(load_scenario(path, [("simulation.steps", SMALL_RUN)]).scenario, 1)
    except Exception:  # the dry run above accepted it: a later check may still refuse
        return False
    return est.particle_steps <= MAX_PARTICLE_STEPS and est.n_walls < 5e4


def sets(case: dict, tmp: Path) -> None:
    args = ["validate", THESIS]
    for s in case["sets"]:
        args += ["--set", s]
    check(invoke(*args), args)
    dry = ["run", THESIS, "--dry-run", *args[2:]]
    check(invoke(*dry), dry)


_GOOD: dict[str, Path] = {}


def good_run(tmp_root: Path) -> Path:
    """A small checkpointed thesis run (made once per process)."""
    if "run" not in _GOOD:
        out = tmp_root / "good.h5"
        r = invoke("run", THESIS, "-o", out, "--force", "-q", "--threads", 1, "--no-xdmf",
                   "--steps", 40, "--set", "fluid.0.count=40", "--set",
                   "simulation.output_every=10", "--checkpoint-every", 20)
        assert r.exit_code == 0, r.output
        _GOOD["run"] = out
    return _GOOD["run"]


def h5(case: dict, tmp: Path) -> None:
    src = good_run(tmp.parent)
    data = bytearray(src.read_bytes())
    for offset, byte in case.get("flips", []):
        if data:
            data[offset % len(data)] = byte & 0xFF
    for cut in case.get("cuts", []):
        if cut >= 0:
            del data[cut % max(1, len(data)):]
    bad = tmp / "bad.h5"
    bad.write_bytes(bytes(data))
    commands = [
        (["inspect", bad], (0, 2)),
        (["inspect", bad, "--json"], (0, 2)),
        (["render", bad, "-o", tmp / "bad.png", "--frame", -1], (0, 2)),
        (["compare", bad, src], (0, 1, 2)),
        (["repair", bad, "-o", tmp / "repaired.h5"], (0, 1, 2)),
        (["run", THESIS, "--from", bad, "-o", tmp / "from.h5", "--force", "-q", "--threads", 1,
          "--no-xdmf", "--steps", 60, "--set", "fluid.0.count=40"], (0, 2, 3)),
    ]
    for args, allowed in commands:
        check(invoke(*args), args, allowed)
    copy = tmp / "resume.h5"
    shutil.copyfile(bad, copy)
    args = ["resume", copy, "--threads", 1, "-q"]
    check(invoke(*args), args, allowed=(0, 2, 3))


TARGETS = {"scenario": scenario, "set": sets, "h5": h5}


def save(target: str, case: dict) -> Path:
    """Store a failing case under tests/corpus/ (its replay is part of `make test`)."""
    CORPUS.mkdir(exist_ok=True)
    text = json.dumps({"target": target, "case": case}, sort_keys=True, ensure_ascii=True)
    name = f"{target}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.json"
    (CORPUS / name).write_text(text + "\n")
    return CORPUS / name


def encode_text(data: bytes) -> str:
    """Scenario bytes as a str that round-trips through JSON (invalid UTF-8 kept)."""
    return data.decode("utf-8", "surrogateescape")
