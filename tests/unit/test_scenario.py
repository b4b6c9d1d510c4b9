"""Scenario loading: strict validation, all errors at once, overrides, key reference."""

from pathlib import Path

import pytest

from sphcli.cli.keyref import key_reference
from sphcli.errors import InputError, ScenarioError
from sphcli.models import load_scenario, validate_document
from sphcli.scenario.overrides import parse_set, parse_vary
from sphcli.scenario.reading import dump_toml

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def errors_of(text: str, tmp_path, overrides=()):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p, overrides)
    return [line.replace(str(p), "S") for line in exc.value.problems]


def test_every_error_at_once_with_key_paths(tmp_path):
    text = """
[simulation]
steps = "many"
substep = 2
[ddr]
stiffness = -1
radius = nan
[[fluid]]
region = [0.0, 0.0, 10.0]
count = 0
[[obstacles]]
shape = "triangle"
"""
    assert errors_of(text, tmp_path) == [
        'S: simulation.steps: expected an integer, got "many"',
        "S: simulation.substep: unknown key (did you mean substeps?)",
        "S: fluid.0.region: expected at least 4 items, got 3",
        "S: fluid.0.count: expected >= 1, got 0",
        "S: ddr.radius: expected a finite number, got nan",
        "S: ddr.stiffness: expected >= 0, got -1",
        'S: obstacles.0.shape: expected shape "rectangle" or "circle", got "triangle"',
    ]


def test_syntax_error_names_line_and_column(tmp_path):
    assert errors_of("[simulation\nsteps=1\n", tmp_path) == [
        "S: line 1, column 12: TOML syntax error: Expected ']' at the end of a table declaration"]


def test_invalid_utf8(tmp_path):
    p = tmp_path / "s.toml"
    p.write_bytes(b"\xff\xfe[x]")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    assert exc.value.problems == [f"{p}: not valid UTF-8 (byte 0)"]


def test_semantic_errors(tmp_path):
    text = """
[[fluid]]
region = [0.0, 0.0, 10.0, 10.0]
count = 10
spacing = 1.0
[[fluid]]
region = [90.0, 0.0, 110.0, 10.0]
spacing = 1.0
[[fluid]]
region = [0.0, 0.0, 1.0, 1.0]
spacing = 5.0
[[interactions]]
kind = "attract"
center = [1.0, 1.0]
radius = 2.0
start = 10
stop = 5
"""
    assert errors_of(text, tmp_path) == [
        'S: fluid.0: expected count or a numeric spacing, not both (count combines with spacing = "rest")',
        "S: fluid.1.region: expected a region inside the domain [0, 0, 100, 100], "
        "got [90.0, 0.0, 110.0, 10.0]",
        "S: fluid.2.spacing: expected a spacing that fits at least one particle in the region, got 5",
        "S: interactions.0.stop: expected a step after start (10), got 5",
    ]


def test_no_particles_rejected(tmp_path):
    assert errors_of("[simulation]\nsteps = 1\n", tmp_path) == ["S: fluid: missing required key"]
    assert errors_of("fluid = []\n", tmp_path) == ["S: fluid: expected at least 1 items, got 0"]


def test_overrides_are_validated_and_marked(tmp_path):
    base = ROOT / "scenarios" / "thesis.toml"
    with pytest.raises(ScenarioError) as exc:
        load_scenario(base, [parse_set("ddr.stiffnes=1"), parse_set("ddr.gravity=\"x\"")])
    assert sorted(exc.value.problems) == [
        f"{base}: ddr.gravity: expected a number, got \"x\" (set by --set)",
        f"{base}: ddr.stiffnes: unknown key (did you mean stiffness?) (set by --set)",
    ]


def test_set_grammar():
    assert parse_set("ddr.rest_density=25") == ("ddr.rest_density", 25)
    assert parse_set("domain.size=[200.0,100.0]") == ("domain.size", [200.0, 100.0])
    assert parse_set("simulation.precision=float32") == ("simulation.precision", "float32")
    assert parse_set('simulation.precision="float32"') == ("simulation.precision", "float32")
    assert parse_vary("domain.size=[100.0,100.0],[200.0,100.0]") == (
        "domain.size", [[100.0, 100.0], [200.0, 100.0]])
    with pytest.raises(InputError, match="expected KEY=VALUE"):
        parse_set("ddr.stiffness")
    with pytest.raises(InputError, match="not a TOML literal"):
        parse_set("ddr.stiffness=1.0.0")


def test_indexed_override():
    base = ROOT / "scenarios" / "thesis.toml"
    sc = load_scenario(base, [("fluid.0.jitter", 0.1), ("domain.size", [200.0, 100.0])]).scenario
    assert sc.fluid[0].jitter == 0.1 and sc.domain.size == [200.0, 100.0]
    with pytest.raises(InputError, match=r"no entry fluid.3 \(fluid has 1\)"):
        load_scenario(base, [("fluid.3.count", 5)])


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_resolved_scenario_round_trips(path):
    loaded = load_scenario(path)
    import tomllib

    again = validate_document(tomllib.loads(loaded.toml), "resolved")
    assert again.scenario == loaded.scenario
    assert dump_toml(again.scenario) == loaded.toml


def test_docs_key_reference_is_current():
    doc = (ROOT / "docs" / "keys.md").read_text()
    start, end = "<!-- keys:start -->", "<!-- keys:end -->"
    assert start in doc and end in doc, "docs/keys.md lacks the generated key reference"
    current = doc.split(start, 1)[1].split(end, 1)[0].strip()
    assert current == key_reference().strip(), "docs/keys.md key reference is stale: run `make docs`"


def test_key_reference_lists_every_key():
    ref = key_reference()
    for key in ["simulation.substeps", "simulation.precision", "domain.size", "fluid.N.jitter",
                "ddr.rest_density", "ddr.obstacle_response", "ddr.viscosity_quadratic",
                "obstacles.N.region", "obstacles.N.radius", "interactions.N.strength",
                "interactions.N.velocity", "output.compression"]:
        assert f"`{key}`" in ref
