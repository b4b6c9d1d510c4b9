"""Bounded property-based fuzzing of every input sphcli takes (scenario text and values,
--set, HDF5 trajectories), derandomized so every run tries the same cases; the long,
random run is `make fuzz` (tests/property/fuzz.py), whose failures land in tests/corpus/
and are replayed by test_corpus.py."""

import pytest
from hypothesis import HealthCheck, given, settings

from tests.property import fuzz_targets as T
from tests.property.strategies import h5_cases, scenario_cases, set_cases

# a numpy warning would be a second line on stderr: make it an error here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


def bounded(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


@bounded(120)
@given(case=scenario_cases)
def test_scenarios(tmp_path_factory, case):
    T.scenario(case, tmp_path_factory.mktemp("fz"))


@bounded(200)
@given(case=set_cases())
def test_set_overrides(tmp_path_factory, case):
    T.sets(case, tmp_path_factory.mktemp("fz"))


@bounded(25)
@given(case=h5_cases())
def test_trajectory_mutations(tmp_path_factory, case):
    T.h5(case, tmp_path_factory.mktemp("fz"))
