"""Load, override and validate scenarios; report every error at once, one line each.

The functions here take the scenario type to validate with (`schema`): the model-
independent `Scenario` composed with every registered model's tables. sphcli.models
passes the registry's (`sphcli.models.load_scenario`), so this layer names no model."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from pydantic import ValidationError

from sphcli.errors import ScenarioError
from sphcli.scenario import randomize
from sphcli.scenario.checks import semantic_errors
from sphcli.scenario.messages import format_errors, mark
from sphcli.scenario.overrides import apply_override
from sphcli.scenario.reading import depth_problem, dump_toml, read_toml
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
    """Validate a TOML document (with `--set` overrides) strictly: ScenarioError with one
    line per problem, each naming `source` and a key path as the user wrote it. A document
    that nests deeper than a scenario can (reading.MAX_DEPTH) is refused before it is
    copied or validated (a document from a trajectory file is not bounded by read_toml)."""
    problem = depth_problem(doc)
    if problem is not None:
        raise ScenarioError([f"{source}: {problem[0]}: {problem[1]}"])
    doc = copy.deepcopy(doc)
    overridden = []
    for key, value in overrides:
        apply_override(doc, key, value)
        overridden.append(key)
    problem = depth_problem(doc)
    if problem is not None:
        raise ScenarioError([f"{source}: {mark(*problem, overridden)}"])
    with np.errstate(all="ignore"):  # the checks' arithmetic at the extremes is bounded
        scenario, problems = _validate(doc, source, overridden, schema)
    if problems:
        raise ScenarioError([f"{source}: {mark(p, m, overridden)}" for p, m in problems])
    return LoadedScenario(scenario, source)


def _validate(doc: dict, source: str, overridden: list[str], schema: type[Scenario]):
    try:
        scenario = schema.model_validate(doc)
    except ValidationError as exc:
        raise ScenarioError([f"{source}: {line}"
                             for line in format_errors(exc, overridden, doc, schema)]) from None
    problems = semantic_errors(scenario)
    if not problems and scenario.randomize is not None:
        # the concrete scene of this seed; the worst case was checked above, this re-check
        # only guards the drawing code
        scenario = randomize.resolve(scenario)
        problems = semantic_errors(scenario)
    return scenario, problems
