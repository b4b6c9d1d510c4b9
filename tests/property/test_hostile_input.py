"""Hostile input: random TOML documents and random mutations of every shipped scenario
through `sphcli validate` (never a traceback; exit 0 with a valid resolved scenario, or
exit 2 with one line per error naming the file and a key path, or line and column), and
files that are not ours, truncated or missing datasets through every command that reads
trajectories (one-line error, exit 2). Hypothesis runs derandomized (the same examples in
every run) and bounded."""

import json
import math
import re
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphcli.cli import main
from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file

# a numpy warning would be a second line on stderr: make it an error here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
SECTIONS = ["simulation", "domain", "fluid", "ddr", "obstacles", "interactions", "output"]
KEYS = ["model", "steps", "output_every", "seed", "substeps", "precision", "size", "region",
        "count", "spacing", "jitter", "velocity", "radius", "rest_density", "stiffness",
        "near_stiffness", "gravity", "wall_response", "obstacle_response", "shape", "center",
        "kind", "strength", "start", "stop", "fields", "compression", "compression_level"]

FAST = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# --- strategies ---------------------------------------------------------------------------
keys = st.one_of(st.sampled_from(SECTIONS + KEYS), st.text(min_size=1, max_size=8))
scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, -1, 1, 2**31, 10**12, 2**63 - 1, -(2**63)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 1e308, 5e-324, 1e-300]),
    st.text(max_size=12),
    st.sampled_from(["rest", "ddr", "rectangle", "circle", "attract", "float32", "gzip",
                     "a\nb", "\x00", "\u202e"]),
    st.dates(), st.datetimes(),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(keys, inner, max_size=4)),
    max_leaves=12)
documents = st.dictionaries(keys, values, max_size=6)


def key_paths(doc, prefix=()):
    """Every key path of a TOML document (integer segments for array items)."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for k, v in items:
        path = prefix + (k,)
        out.append(path)
        if isinstance(v, (dict, list)):
            out += key_paths(v, path)
    return out


SHIPPED = {p.name: tomllib.loads(p.read_text()) for p in SCENARIOS}
SHIPPED_TEXT = {p.name: p.read_bytes() for p in SCENARIOS}


@st.composite
def mutated(draw):
    """A shipped scenario with one or two structural mutations."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    doc = tomllib.loads(tomli_w.dumps(SHIPPED[name]))  # a deep copy
    for _ in range(draw(st.integers(1, 2))):
        paths = key_paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for seg in path[:-1]:
            parent = parent[seg]
        op = draw(st.sampled_from(["replace", "delete", "unknown", "wrap", "huge", "negate"]))
        last = path[-1]
        if op == "replace":
            parent[last] = draw(values)
        elif op == "delete":
            del parent[last]
        elif op == "unknown" and isinstance(parent, dict):
            parent[draw(keys)] = draw(values)
        elif op == "wrap":
            parent[last] = [parent[last]]
        elif op == "huge":
            parent[last] = draw(st.sampled_from([10**18, 1e308, -1e308, 2**63 - 1, math.inf]))
        elif op == "negate" and isinstance(parent[last], (int, float)) \
                and not isinstance(parent[last], bool):
            parent[last] = -parent[last] - 1
    return name, doc


@st.composite
def corrupted_bytes(draw):
    """A shipped scenario's bytes with a few bytes inserted, deleted or replaced."""
    name = draw(st.sampled_from(sorted(SHIPPED_TEXT)))
    data = bytearray(SHIPPED_TEXT[name])
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(data)))
        op = draw(st.sampled_from(["insert", "delete", "replace"]))
        b = draw(st.sampled_from([b"\xff", b"\xc3", b"[", b"]", b"=", b'"', b"\n", b"\x00",
                                  b"#", b",", b"{", b"."]))
        if op == "insert":
            data[i:i] = b
        elif op == "delete":
            del data[i:i + 1]
        else:
            data[i:i + 1] = b
    return name, bytes(data)


# --- the property -------------------------------------------------------------------------
_SEGMENT = r'(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*")'
_LOCATION = re.compile(r"^(line \d+, column \d+: TOML syntax error: .+"
                       r"|not valid UTF-8 \(byte \d+\)"
                       r"|\(top level\): .+"
                       rf"|(?P<path>{_SEGMENT}(?:\.{_SEGMENT})*): .+)$")


def check_validate(path: Path, doc: dict | None) -> None:
    r = CliRunner().invoke(main, ["validate", str(path)])
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"traceback for {path.read_bytes()[:300]!r}") from r.exception
    assert r.exit_code in (0, 2), r.output
    if r.exit_code == 0:  # valid: the resolved scenario, which validates again
        load_scenario_text(r.output)
        return
    lines = r.output.splitlines()
    assert lines, "exit 2 without a message"
    prefix = f"error: {path}: "
    for line in lines:
        assert line.startswith(prefix), line
        m = _LOCATION.match(line[len(prefix):])
        assert m, line
        if m.group("path") and doc is not None:
            first = re.match(_SEGMENT, m.group("path")).group(0)
            first = json.loads(first) if first.startswith('"') else first
            assert first in doc or first in ("fluid",), line  # a key of the document


def load_scenario_text(text: str) -> None:
    from sphcli.models import validate_document

    validate_document(tomllib.loads(text), "resolved")


@FAST
@given(doc=documents)
def test_random_documents(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("doc") / "s.toml"
    path.write_text(tomli_w.dumps(doc))
    check_validate(path, doc)


@FAST
@given(case=mutated())
def test_mutated_shipped_scenarios(tmp_path_factory, case):
    name, doc = case
    path = tmp_path_factory.mktemp("mut") / name
    path.write_text(tomli_w.dumps(doc))
    check_validate(path, doc)


@FAST
@given(case=corrupted_bytes())
def test_corrupted_bytes_of_shipped_scenarios(tmp_path_factory, case):
    name, data = case
    path = tmp_path_factory.mktemp("bytes") / name
    path.write_bytes(data)
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        doc = None
    check_validate(path, doc)


@pytest.mark.parametrize("data, expected", [
    (b"", ["fluid: missing required key"]),
    (b"# only a comment\n", ["fluid: missing required key"]),
    (b"\xef\xbb\xbf[[fluid]]\n", ["fluid.0.region: missing required key"]),  # BOM skipped
    (b"\xff\xfe\x00", ["not valid UTF-8 (byte 0)"]),
    (b"a = 1\na = 2\n", ["line 2, column 6: TOML syntax error: Cannot overwrite a value"]),
    (b"[[fluid]]\nregion = [0.0,", ["line 2, column 15: TOML syntax error: Invalid value (at "
                                   "the end of the file)"]),
    (b'[simulation]\nmodel = "a\\nb"\n[[fluid]]\nregion = [0.0, 0.0, 1.0, 1.0]\ncount = 1\n',
     ["simulation.model: expected 'ddr', 'wcsph' or 'dfsph', got \"a\\nb\""]),
    (b'[simulation]\n"we\\nird" = 1\n[[fluid]]\nregion = [0.0, 0.0, 1.0, 1.0]\ncount = 1\n',
     ['simulation."we\\nird": unknown key']),
    (b"[domain]\nsize = [1.7e308, 1.7e308]\n[[fluid]]\nregion = [0.0, 0.0, 1.7e308, 1.7e308]"
     b"\nspacing = 1e-300\n",
     ["fluid: expected at most 20000000 particles in all, got more than 1e+12"]),
    (b"[[fluid]]\nregion = [0.0, 0.0, 10.0, 10.0]\ncount = 5\nspacing = \"rest\"\n[ddr]\n"
     b"stiffness = 1e308\nrest_density = 1e308\nnear_stiffness = 1e308\n[[interactions]]\n"
     b"kind = \"attract\"\ncenter = [1.0, 1.0]\nradius = 1.0\nstart = 10\nstop = 5\n",
     ["interactions.0.stop: expected a step after start (10), got 5"]),  # and the rest
    # spacing search overflowed on the way, silently (a numpy warning fails this module)
    (b"simulation = []\nfluid = 3\n", ["simulation: expected a table, got an array of 0",
                                       "fluid: expected an array, got 3"]),
    (b"[[fluid]]\nregion = [0.0, 0.0, 10.0, 10.0]\ncount = 100000000000000000000\n",
     ["fluid.0.count: expected <= 20000000, got 100000000000000000000"]),
])
def test_hostile_documents_exact_messages(tmp_path, data, expected):
    path = tmp_path / "s.toml"
    path.write_bytes(data)
    r = CliRunner().invoke(main, ["validate", str(path)])
    assert r.exception is None or isinstance(r.exception, SystemExit)
    assert r.exit_code == 2
    assert r.output.splitlines() == [f"error: {path}: {e}" for e in expected]


def test_no_eval_of_user_input_anywhere():
    """No code path evaluates text: no eval/exec/compile of strings, no pickle or unsafe
    YAML loading, no shell=True."""
    pattern = re.compile(r"(?<![.\w])(eval|exec|compile)\s*\(|pickle\.loads?\(|"
                         r"yaml\.load\(|shell\s*=\s*True|__import__\((?![\"'])")
    hits = []
    for path in sorted((ROOT / "sphcli").rglob("*.py")):
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line) and not line.lstrip().startswith("#"):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert hits == []


# --- trajectory files that are not ours, truncated or incomplete ------------------------

@pytest.fixture(scope="module")
def good(tmp_path_factory):
    out = tmp_path_factory.mktemp("good") / "good.h5"
    sc = load_scenario(ROOT / "scenarios" / "thesis.toml",
                       [("fluid.0.count", 60), ("simulation.steps", 40)])
    run_to_file(sc, out, threads=1, xdmf=False)
    return out


def _copy_without(good, tmp_path, name, *paths):
    out = tmp_path / name
    out.write_bytes(good.read_bytes())
    with h5py.File(out, "r+") as f:
        for p in paths:
            del f[p]
    return out


def _bad_files(good, tmp_path):
    """(file, the one-line message) for every kind of foreign or incomplete file."""
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    h5md_only = tmp_path / "h5md_only.h5"
    with h5py.File(h5md_only, "w") as f:
        f.create_group("h5md")
        f.create_group("particles/fluid/position").create_dataset("value", data=np.zeros((1, 2, 3)))
    cut = tmp_path / "cut.h5"
    data = good.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    shape = tmp_path / "shape.h5"
    shape.write_bytes(data)
    with h5py.File(shape, "r+") as f:
        del f["particles/fluid/density/value"]
        f["particles/fluid/density/value"] = np.zeros((5, 7))
    return [
        (tmp_path / "missing.h5", "no such file"),
        (tmp_path, "is a directory, expected a trajectory file"),
        (junk, "not an HDF5 file (or truncated/corrupt)"),
        (empty, "not an HDF5 file (or truncated/corrupt)"),
        (other, "not an H5MD file (no /h5md group)"),
        (h5md_only, "not an sphcli file (missing /parameters)"),
        (cut, f"truncated HDF5 file ({len(data) // 2} of {len(data)} bytes); `sphcli repair` "
              "may recover the frames before the cut"),
        (_copy_without(good, tmp_path, "nostep.h5", "particles/fluid/position/step"),
         "missing dataset particles/fluid/position/step"),
        (_copy_without(good, tmp_path, "noparams.h5", "parameters"),
         "not an sphcli file (missing /parameters)"),
        (_copy_without(good, tmp_path, "noobs.h5", "observables/kinetic_energy/value"),
         "observables/kinetic_energy/value: expected a dataset [frames]"),
        (shape, "particles/fluid/density/value: expected [frames, 60] or [frames, 60, 3], "
                "got shape [5, 7]"),
    ]


COMMANDS = {
    "inspect": lambda f, d: ["inspect", f],
    "inspect --json": lambda f, d: ["inspect", f, "--json"],
    "render": lambda f, d: ["render", f, "-o", d / "r.png"],
    "plot": lambda f, d: ["plot", f, "-o", d / "p.png"],
    "compare": lambda f, d: ["compare", f, d / "good_copy.h5"],
    "compare (second)": lambda f, d: ["compare", d / "good_copy.h5", f],
    "resume": lambda f, d: ["resume", f],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_foreign_truncated_and_incomplete_files_are_one_line_errors(good, tmp_path, command):
    (tmp_path / "good_copy.h5").write_bytes(good.read_bytes())
    for path, message in _bad_files(good, tmp_path):
        r = CliRunner().invoke(main, [str(a) for a in COMMANDS[command](path, tmp_path)])
        assert r.exception is None or isinstance(r.exception, SystemExit), (path, r.output)
        assert r.exit_code == 2, (path, r.output)
        assert r.output == f"error: {path}: {message}\n"
        assert not (tmp_path / "r.png").exists() and not (tmp_path / "p.png").exists()


def test_resume_needs_the_stored_scenario(good, tmp_path):
    out = tmp_path / "s.h5"
    out.write_bytes(good.read_bytes())
    with h5py.File(out, "r+") as f:
        f["parameters"].attrs["status"] = "running"
        del f["parameters"].attrs["scenario"]
    r = CliRunner().invoke(main, ["resume", str(out)])
    assert r.exit_code == 2
    assert r.output == f"error: {out}: no stored scenario (parameters/scenario): cannot resume\n"
    with h5py.File(out, "r+") as f:
        f["parameters"].attrs["scenario"] = "[simulation]\nsteps = -4\n"
    r = CliRunner().invoke(main, ["resume", str(out)])
    assert r.exit_code == 2 and r.output.startswith(f"error: {out}: simulation.steps: expected")


def test_repair_refuses_foreign_files_and_leaves_them(good, tmp_path):
    for path, message in _bad_files(good, tmp_path)[2:6]:
        before = path.read_bytes()
        r = CliRunner().invoke(main, ["repair", str(path)])
        assert r.exit_code == 2 and len(r.output.splitlines()) == 1, r.output
        assert r.output.startswith(f"error: {path}: cannot repair: ")
        assert path.read_bytes() == before


def test_a_time_independent_particle_group_is_not_a_damaged_file(good, tmp_path):
    """particles/<group>/position as a plain dataset (wall particles of the wcsph model) is
    checked as such: the file opens and its frames are unaffected; compare --exact sees the
    group (equal to a copy, a difference against the file without it)."""
    out = tmp_path / "walls.h5"
    out.write_bytes(good.read_bytes())
    with h5py.File(out, "r+") as f:
        g = f.create_group("particles/walls")
        g.create_group("box")
        g.create_dataset("position", data=np.zeros((3, 3)))
    from sphcli.io.reader import Trajectory

    with Trajectory(out) as tr:
        assert tr.groups == ["fluid", "walls"] and tr.n_frames == 5
    copy = tmp_path / "walls_copy.h5"
    copy.write_bytes(out.read_bytes())
    r = CliRunner().invoke(main, ["compare", str(out), str(copy), "--exact"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["compare", str(out), str(good), "--exact"])
    assert r.exit_code == 1 and "particles/walls/position" in r.output, r.output
