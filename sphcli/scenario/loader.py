"""Load, override and validate scenarios; report every error at once, one line each."""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import tomli_w
from pydantic import ValidationError

from sphcli.errors import InputError, ScenarioError
from sphcli.scenario import limits, randomize
from sphcli.scenario.overrides import apply_override
from sphcli.scenario.schema import MAX_PARTICLES, Scenario

_UNION_TAGS = {"rectangle", "circle"}
_PHRASES = [("a valid integer", "an integer"), ("a valid number", "a number"),
            ("a valid string", "a string"), ("a valid list", "an array"),
            ("a valid boolean", "a boolean"), ("a valid dictionary", "a table"),
            ("greater than or equal to", ">="), ("less than or equal to", "<="),
            ("greater than", ">"), ("less than", "<")]
_AT_LINE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")
_AT_END = re.compile(r"\s*\(at end of document\)\s*$")


@dataclass(frozen=True)
class LoadedScenario:
    scenario: Scenario
    source: str  # file path, for messages

    @property
    def toml(self) -> str:
        return dump_toml(self.scenario)


def dump_toml(scenario: Scenario) -> str:
    """The resolved scenario (every default filled in) as TOML text."""
    doc = scenario.model_dump(mode="python", exclude_none=True)
    # keys of the other model are left out, so the text reloads as the same scenario
    model = scenario.simulation.model
    for owner, keys in _MODEL_ONLY.items():
        if owner != model:
            for table, key in keys:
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


def load_scenario(path: str | Path, overrides: Iterable[tuple[str, Any]] = ()) -> LoadedScenario:
    """Read a TOML scenario, apply `--set` overrides, validate strictly."""
    doc = read_toml(path)
    return validate_document(doc, str(path), overrides)


def validate_document(doc: dict, source: str,
                      overrides: Iterable[tuple[str, Any]] = ()) -> LoadedScenario:
    doc = copy.deepcopy(doc)
    overridden = []
    for key, value in overrides:
        apply_override(doc, key, value)
        overridden.append(key)
    try:
        scenario = Scenario.model_validate(doc)
    except ValidationError as exc:
        raise ScenarioError([f"{source}: {line}" for line in _format_errors(exc, overridden)]) from None
    problems = semantic_errors(scenario)
    if not problems and scenario.randomize is not None:
        # the concrete scene of this seed; the worst case was checked above, this re-check
        # only guards the drawing code
        scenario = randomize.resolve(scenario)
        problems = semantic_errors(scenario)
    if problems:
        raise ScenarioError([f"{source}: {_mark(p, m, overridden)}" for p, m in problems])
    return LoadedScenario(scenario, source)


def _mark(path: str, message: str, overridden: list[str]) -> str:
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


def _format_errors(exc: ValidationError, overridden: list[str]) -> list[str]:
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
        lines.append(_mark(path, msg, overridden))
    return lines


_LATTICE_CAP = 2**53  # columns or rows beyond this are only "too many" (and may be inf)
_MANY = 10**12


def lattice_shape(region: list[float], spacing: float) -> tuple[int, int]:
    """Columns and rows of a square lattice of `spacing` that fits in `region` (each
    capped at 2^53: a huge region over a tiny spacing overflows to inf)."""
    x0, y0, x1, y1 = region
    with np.errstate(over="ignore"):
        fx = min(float(np.float64(x1 - x0) / spacing) + 1e-9, _LATTICE_CAP)
        fy = min(float(np.float64(y1 - y0) / spacing) + 1e-9, _LATTICE_CAP)
    return max(int(math.floor(fx)), 0), max(int(math.floor(fy)), 0)


def block_spacing(block, scenario) -> float | None:
    """The numeric lattice spacing of a block (None when it is chosen from count)."""
    if block.spacing == "rest":
        from sphcli.physics.ddr import rest_spacing

        p = scenario.ddr
        return rest_spacing(p.radius, p.rest_density, p.stiffness, p.near_stiffness)
    return block.spacing


def block_count(block, scenario) -> int:
    if block.count is not None:
        return block.count
    nx, ny = lattice_shape(block.region, block_spacing(block, scenario))
    return nx * ny


def semantic_errors(sc: Scenario) -> list[tuple[str, str]]:
    """Cross-key checks pydantic cannot express per field: (key path, message)."""
    out: list[tuple[str, str]] = []
    w, h = sc.domain.size
    if w <= 0 or h <= 0:
        out.append(("domain.size", f"expected positive width and height, got {sc.domain.size}"))
    out += _foreign_keys(sc)
    if sc.simulation.model == "wcsph":
        out += _wcsph_errors(sc)
    else:
        out += _ddr_fluid_errors(sc)
    for i, o in enumerate(sc.obstacles):
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            if not (x1 > x0 and y1 > y0):
                out.append((f"obstacles.{i}.region", f"expected x1 > x0 and y1 > y0, got {o.region}"))
    for i, it in enumerate(sc.interactions):
        if it.stop is not None and it.stop <= it.start:
            out.append((f"interactions.{i}.stop", f"expected a step after start ({it.start}), "
                        f"got {it.stop}"))
    if not out:
        out.extend(limits.obstacle_errors(sc))
    if not out:
        n = sum(block_count(b, sc) for b in sc.fluid) if sc.simulation.model == "ddr" else 0
        out.extend(limits.magnitude_errors(sc, n))
    if not out and sc.simulation.model == "wcsph":
        out.extend(limits.wcsph_site_errors(sc))
    if not out:
        out.extend(randomize.range_errors(sc))
    return out


# keys that belong to one model only: declaring them for the other is an error, so a scene
# never silently carries physics it does not run
_MODEL_ONLY = {
    "ddr": [("ddr", None), ("interactions", None), ("simulation", "substeps")],
    "wcsph": [("sph", None), ("reference", None), ("simulation", "t_end"),
              ("simulation", "spacing"), ("output", "interval")],
}


def _foreign_keys(sc: Scenario) -> list[tuple[str, str]]:
    model = sc.simulation.model
    out = []
    for owner, keys in _MODEL_ONLY.items():
        if owner == model:
            continue
        for table, key in keys:
            if key is None:
                if table in sc.model_fields_set and getattr(sc, table) not in (None, []):
                    out.append((table, f"expected no [{table}] with simulation.model = "
                                f"\"{model}\" (it belongs to model \"{owner}\")"))
            elif key in getattr(sc, table).model_fields_set:
                out.append((f"{table}.{key}", f"expected no {table}.{key} with "
                            f"simulation.model = \"{model}\" (it belongs to model \"{owner}\")"))
    return out


WCSPH_FIELDS = ("velocity", "density", "pressure")


def _ddr_fluid_errors(sc: Scenario) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    w, h = sc.domain.size
    total = 0
    for i, b in enumerate(sc.fluid):
        x0, y0, x1, y1 = b.region
        if not (x1 > x0 and y1 > y0):
            out.append((f"fluid.{i}.region", f"expected x1 > x0 and y1 > y0, got {b.region}"))
            continue
        if b.count is None and b.spacing is None:
            out.append((f"fluid.{i}", "expected count or spacing"))
            continue
        if b.count is not None and b.spacing not in (None, "rest"):
            out.append((f"fluid.{i}", "expected count or a numeric spacing, not both "
                        "(count combines with spacing = \"rest\")"))
            continue
        if w > 0 and h > 0 and not (0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h):
            out.append((f"fluid.{i}.region", f"expected a region inside the domain "
                        f"[0, 0, {w:g}, {h:g}], got {b.region}"))
        n = block_count(b, sc)
        s = block_spacing(b, sc)
        if n < 1:
            out.append((f"fluid.{i}.spacing", f"expected a spacing that fits at least one "
                        f"particle in the region, got {s:g}"))
        elif b.count is not None and s is not None:
            nx, ny = lattice_shape(b.region, s)
            if nx < 1 or nx * ny < b.count:
                out.append((f"fluid.{i}.count", f"expected at most {nx * ny} particles: the "
                            f"region holds {nx} x {ny} at the rest spacing {s:.4g}, got {b.count}"))
        total += n
    if total > MAX_PARTICLES:
        got = str(total) if total <= _MANY else f"more than {_MANY:.0e}"
        out.append(("fluid", f"expected at most {MAX_PARTICLES} particles in all, got {got}"))
    return out


def _wcsph_errors(sc: Scenario) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    sim = sc.simulation
    w, h = sc.domain.size
    dx = sim.spacing
    if dx is None:
        out.append(("simulation.spacing", "expected a particle spacing (m) for "
                    "simulation.model = \"wcsph\""))
    if sim.t_end is None and sim.steps is None:
        out.append(("simulation.t_end", "expected t_end (s) or steps for "
                    "simulation.model = \"wcsph\""))
    if sim.precision != "float64":
        out.append(("simulation.precision", "expected \"float64\" (the wcsph kernels compute "
                    f"in float64), got \"{sim.precision}\""))
    if "output_every" in sim.model_fields_set and sc.output.interval is not None:
        out.append(("simulation.output_every", "expected either output.interval or "
                    "simulation.output_every, not both"))
    bad = [f for f in sc.output.fields if f not in WCSPH_FIELDS]
    if bad:
        out.append(("output.fields", f"expected fields of model \"wcsph\" "
                    f"({', '.join(WCSPH_FIELDS)}), got {', '.join(bad)}"))
    p = sc.sph
    if p.dt is not None and "cfl" in p.model_fields_set:
        out.append(("sph.dt", "expected either sph.dt (fixed) or sph.cfl (adaptive), not both"))
    if math.hypot(*p.gravity) == 0 and p.max_velocity is None and p.sound_speed is None and \
            all(math.hypot(*b.velocity) == 0 for b in sc.fluid):
        out.append(("sph.sound_speed", "expected sph.sound_speed or sph.max_velocity: "
                    "without gravity or an initial velocity there is no speed to derive it from"))
    total = 0
    for i, b in enumerate(sc.fluid):
        x0, y0, x1, y1 = b.region
        for key in ("count", "spacing"):
            if getattr(b, key) is not None:
                out.append((f"fluid.{i}.{key}", "expected no per-block count or spacing with "
                            "simulation.model = \"wcsph\" (simulation.spacing sets the lattice)"))
        if not (x1 > x0 and y1 > y0):
            out.append((f"fluid.{i}.region", f"expected x1 > x0 and y1 > y0, got {b.region}"))
            continue
        if w > 0 and h > 0 and not (0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h):
            out.append((f"fluid.{i}.region", f"expected a region inside the domain "
                        f"[0, 0, {w:g}, {h:g}], got {b.region}"))
        if dx is not None:
            nx, ny = lattice_shape(b.region, dx)
            if nx * ny < 1:
                out.append((f"fluid.{i}.region", f"expected a region that holds at least one "
                            f"particle at simulation.spacing = {dx:g}, got {b.region}"))
            total += nx * ny
    if total > MAX_PARTICLES:
        got = str(total) if total <= _MANY else f"more than {_MANY:.0e}"
        out.append(("fluid", f"expected at most {MAX_PARTICLES} particles in all, got {got}"))
    if dx is not None and w > 0 and h > 0 and (w / dx) * (h / dx) > 4 * MAX_PARTICLES:
        out.append(("simulation.spacing", f"expected a spacing that gives at most "
                    f"{4 * MAX_PARTICLES} lattice sites in the domain, got {dx:g}"))
    if sc.reference is not None and len(sc.fluid) != 1:
        out.append(("reference", "expected exactly one [[fluid]] block (the reference case "
                    "takes its column from it)"))
    return out
