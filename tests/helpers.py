"""Helpers shared by the test layers (the fixtures over them are in conftest.py)."""

from __future__ import annotations

import contextlib
import resource
import signal
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
THESIS = SCENARIOS / "thesis.toml"
DAM = SCENARIOS / "validation" / "dam_break.toml"
TANK = SCENARIOS / "validation" / "hydrostatic.toml"

# A small thesis-model pool: 120 particles at the lattice spacing 1.55 in a 40 x 40 box,
# 60 steps of 4 sub-steps (a second or two).
TINY_DDR = """\
[simulation]
steps = 60
output_every = {output_every}
seed = 1
substeps = 4

[domain]
size = [40.0, 40.0]

[[fluid]]
region = [5.0, 0.0, 23.6, 15.5]
spacing = 1.55
jitter = 0.5

[ddr]
stiffness = 0.05
near_stiffness = 0.05
"""


def write_tiny(tmp_path: Path, output_every: int = 10, name: str = "tiny.toml") -> Path:
    p = Path(tmp_path) / name
    p.write_text(TINY_DDR.format(output_every=output_every))
    return p


def invoke(*args, catch_exceptions: bool = False, command=None):
    """Invoke the sphcli CLI in-process (click's CliRunner); arguments may be paths. With
    catch_exceptions=False an unexpected exception fails the test with its traceback."""
    if command is None:
        from sphcli.cli import main as command
    return CliRunner().invoke(command, [str(a) for a in args],
                              catch_exceptions=catch_exceptions)


def invoke_caught(*args, command=None):
    """As `invoke`, with click catching exceptions (result.exception holds them)."""
    return invoke(*args, catch_exceptions=True, command=command)


@contextlib.contextmanager
def memory_cap(extra: int = 2 * 2**30):
    """Address space limited to what the process uses now plus `extra`: a read that would
    allocate gigabytes fails (MemoryError) instead of exhausting the machine."""
    with open("/proc/self/status") as fh:
        size = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (size + extra, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@contextlib.contextmanager
def tmpfs(where: Path, size: str):
    """A small tmpfs at `where` (root only; chmod does not stop root, a read-only mount
    does). Skips the test, saying why, when mounting is not permitted."""
    where.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({(r.stderr or r.stdout).strip()})")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def remount_read_only(where: Path) -> None:
    r = subprocess.run(["mount", "-o", "remount,ro", str(where)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot remount {where} read-only ({r.stderr.strip()})")


@contextlib.contextmanager
def alarm(seconds: int):
    """Fail instead of hanging (a FIFO read, a loop that never ends): TimeoutError after
    `seconds` (the driver returns to Python between chunks of steps)."""
    def fire(signum, frame):
        raise TimeoutError(f"no result within {seconds} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def stop_after(step: int):
    """(progress_factory, should_stop) for run_to_file/resume_file: an observer records the
    latest step, and the run is asked to stop once it reaches `step`."""
    holder: dict = {}

    def progress(model):
        class Latest:
            def on_frame(self, frame):
                holder["step"] = frame.step

            def on_progress(self, step, total):
                holder["step"] = step
        return Latest()

    return progress, (lambda: holder.get("step", 0) >= step)
