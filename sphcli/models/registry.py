"""The one place that lists the models. A model is a package under sphcli/models/ whose
`SPEC` (a ModelSpec) is registered here; the first is the default `simulation.model`.

The registry also composes the scenario type: the model-independent `Scenario` with every
registered model's tables, `simulation.model` narrowed to the registered names and
`output.fields` to the fields they write. Its `catalog` is this registry, which the
scenario layer asks for a model's checks."""

from __future__ import annotations

import typing
from typing import Iterable, Literal

from pydantic import create_model

from sphcli.errors import InputError
from sphcli.models import ddr, dfsph, wcsph
from sphcli.models.base import Knob, Model, ModelSpec
from sphcli.scenario.schema import CommonTables, F, Output, Scenario, Simulation


class Registry:
    """Model specs by name (insertion order), and the scenario type composed from them."""

    def __init__(self, specs: Iterable[ModelSpec] = ()):
        self._specs: dict[str, ModelSpec] = {}
        self._schema: type[Scenario] | None = None
        for s in specs:
            self.register(s)

    def register(self, spec: ModelSpec) -> ModelSpec:
        if not isinstance(spec, ModelSpec):
            raise TypeError(f"{spec!r} is not a ModelSpec")
        self._specs[spec.name] = spec
        self._schema = None
        return spec

    def unregister(self, name: str) -> None:
        self._specs.pop(name, None)
        self._schema = None

    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    def specs(self) -> tuple[ModelSpec, ...]:
        return tuple(self._specs.values())

    def spec(self, name: str) -> ModelSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise InputError(f"unknown model \"{name}\" (registered: "
                             f"{', '.join(self._specs)})") from None

    def knobs(self) -> dict[str, Knob]:
        out: dict[str, Knob] = {}
        for s in self._specs.values():
            out.update(s.knobs)
        return out

    def schema(self) -> type[Scenario]:
        """The scenario type of the registered models (rebuilt after a registration)."""
        if self._schema is None:
            self._schema = self._compose()
        return self._schema

    def _compose(self) -> type[Scenario]:
        names = self.names()
        fields: list[str] = []
        for s in self._specs.values():
            fields += [f for f in s.output_fields if f not in fields]
        models = "; ".join(f"`{s.name}` = {s.summary}" for s in self._specs.values())
        sim_field = Simulation.model_fields["model"]
        sim = create_model("Simulation", __base__=Simulation, __module__=__name__,
                           model=(Literal[names], F(names[0], f"Physics model: {models}.",
                                                    sim_field.json_schema_extra["unit"])))
        out_field = Output.model_fields["fields"]
        out = create_model("Output", __base__=Output, __module__=__name__,
                           fields=(list[Literal[tuple(fields)]],
                                   F(out_field.default, out_field.description)))
        # file order: the model's tables after [[fluid]], its arrays of tables after
        # [[obstacles]]
        tables, arrays = {}, {}
        for s in self._specs.values():
            for key, (ann, info) in s.sections.items():
                (arrays if typing.get_origin(ann) is list else tables)[key] = (ann, info)
        common = {k: (f.annotation, f) for k, f in CommonTables.model_fields.items()}
        common["simulation"] = (sim, F(sim(), common["simulation"][1].description))
        common["output"] = (out, F(out(), common["output"][1].description))
        fields = {}
        for key, value in common.items():
            fields[key] = value
            if key == "fluid":
                fields.update(tables)
            elif key == "obstacles":
                fields.update(arrays)
        schema = create_model("Scenario", __base__=Scenario, __module__=__name__, **fields)
        schema.catalog = self
        return schema


REGISTRY = Registry([ddr.SPEC, wcsph.SPEC, dfsph.SPEC])


def spec_of(sc: Scenario) -> ModelSpec:
    """The spec of a scenario's model."""
    return REGISTRY.spec(sc.simulation.model)


def build_model(sc: Scenario) -> Model:
    return spec_of(sc).build(sc)
