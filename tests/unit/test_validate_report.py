"""The make-validate figures table (tests/validation/figures.py, report.py): a run's tests
replace their own rows only, and the table lands between the markers of the doc."""

from __future__ import annotations

import json

import pytest

from tests.validation import figures, report


def test_a_partial_run_replaces_only_its_own_tests(tmp_path):
    path = tmp_path / "figures.json"
    old = {"a::t1": {"figures": [{"name": "x", "value": 1.0, "unit": "%", "target": "< 2 %"}],
                     "outcome": "passed", "commit": "aaa", "date": "2026-12-01"},
           "a::t2": {"figures": [], "outcome": "failed", "commit": "aaa", "date": "2026-12-01"}}
    path.write_text(json.dumps(old))
    new = {"a::t2": {"figures": [{"name": "y", "value": 0.5, "unit": "dx", "target": "< 0.2"}],
                     "outcome": "xfailed", "commit": "bbb", "date": "2026-12-18"}}
    table = figures.merge(path, new)
    assert table["a::t1"] == old["a::t1"] and table["a::t2"] == new["a::t2"]
    assert json.loads(path.read_text()) == table


def test_the_table_goes_between_the_markers(tmp_path):
    doc = tmp_path / "validation.md"
    doc.write_text(f"# V\n\nbefore\n\n{report.BEGIN}\nold table\n{report.END}\n\nafter\n")
    runs = {"tests/x.py::test_tank[cubic]": {
        "figures": [{"name": "drift", "value": 0.069, "unit": "dx", "target": "< 0.2"},
                    {"name": "ratio", "value": 1.71, "unit": "x", "target": "<= 2"}],
        "outcome": "passed", "commit": "abc1234", "date": "2026-12-18"}}
    report.update(doc, report.table(runs))
    text = doc.read_text()
    assert "old table" not in text and text.startswith("# V\n\nbefore\n")
    assert text.rstrip().endswith("after")
    assert "| `test_tank[cubic]` | drift | 0.069 dx | < 0.2 | passed | abc1234, 2026-12-18 |" in text
    assert "| `test_tank[cubic]` | ratio | 1.71 x | <= 2 | passed |" in text
    report.update(doc, report.table(runs))  # again: the same document
    assert doc.read_text() == text


def test_a_doc_without_markers_is_refused(tmp_path):
    doc = tmp_path / "plain.md"
    doc.write_text("# no markers\n")
    with pytest.raises(SystemExit):
        report.update(doc, "table")
    assert doc.read_text() == "# no markers\n"


def test_merges_from_parallel_processes_keep_every_row(tmp_path):
    # The workers of `pytest -n 2` merge as their tests finish, possibly at the same moment.
    import multiprocessing

    path = tmp_path / "figures.json"
    rows = [{f"w{w}::t{i}": {"figures": [], "outcome": "passed"}} for w in range(4)
            for i in range(25)]
    with multiprocessing.get_context("fork").Pool(4) as pool:
        pool.starmap(figures.merge, [(path, row) for row in rows])
    assert sorted(json.loads(path.read_text())) == sorted(k for row in rows for k in row)
    assert not list(tmp_path.glob("*.tmp"))
