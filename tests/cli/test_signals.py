"""SIGINT and SIGTERM at any moment of `run` and `sweep`, in real processes: exit 130, one
line on stderr, never a traceback, never exit 0; a run stopped mid-way keeps its frames and
a checkpoint (sphcli/cli/__init__.py).

Moments are counted from the child's first line of Python (it writes a byte to a pipe,
then runs exactly what the `sphcli` console script runs): before that the interpreter is
still starting (~30-60 ms here), which no program can handle. One case goes through the
console script itself.
"""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sphcli.io.reader import Trajectory
from tests.helpers import TINY_DDR

ROOT = Path(__file__).resolve().parents[2]
# the console script's two lines, after a byte on the pipe whose fd is argv[1]
CHILD = ("import os, sys; os.write(int(sys.argv.pop(1)), b'.'); sys.argv[0] = 'sphcli'; "
         "from sphcli.cli import main; sys.exit(main())")
SIGNALS = [signal.SIGINT, signal.SIGTERM]
LONG = TINY_DDR.format(output_every=20).replace("steps = 60", "steps = 100000")
RUN_STOPPED = re.compile(r"interrupted at step (\d+); (\d+) frames flushed to (.+)")
SWEEP_STOPPED = re.compile(r"interrupted: \d+ of 2 members complete in .+; run the same "
                           r"command again to resume")


def _env():
    return dict(os.environ, NUMBA_CACHE_DIR=str(ROOT / "build" / "numba_cache"),
                PYTHONWARNINGS="ignore")


def _start(args: list[str]) -> subprocess.Popen:
    """The CLI in a child process; returns once its first line of Python has run."""
    r, w = os.pipe()
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(w), *args], pass_fds=(w,),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=ROOT)
    os.close(w)
    ready, _, _ = select.select([r], [], [], 30)
    assert ready and os.read(r, 1) == b".", "the child did not start"
    os.close(r)
    return proc


def _wait_for(path_ready, proc, timeout=60.0):
    t0 = time.monotonic()
    while not path_ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "never got there"
        time.sleep(0.02)


def _finish(proc) -> list[str]:
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "Error" not in err, err
    return err.strip().splitlines()


def _command(cmd: str, tmp_path: Path) -> tuple[list[str], Path]:
    src = tmp_path / "long.toml"
    src.write_text(LONG)
    if cmd == "run":
        out = tmp_path / "r.h5"
        return ["run", str(src), "-o", str(out), "--threads", "1", "-q"], out
    out = tmp_path / "sw"
    return ["sweep", str(src), "--vary", "simulation.seed=1,2", "-o", str(out), "--threads",
            "1", "-q", "--no-contact-sheet"], out


@pytest.mark.parametrize("cmd", ["run", "sweep"])
@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay", [0.05, 0.3, 1.0])
def test_an_early_interrupt_exits_130_with_one_line(tmp_path, cmd, sig, delay):
    """During the imports (0.05 s: click and the commands; 0.3 s: numba, h5py, pydantic),
    validation, the guard or the JIT load (1 s): one line, exit 130."""
    args, out = _command(cmd, tmp_path)
    proc = _start(args)
    time.sleep(delay)
    proc.send_signal(sig)
    lines = _finish(proc)
    last = lines[-1]
    if last == "interrupted":  # nothing had started to run
        assert len(lines) == 1, lines
    elif cmd == "run":  # the run had started: it stopped at once, with its frames saved
        line, hint = lines[-2:]
        assert RUN_STOPPED.fullmatch(line), lines
        assert hint == f"continue with: sphcli resume {out}"
    else:
        assert SWEEP_STOPPED.fullmatch(last), lines


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_a_run_interrupted_mid_way_flushes_its_frames_and_a_checkpoint(tmp_path, sig):
    args, out = _command("run", tmp_path)
    proc = _start(args)
    _wait_for(out.exists, proc)
    time.sleep(0.3)
    proc.send_signal(sig)
    line, hint = _finish(proc)[-2:]
    m = RUN_STOPPED.fullmatch(line)
    assert m and m.group(3) == str(out) and int(m.group(1)) > 0, line
    assert hint == f"continue with: sphcli resume {out}"
    with Trajectory(out) as tr:
        assert tr.status == "interrupted" and tr.n_frames == int(m.group(2))
        assert tr.checkpoints()[0].step == int(m.group(1))


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_a_sweep_interrupted_mid_way_exits_130(tmp_path, sig):
    args, out = _command("sweep", tmp_path)
    proc = _start(args)
    _wait_for(lambda: any((out / "runs").glob("*.h5")), proc)
    time.sleep(0.3)
    proc.send_signal(sig)
    assert SWEEP_STOPPED.fullmatch(_finish(proc)[-1])


def test_the_console_script_itself(tmp_path):
    exe = Path(sys.executable).with_name("sphcli")
    if not exe.exists():
        pytest.skip("no console script next to the interpreter")
    args, _ = _command("run", tmp_path)
    proc = subprocess.Popen([str(exe), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env(), cwd=ROOT)
    time.sleep(0.3)  # well after the interpreter's start (~30-60 ms)
    proc.send_signal(signal.SIGTERM)
    assert _finish(proc)[-1] in ("interrupted", f"continue with: sphcli resume {args[3]}")


def test_a_stop_request_is_never_swallowed():
    """A request that came after the run's last look at the flag (or that a library
    swallowed before) still ends the block with KeyboardInterrupt (exit 130); one the run
    saw is its own to report; a second signal stops at once."""
    from sphcli.cli import StopFlag, _Interrupts

    def signal_self(sig):
        os.kill(os.getpid(), sig)
        time.sleep(0.05)  # the handler has run

    try:
        with pytest.raises(KeyboardInterrupt):
            with StopFlag():
                signal_self(signal.SIGTERM)  # a flag, no exception here
        _Interrupts.requested = False  # reported (the CLI says "interrupted", exit 130)
        with StopFlag() as stop:
            signal_self(signal.SIGINT)
            assert stop()  # seen: the run reports "interrupted at step ..." itself
        _Interrupts.requested = False
        with pytest.raises(KeyboardInterrupt):
            with StopFlag() as stop:
                signal_self(signal.SIGINT)
                assert stop()
                signal_self(signal.SIGINT)  # the second: at once
                pytest.fail("the second signal did not stop the block")
        _Interrupts.requested = True  # an interrupt something swallowed before the run
        with StopFlag() as stop:
            assert stop()  # the run stops at its first look
    finally:
        _Interrupts.requested = False  # this process goes on running commands


def test_an_interrupt_inside_a_compile_callback_is_recorded_not_raised():
    """A signal that lands in Python code C called back (llvmlite's object-cache
    notification during a numba compile; ctypes would print the KeyboardInterrupt's
    traceback and drop it) is recorded for the command's next look instead; anywhere else
    it raises KeyboardInterrupt."""
    from sphcli.cli import _Interrupts, _raise_interrupt

    callback = compile("def notify(handler, frame_of):\n    handler(2, frame_of())\n",
                       "/site-packages/llvmlite/binding/executionengine.py", "exec")
    space: dict = {}
    exec(callback, space)
    try:
        _Interrupts.requested = False
        try:
            space["notify"](_raise_interrupt, sys._getframe)  # inside: no exception
        except KeyboardInterrupt:
            pytest.fail("raised inside the compile callback")
        assert _Interrupts.requested
        _Interrupts.requested = False
        with pytest.raises(KeyboardInterrupt):
            _raise_interrupt(signal.SIGINT, sys._getframe())
        assert _Interrupts.requested
    finally:
        _Interrupts.requested = False
