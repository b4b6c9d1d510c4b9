"""What ParaView users see: the .xdmf sidecar opened with ParaView's default reader
(`OpenDataFile`, Xdmf3ReaderS) through pvpython, the distribution's ParaView (Debian's
python3-paraview; skipped only where pvpython is not installed)."""

import json
import shutil
import subprocess
import textwrap

import numpy as np
import pytest

from sphcli.io.reader import Trajectory
from tests.helpers import DAM, THESIS

PVPYTHON = shutil.which("pvpython")
pytestmark = pytest.mark.skipif(PVPYTHON is None, reason="pvpython (ParaView) not installed")

PROBE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from paraview.simple import OpenDataFile
    from paraview import servermanager as sm
    from vtk.numpy_interface import dataset_adapter as dsa
    r = OpenDataFile(sys.argv[1])
    times = list(r.TimestepValues)
    r.UpdatePipeline(times[-1])
    data = sm.Fetch(r)
    it = data.NewIterator()
    it.InitTraversal()
    blocks = []
    while not it.IsDoneWithTraversal():
        b = dsa.WrapDataObject(it.GetCurrentDataObject())
        blocks.append({"points": np.asarray(b.Points).tolist(),
                       "arrays": {k: np.asarray(b.PointData[k]).tolist()
                                  for k in b.PointData.keys()}})
        it.GoToNextItem()
    print("PROBE " + json.dumps({"reader": r.GetXMLName(), "times": times, "blocks": blocks}))
""")


def paraview_sees(tmp_path, xdmf):
    script = tmp_path / "probe.py"
    script.write_text(PROBE)
    r = subprocess.run([PVPYTHON, str(script), str(xdmf.resolve())], capture_output=True,
                       text=True, timeout=300)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("PROBE ")]
    assert r.returncode == 0 and lines, r.stdout[-2000:] + r.stderr[-2000:]
    assert "unrecognized array type" not in r.stdout + r.stderr
    return json.loads(lines[-1][len("PROBE "):])


def test_paraview_default_reader_shows_every_frame_and_field_of_a_ddr_run(cli, tmp_path):
    out = tmp_path / "t.h5"
    r = cli("run", THESIS, "-o", out, "-q", "--threads", 1, "--steps", 40, "--set",
            "fluid.0.count=40", "--set", 'output.fields=["velocity","density","pressure"]')
    assert r.exit_code == 0, r.output
    seen = paraview_sees(tmp_path, out.with_suffix(".xdmf"))
    assert seen["reader"] == "Xdmf3ReaderS"
    with Trajectory(out) as tr:
        assert np.allclose(seen["times"], tr.times())
        (fluid,) = seen["blocks"]
        assert np.array_equal(np.asarray(fluid["points"])[:, :2], tr.positions(-1))
        assert np.array_equal(fluid["arrays"]["density"], tr.read("density", -1))
        assert np.array_equal(np.asarray(fluid["arrays"]["velocity"])[:, :2],
                              tr.read("velocity", -1))
        assert sorted(fluid["arrays"]) == ["density", "pressure", "velocity"]


def test_paraview_default_reader_shows_wcsph_fluid_and_walls(cli, tmp_path):
    out = tmp_path / "d.h5"
    r = cli("run", DAM, "-o", out, "-q", "--threads", 1, "--set", "simulation.spacing=0.1",
            "--set", "simulation.t_end=0.1")
    assert r.exit_code == 0, r.output
    seen = paraview_sees(tmp_path, out.with_suffix(".xdmf"))
    with Trajectory(out) as tr:
        fluid, walls = seen["blocks"]
        assert len(seen["times"]) == tr.n_frames
        assert np.array_equal(np.asarray(fluid["points"])[:, :2], tr.positions(-1))
        assert np.array_equal(np.asarray(walls["points"])[:, :2], tr.positions(0, "walls"))
        assert np.array_equal(fluid["arrays"]["pressure"], tr.read("pressure", -1))


def test_paraview_opens_the_vtu_series_with_fluid_fields_and_walls(cli, tmp_path):
    out = tmp_path / "d.h5"
    r = cli("run", DAM, "-o", out, "-q", "--threads", 1, "--no-xdmf", "--set",
            "simulation.spacing=0.1", "--set", "simulation.t_end=0.1")
    assert r.exit_code == 0, r.output
    r = cli("export", out, "--format", "vtu", "-o", tmp_path / "vtu")
    assert r.exit_code == 0, r.output
    seen = paraview_sees(tmp_path, tmp_path / "vtu" / "d.pvd")
    assert seen["reader"] == "PVDReader"
    with Trajectory(out) as tr:
        assert np.allclose(seen["times"], tr.times())
        fluid, walls = seen["blocks"]
        assert np.array_equal(np.asarray(fluid["points"])[:, :2], tr.positions(-1))
        assert np.array_equal(fluid["arrays"]["pressure"], tr.read("pressure", -1))
        assert np.array_equal(np.asarray(walls["points"])[:, :2], tr.positions(0, "walls"))
