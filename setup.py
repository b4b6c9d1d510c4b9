"""setuptools shim (the rest is pyproject.toml): the packages are sphcli* plus the shipped
scenarios, the top-level scenarios/ folder mapped to sphcli.bundled, so that an installed
wheel carries them (`sphcli scenarios`)."""

from pathlib import Path

from setuptools import find_packages, setup

BUNDLED = ["sphcli.bundled"] + sorted(
    f"sphcli.bundled.{d.name}" for d in (Path(__file__).parent / "scenarios").iterdir()
    if d.is_dir() and any(d.glob("*.toml")))

setup(packages=find_packages(include=["sphcli", "sphcli.*"]) + BUNDLED)
