"""Key reference (markdown) generated from the scenario type of the registered models
(`sphcli keys`, docs/keys.md via `make docs`)."""

from __future__ import annotations

import json
import types
import typing

from pydantic import BaseModel

from sphcli.models import REGISTRY
from sphcli.scenario.schema import Circle, Rectangle

_ARRAYS = {"fluid": "[[fluid]]", "obstacles": "[[obstacles]]", "interactions": "[[interactions]]"}


def _type_name(ann) -> str:
    origin = typing.get_origin(ann)
    args = typing.get_args(ann)
    if origin is typing.Annotated:
        base = _type_name(args[0])
        for meta in args[1:]:
            n = getattr(meta, "min_length", None)
            if n is not None and getattr(meta, "max_length", None) == n:
                return f"{base.replace('array of ', '')}[{n}]"
        return base
    if origin is typing.Literal:
        return " \\| ".join(f'"{a}"' for a in args)
    if origin is list:
        return "array of " + _type_name(args[0])
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        names = [_type_name(a) for a in args if a is not type(None)]
        return " or ".join(names) + (" (optional)" if type(None) in args else "")
    if isinstance(ann, type):
        return {"float": "float", "int": "integer", "str": "string", "bool": "boolean"}.get(
            ann.__name__, ann.__name__)
    return str(ann)


def _default(field) -> str:
    if field.is_required():
        return "required"
    d = field.default
    if isinstance(d, BaseModel) or (isinstance(d, list) and d and isinstance(d[0], BaseModel)):
        return "-"
    if d is None:
        return "none"
    if isinstance(d, float):
        return f"{d:.6g}"
    return json.dumps(d)


def _rows(model: type[BaseModel], prefix: str):
    for name, field in model.model_fields.items():
        ann = field.annotation
        sub = None
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            sub = ann
        if sub is not None:
            yield from _rows(sub, f"{prefix}{name}.")
            continue
        unit = (field.json_schema_extra or {}).get("unit", "-")
        yield (f"`{prefix}{name}`", _type_name(field.metadata and typing.Annotated[ann, *field.metadata] or ann),
               unit, _default(field), field.description or "")


def _section_model(ann):
    """The table type of a section annotation (a list or an optional of it unwrapped)."""
    if typing.get_origin(ann) in (list, typing.Union, types.UnionType):
        return next(a for a in typing.get_args(ann) if a is not type(None))
    return ann


def key_reference() -> str:
    """Every scenario key with type, unit, default and meaning, as markdown tables: the
    common tables, then each registered model's."""
    schema = REGISTRY.schema()
    sections = [("[simulation]", "simulation"), ("[domain]", "domain"), ("[[fluid]]", "fluid"),
                ("[[obstacles]] shape = \"rectangle\"", Rectangle),
                ("[[obstacles]] shape = \"circle\"", Circle),
                ("[output]", "output"), ("[randomize]", "randomize")]
    for spec in REGISTRY.specs():
        for key, (ann, _) in spec.sections.items():
            title = f"[[{key}]]" if typing.get_origin(ann) is list else f"[{key}]"
            sections.append((f"{title} (model \"{spec.name}\")", key))
    out = []
    for title, key in sections:
        if isinstance(key, str):
            model = _section_model(schema.model_fields[key].annotation)
            is_array = typing.get_origin(schema.model_fields[key].annotation) is list
            prefix = f"{key}.N." if is_array else f"{key}."
        else:
            model, prefix = key, "obstacles.N."
        out.append(f"#### `{title}`\n")
        out.append("| key | type | unit | default | meaning |")
        out.append("|---|---|---|---|---|")
        for row in _rows(model, prefix):
            out.append("| " + " | ".join(c.replace("|", "\\|") if i != 1 else c
                                         for i, c in enumerate(row)) + " |")
        out.append("")
    return "\n".join(out)


START, END = "<!-- keys:start -->", "<!-- keys:end -->"


def update_readme(path: str) -> None:
    """Replace the generated block of a markdown file (docs/keys.md) with the current
    reference."""
    from pathlib import Path

    p = Path(path)
    text = p.read_text()
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    p.write_text(f"{head}{START}\n{key_reference().strip()}\n{END}{tail}")


if __name__ == "__main__":
    import sys

    if len(sys.argv) == 3 and sys.argv[1] == "--update":
        update_readme(sys.argv[2])
    else:
        print(key_reference())
