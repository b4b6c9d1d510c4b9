"""`sphcli export TRAJECTORY --format vtu`: a VTU file per frame (every field), the wall
particles, a .pvd series; read back with meshio, exactly."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np

from sphcli.io.reader import Trajectory
from tests.helpers import DAM, THESIS


def test_vtu_series_holds_every_frame_field_and_the_walls(cli, tmp_path):
    out = tmp_path / "d.h5"
    r = cli("run", DAM, "-o", out, "-q", "--threads", 1, "--no-xdmf", "--set",
            "simulation.spacing=0.1", "--set", "simulation.t_end=0.1")
    assert r.exit_code == 0, r.output
    r = cli("export", out, "--format", "vtu", "-o", tmp_path / "vtu")
    assert r.exit_code == 0, r.output
    assert r.output.startswith(f"wrote vtu series {tmp_path / 'vtu' / 'd.pvd'}: 6 frames, "
                               "200 particles + 432 wall particles, ")  # 4 layers at h = 2 dx
    pvd = ET.parse(tmp_path / "vtu" / "d.pvd").getroot()
    sets = pvd.findall("./Collection/DataSet")
    with Trajectory(out) as tr:
        times = tr.times()
        assert [float(d.get("timestep")) for d in sets[::2]] == list(times)
        assert {d.get("file") for d in sets[1::2]} == {"d_walls.vtu"}
        for k, d in enumerate(sets[::2]):
            mesh = meshio.read(tmp_path / "vtu" / d.get("file"))
            assert np.array_equal(mesh.points[:, :2], tr.positions(k))
            assert np.all(mesh.points[:, 2] == 0)
            for f in ("density", "pressure"):
                assert np.array_equal(mesh.point_data[f], tr.read(f, k))
            assert np.array_equal(mesh.point_data["velocity"][:, :2], tr.read("velocity", k))
        walls = meshio.read(tmp_path / "vtu" / "d_walls.vtu")
        assert np.array_equal(walls.points[:, :2], tr.positions(0, "walls"))
    # binary, zlib-compressed
    head = (tmp_path / "vtu" / sets[-2].get("file")).read_bytes()[:400]
    assert b'compressor="vtkZLibDataCompressor"' in head


def test_vtu_export_refuses_existing_output_and_folders(cli, tmp_path):
    out = tmp_path / "t.h5"
    r = cli("run", THESIS, "-o", out, "-q", "--threads", 1, "--no-xdmf", "--steps", 20,
            "--set", "fluid.0.count=30")
    assert r.exit_code == 0, r.output
    (tmp_path / "taken").mkdir()
    r = cli("export", out, "--format", "vtu", "-o", tmp_path / "taken")
    assert r.exit_code == 2
    assert r.output == f"error: {tmp_path / 'taken'}: output exists; pass --force to replace it\n"
    r = cli("export", out, "--format", "vtu", "-o", tmp_path / "taken", "--force")
    assert r.exit_code == 2 and "is not a VTU series written by sphcli" in r.output
    r = cli("export", tmp_path, "--format", "vtu", "-o", tmp_path / "v")
    assert r.exit_code == 2 and "--format vtu takes a trajectory file" in r.output
    r = cli("export", out, "--format", "vtu", "-o", tmp_path / "v")
    assert r.exit_code == 0, r.output
    r = cli("export", out, "--format", "vtu", "-o", tmp_path / "v", "--force")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "v").iterdir())[:2] == [".sphcli-vtu", "t.pvd"]
