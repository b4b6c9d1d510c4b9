"""Checkpoints, resume and --from: the model protocol round-trips bit for bit, a stopped or
killed run resumed gives every dataset identical to the uninterrupted run (any thread
count), and a new run continues exactly from a checkpointed frame."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.io import checkpoint
from sphcli.io.compare import compare_files
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario
from sphcli.models.ddr.model import DDRModel
from sphcli.run.driver import set_threads
from sphcli.run.runner import partial_name, resume_file, run_to_file
from tests.helpers import invoke, stop_after

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "scenarios" / "thesis.toml"
POINTER = ROOT / "scenarios" / "pointer.toml"
# 100 particles: a run of a few hundred steps takes a fraction of a second on one thread
SMALL = [("fluid.0.count", 100), ("simulation.output_every", 10)]




def small(steps, scenario=THESIS, extra=()):
    return load_scenario(scenario, SMALL + [("simulation.steps", steps)] + list(extra))


def identical(a, b):
    diffs = compare_files(str(a), str(b), exact=True)
    assert diffs and all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Uninterrupted 300-step runs (thesis and the pointer scene), one thread."""
    d = tmp_path_factory.mktemp("ref")
    out = {}
    for name, sc in (("thesis", THESIS), ("pointer", POINTER)):
        out[name] = d / f"{name}.h5"
        assert run_to_file(small(300, sc), out[name], threads=1, xdmf=False).status == "completed"
    return out


@pytest.mark.parametrize("scenario", [THESIS, POINTER], ids=["thesis", "pointer"])
def test_state_round_trip_is_bitwise(scenario):
    """restore_state(checkpoint_state()) of one model into a fresh one: both continue
    identically (pointer scene: the pointer rows evolve too)."""
    set_threads(1)
    sc = small(300, scenario).scenario
    a = DDRModel(sc)
    a.advance(217)  # the pointer scene's attract interaction is active from step 200
    b = DDRModel(sc)
    b.restore_state(a.checkpoint_state())
    assert b.step == 217
    a.advance(31)
    b.advance(31)
    sa, sb = a.checkpoint_state(), b.checkpoint_state()
    assert set(sa) == {"x", "v", "D", "ids", "fields", "pointer_rows", "step"}
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    fa, fb = a.frame(["velocity", "density"]), b.frame(["velocity", "density"])
    assert np.array_equal(fa.position, fb.position) and fa.observables == fb.observables


def test_restore_refuses_a_state_of_another_shape():
    sc = small(10).scenario
    state = DDRModel(sc).checkpoint_state()
    other = DDRModel(small(10, extra=[("fluid.0.count", 90)]).scenario)
    with pytest.raises(ValueError, match=r"state entry x: expected float64\[90, 2\], got "
                                         r"float64\[100, 2\]"):
        other.restore_state(state)
    state["ids"][:2] = 0
    with pytest.raises(ValueError, match="not a permutation"):
        DDRModel(sc).restore_state(state)


def test_slots_alternate_and_a_torn_slot_is_not_trusted(tmp_path):
    path = tmp_path / "c.h5"
    template = {"a": np.zeros((4, 2)), "n": np.array(0, np.int64)}
    with h5py.File(path, "w") as f:
        checkpoint.create(f, template, every=5)
        assert checkpoint.save(f, {"a": np.ones((4, 2)), "n": np.array(5)}, 5, 5.0, 2) == "slot0"
        assert checkpoint.save(f, {"a": np.full((4, 2), 2.0), "n": np.array(10)}, 10, 10.0,
                               3) == "slot1"
        assert [c.step for c in checkpoint.valid(f, 3)] == [10, 5]
        assert [c.step for c in checkpoint.valid(f, 2)] == [5]  # frames 3 not in the file
        f["checkpoint/slot1/a"][0, 0] = 7.0  # the data no longer match the checksum
        assert [c.step for c in checkpoint.valid(f, 3)] == [5]
        with pytest.raises(ValueError, match="state shapes are fixed"):
            checkpoint.save(f, {"a": np.zeros((5, 2)), "n": np.array(1)}, 1, 1.0, 0)


def test_stop_and_resume_with_other_threads_is_identical(tmp_path, reference):
    """Stop after step 250 (a stop always saves a checkpoint), resume on 2 threads:
    identical to the uninterrupted 1-thread run, and the frames after the checkpoint are
    not written twice."""
    out = tmp_path / "s.h5"
    progress, stop = stop_after(250)
    res = run_to_file(small(300), out, threads=1, xdmf=False, progress_factory=progress,
                      should_stop=stop)
    assert res.status == "interrupted" and res.steps_done == 250
    with Trajectory(out) as tr:
        assert tr.status == "interrupted" and tr.n_frames == 26
        assert [c.step for c in tr.checkpoints()] == [250]
    res = resume_file(out, threads=2, xdmf=False)  # 2 threads: slow for 100 particles
    assert res.status == "completed" and res.extra["resumed_from_step"] == 250
    identical(out, reference["thesis"])
    with Trajectory(out) as tr:
        assert tr.attrs["resumes"] == 1 and tr.completed


def test_resume_without_checkpoint_restarts_and_matches(tmp_path, reference):
    """A run that ends without a checkpoint (an exception: the outcome is recorded, no
    state saved) resumes from step 0 and still ends identical."""
    out = tmp_path / "e.h5"
    calls = {"n": 0}

    def explode():
        calls["n"] += 1
        if calls["n"] > 12:
            raise KeyboardInterrupt
        return False

    with pytest.raises(KeyboardInterrupt):
        run_to_file(small(300, POINTER), out, threads=1, xdmf=False, should_stop=explode)
    with Trajectory(out) as tr:
        assert tr.status == "interrupted" and tr.n_frames > 1 and tr.checkpoints() == []
    assert resume_file(out, threads=1, xdmf=False).extra["resumed_from_step"] == 0
    identical(out, reference["pointer"])


def test_checkpoint_every_keeps_the_two_newest(tmp_path, reference):
    out = tmp_path / "c.h5"
    res = run_to_file(small(300), out, threads=1, xdmf=False, checkpoint_every=70)
    assert res.extra["checkpoints"] == 5  # steps 70, 140, 210, 280 and the end
    identical(out, reference["thesis"])  # checkpoints change no frame
    with Trajectory(out) as tr:
        assert [c.step for c in tr.checkpoints()] == [300, 280]
        assert tr.checkpoint_every == 70
    assert invoke("inspect", out).output.splitlines()[-1] == "checkpoint: step 300 (every 70 steps)"
    assert json.loads(invoke("inspect", out, "--json").output)["checkpoint"] == {
        "step": 300, "every": 70}


def test_sigint_prints_how_to_resume_and_resume_finishes_identically(tmp_path):
    """Ctrl-C: stop after the current chunk, save a checkpoint, exit 130 with the resume
    command; `sphcli resume` then ends with the uninterrupted run's file."""
    ref, out = tmp_path / "ref.h5", tmp_path / "i.h5"
    # the thesis scene at its former 4 sub-steps (the stop is under test; 32 cost 8x)
    four = [("simulation.substeps", 4)]
    assert run_to_file(small(3000, extra=four), ref, threads=1,
                       xdmf=False).status == "completed"
    cmd = [sys.executable, "-m", "sphcli", "run", str(THESIS), "-o", str(out), "-q",
           "--threads", "1", "--checkpoint-every", "100", "--steps", "3000",
           "--set", "fluid.0.count=100", "--set", "simulation.output_every=10",
           "--set", "simulation.substeps=4"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
        try:
            with Trajectory(out) as tr:
                if tr.n_frames >= 3:
                    break
        except InputError:  # not created yet, or caught in the middle of a flush
            pass
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert lines[-2].startswith("interrupted at step ") and lines[-2].endswith(f"to {out}")
    assert lines[-1] == f"continue with: sphcli resume {out}"
    stopped = int(lines[-2].split()[3].rstrip(";"))
    with Trajectory(out) as tr:
        assert tr.status == "interrupted" and tr.checkpoints()[0].step == stopped
    r = invoke("resume", out, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    r = invoke("compare", out, ref, "--exact")
    assert r.exit_code == 0 and r.output.splitlines()[-1] == "11 fields compared (exact): 0 differ"


def test_cli_resume_messages(tmp_path, reference):
    r = invoke("resume", reference["thesis"])
    assert r.exit_code == 0
    assert r.output == f"{reference['thesis']}: the run is already complete; nothing to resume\n"
    d = tmp_path / "d.h5"
    assert invoke("run", THESIS, "-o", d, "--set", "simulation.substeps=1", "--steps", 500,
                  "-q").exit_code == 3
    r = invoke("resume", d)
    assert r.exit_code == 2 and r.output.startswith(f"error: {d}: the run diverged (diverged "
                                                    "at step ")
    assert r.output.rstrip().endswith("resuming would diverge again")
    assert len(r.output.splitlines()) == 1


def test_from_a_checkpointed_frame_continues_exactly(tmp_path, reference):
    first = tmp_path / "first.h5"
    run_to_file(small(150), first, threads=1, xdmf=False, checkpoint_every=1000)
    r = invoke("run", THESIS, "--from", first, "--steps", 300, "-o", tmp_path / "b.h5",
               "--set", "fluid.0.count=100", "--set", "simulation.output_every=10",
               "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    with Trajectory(tmp_path / "b.h5") as b, Trajectory(reference["thesis"]) as ref:
        assert b.attrs["started_from"] == (f"{first} frame 15 (step 150): full checkpoint "
                                           "state (exact continuation)")
        assert list(b.steps()) == list(ref.steps()[15:])
        for name in ref.datasets():
            assert np.array_equal(b.values(name), ref.values(name)[15:]), name


def test_from_a_plain_frame_takes_positions_and_velocities(tmp_path, reference):
    out = tmp_path / "p.h5"
    res = run_to_file(small(300), out, threads=1, xdmf=False, start_from=reference["thesis"],
                      start_frame=20)
    assert res.status == "completed" and res.frames == 11
    with Trajectory(out) as tr, Trajectory(reference["thesis"]) as ref:
        assert tr.attrs["started_from"].endswith("positions and velocities only (not bitwise)")
        assert tr.steps()[0] == 200
        assert np.array_equal(tr.positions(0), ref.positions(20))  # float32 both sides
        assert np.array_equal(tr.read("velocity", 0), ref.read("velocity", 20))
        assert not np.array_equal(tr.positions(-1), ref.positions(-1))  # not bitwise


@pytest.mark.parametrize("args, message", [
    (["--frame", "-1"], "frame 30 is at step 300; simulation.steps (300) is the last step "
                        "and must be after it"),
    (["--frame", "40"], "frame 40 out of range (file has 31 frames)"),
    (["--frame", "3", "--set", "fluid.0.count=90"],
     "frame 3 does not fit this scenario (expected 90 particles, the frame has 100)"),
])
def test_from_errors_are_one_line(reference, tmp_path, args, message):
    r = invoke("run", THESIS, "--from", reference["thesis"], "--steps", 300, "-o",
               tmp_path / "x.h5", "--set", "fluid.0.count=100", "--set",
               "simulation.output_every=10", *args)
    assert r.exit_code == 2 and r.output == f"error: {reference['thesis']}: {message}\n"
    assert not (tmp_path / "x.h5").exists()


def test_force_replaces_the_old_file_only_when_the_run_ends(tmp_path, reference):
    """--force writes NAME.partial: a run that ends (here: stopped) replaces NAME; one that
    dies (an exception, like a kill: no outcome settled) leaves NAME untouched and its
    partial file, whose resumed run then replaces NAME."""
    out = tmp_path / "f.h5"
    part = partial_name(out)
    out.write_bytes(reference["thesis"].read_bytes())
    before = out.read_bytes()
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 10

    res = run_to_file(small(300), out, force=True, threads=1, should_stop=stop)
    assert res.status == "interrupted" and res.extra["path"] == str(out)
    assert not part.exists()
    with Trajectory(out) as tr:
        assert tr.status == "interrupted"
    out.write_bytes(before)
    calls["n"] = 0

    def die():
        calls["n"] += 1
        if calls["n"] > 10:
            raise KeyboardInterrupt
        return False

    with pytest.raises(KeyboardInterrupt):
        run_to_file(small(300), out, force=True, threads=1, should_stop=die)
    assert out.read_bytes() == before and part.exists()
    r = invoke("resume", part, "--threads", 1, "-q")
    assert r.exit_code == 0, r.output
    assert not part.exists()
    identical(out, reference["thesis"])
    with Trajectory(out) as tr:
        assert tr.attrs["resumes"] == 1  # the resumed partial file replaced the old one


def test_a_model_without_the_protocol_runs_and_resumes_from_the_start(tmp_path, reference,
                                                                     monkeypatch):
    """A model that does not declare the checkpoint capability (Model.can_checkpoint): its
    runs write no checkpoint slots, --checkpoint-every is refused in one line, and resume
    re-runs it."""
    monkeypatch.setattr(DDRModel, "can_checkpoint", False)
    out = tmp_path / "n.h5"
    with pytest.raises(InputError, match="--checkpoint-every: the ddr model cannot save its "
                                         r"state \(no checkpoint_state/restore_state\)"):
        run_to_file(small(300), out, threads=1, checkpoint_every=10)
    assert not out.exists()
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 10

    assert run_to_file(small(300), out, threads=1, xdmf=False,
                       should_stop=stop).status == "interrupted"
    with h5py.File(out, "r") as f:
        assert "checkpoint" not in f
    assert resume_file(out, threads=1, xdmf=False).extra["resumed_from_step"] == 0
    identical(out, reference["thesis"])


def test_wcsph_stop_and_resume_is_identical(tmp_path):
    """The same contract for the WCSPH model (adaptive dt, frames at a time interval, wall
    particles): stopped mid-run, resumed on 2 threads, identical to the uninterrupted run."""
    dam = Path(__file__).resolve().parents[2] / "scenarios" / "validation" / "dam_break.toml"
    sets = [("simulation.spacing", 0.1), ("simulation.t_end", 0.2), ("output.interval", 0.02)]
    ref, out = tmp_path / "ref.h5", tmp_path / "s.h5"
    run_to_file(load_scenario(dam, sets), ref, threads=1, xdmf=False)
    holder = {}

    def progress(model):
        class P:
            def on_frame(self, frame):
                holder["t"] = frame.time

            def on_progress(self, value, total):
                holder["t"] = value
        return P()

    res = run_to_file(load_scenario(dam, sets), out, threads=1, xdmf=False,
                      progress_factory=progress, should_stop=lambda: holder.get("t", 0) >= 0.09)
    assert res.status == "interrupted"
    res = resume_file(out, threads=2, xdmf=False)
    assert res.status == "completed" and res.extra["resumed_from_step"] > 0
    identical(out, ref)


def test_resume_refuses_a_stored_scenario_that_does_not_build_the_files_particles(tmp_path):
    """A crafted file whose stored scenario builds another particle count: one line, exit
    2, before anything runs (it used to crash at the first checkpoint save)."""
    out = tmp_path / "m.h5"
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 3

    assert run_to_file(small(300), out, threads=1, xdmf=False,
                       should_stop=stop).status == "interrupted"
    with h5py.File(out, "r+") as f:
        text = f["parameters"].attrs["scenario"]
        text = text.decode() if isinstance(text, bytes) else str(text)
        f["parameters"].attrs["scenario"] = text.replace("count = 100", "count = 70")
    r = invoke("resume", out, "--threads", 1)
    assert r.exit_code == 2
    fields = "['density', 'pressure', 'velocity']"
    assert r.output == (f"error: {out}: the stored scenario builds 70 particles with fields "
                        f"{fields}, the file holds 100 with {fields}: not this file's "
                        "scenario; cannot resume\n")
