"""The LagrangeBench dataset layout of walls (sph.dataset_walls, moving-wall type 2) and
the time split of one trajectory (sphcli/export/api.py time_split), without running."""

from pathlib import Path

import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.export.api import time_split
from sphcli.export.source import Member
from sphcli.export.writers import LB_FLUID, LB_MOVING_WALL, LB_WALL, particle_types
from sphcli.models import load_scenario
from sphcli.models.walls import wall_particles
from sphcli.models.wcsph.spec import SPEC, dataset_walls

ROOT = Path(__file__).resolve().parents[2]
LB = ROOT / "scenarios" / "datasets" / "lagrangebench"


def test_first_layer_walls_give_lagrangebench_particle_counts():
    """LagrangeBench's generator keeps one wall layer: 2D_LDC_2708 = 2,500 fluid + 208
    walls (the lid's row of 56, corner columns included, type 2), 2D_DAM_5740 = 5,000
    fluid + 740 walls (all at rest)."""
    for name, fluid, walls, moving in (("ldc", 2500, 208, 56), ("dam", 5000, 740, 0)):
        sc = load_scenario(LB / f"{name}.toml", []).scenario
        assert sum(b.count for b in SPEC.lattices(sc)) == fluid
        x, kinds = SPEC.export_facts(sc).dataset_walls()
        assert len(x) == walls and np.count_nonzero(kinds == 2) == moving
        assert set(np.unique(kinds)) <= {1, 2}
        # every exported wall particle is one of the solver's own, within dx of the box
        own = wall_particles(sc)
        d = np.min(np.hypot(*(x[:, None, :] - own[None]).transpose(2, 0, 1)), axis=1)
        assert d.max() == 0.0
    sc = load_scenario(LB / "ldc.toml", [("sph.dataset_walls", "all")]).scenario
    x, kinds = dataset_walls(sc)
    assert len(x) == len(wall_particles(sc)) and np.count_nonzero(kinds == 2) == 3 * 56


def test_static_walls_have_no_dataset_walls():
    sc = load_scenario(ROOT / "scenarios/datasets/wcsph_dam_break.toml", []).scenario
    assert SPEC.export_facts(sc).dataset_walls is None
    assert SPEC.export_facts(sc).adaptive
    sc = load_scenario(LB / "dam.toml", []).scenario
    assert not SPEC.export_facts(sc).adaptive  # a fixed sph.dt: write_every from the steps


def test_particle_types_mark_moving_walls():
    t = particle_types(3, 4, LB_FLUID, LB_WALL, np.array([1, 2, 2, 1]), LB_MOVING_WALL)
    assert t.tolist() == [0, 0, 0, 1, 2, 2, 1]
    assert particle_types(1, 2, 5, 3, np.array([2, 1]), None).tolist() == [5, 3, 3]


def _member(n):
    return Member("r", 0, Path("x.h5"), n_frames=n, steps=np.arange(n) * 100,
                  times=np.arange(n) * 0.04)


def test_time_split_as_lagrangebench():
    """gen_dataset.py, one long trajectory: valid and test ceil(1/4 n) frames each, train
    the first rest: 2D_LDC's 21,251 frames less 1,248 skipped = 20,003 -> 10,001 / 5,001 /
    5,001 (sequence lengths 10,000 and 5,000)."""
    splits = time_split(_member(20003), (2, 1, 1))
    assert [s[0].n_frames for s in splits.values()] == [10001, 5001, 5001]
    assert [s[0].first_frame for s in splits.values()] == [0, 10001, 15002]
    assert splits["test"][0].times[0] == pytest.approx(15002 * 0.04)
    with pytest.raises(InputError, match="each split needs at least 3 frames"):
        time_split(_member(8), (2, 1, 1))
