"""The model-independent scenario layer: TOML reading and error wording, the common tables,
geometry, overrides and the common checks. Loading a full scenario (with the models'
tables) goes through the registry: `sphcli.models.load_scenario`."""

from sphcli.scenario.loader import LoadedScenario
from sphcli.scenario.overrides import parse_set, parse_vary
from sphcli.scenario.reading import dump_toml, read_toml
from sphcli.scenario.schema import Scenario

__all__ = ["LoadedScenario", "Scenario", "dump_toml", "parse_set", "parse_vary", "read_toml"]
