"""`sphcli repair` on damaged and crafted files (issue 20).

- A truncated copy of a completed run (cut at several byte offsets), repaired, is left
  resumable when frames were lost, and `sphcli resume` recomputes them: the result is
  identical to the original (`sphcli compare --exact`). The same after SIGKILL mid-run.
- Damage it cannot fix (a cut before the end of the file's skeleton, crafted values with no
  default, a dataset declaring more than the file can hold) is bad input: exit 2, one
  line, the file unchanged, nothing left behind; damage it can fix gives a file every reader
  accepts. A damaged or crafted file is never called "healthy".
- 200 random byte flips: never a traceback; exit 0 with a file the readers accept, or 2.
- -o on a read-only or full file system: one line, nothing left behind.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from sphcli.cli import main
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario
from sphcli.run.runner import run_to_file
from tests.helpers import memory_cap, remount_read_only, tmpfs, write_tiny

STEPS, CKPT = 200, 50  # 21 frames (a frame every 10 steps), checkpoints at 150 and 200 kept


def cli(*args):
    """Invoke sphcli in-process: never an exception or a traceback."""
    r = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=True)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"sphcli {' '.join(map(str, args))}: "
                             f"{type(r.exception).__name__}: {r.exception}") from r.exception
    assert "Traceback" not in r.output, r.output
    return r


def assert_bad_input(r, where: Path) -> None:
    """exit 2 and exactly one line, an error naming `where`."""
    assert r.exit_code == 2, r.output
    lines = r.output.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {where}: "), r.output


def assert_identical(a: Path, b: Path) -> None:
    r = cli("compare", a, b, "--exact")
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[-1].endswith("compared (exact): 0 differ"), r.output


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())








@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    return write_tiny(tmp_path_factory.mktemp("scene"))


@pytest.fixture(scope="module")
def completed(scene, tmp_path_factory) -> Path:
    """A completed run with --checkpoint-every 50: 21 frames, checkpoints at 150 and 200."""
    out = tmp_path_factory.mktemp("completed") / "run.h5"
    sc = load_scenario(scene, [("simulation.steps", STEPS)])
    run_to_file(sc, out, threads=1, xdmf=False, checkpoint_every=CKPT)
    with Trajectory(out) as tr:
        assert tr.n_frames == 21 and tr.status == "completed"
        assert sorted(c.step for c in tr.checkpoints()) == [150, 200]
    return out


def copy_of(src: Path, folder: Path, name: str = "bad.h5") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / name
    out.write_bytes(src.read_bytes())
    return out


# --- truncated copies and killed runs: repaired, then resumed to the identical file ------

CUTS = (0.3, 0.45, 0.6, 0.75, 0.9, 0.95, 0.999)


def test_truncated_copies_repair_resumable_and_resume_identical(completed, tmp_path):
    data = completed.read_bytes()
    seen = []
    for frac in CUTS:
        cut = tmp_path / f"cut{int(frac * 1000)}.h5"
        cut.write_bytes(data[: int(len(data) * frac)])
        r = cli("repair", cut)
        if r.exit_code == 2:  # the cut took the file's skeleton: nothing to recover
            assert_bad_input(r, cut)
            assert "cannot repair" in r.output
            assert cut.read_bytes() == data[: int(len(data) * frac)]
            seen.append(("refused", frac))
            continue
        assert r.exit_code == 0, r.output
        assert r.output.splitlines()[0].startswith(f"repaired {cut}: kept "), r.output
        assert (tmp_path / f"{cut.name}.bak").read_bytes() == data[: int(len(data) * frac)]
        with Trajectory(cut) as tr:
            kept, status = tr.n_frames, tr.status
            assert tr.attrs["frames_committed"] == kept
            checkpoints = [c.step for c in tr.checkpoints()]
            tr.verify()
        if kept < 21:  # frames lost: resumable, never "completed"
            assert status == "interrupted" and not tr.completed, (frac, status)
        r = cli("repair", cut)
        assert r.output == f"{cut}: healthy ({kept} frames); nothing to repair\n"
        r = cli("resume", cut, "--threads", 1, "-q", "--no-xdmf")
        assert r.exit_code == 0, r.output
        if kept == 21 and status == "completed":
            assert "nothing to resume" in r.output
        assert_identical(completed, cut)
        seen.append((kept, bool(checkpoints)))
    repaired = [s for s in seen if s[0] != "refused"]
    assert len(repaired) >= 5, seen
    assert any(k < 21 and ck for k, ck in repaired), seen       # resumed from a checkpoint
    assert any(k < 21 and not ck for k, ck in repaired), seen   # re-run from step 0


def test_sigkill_mid_run_then_cut_repair_and_resume(scene, tmp_path):
    """SIGKILL at seeded random moments of a checkpointing run: the killed file, and a copy
    of it that lost its last 15 % of bytes, are repaired (or found healthy) and resume to the
    uninterrupted run's file."""
    steps = ["--steps", "3000", "--checkpoint-every", "250", "--threads", "1"]
    ref = tmp_path / "ref.h5"
    r = cli("run", scene, "-o", ref, "-q", "--no-xdmf", *steps)
    assert r.exit_code == 0, r.output
    # the cut must fall after the skeleton (a file of 0 steps; cuts inside it are bad input,
    # test_cuts_before_the_skeleton_ends_are_bad_input): each kill waits until the file is
    # past skeleton / 0.85 (on a loaded machine a kill 0.05 s in had written less)
    bare = tmp_path / "bare.h5"
    assert cli("run", scene, "-o", bare, "-q", "--no-xdmf", "--steps", 0).exit_code == 0
    past_skeleton = bare.stat().st_size / 0.85 * 1.05
    rng = np.random.default_rng(20)
    mid_run = 0
    for trial, delay in enumerate(rng.uniform(0.05, 0.4, 2)):
        out = tmp_path / f"killed{trial}.h5"
        proc = subprocess.Popen([sys.executable, "-m", "sphcli", "run", str(scene), "-o",
                                 str(out), "-q", "--no-xdmf", *steps],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 120
        while (not out.exists() or out.stat().st_size < past_skeleton) \
                and time.time() < deadline and proc.poll() is None:
            time.sleep(0.005)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert out.exists()
        with Trajectory(out) as tr:
            mid_run += tr.status == "running"
            frames = tr.n_frames
        cut = tmp_path / f"killed{trial}_cut.h5"
        data = out.read_bytes()
        cut.write_bytes(data[: int(len(data) * 0.85)])
        for path in (out, cut):
            r = cli("repair", path)
            assert r.exit_code == 0, r.output
            r = cli("resume", path, "--threads", 1, "-q", "--no-xdmf")
            assert r.exit_code == 0, r.output
            assert_identical(ref, path)
        assert frames <= 301
    assert mid_run >= 1, "every kill landed after the run ended"


# --- damage repair cannot fix ------------------------------------------------------------

def test_cuts_before_the_skeleton_ends_are_bad_input(completed, tmp_path):
    data = completed.read_bytes()
    for cut in (512, 2048, len(data) // 10):
        folder = tmp_path / f"c{cut}"
        folder.mkdir()
        bad = folder / "bad.h5"
        bad.write_bytes(data[:cut])
        for args in (["repair", bad], ["repair", bad, "-o", folder / "fixed.h5"]):
            r = cli(*args)
            assert_bad_input(r, bad)
            assert "cannot repair" in r.output
            assert bad.read_bytes() == data[:cut] and listing(folder) == ["bad.h5"]


def _set_attr(key, value):
    def damage(f):
        f["parameters"].attrs[key] = value
    return damage


def _del_attr(key):
    def damage(f):
        del f["parameters"].attrs[key]
    return damage


def _huge_fields(f):
    """Every per-particle dataset declares 2^29 particles (6.4 GB a frame), none stored."""
    g = f["particles/fluid"]
    n = 2**29
    for name in ("position", "velocity", "density"):
        el = g[name]
        rows = el["value"].shape[0]
        del el["value"]
        shape = (rows, n, 3) if name != "density" else (rows, n)
        chunks = (1, 2**26, 3) if name != "density" else (1, 2**26)
        el.create_dataset("value", shape=shape, maxshape=(None,) + shape[1:], chunks=chunks,
                          dtype="f4")


def _huge_committed_slot(f):
    """The committed checkpoint slot declares a 32 GiB array, with nothing stored."""
    s = f["checkpoint/slot0"]
    del s["x"]
    s.create_dataset("x", shape=(2**31, 2), dtype="f8")
    s.attrs.modify("frames", np.int64(5))
    f["checkpoint"].attrs.modify("committed", np.int64(0))


def _steps_go_back(f):
    f["particles/fluid/position/step"][8] = 0


def _nan_frame(f):
    f["particles/fluid/position/value"][12, 3, 0] = np.nan


def _external_link(f):
    f["particles/fluid/extra"] = h5py.ExternalLink("/etc/hostname", "/x")


def _geometry_rows(f):
    f["parameters/geometry"].attrs["rectangles"] = np.zeros(5)


def _string_observable(f):
    g = f["observables/kinetic_energy"]
    n = g["value"].shape[0]
    del g["value"]
    g.create_dataset("value", data=np.array([b"x"] * n), maxshape=(None,), chunks=(256,))


def _slots_differ(f):
    s = f["checkpoint/slot1"]
    del s["ids"]
    s.create_dataset("ids", data=np.zeros(7, np.int64))


# (damage, fixable): a fixable file is repaired into one every reader accepts, and resumes
# to the original; an unfixable one is refused (exit 2, one line, nothing changed)
CRAFTED = {
    "frames_committed=-5": (_set_attr("frames_committed", np.int64(-5)), True),
    "frames_committed=10**6": (_set_attr("frames_committed", np.int64(10**6)), True),
    "frames_committed='x'": (_set_attr("frames_committed", "x"), True),
    "frames_committed missing": (_del_attr("frames_committed"), True),
    "status missing": (_del_attr("status"), True),
    "status=5": (_set_attr("status", np.int64(5)), True),
    "summary not JSON": (_set_attr("summary", "{"), True),
    "resumes='x'": (_set_attr("resumes", "x"), True),
    "seed='x'": (_set_attr("seed", "x"), True),
    "steps go back at frame 8": (_steps_go_back, True),
    "NaN in frame 12": (_nan_frame, True),
    "huge committed checkpoint slot": (_huge_committed_slot, True),
    "checkpoint slots differ": (_slots_differ, True),
    "checkpoint every='x'": (lambda f: f["checkpoint"].attrs.__setitem__("every", "x"), True),
    "external link": (_external_link, True),
    "particle_radius=-1": (_set_attr("particle_radius", -1.0), False),
    "domain_size='x'": (_set_attr("domain_size", "x"), True),
    "geometry of 5 numbers": (_geometry_rows, False),
    "observable of strings": (_string_observable, False),
    "huge fields": (_huge_fields, False),
}


@pytest.mark.parametrize("name", sorted(CRAFTED))
def test_crafted_files_are_repaired_or_refused_never_healthy(completed, tmp_path, name):
    damage, fixable = CRAFTED[name]
    bad = copy_of(completed, tmp_path / "in")
    with h5py.File(bad, "r+") as f:
        damage(f)
    before = bad.read_bytes()
    out = tmp_path / "out"
    out.mkdir()
    with memory_cap():
        r = cli("repair", bad, "-o", out / "fixed.h5")
    assert "healthy" not in r.output
    if not fixable:
        assert_bad_input(r, bad)
        assert "cannot repair" in r.output
        assert bad.read_bytes() == before
        assert listing(out) == [] and listing(bad.parent) == ["bad.h5"]
        return
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[0].startswith(f"repaired {out / 'fixed.h5'}: kept "), r.output
    assert bad.read_bytes() == before and listing(out) == ["fixed.h5"]
    with Trajectory(out / "fixed.h5") as tr:
        tr.verify()  # every reader check passes
    for args in (["inspect", out / "fixed.h5"], ["render", out / "fixed.h5", "-o",
                                                  out / "last.png", "-q"]):
        assert cli(*args).exit_code == 0
    r = cli("repair", out / "fixed.h5")
    assert "healthy" in r.output, r.output
    r = cli("resume", out / "fixed.h5", "--threads", 1, "-q", "--no-xdmf")
    assert r.exit_code == 0, r.output
    assert_identical(completed, out / "fixed.h5")
    # and in place: the original is kept as .bak
    with memory_cap():
        r = cli("repair", bad)
    assert r.exit_code == 0 and "healthy" not in r.output, r.output
    assert (bad.parent / "bad.h5.bak").read_bytes() == before


def test_byte_flips_never_crash_and_never_leave_a_file_readers_refuse(completed, tmp_path):
    data = completed.read_bytes()
    outcomes = {0: 0, 2: 0}
    for seed in range(16):
        rng = random.Random(seed)
        flipped = bytearray(data)
        for _ in range(200):
            flipped[rng.randrange(len(flipped))] = rng.randrange(256)
        folder = tmp_path / f"s{seed}"
        folder.mkdir()
        bad = folder / "bad.h5"
        bad.write_bytes(bytes(flipped))
        with memory_cap():
            r = cli("repair", bad, "-o", folder / "fixed.h5")
        assert r.exit_code in (0, 2), r.output
        outcomes[r.exit_code] += 1
        assert bad.read_bytes() == bytes(flipped)
        if r.exit_code == 2:
            assert_bad_input(r, bad)
            assert listing(folder) == ["bad.h5"]
            continue
        assert "healthy" not in r.output
        with Trajectory(folder / "fixed.h5") as tr:
            tr.verify()
        assert cli("inspect", folder / "fixed.h5").exit_code == 0
    assert outcomes[2] >= 1, outcomes  # 200 flips usually hit the skeleton somewhere


# --- where the repaired file cannot be written ---------------------------------------------

def _damaged(completed, folder: Path) -> Path:
    """A copy of `completed` that lost its last 20 % of bytes (repairable)."""
    folder.mkdir(parents=True, exist_ok=True)
    data = completed.read_bytes()
    bad = folder / "bad.h5"
    bad.write_bytes(data[: int(len(data) * 0.8)])
    return bad


def test_output_on_a_read_only_file_system(completed, tmp_path):
    bad = _damaged(completed, tmp_path / "in")
    before = bad.read_bytes()
    with tmpfs(tmp_path / "ro", "1m") as ro:
        remount_read_only(ro)
        r = cli("repair", bad, "-o", ro / "fixed.h5")
        assert_bad_input(r, bad)
        assert "Read-only file system" in r.output and "is unchanged" in r.output
        assert listing(ro) == [] and listing(bad.parent) == ["bad.h5"]
        assert bad.read_bytes() == before
    # in place, in a folder on a read-only file system
    with tmpfs(tmp_path / "ro2", "1m") as ro:
        inside = ro / "bad.h5"
        inside.write_bytes(before)
        remount_read_only(ro)
        r = cli("repair", inside)
        assert_bad_input(r, inside)
        assert "Read-only file system" in r.output
        assert listing(ro) == ["bad.h5"] and inside.read_bytes() == before


def test_output_on_a_full_file_system(completed, tmp_path):
    bad = _damaged(completed, tmp_path / "in")
    with tmpfs(tmp_path / "full", "64k") as full:
        r = cli("repair", bad, "-o", full / "fixed.h5")
        assert_bad_input(r, bad)
        assert "No space left on device" in r.output
        assert listing(full) == [] and listing(bad.parent) == ["bad.h5"]
    r = cli("repair", bad, "-o", tmp_path / "fixed.h5")  # with space it works
    assert r.exit_code == 0, r.output


def test_the_input_as_output_is_refused(completed, tmp_path):
    # (a FIFO as the input: tests/cli/test_readers_hostile.py, in a subprocess: it blocks)
    bad = _damaged(completed, tmp_path / "in")
    r = cli("repair", bad, "-o", bad, "--force")
    assert_bad_input(r, bad)
