"""Scenario files as TOML: reading (with line/column error wording) and writing the
resolved scenario back."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import tomli_w

from sphcli.errors import InputError, ScenarioError

_AT_LINE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")
_AT_END = re.compile(r"\s*\(at end of document\)\s*$")


def dump_toml(scenario) -> str:
    """The resolved scenario (every default filled in) as TOML text. Keys that belong to
    another model than the scenario's are left out, so the text reloads as the same
    scenario (the composed scenario type's catalog knows which)."""
    doc = scenario.model_dump(mode="python", exclude_none=True)
    catalog = type(scenario).catalog
    model = scenario.simulation.model
    for owner in (catalog.specs() if catalog is not None else ()):
        if owner.name == model:
            continue
        for table, key in owner.owned_keys:
            if key is None:
                doc.pop(table, None)
            else:
                doc.get(table, {}).pop(key, None)
    if scenario.output.interval is not None and "output_every" not in \
            scenario.simulation.model_fields_set:
        doc["simulation"].pop("output_every", None)
    return tomli_w.dumps(doc)


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a TOML scenario file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_toml_text(raw, str(path))


def parse_toml_text(raw: bytes | str, source: str) -> dict:
    if isinstance(raw, bytes):
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError([f"{source}: not valid UTF-8 (byte {exc.start})"]) from None
    else:
        text = raw
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _AT_LINE.search(msg)
        if m:
            msg = _AT_LINE.sub("", msg)
            raise ScenarioError([f"{source}: line {m.group(1)}, column {m.group(2)}: "
                                 f"TOML syntax error: {msg}"]) from None
        if _AT_END.search(msg):  # where the document ends, as a line and a column
            lines = text.split("\n")
            raise ScenarioError([f"{source}: line {len(lines)}, column {len(lines[-1]) + 1}: "
                                 f"TOML syntax error: {_AT_END.sub('', msg)} (at the end of "
                                 "the file)"]) from None
        raise ScenarioError([f"{source}: TOML syntax error: {msg}"]) from None
