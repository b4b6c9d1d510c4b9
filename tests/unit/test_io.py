"""Output files: H5MD structure, MDAnalysis, XDMF sidecar, kill safety."""

import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("io") / "t.h5"
    loaded = load_scenario(THESIS, [("simulation.steps", 60), ("simulation.output_every", 20)])
    res = run_to_file(loaded, out)
    assert res.status == "completed"
    return out


def test_h5md_layout(small_run):
    with h5py.File(small_run, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "sphcli"
        assert "name" in f["h5md/author"].attrs
        box = f["particles/fluid/box"]
        assert box.attrs["dimension"] == 3
        assert [b.decode() for b in box.attrs["boundary"]] == ["none"] * 3
        pos = f["particles/fluid/position"]
        assert pos["value"].shape == (4, 500, 3)
        assert np.all(pos["value"][:, :, 2] == 0)
        assert list(pos["step"][()]) == [0, 20, 40, 60]
        assert f["particles/fluid/velocity/step"].id == pos["step"].id  # hard link
        for name in ("kinetic_energy", "mean_density", "max_density", "outside_box"):
            assert f[f"observables/{name}/value"].shape == (4,)
        p = f["parameters"].attrs
        assert p["completed"] and p["status"] == "completed"
        for key in ("scenario", "seed", "threads", "sphcli_version", "numba_version",
                    "numpy_version", "h5py_version", "cpu", "git_commit"):
            assert key in p
        assert "[ddr]" in p["scenario"] and "stiffness = 0.05" in p["scenario"]
        assert pos["value"].chunks == (1, 500, 3)
        assert f["particles/fluid/density/value"].compression == "gzip"


def test_per_frame_columns_stacks_observables_and_names_a_bad_one(small_run, tmp_path):
    with Trajectory(small_run) as tr:
        ke = np.asarray(tr.observable("kinetic_energy")[1])
        both = tr.per_frame_columns(("kinetic_energy", "mean_density"))
        assert both.shape == (4, 2) and np.array_equal(both[:, 0], ke)
        with pytest.raises(InputError, match=r"t\.h5: no observable 'tank_dx' \(one value"):
            tr.per_frame_columns(("kinetic_energy", "tank_dx"))
    damaged = tmp_path / "nan.h5"
    damaged.write_bytes(small_run.read_bytes())
    with h5py.File(damaged, "r+") as f:
        f["observables/mean_density/value"][2] = np.nan
    with Trajectory(damaged) as tr, pytest.raises(
            InputError, match=r"nan\.h5: observables/mean_density: expected 4 finite values "
                              r"\(one per frame\), got 4 with non-finite ones"):
        tr.per_frame_columns(("mean_density",))


def test_particles_written_in_id_order(small_run):
    """Frame 0 is the initial lattice (at the rest spacing), row by row, in id order."""
    from sphcli.models.ddr.model import rest_spacing

    s = rest_spacing(6.0, 10.0, 0.05, 0.05)
    with Trajectory(small_run) as tr:
        x0 = tr.positions(0)
    assert np.allclose(np.diff(x0[:21, 0]), s, atol=1e-5)  # 21 columns of 1.443 in 31
    assert np.allclose(x0[21, 1] - x0[0, 1], s, atol=1e-5)


def test_mdanalysis_reads_the_file(small_run):
    import MDAnalysis as mda

    with Trajectory(small_run) as tr:
        expected = tr.positions(-1)
    u = mda.Universe.empty(500, trajectory=True)
    u.load_new(str(small_run), format="H5MD", convert_units=False)
    assert len(u.trajectory) == 4
    u.trajectory[-1]
    np.testing.assert_allclose(u.atoms.positions[:, :2], expected, rtol=1e-6)
    assert np.all(u.atoms.positions[:, 2] == 0)
    u.trajectory.close()


def test_xdmf_sidecar_parses_and_references_exist(small_run):
    x = small_run.with_suffix(".xdmf")
    root = ET.parse(x).getroot()
    grids = root.findall("./Domain/Grid/Grid")
    assert len(grids) == 4
    refs = [d.text for d in root.iter("DataItem") if d.get("Format") == "HDF"]
    assert refs
    with h5py.File(small_run, "r") as f:
        for ref in refs:  # file:/dataset, or file:/dataset|start:stride:count:dataspace
            fname, rest = ref.split(":", 1)
            dset, _, subset = rest.partition("|")
            assert (x.parent / fname).exists()
            assert dset in f
            if subset:
                start, stride, count, space = ([int(v) for v in part.split()]
                                               for part in subset.split(":"))
                assert space == list(f[dset].shape) and set(stride) == {1}
                assert all(0 <= a and a + c <= d for a, c, d in zip(start, count, space))
    times = [float(g.find("Time").get("Value")) for g in grids]
    assert times == [0.0, 20.0, 40.0, 60.0]


def test_existing_output_is_not_overwritten(small_run):
    before = small_run.read_bytes()
    loaded = load_scenario(THESIS, [("simulation.steps", 5)])
    with pytest.raises(InputError, match="output exists; pass --force"):
        run_to_file(loaded, small_run)
    assert small_run.read_bytes() == before


# the thesis scene at its former 4 sub-steps: the file mechanics are under test, not the
# physics, and its 32 sub-steps cost 8x
KILL_SCENE = ["--steps", "3000", "--set", "fluid.0.count=100", "--set",
              "simulation.output_every=10", "--set", "simulation.substeps=4", "--threads", "1"]
DAM = Path(__file__).resolve().parents[2] / "scenarios" / "validation" / "dam_break.toml"
# the WCSPH dam break, coarse: 200 fluid particles, about 11,000 adaptive steps, 301 frames
WCSPH_KILL_SCENE = ["--set", "simulation.spacing=0.1", "--set", "simulation.t_end=6.0",
                    "--set", "output.interval=0.02", "--threads", "1"]
KILL_CASES = {"ddr": (THESIS, KILL_SCENE, "250"), "wcsph": (DAM, WCSPH_KILL_SCENE, "1000")}


@pytest.mark.parametrize("model", sorted(KILL_CASES))
def test_killed_runs_open_and_resume_to_the_uninterrupted_file(tmp_path, model):
    """SIGKILL at 6 seeded random moments of a checkpointing run: the file opens with h5py
    (or `sphcli repair` makes it open), its frames are a prefix of the uninterrupted run's
    (steps increasing, values finite), and `sphcli resume` ends with a file identical to the
    uninterrupted one. (tests/cli/test_crash.py replays every write instead: kills at random
    times almost never land inside a flush.)"""
    from click.testing import CliRunner

    from sphcli.cli import main

    scenario, scene, every = KILL_CASES[model]
    ref = tmp_path / "ref.h5"
    r = CliRunner().invoke(main, ["run", str(scenario), "-o", str(ref), "-q", "--no-xdmf",
                                  *scene])
    assert r.exit_code == 0, r.output
    with Trajectory(ref) as tr:
        ref_steps = tr.steps()
        ref_last = {k: tr.positions(k) for k in range(tr.n_frames)}
    rng = np.random.default_rng(0)
    mid_run = repaired = 0
    for trial in range(6):
        out = tmp_path / f"k{trial}.h5"
        cmd = [sys.executable, "-m", "sphcli", "run", str(scenario), "-o", str(out), "-q",
               "--no-xdmf", "--checkpoint-every", every, *scene]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.time() + 60
        while not out.exists() and time.time() < deadline:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 1.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        with h5py.File(out, "r", locking=False):
            pass
        try:
            tr = Trajectory(out)
        except InputError:
            r = CliRunner().invoke(main, ["repair", str(out)])
            assert r.exit_code == 0, r.output
            repaired += 1
            tr = Trajectory(out)
        with tr:
            n = tr.n_frames
            # a kill between the skeleton's link into place and the first frame's commit
            # leaves 0 frames (the contract: every frame committed before the kill)
            assert n >= 0 and tr.status in ("running", "completed")
            mid_run += tr.status == "running"
            assert np.array_equal(tr.steps(), ref_steps[:n])
            for k in range(n):
                p = tr.positions(k)
                assert np.all(np.isfinite(p)) and np.array_equal(p, ref_last[k])
        r = CliRunner().invoke(main, ["resume", str(out), "-q", "--no-xdmf", "--threads", "1"])
        assert r.exit_code == 0, r.output
        r = CliRunner().invoke(main, ["compare", str(out), str(ref), "--exact"])
        assert r.exit_code == 0, r.output
    assert mid_run >= 3, f"only {mid_run} of 6 kills landed while the run was going on"
    assert repaired == 0  # measured: no kill time needed repair (docs/crash-safety.md)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_flushes_and_exits_130(tmp_path, sig):
    out = tmp_path / "i.h5"
    cmd = [sys.executable, "-m", "sphcli", "run", str(THESIS), "-o", str(out), "-q",
           "--steps", "1000000", "--set", "simulation.output_every=5"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        time.sleep(0.2)
        try:
            with Trajectory(out) as tr:
                if tr.n_frames >= 3:
                    break
        except InputError:  # not there yet, or read in the middle of a flush
            pass
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    line, hint = err.strip().splitlines()[-2:]
    assert line.startswith("interrupted at step ") and line.endswith(f"frames flushed to {out}")
    assert hint == f"continue with: sphcli resume {out}"
    with Trajectory(out) as tr:
        assert tr.status == "interrupted" and not tr.completed
        assert tr.n_frames >= 3
        assert tr.checkpoints()[0].step == int(line.split()[3].rstrip(";"))  # saved on stop
    assert out.with_suffix(".xdmf").exists()


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_isal_compressed_chunks_read_back_as_hdf5s_own_gzip(tmp_path, precision):
    """gzip level 1 chunks are compressed by sphcli (ISA-L) and written directly; level 4
    goes through HDF5's filter pipeline. Both files must hold the same values, with the
    same shuffle + deflate filters declared, readable by plain h5py."""
    files = {}
    for level in (1, 4):
        loaded = load_scenario(THESIS, [("simulation.steps", 40),
                                        ("simulation.output_every", 20),
                                        ("output.compression_level", level),
                                        ("output.precision", precision),
                                        ("output.fields", ["velocity", "density"])])
        files[level] = tmp_path / f"l{level}.h5"
        assert run_to_file(loaded, files[level], xdmf=False).status == "completed"
    with h5py.File(files[1]) as a, h5py.File(files[4]) as b:
        for name in ("position", "velocity", "density"):
            da = a[f"particles/fluid/{name}/value"]
            db = b[f"particles/fluid/{name}/value"]
            assert da.compression == "gzip" and da.shuffle and da.compression_opts == 1
            assert da.dtype == np.dtype(precision) and da.shape == db.shape
            assert da.shape[0] > 1
            np.testing.assert_array_equal(da[...], db[...])
