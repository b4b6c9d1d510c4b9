"""Load, override and validate scenarios; report every error at once, one line each.

The functions here take the scenario type to validate with (`schema`): the model-
independent `Scenario` composed with every registered model's tables. sphcli.models
passes the registry's (`sphcli.models.load_scenario`), so this layer names no model."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from pydantic import ValidationError

from sphcli.errors import ScenarioError
from sphcli.scenario import randomize
from sphcli.scenario.checks import semantic_errors
from sphcli.scenario.messages import format_errors, mark
from sphcli.scenario.overrides import apply_override
from sphcli.scenario.reading import dump_toml, read_toml
from sphcli.scenario.schema import Scenario


@dataclass(frozen=True)
class LoadedScenario:
    scenario: Scenario
    source: str  # file path, for messages

    @property
    def toml(self) -> str:
        return dump_toml(self.scenario)


def load_scenario(path: str | Path, overrides: Iterable[tuple[str, Any]] = (), *,
                  schema: type[Scenario]) -> LoadedScenario:
    """Read a TOML scenario, apply `--set` overrides, validate strictly."""
    doc = read_toml(path)
    return validate_document(doc, str(path), overrides, schema=schema)


def validate_document(doc: dict, source: str, overrides: Iterable[tuple[str, Any]] = (), *,
                      schema: type[Scenario]) -> LoadedScenario:
    doc = copy.deepcopy(doc)
    overridden = []
    for key, value in overrides:
        apply_override(doc, key, value)
        overridden.append(key)
    try:
        scenario = schema.model_validate(doc)
    except ValidationError as exc:
        raise ScenarioError([f"{source}: {line}" for line in format_errors(exc, overridden)]) from None
    problems = semantic_errors(scenario)
    if not problems and scenario.randomize is not None:
        # the concrete scene of this seed; the worst case was checked above, this re-check
        # only guards the drawing code
        scenario = randomize.resolve(scenario)
        problems = semantic_errors(scenario)
    if problems:
        raise ScenarioError([f"{source}: {mark(p, m, overridden)}" for p, m in problems])
    return LoadedScenario(scenario, source)
