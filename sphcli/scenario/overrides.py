"""`--set KEY=VALUE` / `--vary KEY=V1,V2` grammar, shared by run, sweep and tradeoff.

KEY is a dotted path; integer segments index arrays of tables (`fluid.0.count`).
VALUE is one TOML literal (`0.05`, `[200.0, 100.0]`, `"float32"`); a bare word such as
`float32` is taken as a string for convenience.
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

from sphcli.errors import InputError
from sphcli.scenario.reading import MAX_DEPTH, depth_problem, too_deep, too_long_integer

_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]+))*$")


def _shown(text: str) -> str:
    """A value as an error message quotes it: one line, at most 60 characters."""
    text = " ".join(text.split())
    return text if len(text) <= 60 else text[:57] + "..."


def parse_literal(text: str, where: str) -> Any:
    """One TOML literal; a bare identifier-like word becomes a string. Nesting deeper than
    a scenario can (reading.MAX_DEPTH) and integers beyond the interpreter's digit limit
    are refused."""
    text = text.strip()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.match(text) and text not in ("true", "false", "inf", "nan"):
            return text
        raise InputError(f"{where}: '{_shown(text)}' is not a TOML literal "
                         f"(examples: 0.05, 12, true, \"text\", [1.0, 2.0])") from None
    except RecursionError:
        raise InputError(f"{where}: {too_deep()}") from None
    except ValueError:  # an integer beyond the interpreter's digit limit
        raise InputError(f"{where}: {too_long_integer()}") from None
    if depth_problem({"v": value}) is not None:
        raise InputError(f"{where}: {too_deep()}")
    return value


def split_key_value(item: str, option: str) -> tuple[str, str]:
    if "=" not in item:
        raise InputError(f"{option} {_shown(item)}: expected KEY=VALUE")
    key, value = item.split("=", 1)
    key = key.strip()
    if key.count(".") >= MAX_DEPTH:
        raise InputError(f"{option} {_shown(key)}: expected a key of at most {MAX_DEPTH} "
                         f"dotted segments, got {key.count('.') + 1}")
    if not _KEY.match(key):
        raise InputError(f"{option} {_shown(item)}: '{_shown(key)}' is not a dotted key such "
                         "as ddr.stiffness or fluid.0.count")
    return key, value


def parse_set(item: str) -> tuple[str, Any]:
    """`KEY=VALUE` -> (key, value)."""
    key, value = split_key_value(item, "--set")
    return key, parse_literal(value, f"--set {key}")


def split_top_level(text: str) -> list[str]:
    """Split on commas that are not inside brackets or quotes."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts]


def parse_vary(item: str) -> tuple[str, list[Any]]:
    """`KEY=V1,V2,...` -> (key, [values]); list values in brackets."""
    key, value = split_key_value(item, "--vary")
    items = split_top_level(value)
    if any(v.strip() == "" for v in items):
        raise InputError(f"--vary {item}: expected a value between every two commas "
                         f"(an empty value: write \"\" for an empty string)")
    values = [parse_literal(v, f"--vary {key}") for v in items]
    if not values:
        raise InputError(f"--vary {key}: expected at least one value")
    return key, values


def apply_override(doc: dict, key: str, value: Any, option: str = "--set") -> None:
    """Set `key` (dotted, integer segments index arrays) in a raw TOML document, in place."""
    parts = key.split(".")
    node: Any = doc
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit():
                raise InputError(f"{option} {key}: {'.'.join(parts[:i])} is an array; "
                                 f"expected an index, got '{part}'")
            idx = int(part)
            if idx >= len(node):
                raise InputError(f"{option} {key}: no entry {where} "
                                 f"({'.'.join(parts[:i])} has {len(node)})")
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if part.isdigit():
                raise InputError(f"{option} {key}: {'.'.join(parts[:i]) or 'the scenario'} "
                                 f"is a table; '{part}' is not a key")
            if last:
                node[part] = value
            else:
                if part not in node:
                    node[part] = {}
                node = node[part]
        else:
            raise InputError(f"{option} {key}: {'.'.join(parts[:i])} is a value, not a table")
