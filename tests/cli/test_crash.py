"""What survives a crash: every on-disk state a kill can leave (replayed write by write),
full disks and size limits, and `sphcli repair`."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.io import h5md, superblock
from sphcli.io.compare import compare_files
from sphcli.io.reader import Trajectory
from sphcli.io.repair import repair_file
from sphcli.models import load_scenario
from sphcli.run.runner import partial_name, resume_file, run_to_file
from tests.crashsim import record_appends
from tests.helpers import invoke

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"




def scene(steps, count=60, every=2, extra=()):
    return load_scenario(THESIS, [("fluid.0.count", count), ("simulation.steps", steps),
                                  ("simulation.output_every", every), *extra])


def reference_values(path):
    with Trajectory(path) as tr:
        return {name: tr.values(name) for name in tr.datasets()}


def identical(a, b):
    diffs = compare_files(str(a), str(b), exact=True)
    assert diffs and all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


def recorded_run(tmp_path, monkeypatch, sc, **kw):
    """Run `sc` recording every write of its file, and after each committed frame the
    write count: [(writes, frames committed)]."""
    marks = []
    write = h5md.H5MDWriter.write
    out = tmp_path / "full.h5"
    with record_appends(monkeypatch) as recs:
        def committing_write(self, frame):
            write(self, frame)
            marks.append((len(recs[0].writes), self.frames))

        monkeypatch.setattr(h5md.H5MDWriter, "write", committing_write)
        result = run_to_file(sc, out, threads=1, xdmf=False, **kw)
    monkeypatch.undo()
    return out, result, recs[0], marks


def check_state(path, ref, committed_before):
    """The contract: the state opens (or `repair` makes it open) with at least every frame
    committed before the kill, each identical to the full run's. Returns whether repair
    was needed."""
    repaired = False
    try:
        tr = Trajectory(path)
    except InputError:
        repair_file(path)
        tr = Trajectory(path)
        repaired = True
    with tr:
        n = tr.n_frames
        assert n >= committed_before
        assert np.all(np.diff(tr.steps()) > 0)
        for name, values in ref.items():
            got = tr.values(name)
            assert np.array_equal(got, values[:n]), name
    return repaired


def test_every_write_of_a_checkpointing_run_is_a_recoverable_state(tmp_path, monkeypatch):
    """Replay the run's writes up to every point W (= SIGKILL before write W+1) across
    frames, checkpoints and the final flush; then resume a seeded sample of the states."""
    out, result, rec, marks = recorded_run(tmp_path, monkeypatch, scene(40),
                                           checkpoint_every=10)
    assert result.status == "completed" and result.extra["checkpoints"] == 4
    assert len(rec) > 500
    ref = reference_values(out)
    state = tmp_path / "state.h5"
    repaired, stale = 0, []
    for w in range(len(rec) + 1):
        before = max([f for at, f in marks if at <= w], default=0)
        rec.state_after(w, state)
        if superblock.read_eoa(state)[1] < state.stat().st_size:
            stale.append(w)  # killed inside a flush: objects beyond the end address
        repaired += check_state(state, ref, before)
    # measured: no state needs repair (docs/crash-safety.md)
    assert repaired == 0, f"{repaired} of {len(rec) + 1} states needed repair"
    assert len(stale) > 10
    rng = np.random.default_rng(8)
    # every state of the first frame's flush (where every chunk index used to get its
    # root), then a sample of the rest
    picks = list(range(0, marks[0][0] + 1)) + list(rng.choice(stale, 3, replace=False))
    for w in picks:  # resume raises the stale end address before appending
        rec.state_after(int(w), state)
        resume_file(state, threads=1, xdmf=False)
        identical(state, out)


@pytest.mark.parametrize("kind", ["diverged", "interrupted"])
def test_every_moment_of_the_final_flush_is_recoverable(tmp_path, monkeypatch, kind):
    """The last writes of a diverging run (divergence record) and of a stopped one (final
    checkpoint), where a run creates its only late HDF5 objects."""
    if kind == "diverged":
        sc, kw = scene(200, count=100, every=1, extra=[("simulation.substeps", 1)]), {}
    else:
        calls = {"n": 0}

        def stop():
            calls["n"] += 1
            return calls["n"] > 15

        sc, kw = scene(200), {"should_stop": stop}
    out, result, rec, marks = recorded_run(tmp_path, monkeypatch, sc, **kw)
    assert result.status == kind
    ref = reference_values(out)
    last = marks[-1][0]
    state = tmp_path / "state.h5"
    for w in range(last, len(rec) + 1):
        check_state(rec.state_after(w, state), ref, marks[-1][1])
    assert len(rec) - last >= 3  # the outcome and its flushes came after the last frame


def test_repair_raises_a_stale_end_of_file_address(tmp_path):
    """The damage a kill in the middle of a flush leaves in files HDF5 wrote without
    sphcli's precautions: objects beyond the superblock's end address. inspect names the
    remedy; repair keeps every frame and the original as .bak; resume then finishes."""
    full = tmp_path / "full.h5"
    run_to_file(scene(100, every=5), full, threads=1, xdmf=False, checkpoint_every=50)
    damaged = tmp_path / "d.h5"
    damaged.write_bytes(full.read_bytes())
    version, eoa = superblock.read_eoa(damaged)
    _set_eoa(damaged, version, int(eoa * 0.6))
    original = damaged.read_bytes()
    r = invoke("inspect", damaged)
    assert r.exit_code == 2 and r.output.startswith(f"error: {damaged}: damaged file (")
    assert r.output.rstrip().endswith(f"`sphcli repair {damaged}` may recover its frames")
    r = invoke("repair", damaged)
    assert r.exit_code == 0
    assert r.output == (f"repaired {damaged}: kept 21 of 21 committed frames (steps 0..100); "
                        f"the run is complete; original kept as {damaged}.bak\n")
    assert (tmp_path / "d.h5.bak").read_bytes() == original
    identical(damaged, full)
    r = invoke("repair", damaged)
    assert r.output == f"{damaged}: healthy (21 frames); nothing to repair\n"


def _set_eoa(path, version, value):
    import struct

    with open(path, "r+b") as fh:
        head = bytearray(fh.read(48))
        off = {0: 40, 1: 44, 2: 28, 3: 28}[version]
        head[off:off + 8] = struct.pack("<Q", value)
        if version >= 2:
            head[44:48] = struct.pack("<I", superblock.lookup3(bytes(head[:44])))
        fh.seek(0)
        fh.write(head)


def test_superblock_checksum_is_lookup3(tmp_path):
    """The v2 superblock checksum computed here equals the one HDF5 wrote."""
    import struct

    path = tmp_path / "s.h5"
    run_to_file(scene(2), path, threads=1, xdmf=False)
    head = path.read_bytes()[:48]
    assert head[8] == 2
    assert superblock.lookup3(head[:44]) == struct.unpack("<I", head[44:48])[0]


def test_repair_salvages_a_truncated_copy(tmp_path):
    full = tmp_path / "full.h5"
    run_to_file(scene(200, every=2), full, threads=1, xdmf=False)
    cut = tmp_path / "cut.h5"
    data = full.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.7)])
    r = invoke("inspect", cut)
    assert r.exit_code == 2 and r.output.startswith(f"error: {cut}: truncated HDF5 file (")
    r = invoke("repair", cut, "-o", tmp_path / "fixed.h5")
    assert r.exit_code == 0, r.output
    assert cut.read_bytes() == data[: int(len(data) * 0.7)]  # -o: the input is untouched
    with Trajectory(tmp_path / "fixed.h5") as tr, Trajectory(full) as ref:
        n = tr.n_frames
        assert 10 < n < ref.n_frames
        for k in (0, n - 1):
            assert np.array_equal(tr.positions(k), ref.positions(k))


def test_repair_refuses_what_is_not_ours(tmp_path):
    import h5py

    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    r = invoke("repair", other)
    assert r.exit_code == 2
    assert r.output == f"error: {other}: cannot repair: not an sphcli file (no /h5md)\n"
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\0" * 4096)
    r = invoke("repair", junk)
    assert r.exit_code == 2 and r.output.startswith(f"error: {junk}: cannot repair: not an "
                                                    "HDF5 file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.h5", "other.h5"]


# --- full disks: a file size limit (RLIMIT_FSIZE; SIGXFSZ ignored, so writes fail EFBIG) ---

def run_limited(limit: int, *args) -> subprocess.CompletedProcess:
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))\n"
            "from sphcli.cli import main\n"
            "sys.exit(main())\n")
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "COLUMNS": "200"})


# the thesis scene at its former 4 sub-steps (the writes are under test; 32 cost 8x)
RUN = ["run", THESIS, "--threads", "1", "-q", "--no-xdmf", "--steps", "1000",
       "--set", "fluid.0.count=100", "--set", "simulation.output_every=10",
       "--set", "simulation.substeps=4"]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "ref.h5"
    run_to_file(load_scenario(THESIS, [("fluid.0.count", 100), ("simulation.steps", 1000),
                                       ("simulation.output_every", 10),
                                       ("simulation.substeps", 4)]),
                out, threads=1, xdmf=False)
    return out


def test_disk_full_keeps_every_flushed_frame_and_resume_finishes(tmp_path, full_run):
    out = tmp_path / "o.h5"
    r = run_limited(150_000, *RUN, "-o", out, "--checkpoint-every", "100")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {out}: cannot ")
    assert "(File too large)" in lines[0] and lines[0].endswith(
        f"`sphcli resume {out}` continues the run once there is space")
    with Trajectory(out) as tr, Trajectory(full_run) as ref:
        n = tr.n_frames
        assert 5 < n < ref.n_frames
        assert np.array_equal(tr.positions(n - 1), ref.positions(n - 1))
    assert resume_file(out, threads=1, xdmf=False).status == "completed"
    identical(out, full_run)


def test_disk_full_on_force_leaves_the_old_file(tmp_path, full_run):
    out = tmp_path / "o.h5"
    out.write_bytes(full_run.read_bytes())
    r = run_limited(150_000, *RUN, "-o", out, "--force", "--set", "simulation.seed=5")
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [r.stderr.strip()]
    assert r.stderr.strip().endswith(f"; {out} is unchanged (the new run's o.h5.partial was "
                                     "removed)")
    assert out.read_bytes() == full_run.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.h5"]


def test_no_room_for_the_file_itself(tmp_path):
    out = tmp_path / "o.h5"
    r = run_limited(4_000, *RUN, "-o", out)
    assert r.returncode == 2
    assert r.stderr == f"error: {out}: cannot write output (File too large)\n"
    assert list(tmp_path.iterdir()) == []  # no file, no temporary left


def test_existing_output_without_force_is_refused_before_anything_runs(tmp_path, full_run):
    out = tmp_path / "o.h5"
    out.write_bytes(full_run.read_bytes())
    r = invoke(*RUN, "-o", out)
    assert r.exit_code == 2
    assert r.output == f"error: {out}: output exists; pass --force to overwrite it\n"
    assert out.read_bytes() == full_run.read_bytes()
    assert not partial_name(out).exists()
