"""Scenario limits (issue 20): what is read is bounded (regular files only, a size cap,
nesting and integer digits), key paths are the user's, and everything a run computes from
a scenario (lattices, counts, kernel parameters, time steps, steps, frames, grids, wall
particles, positions and speeds in their precisions) is checked at validation, so a
scenario that validates runs. Each refusal: exit 2, one line naming the file and the key
path, no traceback, nothing left behind; the same for `validate`, `run --dry-run` and
`run`."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from sphcli.core import Frame
from sphcli.errors import ScenarioError
from sphcli.models import build_model, validate_document
from sphcli.run import driver
from sphcli.scenario.reading import MAX_DEPTH, MAX_SCENARIO_BYTES, parse_toml_text
from tests.helpers import TINY_DDR, alarm, invoke

# a numpy warning would be a second line on stderr: make it an error here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

DDR = TINY_DDR.format(output_every=10)
DDR64 = DDR + '\n[output]\nprecision = "float64"\n'
WCSPH = """\
[simulation]
model = "wcsph"
spacing = 0.1
t_end = 0.05

[domain]
size = [4.0, 3.0]

[[fluid]]
region = [0.0, 0.0, 1.0, 2.0]

[sph]
walls = ["left", "right", "bottom"]

[output]
interval = 0.02
"""
DEEP = 500  # ~500 levels: a RecursionError in tomllib / deepcopy before


def write(tmp_path: Path, text: str | bytes, name: str = "s.toml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


COMMANDS = {
    "validate": lambda src, out: ["validate", src],
    "dry-run": lambda src, out: ["run", src, "--dry-run", "--threads", 1],
    "run": lambda src, out: ["run", src, "-o", out, "-q", "--threads", 1],
}


def refused(tmp_path: Path, src: Path, expected: str, *sets: str,
            commands=tuple(COMMANDS)) -> None:
    """Every command refuses `src` with exactly one line `error: SRC: EXPECTED` (exit 2,
    nothing on stdout, no output file or claim left behind)."""
    source = str(src)
    for name in commands:
        out = tmp_path / f"{name}.h5"
        args = COMMANDS[name](src, out) + [a for s in sets for a in ("--set", s)]
        with alarm(60):
            r = invoke(*args)  # an exception is a traceback: the test fails with it
        assert r.exit_code == 2, (name, r.output)
        assert r.stdout == "", (name, r.stdout)
        assert r.stderr.splitlines() == [f"error: {source}: {expected}"], (name, r.stderr)
        assert not out.exists()
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def runs(tmp_path: Path, src: Path, *sets: str) -> Path:
    """`run` ends by itself (completed, or a clean divergence stop) and writes only finite
    values."""
    out = tmp_path / "o.h5"
    args = ["run", src, "-o", out, "-q", "--threads", 1, "--force"]
    with alarm(60):
        r = invoke(*args, *[a for s in sets for a in ("--set", s)])
    assert r.exit_code in (0, 3), r.output
    assert "Warning" not in r.output
    with h5py.File(out, "r") as f:
        bad = []
        f.visititems(lambda name, obj: bad.append(name) if isinstance(obj, h5py.Dataset)
                     and obj.dtype.kind == "f" and not np.all(np.isfinite(obj[()])) else None)
    assert bad == []
    return out


# --- what is read --------------------------------------------------------------------------

@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")
def test_a_fifo_without_a_writer_is_refused_at_once(tmp_path):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)
    refused(tmp_path, fifo, "not a regular file (a FIFO), expected a TOML scenario file",
            commands=("validate", "dry-run"))


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_a_device_is_refused_without_reading_it(tmp_path):
    refused(tmp_path, Path("/dev/zero"), "not a regular file (a character device), expected "
            "a TOML scenario file", commands=("validate", "dry-run"))


def test_a_file_over_the_size_cap_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "s.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_SCENARIO_BYTES + 1)  # sparse: nothing to read, only its size
    refused(tmp_path, big, f"a file of {MAX_SCENARIO_BYTES + 1} bytes, expected a scenario "
            f"file of at most {MAX_SCENARIO_BYTES} bytes (10 MB)", commands=("validate",))
    ok = write(tmp_path, DDR + "#" * (MAX_SCENARIO_BYTES - len(DDR) - 1) + "\n", "ok.toml")
    assert invoke("validate", ok).exit_code == 0  # at the cap: read


def test_a_utf8_byte_order_mark_is_skipped(tmp_path):
    plain = write(tmp_path, DDR, "plain.toml")
    bom = write(tmp_path, b"\xef\xbb\xbf" + DDR.encode(), "bom.toml")
    a, b = invoke("validate", plain), invoke("validate", bom)
    assert a.exit_code == b.exit_code == 0 and a.output == b.output
    # only at the start: elsewhere it is text TOML does not allow
    r = invoke("validate", write(tmp_path, DDR + "\ufeff", "late.toml"))
    assert r.exit_code == 2 and "TOML syntax error" in r.stderr


DEPTH_MESSAGE = f"expected at most {MAX_DEPTH} levels of nested tables and arrays, got more"


@pytest.mark.parametrize("tail, where", [
    ("x = " + "[" * DEEP + "]" * DEEP, "(top level)"),             # the parser recursed
    ("x = " + "{a = " * DEEP + "1" + "}" * DEEP, "(top level)"),
    ("x = " + "[" * 40 + "]" * 40, "ddr.x"),                          # parses, then refused
    ("[" + ".".join(["a"] * 5000) + "]\nb = 1", "a.a"),                # 5,000-segment keys
    (".".join(["y"] * 5000) + " = 1", "ddr.y"),
])
def test_deep_nesting_in_a_file_is_one_line(tmp_path, tail, where):
    src = write(tmp_path, DDR + "\n" + tail + "\n")
    refused(tmp_path, src, f"{where}: {DEPTH_MESSAGE}", commands=("validate", "dry-run"))


@pytest.mark.parametrize("item, message", [
    ("ddr.stiffness=" + "[" * DEEP + "]" * DEEP, f"--set ddr.stiffness: {DEPTH_MESSAGE}"),
    ("ddr.stiffness=" + "[" * 40 + "]" * 40, f"--set ddr.stiffness: {DEPTH_MESSAGE}"),
    (".".join(["a"] * 5000) + "=1", "--set " + ".".join(["a"] * 29) + "...: expected a key "
     f"of at most {MAX_DEPTH} dotted segments, got 5000"),
    ("simulation.seed=" + "9" * 5000, "--set simulation.seed: expected an integer of at "
     f"most {sys.get_int_max_str_digits()} digits (far beyond any key's range), got more"),
])
def test_deep_or_huge_set_values_are_one_line(tmp_path, item, message):
    src = write(tmp_path, DDR)
    for args in (["validate", src], ["run", src, "--dry-run"]):
        r = invoke(*args, "--set", item)
        assert r.exit_code == 2 and r.stderr.splitlines() == [f"error: {message}"], r.stderr


def test_a_key_and_a_value_that_together_nest_too_deep(tmp_path):
    src = write(tmp_path, DDR)
    key = ".".join(["a"] * 20)
    r = invoke("validate", src, "--set", f"{key}=" + "[" * 20 + "]" * 20)
    assert r.exit_code == 2
    assert r.stderr == f"error: {src}: a.a: {DEPTH_MESSAGE} (set by --set)\n"


def test_a_deep_stored_scenario_is_refused_before_it_is_copied():
    """A trajectory file's stored scenario is not read through read_toml: the document
    check (validate_document) and parse_toml_text refuse it in one line too."""
    doc: dict = {"simulation": {"model": "ddr"}}
    node = doc
    for _ in range(5000):  # deeper than copy.deepcopy or pydantic can recurse
        node["a"] = {}
        node = node["a"]
    with pytest.raises(ScenarioError) as e:
        validate_document(doc, "run.h5 parameters/scenario")
    assert e.value.problems == [f"run.h5 parameters/scenario: a.a: {DEPTH_MESSAGE}"]
    text = "x = " + "[" * DEEP + "]" * DEEP
    with pytest.raises(ScenarioError) as e:
        parse_toml_text(text, "run.h5 parameters/scenario")
    assert e.value.problems == [f"run.h5 parameters/scenario: (top level): {DEPTH_MESSAGE}"]


def test_integers_beyond_the_digit_limit_are_one_line(tmp_path):
    digits = sys.get_int_max_str_digits()
    src = write(tmp_path, DDR.replace("seed = 1", "seed = " + "9" * (digits + 1)))
    refused(tmp_path, src, f"line 4, column 8: expected an integer of at most {digits} "
            "digits (far beyond any key's range), got more", commands=("validate", "dry-run"))
    # hexadecimal has no digit limit: the value is named without printing it
    src = write(tmp_path, DDR.replace("seed = 1", "seed = 0x" + "f" * 5000))
    refused(tmp_path, src, "simulation.seed: expected <= 9223372036854775807, got an integer "
            "of about 6021 digits", commands=("validate",))


# --- key paths ---------------------------------------------------------------------------

@pytest.mark.parametrize("value, message", [
    ("-1.0", "fluid.0.spacing: expected > 0 or 'rest', got -1.0"),
    ('"x"', "fluid.0.spacing: expected a number or 'rest', got \"x\""),
    ("{ float = 1 }", "fluid.0.spacing: expected a number or 'rest', got a table"),
    ("nan", "fluid.0.spacing: expected a finite number or 'rest', got nan"),
])
def test_key_paths_name_no_pydantic_internals(tmp_path, value, message):
    src = write(tmp_path, DDR.replace("spacing = 1.55", f"spacing = {value}"))
    refused(tmp_path, src, message, commands=("validate",))


def test_a_missing_key_of_an_obstacle_is_its_own_path(tmp_path):
    src = write(tmp_path, DDR + '\n[[obstacles]]\nshape = "circle"\nradius = 1.0\n')
    refused(tmp_path, src, "obstacles.0.center: missing required key", commands=("validate",))


# --- validated scenarios that crashed at run time ------------------------------------------

@pytest.mark.parametrize("text, sets, message", [
    (DDR + '\n[output]\nfields = ["velocity", "velocity"]\n', (),
     "output.fields: expected each field once, got velocity more than once"),
    (WCSPH.replace("interval = 0.02", "interval = 1e-300"), (),
     "output.interval: expected at most 1e+09 frames (t_end / interval), got 5e+298"),
    # dt = cfl h / (c0 + |v|max): the wcsph default h is 2 dx for Wendland since 2026-12-18
    # (0.000566 s at the former 1.3 dx)
    (WCSPH.replace("[output]\ninterval = 0.02\n", ""), ("simulation.t_end=1e300",),
     "simulation.t_end: expected a run of at most 1e+09 steps (t_end / dt, dt = 0.000871 s "
     "from sph.cfl), got 1.15e+303 steps (set by --set)"),
    (WCSPH.replace("[output]\ninterval = 0.02\n", ""), ("simulation.t_end=1e300",
                                                          "simulation.steps=5"),
     "simulation.t_end: expected t_end / dt <= 4.61e+18 (dt = 0.000871 s from sph.cfl), got "
     "1.15e+303 (set by --set)"),
    (DDR, ("ddr.radius=1e-200",),
     "ddr.radius: expected a value whose kernel parameter (1e-06 r)^2 stays above 0 in "
     "simulation.precision = \"float64\", got 1e-200 ((1e-06 r)^2 underflows to 0) "
     "(set by --set)"),
    (DDR, ("ddr.radius=1e300",),
     "ddr.radius: expected a radius whose kernel parameters fit float64 ((1e-06 r)^2 <= "
     "1.8e+308), got 1e+300 (set by --set)"),
    (WCSPH, ("sph.alpha=1e308",),
     "sph.alpha: expected a time step that is finite and above 0, got dt = 0 (from "
     "sph.alpha) (set by --set)"),
    (WCSPH, ("sph.sound_speed=5e-324",),
     "sph.sound_speed: expected a pressure scale rho0 c0^2 / gamma above 2.23e-308 "
     "(float64), got 1e+03 x 4.94e-324^2 / 7 = 0 (set by --set)"),
    (WCSPH, ("sph.cfl=5e-324",),
     "sph.cfl: expected a time step that is finite and above 0, got dt = 0 (from sph.cfl) "
     "(set by --set)"),
    (WCSPH, ("sph.dt=1e-300",),
     "simulation.t_end: expected a run of at most 1e+09 steps (t_end / dt, dt = 1e-300 s "
     "from sph.dt), got 5e+298 steps"),
    (WCSPH, ("domain.size=[1e-300,1e-300]", "fluid.0.region=[0.0,0.0,1e-300,1e-300]",
             "simulation.spacing=1e-301"),
     "simulation.spacing: expected a spacing whose smoothing length h and h^2 are finite "
     "and above 0 in float64, got 1e-301 (h = 2e-301) (set by --set)"),
    (WCSPH, ("sph.rest_density=1e-160",),
     "sph.rest_density: expected rho0 whose squared densities stay normal in float64 "
     "(1.49e-151 <= rho0 <= 6.7e+153), got 1e-160 (set by --set)"),
    (WCSPH, ("sph.gamma=1e308",),
     "sph.gamma: expected a pressure at 2 rho0 that fits float64 (rho0 c0^2 / gamma x "
     "2^gamma <= 1.8e+308), got gamma = 1e+308 (set by --set)"),
    (WCSPH + '\n[[obstacles]]\nshape = "rectangle"\nregion = [2.0, -1e308, 1e308, 1.0]\n', (),
     "obstacles.0.region: expected a rectangle of at most 80000000 lattice sites at "
     "simulation.spacing (its wall band is cut from them), got about inf"),
    (WCSPH + '\n[[obstacles]]\nshape = "circle"\ncenter = [1e300, 1e300]\nradius = 0.5\n', (),
     "obstacles.0: expected an obstacle that reaches into the box and its wall layers "
     "[-0.5, -0.5, 4.5, 3.5] (its wall particles would lie outside the neighbour grid), got "
     "one within [1e+300, 1e+300, 1e+300, 1e+300]"),
])
def test_what_crashed_at_run_time_is_refused_by_every_command(tmp_path, text, sets, message):
    refused(tmp_path, write(tmp_path, text), message, *sets)


def test_a_thin_box_whose_cell_grid_would_not_fit_is_refused(tmp_path):
    src = write(tmp_path, DDR64.replace("spacing = 1.55", "count = 1000"))
    refused(tmp_path, src, "domain.size: expected a neighbour grid of at most 8e+07 cells "
            "(domain.size over ddr.radius), got 6.4e+155 x 1 cells (set by --set)",
            "domain.size=[1e308,1.0]", "fluid.0.region=[0.0,0.0,1e308,1.0]")


@pytest.mark.parametrize("sets", [
    ("domain.size=[1e-300,1e-300]", "fluid.0.region=[0.0,0.0,1e-300,1e-300]",
     "fluid.0.count=1"),
    ("ddr.radius=1e-20",),
])
def test_tiny_lengths_that_validate_also_run(tmp_path, sets):
    src = write(tmp_path, DDR.replace("spacing = 1.55", "count = 2")
                .replace("jitter = 0.5", "jitter = 0.0"))
    assert invoke("run", src, "--dry-run", *[a for s in sets for a in ("--set", s)]
                  ).exit_code == 0
    runs(tmp_path, src, *sets)


# --- counts: the spacing search of `count` ---------------------------------------------------

def test_a_huge_region_given_a_count_runs_instead_of_looping(tmp_path):
    """The spacing sqrt(area / count) overflowed to inf and the search loop never ended
    (ignoring Ctrl-C)."""
    text = DDR64.replace("size = [40.0, 40.0]", "size = [1e308, 1e308]").replace(
        "region = [5.0, 0.0, 23.6, 15.5]\nspacing = 1.55", "region = [0.0, 0.0, 1e308, 1e308]"
        "\ncount = 100")
    out = runs(tmp_path, write(tmp_path, text))
    with h5py.File(out, "r") as f:
        assert f["particles/fluid/position/value"].shape[1] == 100
    # stored in float32 (the default), those positions would be inf: refused
    refused(tmp_path, write(tmp_path, text.replace('"float64"', '"float32"'), "f.toml"),
            "domain.size: expected positions that fit output.precision = \"float32\" (<= "
            "3.4e+38), got up to 1e+308 (the box and what is in it) + 6 (ddr.radius: how far "
            "a particle may leave the box)", commands=("validate",))


@pytest.mark.parametrize("region, count", [
    ([0.0, 0.0, 1e308, 1e308], 20_000_000), ([0.0, 0.0, 1.7976931348623157e308, 1e-300], 7),
    ([0.0, 0.0, 1e-300, 1.7976931348623157e308], 1000), ([0.0, 0.0, 1e-150, 1e-150], 3),
    ([5.0, 5.0, 5.0 + 1e-13, 5.0 + 1e-13], 50),
])
def test_the_count_lattice_is_bounded_and_holds_its_count(region, count):
    from sphcli.models.ddr.model import count_lattice

    s, nx, ny = count_lattice(region, count)
    assert np.isfinite(s) and s > 0 and nx * ny >= count and ny == -(-count // nx)


@pytest.mark.parametrize("region, count", [
    ([0.0, 0.0, 1e-320, 1e-320], 2), ([0.0, 0.0, 0.0, 1.0], 1), ([0.0, 0.0, 1.0, 1.0], 0),
])
def test_the_count_lattice_refuses_what_it_cannot_build(region, count):
    from sphcli.models.ddr.model import count_lattice

    with pytest.raises(ValueError, match="expected a region"):
        count_lattice(region, count)


def test_a_subnormal_region_given_a_count_is_refused(tmp_path):
    src = write(tmp_path, DDR64.replace("spacing = 1.55", "count = 2"))
    refused(tmp_path, src, "fluid.0.region: expected a region that holds 2 particles at a "
            "spacing >= 2.23e-308, got 1e-320 x 1e-320 (set by --set)",
            "domain.size=[1e-320,1e-320]", "fluid.0.region=[0.0,0.0,1e-320,1e-320]")


# --- non-finite values ---------------------------------------------------------------------

@pytest.mark.parametrize("text, sets, message", [
    (DDR, ("fluid.0.jitter=3.4e38",), "fluid.0.jitter: expected initial speeds that fit "
     "output.precision = \"float32\" (|v| <= 3.4e+38), got |v| up to 4.81e+38"),
    (DDR, ("fluid.0.velocity=[3.5e38,0.0]",), "fluid.0.velocity: expected initial speeds "
     "that fit output.precision = \"float32\" (|v| <= 3.4e+38), got |v| up to 3.5e+38"),
    (DDR64, ("fluid.0.jitter=1e154",), "fluid.0.jitter: expected initial speeds whose "
     "kinetic energy fits float64 (|v| <= 1.22e+153 for 120 particles), got |v| up to "
     "1.41e+154"),
    (DDR, ("simulation.precision=\"float32\"", "fluid.0.jitter=3e38"),
     "fluid.0.jitter: expected initial speeds that fit simulation.precision = \"float32\" "
     "(|v| <= 3.4e+38), got |v| up to 4.24e+38"),
    (WCSPH, ("fluid.0.jitter=3.5e38",), "fluid.0.jitter: expected initial speeds that fit "
     "output.precision = \"float32\" (|v| <= 3.4e+38), got |v| up to 4.95e+38"),
    (WCSPH, ("fluid.0.jitter=1e10",), "simulation.t_end: expected a run of at most 1e+09 "
     "steps (t_end / dt, dt = 4.24e-12 s from sph.cfl), got 1.18e+10 steps"),
])
def test_initial_speeds_that_overflow_are_refused(tmp_path, text, sets, message):
    src = write(tmp_path, text)
    if "(set by --set)" not in message and not message.startswith("simulation.t_end"):
        message += " (set by --set)"
    refused(tmp_path, src, message, *sets)


class _Poisoned:
    """A built model whose `frame()` returns `value` in a field from its k-th frame on."""

    def __init__(self, model, k: int, field: str, value: float):
        self._m, self._k, self._field, self._value, self._n = model, k, field, value, 0

    def __getattr__(self, name):
        return getattr(self._m, name)

    def frame(self, fields):
        fr = self._m.frame(fields)
        self._n += 1
        if self._n >= self._k:
            target = fr.position if self._field == "position" else fr.fields[self._field]
            target[3] = self._value
        return fr


class _Frames:
    def __init__(self):
        self.frames: list[Frame] = []

    def on_frame(self, frame):
        self.frames.append(frame)

    def on_progress(self, step, total):
        pass


@pytest.mark.parametrize("field, value, criterion, what", [
    ("position", np.nan, "non-finite position", "non-finite position of particle 3"),
    ("velocity", np.inf, "non-finite velocity", "non-finite velocity of particle 3"),
    ("density", 1e39, "density beyond output.precision",
     "density of particle 3 is 1e+39, beyond output.precision = \"float32\" (3.4e+38)"),
])
def test_a_frame_with_values_its_file_cannot_hold_is_never_written(field, value, criterion,
                                                                   what):
    sc = validate_document(parse_toml_text(DDR, "tiny"), "tiny").scenario
    driver.set_threads(1)
    model = _Poisoned(build_model(sc), 3, field, value)
    seen = _Frames()
    result = driver.run(sc, [seen], model=model)
    assert result.status == "diverged" and result.frames == 2 and len(seen.frames) == 2
    assert all(np.isfinite(f.position).all() and all(np.isfinite(v).all()
               for v in f.fields.values()) for f in seen.frames)
    d = result.divergence
    assert d.criterion == criterion and d.step == 20 and d.particle_ids == [3]
    advice = "raise simulation.substeps"
    if "beyond" in criterion:
        advice += "; or set output.precision = \"float64\""
    assert d.message == f"diverged at step 20: {what} - {advice}"


def test_a_run_stops_before_writing_a_non_finite_frame(tmp_path, monkeypatch):
    """Through `sphcli run`: the file keeps the frames before it, is marked diverged, and
    holds no non-finite value; exit 3 with the divergence line."""
    build = driver.build_model
    monkeypatch.setattr(driver, "build_model",
                        lambda sc: _Poisoned(build(sc), 3, "velocity", np.inf))
    src = write(tmp_path, DDR)
    out = tmp_path / "o.h5"
    r = invoke("run", src, "-o", out, "-q", "--threads", 1)
    assert r.exit_code == 3, r.output
    assert r.stderr.splitlines()[0] == ("diverged at step 20: non-finite velocity of particle "
                                        "3 - raise simulation.substeps")
    with h5py.File(out, "r") as f:
        assert int(f["parameters"].attrs["frames_committed"]) == 2
        v = f["particles/fluid/velocity/value"][:2]
        assert np.isfinite(v).all()


def test_the_knob_advice_is_the_models():
    wc = validate_document(parse_toml_text(WCSPH, "w"), "w").scenario
    assert driver.knob_advice(wc) == "lower sph.cfl or sph.dt"


def test_a_non_finite_first_frame_is_the_scenarios_not_a_knobs():
    sc = validate_document(parse_toml_text(DDR, "tiny"), "tiny").scenario
    model = _Poisoned(build_model(sc), 1, "velocity", np.nan)
    result = driver.run(sc, [], model=model)
    assert result.status == "diverged" and result.frames == 0
    assert result.divergence.message == ("diverged at step 0: non-finite velocity of particle "
                                         "3 - nothing was stepped yet: check the scenario's "
                                         "extreme values")


@pytest.mark.parametrize("text", [DDR, WCSPH], ids=["ddr", "wcsph"])
@pytest.mark.parametrize("what", ["position", "velocity"])
def test_a_start_frame_with_non_finite_values_is_refused_by_the_model(text, what):
    sc = validate_document(parse_toml_text(text, "s"), "s").scenario
    model = build_model(sc)
    fr = model.frame(["velocity"])
    pos, vel = fr.position.copy(), fr.fields["velocity"].copy()
    (pos if what == "position" else vel)[5, 1] = np.nan
    with pytest.raises(ValueError, match=rf"^expected finite {what}s \(in simulation"
                                         rf".precision = \"float64\"\), particle 5 has "):
        model.start_from_frame(pos, vel, 10, 0.01)


def test_a_float32_model_refuses_a_start_frame_beyond_float32():
    sc = validate_document(parse_toml_text(DDR.replace("substeps = 4", "substeps = 4\n"
                                                       "precision = \"float32\""), "s"),
                           "s").scenario
    model = build_model(sc)
    fr = model.frame(["velocity"])
    pos = fr.position.copy()
    pos[0, 0] = 1e300
    with pytest.raises(ValueError, match="particle 0 has \\[1e\\+300, "):
        model.start_from_frame(pos, fr.fields["velocity"], 10, 10.0)


def test_run_from_a_frame_with_nan_positions_is_refused(tmp_path):
    src = write(tmp_path, DDR)
    first = tmp_path / "a.h5"
    assert invoke("run", src, "-o", first, "-q", "--threads", 1).exit_code == 0
    with h5py.File(first, "r+") as f:
        f["particles/fluid/position/value"][1, 7] = np.nan
    out = tmp_path / "b.h5"
    r = invoke("run", src, "--from", first, "--frame", 1, "-o", out, "-q", "--threads", 1)
    assert r.exit_code == 2, r.output
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {first}: ") and "finite" in lines[0]
    assert not out.exists()


def test_the_first_steps_divergence_names_the_jitter_when_it_is_the_cause(tmp_path):
    src = write(tmp_path, DDR.replace("jitter = 0.5", "jitter = 100.0"))
    r = invoke("run", src, "-o", tmp_path / "o.h5", "-q", "--threads", 1)
    assert r.exit_code == 3
    first = r.stderr.splitlines()[0]
    assert first.startswith("diverged at step 1: displacement ")
    assert first.endswith(" - lower fluid.0.jitter or raise simulation.substeps")
