"""How a scenario error names a key and a value: one line each, user-facing key paths."""

from __future__ import annotations

import difflib
import json
import re
import typing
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


def user_loc(loc: tuple, doc: Any = None, missing: bool = False) -> tuple:
    """The key path of an error as the user wrote it: pydantic's union member tags
    (`constrained-float`, `literal['rest']`, `circle`) are left out. With the document,
    a segment is kept only where it names a key or an index of it (or the missing key at
    the end); without, the known tag forms are dropped."""
    out: list = []
    node = doc
    for i, item in enumerate(loc):
        last = i == len(loc) - 1
        if doc is None:
            if not _is_tag(item, loc[i - 1] if i else None):
                out.append(item)
            continue
        if isinstance(node, dict) and isinstance(item, str) and item in node:
            out.append(item)
            node = node[item]
        elif isinstance(node, list) and isinstance(item, int) and 0 <= item < len(node):
            out.append(item)
            node = node[item]
        elif last and missing and isinstance(node, dict):
            out.append(item)  # the key that is missing
        # else: a union member's tag (the value stays the node)
    return tuple(out)


_TAG = re.compile(r"^(constrained-\w+|literal\[.*\]|[a-z-]+\[.*\]|int|float|str|bool|none|"
                  r"list|dict|tagged-union)$")


def _is_tag(item, previous) -> bool:
    if not isinstance(item, str):
        return False
    if item in _UNION_TAGS and isinstance(previous, int):
        return True
    return bool(_TAG.match(item)) and previous is not None


def _loc_path(loc: tuple) -> str:
    return ".".join(key_segment(item) for item in loc) or "(top level)"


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
    if isinstance(value, int) and abs(value) >= 10**40:  # no 4,000-digit line (or repr error)
        digits = int(abs(value).bit_length() * 0.30103) + 1
        return f"an integer of about {digits} digits"
    return repr(value)


def _expected(err: dict) -> str:
    """What was expected, from one pydantic error (without the "got ...")."""
    text = err["msg"]
    text = re.sub(r"^Input should be", "expected", text)
    text = re.sub(r"^Input should have", "expected", text)
    text = text.replace("Value error, ", "")
    text = re.sub(r" or instance of \w+", "", text)
    if err["type"] == "finite_number":
        text = "expected a finite number"
    for a, b in _PHRASES:
        text = text.replace(a, b)
    return _one_line(text)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _known_keys(schema, loc: tuple) -> list[str]:
    """The keys a table at `loc` (a path into the scenario type) accepts."""
    node = schema
    for item in loc:
        if isinstance(item, int):
            continue
        fields = getattr(node, "model_fields", None)
        if not fields or item not in fields:
            return []
        node = fields[item].annotation
        for _ in range(3):  # list[T], T | None, Annotated[...]: the table type inside
            args = [a for a in typing.get_args(node) if isinstance(a, type)]
            if getattr(node, "model_fields", None) or not args:
                break
            node = args[0]
    fields = getattr(node, "model_fields", None)
    return list(fields) if fields else []


def _suggestion(schema, loc: tuple) -> str:
    """" (did you mean ...?)" for a misspelled key, like click does for options."""
    if schema is None or not loc or not isinstance(loc[-1], str):
        return ""
    close = difflib.get_close_matches(loc[-1], _known_keys(schema, loc[:-1]), n=1,
                                      cutoff=0.7)
    return f" (did you mean {close[0]}?)" if close else ""


def format_errors(exc: ValidationError, overridden: list[str], doc: Any = None,
                  schema=None) -> list[str]:
    """One line per error, key paths as the user wrote them (`doc`: the validated
    document). A value that fails every member of a union (fluid.0.spacing: a number or
    "rest") is one line naming every alternative."""
    lines: list[str] = []
    merged: dict[str, int] = {}  # path -> index in lines of a union's line
    alternatives: dict[str, list[str]] = {}
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        kind = err["type"]
        uloc = user_loc(loc, doc, missing=kind == "missing")
        tagged = len(uloc) < len(loc) and kind not in ("missing", "extra_forbidden") \
            and not any(isinstance(i, str) and i in _UNION_TAGS for i in loc)
        path = _loc_path(uloc)
        if kind == "extra_forbidden":
            msg = "unknown key" + _suggestion(schema, loc)
        elif kind == "missing":
            msg = "missing required key"
        elif kind == "union_tag_invalid":
            msg = f"expected shape \"rectangle\" or \"circle\", got {describe_value(err['ctx']['tag'])}"
            path = _loc_path(uloc + ("shape",))
        elif kind in ("too_short", "too_long"):
            ctx = err.get("ctx", {})
            bound = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
            word = "at least" if kind == "too_short" else "at most"
            msg = f"expected {word} {bound} items, got {ctx.get('actual_length')}"
        elif kind == "union_tag_not_found":
            msg = "missing required key shape (\"rectangle\" or \"circle\")"
        elif kind == "recursion_loop":
            msg = "expected a value nested less deeply"
        else:
            expected = _expected(err)
            if tagged:  # one alternative of a union: one line for all of them
                alts = alternatives.setdefault(path, [])
                alt = re.sub(r"^expected ", "", expected)
                if alt not in alts:
                    alts.append(alt)
                msg = f"expected {' or '.join(alts)}, got {describe_value(err['input'])}"
                if path in merged:
                    lines[merged[path]] = mark(path, msg, overridden)
                    continue
                merged[path] = len(lines)
            else:
                msg = f"{expected}, got {describe_value(err['input'])}"
        lines.append(mark(path, msg, overridden))
    return lines
