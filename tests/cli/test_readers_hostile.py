"""Damaged and crafted trajectory files through every command that reads them (issue 20),
and outputs that cannot be written.

Readers: inspect, render, compare (either side), resume, export and run --from treat every
damage below as bad input: exit 2, one line naming the file, no traceback, nothing
written; none allocates more than the file can hold (the crafted huge datasets are read
with the address space capped, where reading them would need gigabytes). 200 random byte
flips: an allowed exit code, never a traceback, exit 2 in one line.
Outputs: a full disk while the .xdmf sidecar is written is one line and leaves no partial
sidecar (the run's file is complete); sweep, tradeoff and stability refuse a read-only or
full -o before anything runs; a full disk during export is one line.
"""

from __future__ import annotations

import contextlib
import json
import random
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file
from tests.helpers import ROOT, memory_cap, remount_read_only, tmpfs, write_tiny

STEPS = 100  # 11 frames, checkpoints at 50 and 100


def cli(*args):
    r = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=True)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"sphcli {' '.join(map(str, args))}: "
                             f"{type(r.exception).__name__}: {r.exception}") from r.exception
    assert "Traceback" not in r.output, r.output
    return r








def fill(where: Path) -> None:
    """Fill a file system to the last byte."""
    import os

    fd = os.open(where / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        with contextlib.suppress(OSError):
            while os.write(fd, bytes(4096)):
                pass
        with contextlib.suppress(OSError):
            while os.write(fd, b"x"):
                pass
    finally:
        os.close(fd)


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    return write_tiny(tmp_path_factory.mktemp("scene"))


@pytest.fixture(scope="module")
def good(scene, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("good") / "good.h5"
    run_to_file(load_scenario(scene, [("simulation.steps", STEPS)]), out, threads=1,
                xdmf=False, checkpoint_every=50)
    return out


# --- the damage ----------------------------------------------------------------------------

def _attr(key, value):
    return lambda f: f["parameters"].attrs.__setitem__(key, value)


def _del(path_or_attr):
    def damage(f):
        if path_or_attr in f["parameters"].attrs:
            del f["parameters"].attrs[path_or_attr]
        else:
            del f[path_or_attr]
    return damage


def _replace(path, **kw):
    def damage(f):
        old = f[path]
        maxshape = kw.pop("maxshape", old.maxshape)
        del f[path]
        f.create_dataset(path, maxshape=maxshape, **kw)
    return damage


def _huge_fields(f):
    """Every per-particle dataset declares 2^29 particles (6.4 GB a frame), nothing
    stored: reading one frame would allocate gigabytes."""
    n = 2**29
    for name, tail in (("position", (3,)), ("velocity", (3,)), ("density", ())):
        g = f[f"particles/fluid/{name}"]
        rows = g["value"].shape[0]
        del g["value"]
        g.create_dataset("value", shape=(rows, n) + tail, maxshape=(None, n) + tail,
                         chunks=(1, 2**26) + tail, dtype="f4")


def _huge_slot(committed: int):
    def damage(f):
        """Checkpoint slot 0 declares a 32 GiB array, nothing stored, frames in the file."""
        s = f["checkpoint/slot0"]
        del s["x"]
        s.create_dataset("x", shape=(2**31, 2), dtype="f8")
        s.attrs.modify("frames", np.int64(5))
        f["checkpoint"].attrs.modify("committed", np.int64(committed))
    return damage


def _huge_walls(f):
    g = f.create_group("particles/walls")
    g.create_dataset("position", shape=(2**31, 3), dtype="f8")


def _rename_fluid(f):
    f.move("particles/fluid", "particles/liquid")


def _steps_back(f):
    f["particles/fluid/position/step"][4] = 0


def _nan_time(f):
    f["particles/fluid/position/time"][3] = np.nan


def _string_observable(f):
    g = f["observables/kinetic_energy"]
    n = g["value"].shape[0]
    del g["value"]
    g.create_dataset("value", data=np.array([b"x"] * n), maxshape=(None,), chunks=(256,))


def _int_positions(f):
    g = f["particles/fluid/position"]
    v = g["value"][()]
    del g["value"]
    g.create_dataset("value", data=v.astype(np.int32), maxshape=(None,) + v.shape[1:],
                     chunks=(1,) + v.shape[1:])


def _external_link(f):
    f["particles/fluid/extra"] = h5py.ExternalLink("/etc/hostname", "/x")


def _soft_link(f):
    f["observables/alias"] = h5py.SoftLink("/observables/kinetic_energy")


def _cut(fraction=None, size=None):
    def damage(data: bytes) -> bytes:
        return data[: size if size is not None else int(len(data) * fraction)]
    return damage


# name -> (damage, commands that must refuse it; None: every reader). A damage is a
# function of the h5py file, or (a cut) of the bytes.
EVERY = None
READS_CHECKPOINTS = ("inspect", "inspect --json", "resume", "run --from")
DAMAGES = {
    "cut at 512 B": (_cut(size=512), EVERY),
    "cut at 10 %": (_cut(0.10), EVERY),
    "cut at 60 %": (_cut(0.60), EVERY),
    "frames_committed=-5": (_attr("frames_committed", np.int64(-5)), EVERY),
    "frames_committed='x'": (_attr("frames_committed", "x"), EVERY),
    "frames_committed missing": (_del("frames_committed"), EVERY),
    "resumes='x'": (_attr("resumes", "x"), EVERY),
    "status=5": (_attr("status", np.int64(5)), EVERY),
    "domain_size='x'": (_attr("domain_size", "x"), EVERY),
    "particle_radius=-1": (_attr("particle_radius", -1.0), EVERY),
    "particle_radius=nan": (_attr("particle_radius", np.nan), EVERY),
    "summary not JSON": (_attr("summary", "{"), EVERY),
    "seed=[1, 2]": (_attr("seed", np.array([1, 2])), EVERY),
    "rectangles of 5 numbers": (lambda f: f["parameters/geometry"].attrs.__setitem__(
        "rectangles", np.zeros(5)), EVERY),
    "circles with NaN": (lambda f: f["parameters/geometry"].attrs.__setitem__(
        "circles", np.array([[1.0, np.nan, 2.0]])), EVERY),
    "steps go back": (_steps_back, EVERY),
    "time NaN": (_nan_time, EVERY),
    "observable of strings": (_string_observable, EVERY),
    "integer positions": (_int_positions, EVERY),
    "float steps": (_replace("particles/fluid/position/step", data=np.arange(11.0),
                             chunks=(256,)), EVERY),
    "no particles/fluid": (_rename_fluid, EVERY),
    "no /observables": (_del("observables"), EVERY),
    "external link": (_external_link, EVERY),
    "soft link": (_soft_link, EVERY),
    "huge per-particle datasets": (_huge_fields, EVERY),
    "huge wall group": (_huge_walls, EVERY),
    "huge committed checkpoint slot": (_huge_slot(0), READS_CHECKPOINTS),
    "checkpoint every='x'": (lambda f: f["checkpoint"].attrs.__setitem__("every", "x"),
                             ("inspect", "inspect --json", "resume")),
}


def make(good: Path, damage, folder: Path, name: str = "bad.h5") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / name
    data = good.read_bytes()
    if getattr(damage, "__name__", "") == "damage" and damage.__code__.co_varnames[:1] == \
            ("data",):
        out.write_bytes(damage(data))
    else:
        out.write_bytes(data)
        with h5py.File(out, "r+") as f:
            damage(f)
    return out


def sweep_folder(member: Path, folder: Path) -> Path:
    """A sweep folder (manifest.json) whose one completed member is `member`."""
    (folder / "runs").mkdir(parents=True)
    (folder / "runs" / "m.h5").write_bytes(member.read_bytes())
    row = {"run_id": "m", "series": "", "label": "m", "params": {}, "seed": 1,
           "path": "runs/m.h5", "scenario": "scenarios/m.toml", "status": "completed",
           "error": "", "reused": False, "worker": ""}
    (folder / "manifest.json").write_text(json.dumps({"source": "x.toml", "members": [row]}))
    return folder / "runs" / "m.h5"


def commands(bad: Path, good: Path, scene: Path, work: Path) -> dict:
    """command -> (argv, the path its error must name, the files it must not create)"""
    work.mkdir(parents=True, exist_ok=True)
    resume_copy = work / "resume.h5"
    resume_copy.write_bytes(bad.read_bytes())
    member = sweep_folder(bad, work / "sweep")
    return {
        "inspect": (["inspect", bad], bad, []),
        "inspect --json": (["inspect", bad, "--json"], bad, []),
        "render": (["render", bad, "-o", work / "r.png", "-q"], bad, [work / "r.png"]),
        "compare (first)": (["compare", bad, good, "--exact"], bad, []),
        "compare (second)": (["compare", good, bad, "--exact"], bad, []),
        "resume": (["resume", resume_copy, "--threads", 1, "-q", "--no-xdmf"], resume_copy,
                   []),
        # (a usable member is exported: one member is split in time; its frames, 10 steps
        # apart, are sparser than the export allows by default)
        "export": (["export", work / "sweep", "--format", "gns", "-o", work / "ds",
                    "--allow-sparse-frames"], work / "sweep", [work / "ds"]),
        "run --from": (["run", scene, "--from", bad, "--steps", STEPS + 40, "-o",
                        work / "from.h5", "--threads", 1, "-q", "--no-xdmf"], bad,
                       [work / "from.h5"]),
    }, member


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_every_reader_refuses_damaged_and_crafted_files_in_one_line(good, scene, tmp_path,
                                                                    damage):
    fn, refusing = DAMAGES[damage]
    bad = make(good, fn, tmp_path / "in")
    cmds, member = commands(bad, good, scene, tmp_path / "work")
    refused = 0
    for name, (argv, where, creates) in cmds.items():
        with memory_cap():
            r = cli(*argv)
        if refusing is not EVERY and name not in refusing:  # reads nothing damaged
            usable = name == "export" and r.output == (
                "error: --split 2:1:1: needs at least 3 distinct seeds among the usable "
                "members (one per split), got 1\n")  # the member was usable
            assert r.exit_code in (0, 1) or usable, (name, r.output)
            continue
        refused += 1
        assert r.exit_code == 2, (name, r.output)
        lines = r.output.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (name, r.output)
        if name == "export":  # the member is left out: nothing to export
            assert lines[0] == (f"error: {where}: no completed members to export "
                                "(1 excluded)"), lines
        else:
            assert lines[0].startswith(f"error: {where}: "), (name, lines)
        for path in creates:
            assert not path.exists(), (name, path)
    assert refused == (len(cmds) if refusing is EVERY else len(refusing))


def test_why_a_member_is_excluded_names_the_damage(good, tmp_path):
    """export with a good and a damaged member: the damaged one is listed with the
    reader's reason, on one line."""
    bad = make(good, DAMAGES["huge per-particle datasets"][0], tmp_path / "in")
    from sphcli.export.source import scan_sweep

    folder = tmp_path / "sweep"
    sweep_folder(bad, folder)
    with memory_cap():
        found = scan_sweep(folder)
    assert found.usable == [] and len(found.excluded) == 1
    reason = found.excluded[0].reason
    assert "particles/fluid/" in reason and "\n" not in reason, reason


def test_an_uncommitted_huge_checkpoint_slot_is_not_read(good, scene, tmp_path):
    """A slot that declares 32 GiB with nothing stored, not the committed one (a torn first
    write of a slot can look like that): readers never read it; the other slot is used."""
    bad = make(good, _huge_slot(1), tmp_path / "in")
    with memory_cap():
        with Trajectory(bad) as tr:
            assert [c.step for c in tr.checkpoints()] == [100]
        r = cli("inspect", bad)
        assert r.exit_code == 0 and "checkpoint: step 100" in r.output, r.output
        r = cli("run", scene, "--from", bad, "--steps", STEPS + 20, "-o",
                tmp_path / "from.h5", "--threads", 1, "-q", "--no-xdmf")
        assert r.exit_code == 0, r.output
    with Trajectory(tmp_path / "from.h5") as tr:
        assert tr.attrs["started_from"].endswith("full checkpoint state (exact continuation)")


def test_byte_flips_never_give_a_traceback(good, scene, tmp_path):
    data = good.read_bytes()
    for seed in range(6):
        rng = random.Random(100 + seed)
        flipped = bytearray(data)
        for _ in range(200):
            flipped[rng.randrange(len(flipped))] = rng.randrange(256)
        work = tmp_path / f"s{seed}"
        bad = work / "bad.h5"
        work.mkdir()
        bad.write_bytes(bytes(flipped))
        cmds, _ = commands(bad, good, scene, work)
        for name, (argv, where, creates) in cmds.items():
            with memory_cap():
                r = cli(*argv)
            assert r.exit_code in (0, 1, 2, 3), (name, r.output)
            if r.exit_code == 2:
                lines = r.output.splitlines()
                assert len(lines) == 1 and lines[0].startswith("error: "), (name, r.output)


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.h5"
    import os

    os.mkfifo(fifo)
    code = ("import sys\nfrom click.testing import CliRunner\nfrom sphcli.cli import main\n"
            "for args in (['inspect', sys.argv[1]], ['render', sys.argv[1], '-o', "
            "sys.argv[1] + '.png'], ['compare', sys.argv[1], sys.argv[1]], "
            "['resume', sys.argv[1]], ['repair', sys.argv[1]]):\n"
            "    r = CliRunner().invoke(main, args)\n"
            "    print(r.exit_code, r.output.strip())\n")
    out = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True,
                         text=True, timeout=120, cwd=ROOT)
    lines = out.stdout.splitlines()
    assert len(lines) == 5, out
    for line in lines:
        assert line.startswith(f"2 error: {fifo}: not a regular file"), line


# --- outputs that cannot be written ------------------------------------------------------

def test_full_disk_while_the_sidecar_is_written(good, scene, tmp_path):
    """The run's file fits, its .xdmf sidecar does not: one line, exit 2, the file is the
    complete run, no sidecar and no temporary file left."""
    size = good.stat().st_size
    pages = (size + 4095) // 4096 + 2  # the trajectory, not its 20 kB sidecar
    with tmpfs(tmp_path / "full", f"{pages * 4}k") as full:
        r = cli("run", scene, "-o", full / "run.h5", "--steps", STEPS, "--threads", 1,
                "--checkpoint-every", 50, "-q", "--no-guard")  # its disk estimate is larger
        assert r.exit_code == 2, r.output
        assert r.output == (f"error: {full / 'run.xdmf'}: cannot write the ParaView sidecar "
                            f"(No space left on device); {full / 'run.h5'} itself is "
                            "unaffected (`--no-xdmf` skips the sidecar)\n")
        assert sorted(p.name for p in full.iterdir()) == ["run.h5"]
        r = cli("compare", good, full / "run.h5", "--exact")
        assert r.exit_code == 0, r.output
        with Trajectory(full / "run.h5") as tr:
            assert tr.status == "completed"


def _study_commands(scene: Path, out: Path) -> dict:
    # --no-guard: the cost guard (its disk estimate) would refuse a small file system
    # first; the folder's own check is what is tested
    small = ["--set", "simulation.steps=10", "--threads", 1, "-q", "--no-guard"]
    return {
        "sweep": ["sweep", scene, "--seeds", 2, "-o", out, *small],
        "sweep --prepare": ["sweep", scene, "--seeds", 2, "-o", out, "--prepare", "-q",
                            "--no-guard"],
        "tradeoff": ["tradeoff", scene, "--vary", "simulation.substeps=1,2", "-o", out,
                     *small],
        "stability": ["stability", scene, "--x", "ddr.stiffness=0.01:0.1:log:2", "--y",
                      "simulation.substeps=1:2:lin:2", "--steps", 10, "-o", out, "--threads",
                      1, "-q", "--no-guard"],
    }


@pytest.mark.parametrize("kind", ["read-only", "full"])
def test_studies_refuse_an_unwritable_folder_before_running(scene, tmp_path, kind):
    with tmpfs(tmp_path / "fs", "64k") as fs:
        if kind == "read-only":
            remount_read_only(fs)
            reason = "Read-only file system"
        else:
            fill(fs)
            reason = "No space left on device"
        before = sorted(p.name for p in fs.iterdir())
        for name, argv in _study_commands(scene, fs / "study").items():
            r = cli(*argv)
            assert r.exit_code == 2, (name, r.output)
            assert r.output == (f"error: {fs / 'study'}: cannot write the sweep folder "
                                f"({reason}); nothing was run\n"), (name, r.output)
            assert sorted(p.name for p in fs.iterdir()) == before, name


def test_full_disk_during_export_is_one_line(good, tmp_path):
    folder = tmp_path / "sweep"
    sweep_folder(good, folder)
    # four members: splits 2:1:1 need one each
    import shutil

    rows = []
    for k in range(4):
        shutil.copyfile(good, folder / "runs" / f"m{k}.h5")
        rows.append({"run_id": f"m{k}", "seed": k + 1, "path": f"runs/m{k}.h5",
                     "status": "completed", "error": ""})
    (folder / "manifest.json").write_text(json.dumps({"source": "x", "members": rows}))
    for fmt in ("lagrangebench", "gns"):
        for size in ("8k", "24k"):
            with tmpfs(tmp_path / f"full_{fmt}_{size}", size) as full:
                r = cli("export", folder, "--format", fmt, "-o", full / "ds")
                assert r.exit_code == 2, (fmt, size, r.output)
                lines = r.output.splitlines()
                assert len(lines) == 1 and lines[0].endswith(
                    ": cannot write output (No space left on device)"), (fmt, size, lines)
                assert not (full / "ds").exists() or not any((full / "ds").iterdir())
