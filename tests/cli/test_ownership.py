"""One owner per output name (issue 20, "Data lost" 1): for every command that writes (run,
run --force, resume, a sweep member, export, render) two real processes started together
on one output: exactly one wins (exit 0), the other exits 2 with one line, `<output>: in
use (another sphcli process is writing it)`, well before the winner ends (it computed
nothing), and the output holds the winner's result intact. Also: a killed holder's claim is
taken over, and a run never replaces a file that appeared under its name meanwhile."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.io.compare import compare_files
from sphcli.io.h5md import OutputInUse, claim_name, claim_output
from sphcli.io.reader import Trajectory
from sphcli.models import load_scenario
from sphcli.run import driver
from sphcli.run.runner import run_to_file
from tests.helpers import ROOT, invoke, stop_after, write_tiny

STEPS = 5000  # the 120-particle tiny scene: about 1.5 s of stepping on one thread
IN_USE = "in use (another sphcli process is writing it)"
# The loser is refused when it claims, before it builds a model or reads a frame: it exits
# while the winner runs, and it used at least this much less CPU time than the winner (the
# winner's work after its claim: 1.5 to 3 s). CPU time, not wall time, is the measure: the
# two cores of the test machine are shared, and a loaded machine slows both starts.
CPU_MARGIN = 0.8
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@dataclass
class Outcome:
    code: int
    out: str
    err: str
    end: float  # seconds after both were started
    cpu: float  # user + system CPU seconds of the process


def race(tmp: Path, *commands) -> list[Outcome]:
    """Start every command (sphcli arguments) at once as a process; wait for all."""
    logs, procs = [], []
    t0 = time.monotonic()
    for k, args in enumerate(commands):
        o, e = open(tmp / f".race{k}.out", "w+"), open(tmp / f".race{k}.err", "w+")
        logs.append((o, e))
        procs.append(subprocess.Popen([sys.executable, "-m", "sphcli", *map(str, args)],
                                      stdout=o, stderr=e, env=ENV, cwd=ROOT))
    ends, cpus = [None] * len(procs), [None] * len(procs)
    while None in ends:
        for k, p in enumerate(procs):
            if ends[k] is None:
                pid, status, usage = os.wait4(p.pid, os.WNOHANG)
                if pid:
                    ends[k] = time.monotonic() - t0
                    cpus[k] = usage.ru_utime + usage.ru_stime
                    p.returncode = os.waitstatus_to_exitcode(status)
        if time.monotonic() - t0 > 120:
            for p in procs:
                p.kill()
            pytest.fail("a writer did not finish in 120 s")
        time.sleep(0.01)
    result = []
    for (o, e), p, end, cpu in zip(logs, procs, ends, cpus):
        o.seek(0)
        e.seek(0)
        result.append(Outcome(p.returncode, o.read(), e.read(), end, cpu))
        o.close()
        e.close()
        Path(o.name).unlink()
        Path(e.name).unlink()
    return result


def one_winner(outcomes: list[Outcome], name: Path) -> Outcome:
    codes = sorted(o.code for o in outcomes)
    assert codes == [0, 2], [(o.code, o.err) for o in outcomes]
    win = next(o for o in outcomes if o.code == 0)
    lose = next(o for o in outcomes if o.code == 2)
    assert lose.err == f"error: {name}: {IN_USE}\n" and lose.out == ""
    assert lose.end < win.end and lose.cpu < win.cpu - CPU_MARGIN, (lose, win)
    return win


def no_leftovers(name: Path) -> None:
    left = sorted(p.name for p in name.parent.iterdir()
                  if p.name.startswith(f".{name.name}.") or p.name == f"{name.name}.partial")
    assert left == []


def identical(a, b) -> None:
    diffs = compare_files(str(a), str(b), exact=True)
    assert diffs and all(d.ok for d in diffs), [d.line() for d in diffs if not d.ok]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """tiny.toml and its uninterrupted STEPS-step run (in-process, one thread)."""
    d = tmp_path_factory.mktemp("own")
    tiny = write_tiny(d)
    ref = d / "ref.h5"
    run_to_file(load_scenario(tiny, [("simulation.steps", STEPS)]), ref, threads=1,
                xdmf=False)
    return d, tiny, ref


def run_args(tiny, out, *extra):
    return ["run", tiny, "-o", out, "--steps", STEPS, "--threads", 1, "-q", "--no-xdmf",
            *extra]


def test_two_runs_at_once(work):
    d, tiny, ref = work
    out = d / "r.h5"
    one_winner(race(d, run_args(tiny, out), run_args(tiny, out)), out)
    identical(out, ref)
    with Trajectory(out) as tr:
        assert tr.completed
    no_leftovers(out)


def test_two_forced_runs_over_an_existing_file(work):
    """Both with --force over an old file: the loser is refused although it may
    overwrite, and the winner's .partial file replaces the old one at its end."""
    d, tiny, ref = work
    out = d / "live.h5"
    run_to_file(load_scenario(tiny, [("simulation.steps", 20)]), out, threads=1, xdmf=False)
    one_winner(race(d, run_args(tiny, out, "--force"), run_args(tiny, out, "--force")), out)
    identical(out, ref)
    no_leftovers(out)


def test_two_resumes_at_once(work):
    d, tiny, ref = work
    out = d / "stopped.h5"
    progress, stop = stop_after(300)
    res = run_to_file(load_scenario(tiny, [("simulation.steps", STEPS)]), out, threads=1,
                      xdmf=False, progress_factory=progress, should_stop=stop)
    assert res.status == "interrupted"
    resume = ["resume", out, "--threads", 1, "-q", "--no-xdmf"]
    one_winner(race(d, resume, resume), out)
    identical(out, ref)
    with Trajectory(out) as tr:
        assert tr.completed and tr.attrs["resumes"] == 1
    no_leftovers(out)


@pytest.mark.parametrize("prepared", [True, False], ids=["prepared", "created-at-once"])
def test_two_sweeps_of_one_folder_at_once(work, prepared):
    """The sweep process owns its folder (.sweep.lock in it): the second sweep is refused
    (exit 2, naming the folder) before computing, whether the folder was made first
    (--prepare) or both create it at once; the winner's member file is the plain run."""
    d, tiny, ref = work
    folder = d / f"sweep-{prepared}"
    sweep = ["sweep", tiny, "-o", folder, "--seeds", 1, "--set", f"simulation.steps={STEPS}",
             "--jobs", 1, "--threads", 1, "-q", "--no-contact-sheet"]
    if prepared:
        assert invoke(*sweep, "--prepare").exit_code == 0
    outcomes = race(d, sweep, sweep)
    one_winner(outcomes, folder)
    (member,) = sorted((folder / "runs").glob("*.h5"))
    identical(member, ref)
    rows = json.loads((folder / "manifest.json").read_text())["members"]
    assert [r["status"] for r in rows] == ["completed"]
    no_leftovers(member)
    assert not (folder / ".sweep.lock").exists()


@pytest.fixture(scope="module")
def big_sweep(work):
    """Three members of 18,240 particles and 41 frames (an export of them takes seconds)."""
    d, tiny, ref = work
    folder = d / "big"
    r = invoke("sweep", tiny, "-o", folder, "--seeds", 3, "--set", "simulation.steps=40",
               "--set", "simulation.output_every=1", "--set", "domain.size=[400.0,400.0]",
               "--set", "fluid.0.region=[5.0,0.0,300.0,150.0]", "--jobs", 1, "--threads", 1,
               "-q", "--no-contact-sheet", "--no-guard")
    assert r.exit_code == 0, r.output
    return folder


def test_two_exports_at_once(work, big_sweep):
    d, tiny, ref = work
    out = d / "gns"
    export = ["export", big_sweep, "--format", "gns", "-o", out, "--split", "1:1:1", "-q"]
    one_winner(race(d, export, export), out)
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "metadata.json", "test.npz",
                                                    "train.npz", "valid.npz"]
    assert json.loads((out / "metadata.json").read_text())["num_trajs_train"] == 1
    with np.load(out / "train.npz", allow_pickle=True) as z:
        ((positions, ptype),) = z["gns_data"]
    assert positions.shape[0] == 41 and (ptype == 5).sum() == 18240  # + the box's walls
    assert np.isfinite(positions).all()
    no_leftovers(out)


def test_two_renders_at_once(work):
    d, tiny, ref = work
    out = d / "movie.gif"
    render = ["render", ref, "-o", out, "--every", 8, "-q"]
    one_winner(race(d, render, render), out)
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == len(range(0, STEPS // 10 + 1, 8))
    assert not list(d.glob(".movie.partial-*"))
    no_leftovers(out)


# --- the claim itself (in-process) ----------------------------------------------------------

def test_a_sweep_folder_claimed_before_its_manifest_is_in_use_not_foreign(tmp_path):
    """The window the race above can hit: the owner has claimed the folder and made runs/
    but not yet written manifest.json. A second sweep is refused as "in use" (exit 2), not
    as a foreign folder; once the claim is gone the folder is foreign again."""
    src = write_tiny(tmp_path)
    folder = tmp_path / "sw"
    (folder / "runs").mkdir(parents=True)
    claim = claim_output(folder / "sweep")
    r = invoke("sweep", src, "--vary", "simulation.seed=1,2", "-o", folder, "-q",
               catch_exceptions=True)
    assert (r.exit_code, r.output) == (2, f"error: {folder}: {IN_USE}\n")
    claim.release()
    r = invoke("sweep", src, "--vary", "simulation.seed=1,2", "-o", folder, "-q",
               catch_exceptions=True)
    assert r.exit_code == 2 and "holds no manifest.json" in r.output, r.output


def test_a_live_claim_refuses_even_in_one_process_and_release_removes_it(tmp_path):
    out = tmp_path / "x.h5"
    claim = claim_output(out)
    assert claim_name(out).exists()
    with pytest.raises(OutputInUse, match=rf"^{out}: in use \(another sphcli process is "
                                          r"writing it\)$"):
        claim_output(out)
    claim.release()
    claim.release()  # twice is harmless
    assert list(tmp_path.iterdir()) == []
    with claim_output(out):
        pass
    assert list(tmp_path.iterdir()) == []


def test_a_killed_holders_claim_is_taken_over(work, tmp_path):
    """SIGKILL leaves the claim file (unlocked) and the dead holder's .NAME.creating-PID:
    the next run takes the claim over, removes both and writes the file."""
    d, tiny, ref = work
    out = tmp_path / "k.h5"
    code = ("import sys, time; from sphcli.io.h5md import claim_output, creating_name;"
            f"c = claim_output({str(out)!r}); creating_name(c.path).write_bytes(b'x');"
            "print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=ENV,
                            cwd=ROOT, text=True)
    assert proc.stdout.readline() == "held\n"
    with pytest.raises(OutputInUse):
        run_to_file(load_scenario(tiny, [("simulation.steps", 20)]), out, threads=1,
                    xdmf=False)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [f".k.h5.creating-{proc.pid}",
                                                         ".k.h5.lock"]
    assert run_to_file(load_scenario(tiny, [("simulation.steps", 20)]), out, threads=1,
                       xdmf=False).status == "completed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.h5"]


def test_a_file_that_appears_meanwhile_is_never_replaced(work, tmp_path, monkeypatch):
    """Something that does not claim (another program, an old sphcli) creates the output
    while the model is built: the run refuses to put its file there (link(2), not
    rename) and the intruder's bytes stay."""
    d, tiny, ref = work
    out = tmp_path / "o.h5"
    build = driver.build_model

    def build_and_intrude(sc):
        model = build(sc)
        out.write_bytes(b"someone else's file")
        return model

    monkeypatch.setattr(driver, "build_model", build_and_intrude)
    with pytest.raises(InputError, match=rf"^{out}: output exists; pass --force"):
        run_to_file(load_scenario(tiny, [("simulation.steps", 20)]), out, threads=1,
                    xdmf=False)
    assert out.read_bytes() == b"someone else's file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.h5"]
    out.unlink()
    res = run_to_file(load_scenario(tiny, [("simulation.steps", 20)]), out, threads=1,
                      xdmf=False, force=True)  # --force: the intruder is replaced at the end
    assert res.status == "completed" and out.read_bytes() != b"someone else's file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.h5"]
