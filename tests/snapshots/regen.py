"""Rewrite the stored regression snapshot ON PURPOSE (`make regen`); say why in the commit."""

from pathlib import Path

from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "ddr_small.toml"
SNAPSHOT = HERE / "ddr_small.h5"


def regenerate() -> Path:
    res = run_to_file(load_scenario(SCENARIO), SNAPSHOT, threads=1, force=True, xdmf=False)
    assert res.status == "completed", res.status
    return SNAPSHOT


if __name__ == "__main__":
    print(f"rewrote {regenerate()}")
