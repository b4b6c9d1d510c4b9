"""`run --from A.h5 ... -o B.h5`, killed and resumed: `sphcli resume B.h5` continues from the
run's start frame (a checkpoint of the start state is saved with B's first frame, before B
appears under its name), so the resumed file is the file the uninterrupted `run --from`
writes; never a restart of the stored scenario from step 0 (issue 20, "Data lost" 2)."""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from sphcli.io.compare import compare_files
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario
from sphcli.models.ddr.model import DDRModel
from sphcli.run.runner import resume_file, run_to_file
from tests.helpers import ROOT, invoke, write_tiny

STEPS = 5000  # the continuation: 4500 to 4800 steps of the 120-particle tiny scene, ~1.5 s
# (case, --frame of A, extra arguments): A's last frame (step 500) has a checkpoint (exact
# continuation); frame 20 (step 200) has none (positions and velocities only)
CASES = {"exact": (-1, []), "plain": (20, []), "every": (-1, ["--checkpoint-every", "1000"])}
# seeded kill times (seconds after B.h5 appears; a run lasts about 2 s, its resume about 1 s)
KILLS = [("exact", 0), ("exact", 1), ("plain", 2), ("plain", 3), ("every", 4)]


def identical(a, b):
    diffs = compare_files(str(a), str(b), exact=True)
    assert diffs and all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """tiny.toml, its 500-step run A.h5 (a checkpoint at the last frame) and, per case, the
    uninterrupted `run --from A.h5` (in-process, the same arguments)."""
    d = tmp_path_factory.mktemp("from")
    tiny = write_tiny(d)
    a = d / "A.h5"
    assert invoke("run", tiny, "-o", a, "--steps", 500, "--checkpoint-every", 500,
                  "--threads", 1, "-q", "--no-xdmf").exit_code == 0
    refs = {}
    for case in CASES:
        refs[case] = d / f"ref-{case}.h5"
        r = invoke(*from_args(tiny, a, case, refs[case]))
        assert r.exit_code == 0, r.output
    return d, tiny, a, refs


def from_args(tiny, a, case, out):
    frame, extra = CASES[case]
    return ["run", tiny, "--from", a, "--frame", frame, "--steps", STEPS, "-o", out,
            "--threads", 1, "-q", "--no-xdmf", *extra]


def test_an_uninterrupted_run_from_holds_a_checkpoint_at_its_start(work):
    d, tiny, a, refs = work
    with Trajectory(refs["plain"]) as tr:
        assert tr.steps()[0] == 200 and tr.completed
        assert [c.step for c in tr.checkpoints()] == [200]
        assert tr.checkpoints()[0].frames == 1
    with Trajectory(refs["every"]) as tr:
        assert [c.step for c in tr.checkpoints()] == [5000, 4000]


@pytest.mark.parametrize("case, seed", KILLS)
def test_a_killed_run_from_resumes_to_the_uninterrupted_file(work, case, seed):
    """SIGKILL at a seeded moment after B.h5 appears; `sphcli resume B.h5` ends identical
    to the uninterrupted run --from: every dataset bitwise, the same start and origin."""
    d, tiny, a, refs = work
    out = d / f"killed-{case}-{seed}.h5"
    delay = float(np.random.default_rng(seed).uniform(0.0, 1.6))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "sphcli", *map(str, from_args(tiny, a, case,
                                                                                   out))],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                            cwd=ROOT)
    deadline = time.monotonic() + 60
    while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert out.exists(), proc.stderr.read().decode()
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    proc.stderr.close()
    with Trajectory(out) as tr, Trajectory(refs[case]) as ref:
        n = tr.n_frames
        killed = not tr.completed
        assert n >= 1 and tr.steps()[0] == ref.steps()[0]  # never a file from step 0
        assert tr.attrs["started_from"] == ref.attrs["started_from"]
        assert np.array_equal(tr.positions(n - 1), ref.positions(n - 1))
        assert tr.checkpoints() and tr.checkpoints()[-1].step >= ref.steps()[0]
    r = invoke("resume", out, "--threads", 1, "-q", "--no-xdmf")
    assert r.exit_code == 0, r.output
    if killed:  # nothing but the heating warning: the tiny inviscid scene at 4 sub-steps
        # gains ~50 % energy over 5000 steps (ddr.heating_limit; docs/models/ddr.md)
        assert r.stdout == ""
        assert all(line.startswith("warning: heating from step ")
                   for line in r.stderr.splitlines()), r.stderr
    identical(out, refs[case])
    with Trajectory(out) as tr, Trajectory(refs[case]) as ref:
        assert tr.completed and tr.attrs["started_from"] == ref.attrs["started_from"]
        assert tr.attrs["resumes"] == (1 if killed else 0)
    assert sorted(p.name for p in d.iterdir() if p.name.startswith(f".{out.name}")) == []


def test_a_run_from_that_dies_after_its_first_frame_resumes_from_its_start(work):
    """In-process and deterministic: the run dies (an exception, as a kill: no outcome
    recorded) right after its first frame; the file holds that frame and the start
    checkpoint, and resume ends identical to the uninterrupted run."""
    d, tiny, a, refs = work
    out = d / "died.h5"

    def die():
        raise KeyboardInterrupt

    loaded = load_scenario(tiny, [("simulation.steps", STEPS)])
    with pytest.raises(KeyboardInterrupt):
        run_to_file(loaded, out, threads=1, xdmf=False, start_from=a, start_frame=20,
                    should_stop=die)
    with Trajectory(out) as tr:
        assert tr.n_frames == 1 and tr.steps()[0] == 200 and tr.status == "interrupted"
        assert [(c.step, c.frames) for c in tr.checkpoints()] == [(200, 1)]
    res = resume_file(out, threads=1, xdmf=False)
    assert res.status == "completed" and res.extra["resumed_from_step"] == 200
    identical(out, refs["plain"])


def test_resume_refuses_a_run_from_without_a_start_checkpoint(work, monkeypatch):
    """A model that cannot checkpoint (or a file whose checkpoints are all damaged):
    resume says so in one line and leaves the file as it is, instead of restarting the
    stored scenario from step 0."""
    d, tiny, a, refs = work
    out = d / "nockpt.h5"
    monkeypatch.setattr(DDRModel, "can_checkpoint", False)
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 5

    loaded = load_scenario(tiny, [("simulation.steps", STEPS)])
    assert run_to_file(loaded, out, threads=1, xdmf=False, start_from=a, start_frame=20,
                       should_stop=stop).status == "interrupted"
    with h5py.File(out, "r") as f:
        assert "checkpoint" not in f
    before = out.read_bytes()
    r = invoke("resume", out, "--threads", 1)
    assert r.exit_code == 2
    assert r.output == (f"error: {out}: the run started from {a} frame 20 (step 200) and "
                        "the file holds no valid checkpoint to continue from (resuming would "
                        "restart its scenario from step 0); run it again with "
                        "`sphcli run --from`\n")
    assert out.read_bytes() == before
