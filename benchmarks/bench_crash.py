"""What survives a crash, measured (docs/crash-safety.md).

1. replay: record every write of a checkpointing run (tests/crashsim.py) and check the file
   after each prefix of them (= SIGKILL before the next write): opens without repair? every
   frame committed before the kill present and identical to the full run?
2. resume: resume every state killed inside a flush (end address behind the file's end) and
   compare with the full run bit for bit.
3. kills: SIGKILL `sphcli run --checkpoint-every` at seeded random moments; open (or
   repair), compare the frames with the uninterrupted run, resume, compare --exact.
4. checkpoints: cost per checkpoint and share of the run, file overhead, for the thesis
   scene (N = 500) and the benchmark pool (N = 1e5).

    python -m benchmarks.bench_crash [--kills 40] [--json benchmarks/results/bench_crash.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from sphcli.errors import InputError
from sphcli.io import h5md, superblock
from sphcli.io.compare import compare_files
from sphcli.io.reader import Trajectory
from sphcli.io.repair import repair_file
from sphcli.models import load_scenario
from sphcli.run.runner import resume_file, run_to_file
from tests.crashsim import record_appends

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "scenarios" / "thesis.toml"


def identical(a, b) -> bool:
    return all(d.ok for d in compare_files(str(a), str(b), exact=True))


def replay(work: Path, steps=200, every=2, ckpt=25) -> dict:
    sc = load_scenario(THESIS, [("fluid.0.count", 60), ("simulation.steps", steps),
                                ("simulation.output_every", every)])
    marks = []
    write = h5md.H5MDWriter.write
    out = work / "full.h5"
    with pytest.MonkeyPatch.context() as mp, record_appends(mp) as recs:
        def committing_write(self, frame):
            write(self, frame)
            marks.append((len(recs[0].writes), self.frames))

        mp.setattr(h5md.H5MDWriter, "write", committing_write)
        res = run_to_file(sc, out, threads=1, xdmf=False, checkpoint_every=ckpt)
    rec = recs[0]
    with Trajectory(out) as tr:
        ref = {k: tr.values(k) for k in tr.datasets()}
    state = work / "s.h5"
    counts = {"states": len(rec) + 1, "open": 0, "repaired": 0, "lost_frames": 0,
              "mid_flush": 0, "resumed_identical": 0, "resume_failed": 0}
    stale = []
    for w in range(len(rec) + 1):
        before = max([f for at, f in marks if at <= w], default=0)
        rec.state_after(w, state)
        if superblock.read_eoa(state)[1] < state.stat().st_size:
            stale.append(w)
        try:
            tr = Trajectory(state)
            counts["open"] += 1
        except InputError:
            repair_file(state)
            tr = Trajectory(state)
            counts["repaired"] += 1
        with tr:
            n = tr.n_frames
            ok = n >= before and all(np.array_equal(tr.values(k), v[:n]) for k, v in ref.items())
            counts["lost_frames"] += not ok
    counts["mid_flush"] = len(stale)
    t0 = time.perf_counter()
    for w in stale:
        rec.state_after(w, state)
        try:
            resume_file(state, threads=1, xdmf=False)
            counts["resumed_identical" if identical(state, out) else "resume_failed"] += 1
        except Exception:  # noqa: BLE001 - counted, the figure is the point
            counts["resume_failed"] += 1
    counts.update(frames=res.frames, checkpoints=res.extra["checkpoints"],
                  resume_s=round(time.perf_counter() - t0, 1))
    return counts


def kills(work: Path, n: int) -> dict:
    args = ["--steps", "3000", "--set", "fluid.0.count=100", "--set",
            "simulation.output_every=10", "--threads", "1", "-q", "--no-xdmf"]
    ref = work / "ref.h5"
    subprocess.run([sys.executable, "-m", "sphcli", "run", str(THESIS), "-o", str(ref), *args],
                   check=True)
    rng = np.random.default_rng(1)
    out = {"kills": n, "mid_run": 0, "opened": 0, "repaired": 0, "prefix_identical": 0,
           "resumed_identical": 0}
    for k in range(n):
        path = work / f"k{k}.h5"
        proc = subprocess.Popen([sys.executable, "-m", "sphcli", "run", str(THESIS), "-o",
                                 str(path), "--checkpoint-every", "250", *args],
                                stderr=subprocess.DEVNULL)
        while not path.exists():
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 1.2))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        try:
            tr = Trajectory(path)
            out["opened"] += 1
        except InputError:
            repair_file(path)
            tr = Trajectory(path)
            out["repaired"] += 1
        with tr, Trajectory(ref) as rt:
            out["mid_run"] += tr.status == "running"
            m = tr.n_frames
            out["prefix_identical"] += all(np.array_equal(tr.values(name), rt.values(name)[:m])
                                           for name in rt.datasets())
        resume_file(path, threads=1, xdmf=False)
        out["resumed_identical"] += identical(path, ref)
    return out


def checkpoint_cost(work: Path) -> list[dict]:
    rows = []
    for label, scenario, sets, every, threads in [
        ("thesis N=500, 3000 steps", THESIS, [], 100, 1),
        ("pool N=1e5, 200 steps", ROOT / "scenarios" / "pool_100k.toml", [], 50, None),
    ]:
        sc = load_scenario(scenario, sets)
        times, sizes, per = {}, {}, None
        for k in (0, every, 0, every):  # interleaved, best of two
            path = work / f"c{k}.h5"
            t0 = time.perf_counter()
            res = run_to_file(sc, path, threads=threads, force=True, xdmf=False,
                              checkpoint_every=k)
            t = time.perf_counter() - t0
            times[k] = min(times.get(k, t), t)
            sizes[k] = path.stat().st_size
            if k:
                c = res.extra["checkpoints"]
                per = min(per or 1e9, res.extra["checkpoint_time"] / c)
                count = c
        n = res.n_particles
        rows.append({"scene": label, "every": every, "checkpoints": count,
                     "per_checkpoint_ms": round(1e3 * per, 2),
                     "share_of_run_pct": round(100 * per * count / times[every], 2),
                     "run_s_without": round(times[0], 2), "run_s_with": round(times[every], 2),
                     "file_mb_without": round(sizes[0] / 1e6, 3),
                     "file_mb_with": round(sizes[every] / 1e6, 3),
                     "state_bytes_per_particle_per_slot": round(
                         (sizes[every] - sizes[0]) / 2 / n, 1)})
    return rows


def main() -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kills", type=int, default=40)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        report = {"replay": replay(d), "kills": kills(d, a.kills),
                  "checkpoints": checkpoint_cost(d)}
    print(json.dumps(report, indent=2))
    if a.json:
        os.makedirs(os.path.dirname(a.json), exist_ok=True)
        Path(a.json).write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    main()
