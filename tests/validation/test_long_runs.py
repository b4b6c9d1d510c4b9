"""Every shipped scenario at 10x its default length (`make validate`): it must not diverge,
leak or heat up. The brief's rule "defaults hold", checked from each run's own file.

Heating, per model:
- a model with a conserved quantity (ModelSpec.conserved: the thesis model's energy) must
  keep its relative growth within its own heating limit over the whole 10x run (the run's
  heating warning must not appear);
- leaks: wcsph and dfsph count particles through a wall (observable `leaks`, must stay 0);
  the thesis model's walls are penalty springs that particles sit slightly past by design
  (its `outside_box`), and a particle more than r past a wall stops the run as diverged
  (exit 3), which the exit code checks;
- otherwise (wcsph, dfsph: dissipative, no conserved observable) the kinetic energy of the
  last tenth of the run must stay at or below the largest kinetic energy of the stretch just
  after the default length ([T, 2T]), give or take PLATEAU_NOISE of it: a settling or
  sloshing liquid loses energy, one that heats gains it, a driven flow at its steady state
  holds it. A scene that starts at rest and stays at rest passes when both are small.

scenarios/thesis_exact.toml is left out: it is the thesis's step with one sub-step and is
documented as unstable (it diverges in a few steps, tests/cli/test_heating.py). Sweep files
(scenarios/sweeps/) are members of other scenarios' parameter space, not defaults."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphcli.io.reader import Trajectory
from sphcli.models import spec_of, validate_document
from sphcli.scenario.reading import parse_toml_text
from tests.helpers import SCENARIOS, invoke

UNSTABLE_BY_DESIGN = {"thesis_exact.toml"}
# The LagrangeBench dataset generators' default length is the published trajectory itself
# (LDC 850 s of flow, about 1.5 h at one thread; DAM 12 s, about 0.5 h; RPF 2050 s, 4.1e6
# steps, some 3-4 h), so 10x is 5-40 h: left out of this check, said here and in
# docs/validation.md. Their physics at 10x is that of validation/cavity.toml,
# dam_break.toml, taylor_green.toml and reverse_poiseuille.toml, which are checked.
TOO_LONG_AT_10X = {"ldc.toml", "dam.toml", "rpf.toml"}
SHIPPED = sorted(p for p in SCENARIOS.rglob("*.toml")
                 if "sweeps" not in p.parts and p.name not in UNSTABLE_BY_DESIGN
                 and not ("lagrangebench" in p.parts and p.name in TOO_LONG_AT_10X))


def ten_times(path: Path) -> tuple[list[str], float, str]:
    """The CLI arguments that run `path` 10x its default length, the default length and its
    unit ("step" or "s")."""
    sim = tomllib.loads(path.read_text())["simulation"]
    if "t_end" in sim:
        return ["--set", f"simulation.t_end={10 * sim['t_end']!r}"], float(sim["t_end"]), "s"
    return ["--steps", str(10 * sim["steps"])], float(sim["steps"]), "step"


# A driven flow at its steady state (reverse_poiseuille.toml) holds a plateau whose sound
# waves make the kinetic energy of any stretch fluctuate: two stretches' maxima then differ by
# chance. Measured 2026-12-18 on the reverse Poiseuille flow at 10x (100 s): 0.825453 over
# [T, 2T], 0.825454 over the last tenth (1.2e-6 of it), peak to peak 1.5e-4 over [20, 100] s.
# 1e-4 of [T, 2T]'s maximum lets that pass; what heating means here is 20x more (the scene
# with the cubic spline, whose lattice paired up: 0.8655 against 0.8635, 2.3e-3, fails).
PLATEAU_NOISE = 1e-4
KNOWN_FAILURES: dict[str, str] = {}


def _param(path: Path):
    rel = str(path.relative_to(SCENARIOS))
    reason = KNOWN_FAILURES.get(rel)
    marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
    return pytest.param(path, id=rel, marks=marks)


@pytest.mark.validate
@pytest.mark.parametrize("path", [_param(p) for p in SHIPPED])
def test_ten_times_the_default_length_holds(path, tmp_path):
    args, length, unit = ten_times(path)
    out = tmp_path / "long.h5"
    r = invoke("run", path, "-o", out, "--threads", "1", "-q", *args)
    assert r.exit_code == 0, f"{path.name} at 10x: exit {r.exit_code}: {r.output}"
    assert "warning: heating" not in r.stderr, r.stderr
    with Trajectory(out) as tr:
        sc = validate_document(parse_toml_text(tr.scenario_toml, "stored"), "stored").scenario
        clock = tr.steps() if unit == "step" else tr.observable("kinetic_energy")[0]
        clock = np.asarray(clock, np.float64)
        assert clock[-1] >= 10 * length * (1 - 1e-9), (clock[-1], 10 * length)
        obs = tr.observables()
        if "leaks" in obs:  # wcsph, dfsph: particles through a wall
            count = np.asarray(tr.observable("leaks")[1])
            assert count.max() == 0, f"leaks: {count.max()} at frame {count.argmax()}"
        conserved = spec_of(sc).conserved(sc)
        if conserved is not None:
            e = np.asarray(tr.observable(conserved.observable)[1], np.float64)
            steps = tr.steps()
            track = conserved.track()
            for s, v in zip(steps, e):
                track.add(int(s), float(v))
            print(f"{path.name}: {conserved.meaning} growth at 10x {100 * track.last:+.3g} % "
                  f"(max {100 * track.max_growth:+.3g} %, limit {100 * conserved.limit:g} %)")
            assert track.max_growth <= conserved.limit
        else:
            ke = np.asarray(tr.observable("kinetic_energy")[1], np.float64)
            after = ke[(clock >= length) & (clock <= 2 * length)]
            last = ke[clock >= 9 * length]
            print(f"{path.name}: kinetic energy max over [T, 2T] {after.max():.4g}, over the "
                  f"last tenth {last.max():.4g}")
            assert last.max() <= after.max() * (1 + PLATEAU_NOISE), (last.max(), after.max())
