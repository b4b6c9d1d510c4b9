"""Hypothesis strategies for the fuzz targets (tests/property/fuzz_targets.py)."""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path

import tomli_w
from hypothesis import strategies as st

from tests.property.fuzz_targets import encode_text

ROOT = Path(__file__).resolve().parents[2]
# Scenes whose solver variant (periodic boundaries with the transport velocity, moving or
# no-slip walls) takes minutes to compile on a cold numba cache: the bounded fuzz of
# `make test` leaves them out (a cold fresh-clone run spent over 4 min compiling one), the
# long random `make fuzz` (SPHCLI_FUZZ_ALL=1) draws from every shipped scenario.
COSTLY_TO_COMPILE = {"validation/taylor_green.toml", "validation/reverse_poiseuille.toml",
                     "validation/cavity.toml", "validation/sloshing.toml",
                     "validation/poiseuille.toml", "datasets/lagrangebench/tgv.toml",
                     "datasets/lagrangebench/ldc.toml", "datasets/lagrangebench/dam.toml",
                     "datasets/lagrangebench/rpf.toml"}
FUZZ_ALL = os.environ.get("SPHCLI_FUZZ_ALL") == "1"
SHIPPED = {name: tomllib.loads(p.read_text())
           for p in sorted((ROOT / "scenarios").rglob("*.toml"))
           if "sweeps" not in p.parts
           and ((name := p.relative_to(ROOT / "scenarios").as_posix()) not in COSTLY_TO_COMPILE
                or FUZZ_ALL)}

# every numeric or listed key of the shipped scenarios, as --set paths
def _paths(doc, prefix=""):
    for k, v in (doc.items() if isinstance(doc, dict) else enumerate(doc)):
        path = f"{prefix}{k}"
        if isinstance(v, (dict, list)) and not (isinstance(v, list) and v and
                                                not isinstance(v[0], (dict, list))):
            yield from _paths(v, path + ".")
        else:
            yield path


KEY_PATHS = sorted({p for doc in SHIPPED.values() for p in _paths(doc)}
                   | {"sph.alpha", "sph.dt", "sph.cfl", "sph.h_factor", "sph.gamma",
                      "sph.sound_speed", "sph.max_velocity", "sph.gravity_ramp",
                      "output.interval", "simulation.t_end", "simulation.spacing",
                      "ddr.radius", "ddr.viscosity_linear", "fluid.0.jitter",
                      "fluid.0.velocity", "fluid.0.count", "output.compression_level"})

EXTREMES = [0, -1, 1, 2, 10**9, 2**31, 2**63 - 1, 10**30, 1e-300, 5e-324, 1e308, -1e308,
            1e-9, 1e9, 3.4e38, 1e154, 0.5, -0.0]
numbers = st.one_of(st.sampled_from(EXTREMES),
                    st.floats(allow_nan=False, allow_infinity=False, width=64),
                    st.integers(min_value=-(2**64), max_value=2**64))
toml_values = st.recursive(
    st.one_of(numbers, st.booleans(), st.text(max_size=6),
              st.sampled_from(["rest", "wcsph", "ddr", "float32", "circle", "gzip"])),
    lambda inner: st.lists(inner, max_size=4), max_leaves=6)


def _literal(value) -> str:
    """A TOML literal of `value` for --set (tomli_w writes it)."""
    text = tomli_w.dumps({"v": value})
    return text.split("=", 1)[1].strip()


@st.composite
def set_cases(draw):
    out = []
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.one_of(st.sampled_from(KEY_PATHS), st.text(min_size=1, max_size=10)))
        value = draw(st.one_of(toml_values.map(_literal),
                               st.sampled_from(["nan", "inf", "-inf", "[", "{a=1}", "1e400",
                                                "9" * 5000, "[" * 600 + "]" * 600, "''"])))
        out.append(f"{key}={value}")
    return {"sets": out}


@st.composite
def value_scenarios(draw):
    """A shipped scenario with one to three of its values replaced by extremes (the text is
    still valid TOML): the model must validate it or refuse it, and a valid one must run."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    doc = tomllib.loads(tomli_w.dumps(SHIPPED[name]))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(sorted(_paths(doc)))).split(".")
        node = doc
        for seg in path[:-1]:
            node = node[int(seg)] if isinstance(node, list) else node[seg]
        last = int(path[-1]) if isinstance(node, list) else path[-1]
        node[last] = draw(toml_values)
    return {"text": tomli_w.dumps(doc)}


@st.composite
def scaled_scenarios(draw):
    """A shipped scenario with one or two numbers scaled by a modest factor: mostly still
    valid, so the dry run and a short run are exercised too."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    doc = tomllib.loads(tomli_w.dumps(SHIPPED[name]))
    numeric = []
    for path in sorted(_paths(doc)):
        node = doc
        for seg in path.split("."):
            node = node[int(seg)] if isinstance(node, list) else node[seg]
        if isinstance(node, (int, float)) and not isinstance(node, bool):
            numeric.append(path)
    for path in draw(st.lists(st.sampled_from(numeric), min_size=1, max_size=2)):
        segs = path.split(".")
        node = doc
        for seg in segs[:-1]:
            node = node[int(seg)] if isinstance(node, list) else node[seg]
        last = int(segs[-1]) if isinstance(node, list) else segs[-1]
        factor = draw(st.sampled_from([0.25, 0.5, 0.9, 1.1, 2.0, 4.0]))
        value = node[last] * factor
        node[last] = int(value) if isinstance(node[last], int) else value
    return {"text": tomli_w.dumps(doc)}


@st.composite
def byte_scenarios(draw):
    """A shipped scenario's bytes with bytes inserted, deleted or replaced."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data = bytearray(tomli_w.dumps(SHIPPED[name]).encode())
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(data)))
        b = draw(st.sampled_from([b"\xff", b"[", b"]", b"=", b'"', b"\n", b"\x00", b"#",
                                  b",", b"{", b".", b"\xef\xbb\xbf", b"9" * 40]))
        op = draw(st.sampled_from(["insert", "delete", "replace"]))
        if op == "insert":
            data[i:i] = b
        elif op == "delete":
            del data[i:i + 1]
        else:
            data[i:i + len(b)] = b
    return {"text": encode_text(bytes(data))}


@st.composite
def h5_cases(draw):
    flips = draw(st.lists(st.tuples(st.integers(0, 2**31), st.integers(0, 255)), max_size=40))
    cuts = draw(st.lists(st.one_of(st.just(-1), st.integers(0, 2**31)), max_size=1))
    return {"flips": [list(f) for f in flips], "cuts": cuts}


scenario_cases = st.one_of(value_scenarios(), byte_scenarios(), scaled_scenarios())
assert all(math.isfinite(x) for x in EXTREMES)
