"""The layer rules of docs/architecture.md, checked on the source tree."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "sphcli"
# layer of each top-level part of sphcli (lower imports nothing higher)
LAYER = {"core": 0, "errors": 0, "jit_cache": 0, "numerics": 0, "scenario": 1, "models": 2, "run": 4,
         "cost": 5, "io": 3, "render": 3, "sweep": 5, "export": 5, "studies": 5, "cli": 6,
         "__init__": 0, "__main__": 7}
MODEL_NAMES = ("ddr", "wcsph", "dfsph")


def modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        yield rel, ast.parse(path.read_text(), str(path))


def part(rel: Path) -> str:
    return rel.parts[0].removesuffix(".py")


def imported(tree) -> list[tuple[str, bool]]:
    """(module, inside a function) of every sphcli import of a module."""
    out = []

    def visit(node, in_func):
        for child in ast.iter_child_nodes(node):
            f = in_func or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                if child.module == "sphcli":
                    out.extend((f"sphcli.{a.name}", f) for a in child.names)
                else:
                    out.append((child.module, f))
            elif isinstance(child, ast.Import):
                out.extend((a.name, f) for a in child.names)
            visit(child, f)

    visit(tree, False)
    return out


def test_no_import_goes_up_a_layer():
    bad = []
    for rel, tree in modules():
        mine = LAYER[part(rel)]
        for mod, in_func in imported(tree):
            if not mod.startswith("sphcli."):
                continue
            target = mod.split(".")[1]
            if target in LAYER and LAYER[target] > mine:
                bad.append(f"{rel} imports {mod}{' (in a function)' if in_func else ''}")
    assert bad == []


def test_third_party_homes():
    """h5py only in io/ (and the dataset writers of export/); click only in cli/; imageio
    only in render/writer.py."""
    homes = {"h5py": ("io", "export/writers.py"), "click": ("cli",), "imageio": ("render/writer.py",)}
    bad = []
    for rel, tree in modules():
        for mod, _ in imported(tree):
            root = mod.split(".")[0]
            if root in homes and not any(str(rel).startswith(h) for h in homes[root]):
                bad.append(f"{rel} imports {mod}")
    assert bad == []


def test_nothing_outside_models_names_a_model():
    """No comparison against a model name and no read of a model's table (sc.ddr,
    sc.sph, ...) outside sphcli/models/."""
    names = "|".join(MODEL_NAMES)
    compare = re.compile(rf'[!=]= *"({names})"|"({names})" *[!=]=|\bin \(?"({names})"')
    tables = re.compile(r"\b(sc|scenario|self\.scenario)\.(ddr|sph|reference|interactions)\b")
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        if rel.parts[0] == "models":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if compare.search(line) or tables.search(line):
                bad.append(f"{rel}:{i}: {line.strip()}")
    assert bad == []


def test_scenario_layer_imports_no_model():
    code = ("import sys, sphcli.scenario, sphcli.scenario.loader, sphcli.scenario.checks;"
            "print([m for m in sys.modules if m.startswith('sphcli.models')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_a_model_package_loads_no_io_and_no_cli(model):
    code = (f"import sys, sphcli.models.{model};"
            "print(sorted(m for m in ('h5py', 'click', 'imageio', 'sphcli.io', 'sphcli.cli',"
            "'sphcli.run', 'sphcli.render') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_every_model_is_registered_once_and_implements_the_interface():
    from sphcli.models import REGISTRY
    from sphcli.models.base import ModelSpec

    packages = sorted(p.name for p in (PKG / "models").iterdir()
                      if p.is_dir() and (p / "__init__.py").exists())
    assert sorted(REGISTRY.names()) == packages
    for spec in REGISTRY.specs():
        assert isinstance(spec, ModelSpec)
        assert not getattr(type(spec), "__abstractmethods__", None)
