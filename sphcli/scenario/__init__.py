"""Scenario model: TOML -> validated, fully resolved `Scenario`."""

from sphcli.scenario.loader import LoadedScenario, dump_toml, load_scenario, validate_document
from sphcli.scenario.overrides import parse_set, parse_vary
from sphcli.scenario.schema import Scenario

__all__ = ["LoadedScenario", "Scenario", "dump_toml", "load_scenario", "parse_set",
           "parse_vary", "validate_document"]
