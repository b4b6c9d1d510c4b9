"""How a scenario error names a key and a value: one line each, user-facing key paths."""

from __future__ import annotations

import json
import re
from typing import Any

from pydantic import ValidationError

_UNION_TAGS = {"rectangle", "circle"}
_PHRASES = [("a valid integer", "an integer"), ("a valid number", "a number"),
            ("a valid string", "a string"), ("a valid list", "an array"),
            ("a valid boolean", "a boolean"), ("a valid dictionary", "a table"),
            ("greater than or equal to", ">="), ("less than or equal to", "<="),
            ("greater than", ">"), ("less than", "<")]


def mark(path: str, message: str, overridden: list[str]) -> str:
    by_set = any(path == k or path.startswith(k + ".") or k.startswith(path + ".")
                 for k in overridden)
    return f"{path}: {message}" + (" (set by --set)" if by_set else "")


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def key_segment(item) -> str:
    """A key as it appears in a message: bare, or quoted and escaped as TOML writes it
    (a key may hold newlines, quotes, dots or invisible characters)."""
    if isinstance(item, int) or _BARE_KEY.fullmatch(str(item)):
        return str(item)
    return json.dumps(str(item))


def _loc_path(loc: tuple) -> str:
    parts: list[str] = []
    for i, item in enumerate(loc):
        if isinstance(item, str) and item in _UNION_TAGS and i > 0 and isinstance(loc[i - 1], int):
            continue
        parts.append(key_segment(item))
    return ".".join(parts) or "(top level)"


def describe_value(value: Any) -> str:
    """How an error message names a wrong value ("a table", "an array of 3", "\"x\"")."""
    if value is None:
        return "nothing"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):  # escaped: a message stays one line whatever the string holds
        return json.dumps(value) if len(value) < 40 else "a string"
    return repr(value)


def format_errors(exc: ValidationError, overridden: list[str]) -> list[str]:
    lines = []
    for err in exc.errors(include_url=False):
        path = _loc_path(err["loc"])
        kind = err["type"]
        if kind == "extra_forbidden":
            msg = "unknown key"
        elif kind == "missing":
            msg = "missing required key"
        elif kind == "union_tag_invalid":
            msg = f"expected shape \"rectangle\" or \"circle\", got {describe_value(err['ctx']['tag'])}"
            path = _loc_path(tuple(err["loc"]) + ("shape",))
        elif kind in ("too_short", "too_long"):
            ctx = err.get("ctx", {})
            bound = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
            word = "at least" if kind == "too_short" else "at most"
            msg = f"expected {word} {bound} items, got {ctx.get('actual_length')}"
        elif kind == "union_tag_not_found":
            msg = "missing required key shape (\"rectangle\" or \"circle\")"
        else:
            text = err["msg"]
            text = re.sub(r"^Input should be", "expected", text)
            text = re.sub(r"^Input should have", "expected", text)
            text = text.replace("Value error, ", "")
            text = re.sub(r" or instance of \w+", "", text)
            if kind == "finite_number":
                text = "expected a finite number"
            for a, b in _PHRASES:
                text = text.replace(a, b)
            msg = f"{text}, got {describe_value(err['input'])}"
        lines.append(mark(path, msg, overridden))
    return lines
