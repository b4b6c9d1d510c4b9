"""Replay of every case `make fuzz` found and saved in tests/corpus/ (each one a
regression test from then on)."""

import json

import pytest

from tests.property import fuzz_targets as T

CASES = sorted(T.CORPUS.glob("*.json")) if T.CORPUS.exists() else []


def test_the_corpus_is_not_empty():
    assert CASES, "tests/corpus/ holds no case: the replay would test nothing"


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_corpus_case(path, tmp_path):
    saved = json.loads(path.read_text())
    T.TARGETS[saved["target"]](saved["case"], tmp_path)
