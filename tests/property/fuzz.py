"""`make fuzz`: random (not derandomized) fuzzing of every target for N minutes; each
failure is shrunk by hypothesis and saved in tests/corpus/ (replayed by make test).

    python -m tests.property.fuzz --minutes 10 [--target scenario|set|h5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hypothesis import HealthCheck, given, settings

from tests.property import fuzz_targets as T
from tests.property.strategies import h5_cases, scenario_cases, set_cases

STRATEGIES = {"scenario": scenario_cases, "set": set_cases(), "h5": h5_cases()}


def fuzz(target: str, seconds: float) -> list[Path]:
    """Run one target until `seconds` pass; return the saved failures."""
    saved: list[Path] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        last: dict = {}

        @settings(max_examples=200, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        @given(case=STRATEGIES[target])
        def run(case):
            if time.monotonic() > deadline:
                return
            with tempfile.TemporaryDirectory() as tmp:
                try:
                    T.TARGETS[target](case, Path(tmp))
                except Exception:
                    last["case"] = case  # hypothesis replays the shrunk case last
                    raise

        try:
            run()
        except Exception as exc:  # a failure: keep the shrunk case
            path = T.save(target, last["case"])
            saved.append(path)
            print(f"{target}: {type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
                  f" -> {path}")
    return saved


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--target", choices=sorted(T.TARGETS), action="append")
    a = ap.parse_args()
    targets = a.target or sorted(T.TARGETS)
    share = 60.0 * a.minutes / len(targets)
    found = [p for t in targets for p in fuzz(t, share)]
    print(f"fuzzed {', '.join(targets)} for {a.minutes:g} min: {len(found)} new failing "
          f"case(s) in {T.CORPUS}")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
