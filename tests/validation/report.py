"""Writes build/validate/figures.json (what `make validate` measured) as the table between
the markers in docs/validation.md:

    python -m tests.validation.report              # print the table
    python -m tests.validation.report --update docs/validation.md
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tests.validation.figures import FIGURES

BEGIN = "<!-- make validate figures: begin (python -m tests.validation.report; do not edit) -->"
END = "<!-- make validate figures: end -->"


def fmt(value: float) -> str:
    if value == 0 or 1e-3 <= abs(value) < 1e5:
        return f"{value:.4g}"
    return f"{value:.3e}"


def table(runs: dict[str, dict]) -> str:
    rows = ["| test | figure | value | target | outcome | commit, date |",
            "|---|---|---|---|---|---|"]
    for nodeid in sorted(runs):
        run = runs[nodeid]
        test = nodeid.split("::", 1)[-1]
        for f in run["figures"]:
            value = fmt(f["value"]) + (f" {f['unit']}" if f["unit"] else "")
            rows.append(f"| `{test}` | {f['name']} | {value} | {f['target']} | "
                        f"{run['outcome']} | {run['commit']}, {run['date']} |")
    return "\n".join(rows)


def update(doc: Path, text: str) -> None:
    body = doc.read_text()
    if BEGIN not in body or END not in body:
        raise SystemExit(f"{doc}: no markers {BEGIN!r} ... {END!r}")
    head, rest = body.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--update", type=Path, default=None)
    ap.add_argument("--figures", type=Path, default=FIGURES)
    a = ap.parse_args(argv)
    try:
        runs = json.loads(a.figures.read_text())
    except OSError:
        print(f"{a.figures}: no figures yet (run make validate)", file=sys.stderr)
        return 1
    text = table(runs)
    if a.update is None:
        print(text)
    else:
        update(a.update, text)
        print(f"{a.update}: {sum(len(r['figures']) for r in runs.values())} figures of "
              f"{len(runs)} tests")
    return 0


if __name__ == "__main__":
    sys.exit(main())
