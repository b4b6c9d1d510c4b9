"""Scenario files as TOML: reading (with line/column error wording) and writing the
resolved scenario back.

What is read is bounded before it is parsed: only a regular file (a FIFO or a device is
refused, never opened for a blocking read), at most MAX_SCENARIO_BYTES of it, arrays and
tables nested at most MAX_DEPTH levels (key segments included), and integers of at most
the interpreter's digit limit. Each refusal is one line naming the file."""

from __future__ import annotations

import os
import re
import stat
import sys
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from sphcli.errors import InputError, ScenarioError
from sphcli.scenario import bundled
from sphcli.scenario.messages import key_segment

_AT_LINE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")
_AT_END = re.compile(r"\s*\(at end of document\)\s*$")

MAX_SCENARIO_BYTES = 10 * 1024 * 1024  # a scenario is a few kB; a sweep a few hundred
# levels of nested tables and arrays in a document (a scenario needs 4: fluid.0.region.0);
# dotted keys count one level a segment
MAX_DEPTH = 32
BOM = "\ufeff"


def shared_with(mine, table: str, key: str | None) -> tuple[bool, set[str]]:
    """(the current model owns all of it, the keys of `table` it owns) for another model's
    owned (table, key): a key two models own belongs to both (two solvers of one kind
    share the keys that mean the same to them: the spacing, the kernel, the walls)."""
    whole = (table, None) in mine or (key is not None and (table, key) in mine)
    return whole, {k for t, k in mine if t == table and k is not None}


def dump_toml(scenario) -> str:
    """The resolved scenario (every default filled in) as TOML text. Keys that belong to
    another model than the scenario's are left out, so the text reloads as the same
    scenario (the composed scenario type's catalog knows which)."""
    doc = scenario.model_dump(mode="python", exclude_none=True)
    catalog = type(scenario).catalog
    model = scenario.simulation.model
    mine = set(catalog.spec(model).owned_keys) if catalog is not None else set()
    for owner in (catalog.specs() if catalog is not None else ()):
        if owner.name == model:
            continue
        for table, key in owner.owned_keys:
            whole, shared = shared_with(mine, table, key)
            if whole:
                continue
            if key is None and shared and isinstance(doc.get(table), dict):
                doc[table] = {k: v for k, v in doc[table].items() if k in shared}
            elif key is None:
                doc.pop(table, None)
            else:
                doc.get(table, {}).pop(key, None)
    if scenario.output.interval is not None and "output_every" not in \
            scenario.simulation.model_fields_set:
        doc["simulation"].pop("output_every", None)
    return tomli_w.dumps(doc)


def _size_text(n: int) -> str:
    return f"{n / 1024 / 1024:.3g} MB" if n >= 1024 * 1024 else f"{n} bytes"


def read_toml(path: str | Path, max_bytes: int = MAX_SCENARIO_BYTES) -> dict:
    """A TOML document from a regular file of at most `max_bytes` (InputError otherwise:
    a FIFO, a device or a directory is refused without a blocking read). A name that is
    no file but a shipped scenario's ("thesis", "validation/dam_break") reads that one."""
    path = bundled.resolve(path)
    try:
        # O_NONBLOCK: opening a FIFO without a writer returns at once instead of waiting
        # for one (it is then refused as not a regular file); no effect on regular files
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)
                     | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a TOML scenario file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"{path}: is a directory, expected a TOML scenario file")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{path}: not a regular file ({_kind(st.st_mode)}), expected a "
                             "TOML scenario file")
        if st.st_size > max_bytes:
            raise InputError(f"{path}: a file of {st.st_size} bytes, expected a scenario "
                             f"file of at most {max_bytes} bytes ({_size_text(max_bytes)})")
        try:
            os.set_blocking(fd, True)
            with os.fdopen(fd, "rb", closefd=True) as f:
                fd = -1
                raw = f.read(max_bytes + 1)  # a file that grows is cut off here
        except OSError as exc:
            raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(raw) > max_bytes:  # it grew while it was read
        raise InputError(f"{path}: a file of more than {max_bytes} bytes, expected a "
                         f"scenario file of at most {max_bytes} bytes ({_size_text(max_bytes)})")
    return parse_toml_text(raw, str(path))


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a file"


_LONG_INT = re.compile(r"[0-9_]{%d,}" % 1000)


def _digits_limit() -> int:
    get = getattr(sys, "get_int_max_str_digits", None)
    return get() if get is not None else 0


def _long_integer(text: str) -> tuple[int, int] | None:
    """(line, column) of the first run of digits longer than the interpreter converts."""
    limit = _digits_limit()
    if not limit:
        return None
    for m in _LONG_INT.finditer(text):
        if sum(ch != "_" for ch in m.group(0)) > limit:
            line = text.count("\n", 0, m.start()) + 1
            return line, m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
    return None


def parse_toml_text(raw: bytes | str, source: str) -> dict:
    """A TOML document (ScenarioError with line and column on a syntax error). A UTF-8
    byte order mark at the start is skipped; nesting deeper than MAX_DEPTH and integers
    longer than the interpreter converts are refused."""
    if isinstance(raw, bytes):
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError([f"{source}: not valid UTF-8 (byte {exc.start})"]) from None
    else:
        text = raw
    if text.startswith(BOM):  # editors on Windows write one; TOML text starts after it
        text = text[1:]
    try:
        doc = tomllib.loads(text)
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
    except RecursionError:
        raise ScenarioError([f"{source}: (top level): {too_deep()}"]) from None
    except ValueError as exc:  # an integer beyond the interpreter's digit limit
        at = _long_integer(text)
        if at is None:
            raise ScenarioError([f"{source}: TOML error: {one_line(str(exc))}"]) from None
        raise ScenarioError([f"{source}: line {at[0]}, column {at[1]}: "
                             f"{too_long_integer()}"]) from None
    problem = depth_problem(doc)
    if problem is not None:
        raise ScenarioError([f"{source}: {problem[0]}: {problem[1]}"])
    return doc


def one_line(text: str) -> str:
    return " ".join(text.split())


def too_deep() -> str:
    return f"expected at most {MAX_DEPTH} levels of nested tables and arrays, got more"


def too_long_integer() -> str:
    return (f"expected an integer of at most {_digits_limit()} digits (far beyond any "
            "key's range), got more")


def depth_problem(doc: Any, limit: int = MAX_DEPTH) -> tuple[str, str] | None:
    """(key path, "expected at most ... levels") when `doc` nests deeper than `limit`
    tables and arrays (walked without recursion; the path names its first two levels);
    None otherwise."""
    if not isinstance(doc, (dict, list)):
        return None
    stack = [(value, (key,)) for key, value in
             (doc.items() if isinstance(doc, dict) else enumerate(doc))]
    while stack:
        node, path = stack.pop()
        if not isinstance(node, (dict, list)):
            continue
        if len(path) >= limit:
            return ".".join(key_segment(k) for k in path[:2]), too_deep()
        items = node.items() if isinstance(node, dict) else enumerate(node)
        stack.extend((v, path + (k,) if len(path) < 2 else path + (None,)) for k, v in items)
    return None
