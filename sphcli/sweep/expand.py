"""Sweep expansion: one scenario plus axes -> N fully resolved, validated member scenarios.

Pure: reads the base scenario and sweep files, never writes, never runs anything.

A sweep is a list of *series*. Each series varies one or more keys, either as a grid
(`product`) or pairwise (`zip`), on top of settings that apply to every member (`--set`,
the sweep file's `set`) and to the members of that series (the series' `set`). `--seeds N`
replicates every point N times with `simulation.seed` = base seed + k, k = 0..N-1 (the base
seed is the member's resolved seed before replication, so `--seeds 1` is the plain run).

Precedence, lowest first: base scenario, sweep file `set`, series `set`, `--set`, the
varied values, the replicate seed. A key may not be both set and varied by the same
series, nor varied twice, nor varied while `--seeds` replicates.

Run ids are `<slug>-<hash8>`: the slug names the varied values (`rest_density=5_seed=2`),
the hash is the first 8 hex digits of the SHA-256 of the resolved scenario TOML, so the
same resolved scenario always gets the same id (re-running a sweep resumes it).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from sphcli.errors import InputError, ScenarioError
from sphcli.models import validate_document
from sphcli.scenario.messages import describe_value
from sphcli.scenario.overrides import apply_override
from sphcli.scenario.reading import parse_toml_text, read_toml
from sphcli.scenario.schema import Simulation

MODES = ("product", "zip")
MAX_MEMBERS = 100_000
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]+))*$")
_SLUG_UNSAFE = re.compile(r"[^A-Za-z0-9._+=\-]")
SLUG_MAX = 96


@dataclass(frozen=True)
class Setting:
    """One key = value and where it came from (for error messages)."""

    key: str
    value: Any
    origin: str  # "--set", "--vary", "--seeds", "x.toml set", "x.toml series.0.vary", ...


@dataclass
class Series:
    name: str
    mode: str = "product"
    axes: list[tuple[str, list]] = field(default_factory=list)
    sets: list[Setting] = field(default_factory=list)
    origin: str = "--vary"  # origin label of the axes
    label: list[str] | None = None  # varied keys that name the members (default: all)


@dataclass
class SweepSpec:
    """A sweep before expansion."""

    base: Path                       # the base scenario file
    base_doc: dict                   # its raw TOML document
    sets: list[Setting] = field(default_factory=list)
    series: list[Series] = field(default_factory=list)
    seeds: int | None = None
    source: str = ""                 # what the user named: the sweep file or the scenario
    description: str = ""


@dataclass(frozen=True)
class Member:
    run_id: str
    series: str
    params: dict                     # varied key -> value, in axis order (no seed)
    seed: int
    toml: str                        # the resolved scenario
    label: str                       # the slug without the hash
    source: str                      # base scenario path, for messages


# --- building a spec ----------------------------------------------------------------------

def spec_from_scenario(path: str | Path, sets: Iterable[tuple[str, Any]] = (),
                       varies: Iterable[tuple[str, list]] = (), zip_: bool = False,
                       seeds: int | None = None) -> SweepSpec:
    """A sweep around one scenario file from `--set`/`--vary`/`--zip`/`--seeds`."""
    path = Path(path)
    doc = read_toml(path)
    axes = [(k, list(v)) for k, v in varies]
    series = [Series(name="", mode="zip" if zip_ else "product", axes=axes, origin="--vary")]
    return SweepSpec(base=path, base_doc=doc, sets=[Setting(k, v, "--set") for k, v in sets],
                     series=series, seeds=seeds, source=str(path))


def load_spec(path: str | Path, sets: Iterable[tuple[str, Any]] = (),
              varies: Iterable[tuple[str, list]] = (), zip_: bool = False,
              seeds: int | None = None) -> SweepSpec:
    """The CLI's entry: `path` is either a scenario (axes from `varies`) or a sweep file
    (a TOML document with a top-level `base` key, which scenarios never have)."""
    path = Path(path)
    doc = read_toml(path)
    varies = list(varies)
    if "base" not in doc:
        return spec_from_scenario(path, sets, varies, zip_, seeds)
    problems = []
    if varies:
        problems.append(f"{path}: --vary cannot be combined with a sweep file "
                        f"(put the axes in its [[series]])")
    if zip_:
        problems.append(f"{path}: --zip cannot be combined with a sweep file "
                        f"(use mode = \"zip\" in a series)")
    if problems:
        raise InputError("\n".join(problems))
    spec = parse_sweep_document(doc, path)
    spec.sets.extend(Setting(k, v, "--set") for k, v in sets)
    if seeds is not None:
        spec.seeds = seeds
    return spec


def parse_sweep_text(text: str, path: str | Path) -> SweepSpec:
    from sphcli.scenario.reading import parse_toml_text

    return parse_sweep_document(parse_toml_text(text, str(path)), Path(path))


def parse_sweep_document(doc: dict, path: Path) -> SweepSpec:
    """Validate a sweep file strictly; every problem at once, each naming file and key."""
    where = str(path)
    problems: list[str] = []

    def bad(key: str, msg: str):
        problems.append(f"{where}: {key}: {msg}")

    allowed = ("base", "description", "set", "seeds", "mode", "vary", "label", "series")
    for k in doc:
        if k not in allowed:
            bad(k, f"unknown key (expected {', '.join(allowed)})")
    base_doc: dict = {}
    base_path = None
    base = doc.get("base")
    if not isinstance(base, str) or not base:
        bad("base", f"expected the path of the base scenario (a string), got {describe_value(base)}")
    else:
        base_path = Path(base)
        if not base_path.is_absolute():
            base_path = Path(os.path.normpath(path.parent / base_path))
        try:
            base_doc = read_toml(base_path)
        except ScenarioError as exc:
            problems.extend(exc.problems)
        except InputError as exc:
            bad("base", f"{exc} (relative to the sweep file)")
        else:
            if "base" in base_doc:
                bad("base", f"{base_path} is itself a sweep file; expected a scenario")
    description = doc.get("description", "")
    if not isinstance(description, str):
        bad("description", f"expected a string, got {describe_value(description)}")
        description = ""
    sets = _settings(doc.get("set", {}), "set", f"{path.name} set", bad)
    seeds = doc.get("seeds")
    if seeds is not None and (isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1):
        bad("seeds", f"expected a positive integer, got {describe_value(seeds)}")
        seeds = None
    series: list[Series] = []
    if "series" in doc:
        for k in ("vary", "mode", "label"):
            if k in doc:
                bad(k, "give the top-level vary/mode/label or [[series]], not both")
        raw = doc["series"]
        if not isinstance(raw, list) or not all(isinstance(s, dict) for s in raw) or not raw:
            bad("series", f"expected an array of tables ([[series]]), got {describe_value(raw)}")
        else:
            names = set()
            for i, s in enumerate(raw):
                ser = _parse_series(s, f"series.{i}", path, bad, named=True)
                if ser.name in names:
                    bad(f"series.{i}.name", f"duplicate series name \"{ser.name}\"")
                names.add(ser.name)
                series.append(ser)
    else:
        top = {k: doc[k] for k in ("vary", "mode", "label") if k in doc}
        series.append(_parse_series(top, "", path, bad, named=False))
    if problems:
        raise ScenarioError(problems)
    return SweepSpec(base=base_path, base_doc=base_doc, sets=sets, series=series, seeds=seeds,
                     source=where, description=description)


def _parse_series(s: dict, prefix: str, path: Path, bad, named: bool) -> Series:
    def at(k: str) -> str:
        return f"{prefix}.{k}" if prefix else k

    if named:
        for k in s:
            if k not in ("name", "mode", "vary", "set", "label"):
                bad(at(k), "unknown key (expected name, mode, vary, set, label)")
    name = s.get("name", prefix.replace(".", "") if prefix else "")
    if not isinstance(name, str) or (named and not name):
        bad(at("name"), f"expected a non-empty string, got {describe_value(name)}")
        name = prefix
    mode = s.get("mode", "product")
    if mode not in MODES:
        bad(at("mode"), f"expected \"product\" or \"zip\", got {describe_value(mode)}")
        mode = "product"
    axes = []
    vary = s.get("vary", {} if not named else None)
    if vary is None:
        bad(at("vary"), "missing required key (a table of key = [values])")
        vary = {}
    origin = f"{path.name} {at('vary')}"
    for st in _settings(vary, at("vary"), origin, bad):
        if not isinstance(st.value, list) or not st.value:
            bad(f"{at('vary')}.{st.key}", f"expected a non-empty array of values, got "
                f"{describe_value(st.value)}")
            continue
        axes.append((st.key, st.value))
    sets = _settings(s.get("set", {}), at("set"), f"{path.name} {at('set')}", bad) if named else []
    label = s.get("label")
    if label is not None:
        varied = [k for k, _ in axes]
        if not isinstance(label, list) or not all(isinstance(x, str) for x in label):
            bad(at("label"), f"expected an array of varied keys, got {describe_value(label)}")
            label = None
        else:
            for x in label:
                if x not in varied:
                    bad(at("label"), f"\"{x}\" is not a key this series varies")
    return Series(name=name, mode=mode, axes=axes, sets=sets, origin=origin, label=label)


def _settings(table, where: str, origin: str, bad) -> list[Setting]:
    """Flatten `{ "a.b" = 1, c = { d = 2 } }` into settings a.b = 1, c.d = 2."""
    if not isinstance(table, dict):
        bad(where, f"expected a table of key = value, got {describe_value(table)}")
        return []
    out: list[Setting] = []

    def walk(node: dict, prefix: str):
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict):
                walk(v, key)
            elif not _KEY.match(key):
                bad(f"{where}.{key}", "not a dotted key such as ddr.stiffness or fluid.0.count")
            else:
                out.append(Setting(key, v, origin))

    walk(table, "")
    return out


# --- expansion ----------------------------------------------------------------------------

def _related(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _points(series: Series) -> tuple[list[dict], list[str]]:
    """The points of a series (key -> value dicts, axis order) and problems."""
    if not series.axes:
        return [{}], []
    keys = [k for k, _ in series.axes]
    problems = []
    for i, a in enumerate(keys):
        for b in keys[:i]:
            if _related(a, b):
                problems.append(f"{series.origin}: {a}: varied twice (also {b})")
    if series.mode == "zip":
        lengths = {len(v) for _, v in series.axes}
        if len(lengths) > 1:
            desc = ", ".join(f"{k} {len(v)}" for k, v in series.axes)
            where = "--zip" if series.origin == "--vary" else series.origin
            problems.append(f"{where}: zip needs the same number of values on every "
                            f"axis, got {desc}")
            return [], problems
        combos = list(zip(*[v for _, v in series.axes]))
    else:
        n = math.prod(len(v) for _, v in series.axes)
        if n > MAX_MEMBERS:
            return [], [f"{series.origin}: {n} members; at most {MAX_MEMBERS} allowed"]
        combos = list(itertools.product(*[v for _, v in series.axes]))
    return [dict(zip(keys, c)) for c in combos], problems


def short_names(keys: list[str]) -> dict[str, str]:
    """Readable, unambiguous names for slugs: the last key segment (with a trailing index
    kept: `size.0`), or the whole dotted key where last segments collide."""
    def tail(k: str) -> str:
        parts = k.split(".")
        i = len(parts) - 1
        while i > 0 and parts[i].isdigit():
            i -= 1
        return ".".join(parts[i:])

    tails = {k: tail(k) for k in keys}
    out = {}
    for k in keys:
        clash = any(tails[o] == tails[k] for o in keys if o != k)
        out[k] = k if clash else tails[k]
    return out


def format_value(v: Any) -> str:
    """A value as it appears in a slug or label."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "x".join(format_value(x) for x in v)
    if isinstance(v, dict):
        return "table"
    return str(v)


def make_slug(params: dict, names: dict[str, str], seed: int | None, fallback: str) -> str:
    parts = [f"{names[k]}={format_value(v)}" for k, v in params.items()]
    if seed is not None:
        parts.append(f"seed={seed}")
    slug = "_".join(parts) or fallback
    slug = _SLUG_UNSAFE.sub("_", slug)
    return slug[:SLUG_MAX].rstrip("._") or "member"


def scenario_hash(toml_text: str) -> str:
    return hashlib.sha256(toml_text.encode("utf-8")).hexdigest()[:8]


def _base_seed(doc: dict) -> int | None:
    sim = doc.get("simulation", {})
    if not isinstance(sim, dict):
        return None
    seed = sim.get("seed", Simulation.model_fields["seed"].default)
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else None


def series_sizes(spec: SweepSpec) -> list[int]:
    """Members of each series, counted without resolving or validating any (a zip of
    unequal axes counts its shortest; expand reports it)."""
    seeds = spec.seeds if spec.seeds is not None else 1
    out = []
    for series in spec.series:
        lengths = [len(v) for _, v in series.axes]
        if not lengths:
            points = 1
        elif series.mode == "zip":
            points = min(lengths)
        else:
            points = math.prod(lengths)
        out.append(points * seeds)
    return out


def member_count(spec: SweepSpec) -> int:
    """How many members `expand` would resolve (nothing validated)."""
    return sum(series_sizes(spec))


def check_size(spec: SweepSpec) -> int:
    """The member count, or ScenarioError (one line) beyond MAX_MEMBERS: checked before any
    member is resolved or validated (~20 ms each)."""
    if spec.seeds is not None and (spec.seeds < 1 or spec.seeds > MAX_MEMBERS):
        raise ScenarioError([f"--seeds {spec.seeds}: expected 1..{MAX_MEMBERS}"])
    sizes = series_sizes(spec)
    for series, n in zip(spec.series, sizes):
        if n > MAX_MEMBERS:
            what = f"{series.origin}: " if series.axes else ""
            seeds = (f" ({n // spec.seeds} points x {spec.seeds} seeds)"
                     if spec.seeds is not None else "")
            raise ScenarioError([f"{what}{n} members{seeds}; at most {MAX_MEMBERS} "
                                 f"allowed"])
    if sum(sizes) > MAX_MEMBERS:
        raise ScenarioError([f"{sum(sizes)} members in {len(sizes)} series; at most "
                             f"{MAX_MEMBERS} allowed"])
    return sum(sizes)


def sample_members(spec: SweepSpec) -> list[tuple[Member, int]]:
    """The first member of every series, resolved and validated, with the number of
    members it stands for: what a sweep's total cost is estimated from before all its
    members are validated. Raises as `expand` does for the problems it meets."""
    check_size(spec)
    return _expand(spec, sample=True)


def expand(spec: SweepSpec) -> list[Member]:
    """Every member, resolved and validated. Raises ScenarioError listing every problem of
    every member (duplicates collapsed) so that nothing runs unless all are valid; a sweep
    of more than MAX_MEMBERS members is refused before any is resolved."""
    check_size(spec)
    return _expand(spec)


def _expand(spec: SweepSpec, sample: bool = False):
    """expand; `sample`: only the first member of each series, as (member, series size)."""
    problems: list[str] = []
    sizes = series_sizes(spec)
    samples: list[tuple[Member, int]] = []
    all_keys = list(dict.fromkeys(k for s in spec.series for k, _ in s.axes))
    names = short_names(all_keys)
    fallback = spec.base.stem if spec.base else "member"
    members: list[Member] = []
    seen: dict[str, int] = {}
    base_source = str(spec.base)
    for series, size in zip(spec.series, sizes):
        points, p = _points(series)
        problems.extend(p)
        if sample:
            points = points[:1]
        varied = [k for k, _ in series.axes]
        for st in list(series.sets) + list(spec.sets):
            clash = next((k for k in varied if _related(k, st.key)), None)
            if clash is not None:
                problems.append(f"{st.origin} {st.key}: also varied by {series.origin} "
                                f"({clash}); remove one")
        if spec.seeds is not None:
            for k in varied:
                if _related(k, "simulation.seed"):
                    problems.append(f"--seeds: {series.origin} varies {k}; use one of them")
        if p:
            continue
        for point in points:
            doc = copy.deepcopy(spec.base_doc)
            file_sets = [s for s in spec.sets if s.origin != "--set"]
            cli_sets = [s for s in spec.sets if s.origin == "--set"]
            settings = (file_sets + list(series.sets) + cli_sets
                        + [Setting(k, v, series.origin) for k, v in point.items()])
            for st in settings:
                try:
                    apply_override(doc, st.key, copy.deepcopy(st.value), option=st.origin)
                except InputError as exc:  # reported; the rest is still validated
                    problems.append(str(exc))
            seeds: list[int | None] = [None]
            if spec.seeds is not None:
                base_seed = _base_seed(doc)
                if base_seed is None:
                    problems.append(f"{base_source}: simulation.seed: expected an integer "
                                    f"to replicate from (--seeds)")
                    continue
                seeds = [base_seed + k for k in range(1 if sample else spec.seeds)]
                settings = settings + [Setting("simulation.seed", 0, "--seeds")]
            for seed in seeds:
                mdoc = doc
                if seed is not None:
                    mdoc = copy.deepcopy(doc)
                    apply_override(mdoc, "simulation.seed", seed, option="--seeds")
                try:
                    loaded = validate_document(mdoc, base_source)
                except ScenarioError as exc:
                    problems.extend(_mark_origins(exc.problems, base_source, settings))
                    continue
                toml = loaded.toml
                named = point if series.label is None else {
                    k: v for k, v in point.items() if k in series.label}
                slug = make_slug(named, names, seed, fallback)
                run_id = f"{slug}-{scenario_hash(toml)}"
                if run_id in seen:
                    problems.append(f"{series.origin}: {run_id}: two members resolve to the "
                                    f"same scenario (a value repeated?)")
                    continue
                seen[run_id] = len(members)
                members.append(Member(run_id=run_id, series=series.name, params=dict(point),
                                      seed=loaded.scenario.simulation.seed, toml=toml,
                                      label=slug, source=base_source))
                if sample:
                    samples.append((members[-1], size))
                if len(members) > MAX_MEMBERS:
                    problems.append(f"more than {MAX_MEMBERS} members")
                    raise ScenarioError(_dedupe(problems))
    if problems:
        raise ScenarioError(_dedupe(problems))
    return samples if sample else members


def _mark_origins(lines: list[str], source: str, settings: list[Setting]) -> list[str]:
    """Append "(set by ORIGIN)" to validation lines whose key path was set by the sweep."""
    out = []
    head = f"{source}: "
    for line in lines:
        if line.startswith(head):
            rest = line[len(head):]
            path = rest.split(": ", 1)[0]
            origin = None
            for st in reversed(settings):
                if _related(path, st.key):
                    origin = st.origin
                    break
            if origin is not None:
                line = f"{line} (set by {origin})"
        out.append(line)
    return out


def _dedupe(lines: list[str]) -> list[str]:
    return list(dict.fromkeys(lines))


def member_scenario(member: Member):
    """The member's LoadedScenario (re-validated from its TOML text)."""
    return validate_document(parse_toml_text(member.toml, member.source), member.source)
