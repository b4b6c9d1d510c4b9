"""Physics models, one package each, behind one interface (base.py) and one registry
(registry.py). Loading a full scenario goes through the registry, which knows every
model's tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from sphcli.models.base import Model, ModelSpec
from sphcli.models.registry import REGISTRY, build_model, spec_of
from sphcli.scenario import loader as _loader
from sphcli.scenario.loader import LoadedScenario


def scenario_type():
    """The scenario type of the registered models."""
    return REGISTRY.schema()


def load_scenario(path: str | Path, overrides: Iterable[tuple[str, Any]] = ()) -> LoadedScenario:
    """Read a TOML scenario, apply `--set` overrides, validate strictly (every error at
    once, one line each: ScenarioError)."""
    return _loader.load_scenario(path, overrides, schema=REGISTRY.schema())


def validate_document(doc: dict, source: str,
                      overrides: Iterable[tuple[str, Any]] = ()) -> LoadedScenario:
    return _loader.validate_document(doc, source, overrides, schema=REGISTRY.schema())


__all__ = ["REGISTRY", "LoadedScenario", "Model", "ModelSpec", "build_model", "load_scenario",
           "scenario_type", "spec_of", "validate_document"]
