"""`sphcli run --render`: the live renderer colours by the model's own natural range
(ModelSpec.field_range), for both models: the range holds the run's values."""

from pathlib import Path

import numpy as np
import pytest

from sphcli.io.reader import Trajectory
from sphcli.render import api

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
DAM = ROOT / "scenarios" / "validation" / "dam_break.toml"


@pytest.mark.parametrize("scene,sets,field", [
    (THESIS, ["fluid.0.count=80", "simulation.steps=40"], "density"),
    (THESIS, ["fluid.0.count=80", "simulation.steps=40"], "speed"),
    (DAM, ["simulation.spacing=0.1", "simulation.t_end=0.1"], "density"),
    (DAM, ["simulation.spacing=0.1", "simulation.t_end=0.1"], "pressure"),
])
def test_run_render_uses_the_models_range(cli, tmp_path, monkeypatch, scene, sets, field):
    seen = {}

    class Spy(api.FrameRenderer):
        def __init__(self, *args, **kw):
            seen.update(kw)
            super().__init__(*args, **kw)

    monkeypatch.setattr(api, "FrameRenderer", Spy)
    out, gif = tmp_path / "r.h5", tmp_path / "r.gif"
    args = [a for s in sets for a in ("--set", s)]
    r = cli("run", scene, *args, "-o", out, "--render", gif, "--color-by", field, "-q",
            "--threads", 1)
    assert r.exit_code == 0, r.output
    assert gif.stat().st_size > 0
    lo, hi = seen["value_range"]
    with Trajectory(out) as tr:
        k = tr.n_frames - 1
        if field == "speed":
            values = np.hypot(*tr.read("velocity", k).T)
        else:
            values = tr.read(field, k)
    median = float(np.median(values))
    # the bulk of the values sits inside the range, not at one end of it
    assert lo + 0.05 * (hi - lo) < median < hi - 0.05 * (hi - lo), (lo, hi, median)
