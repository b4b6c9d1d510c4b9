"""The command line: thin click commands over the library. The only package importing click.

Interrupts (SIGINT, SIGTERM) are handled from the first lines of this module, before click
or anything heavy (numba, h5py, pydantic) is imported (`sphcli/__init__.py` imports
nothing): from then on every interrupt ends the command with one line on stderr and exit
130, never a traceback and never exit 0.

- While the commands import, a signal is recorded; `SphcliGroup.main` acts on it first.
- Outside a run a signal raises KeyboardInterrupt, which `SphcliGroup.main` turns into
  "interrupted" and exit 130 (cleanup code on the way out runs: `finally` blocks, partial
  files removed).
- During a run (`StopFlag`, around run, resume, sweep, tradeoff, stability) the first
  signal asks the run to stop after the current chunk of steps: its frames and a
  checkpoint are flushed and the command reports where (exit 130); a second signal stops
  it at once (KeyboardInterrupt, the file marked interrupted).
- A request is never swallowed: one that a library caught, or that came after the run's
  last look at the flag, still ends the command with exit 130; one during the
  interpreter's shutdown too (`_late_interrupt`).

Only the interpreter's own start-up (site, before this package is imported: 30-60 ms on
the project's machine) is left to Python's and the system's defaults.
"""

from __future__ import annotations

import os
import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Interrupts:
    """Process-wide interrupt state: `requested` once any SIGINT/SIGTERM arrived (reset
    when a command has reported it)."""

    requested = False


def _record_interrupt(signum, frame):
    """While this package imports: remember the request; `main` acts on it first."""
    _Interrupts.requested = True


def _in_foreign_callback(frame) -> bool:
    """Whether the signal arrived in Python code that C called back: llvmlite's object-cache
    notification while numba compiles. ctypes prints an exception raised there with its
    traceback and drops it (seen on an early Ctrl-C of a sweep that was compiling)."""
    while frame is not None:
        if "llvmlite" in frame.f_code.co_filename:
            return True
        frame = frame.f_back
    return False


def _raise_interrupt(signum, frame):
    _Interrupts.requested = True
    if _in_foreign_callback(frame):
        return  # recorded: the command acts on it at its next look (StopFlag, the sweep)
    raise KeyboardInterrupt


def _in_spawned_worker() -> bool:
    """True while a multiprocessing "spawn" child re-imports the console script as
    __mp_main__ (a sweep's pool worker): the sweep process coordinates stops there."""
    return "__mp_main__" in sys.modules


def install_interrupt_handlers(handler=_raise_interrupt) -> None:
    """SIGINT and SIGTERM call `handler` (by default: raise KeyboardInterrupt; both end the
    command with exit 130). In a sweep's spawned worker SIGINT is ignored instead, as its
    pool initializer does."""
    try:
        if _in_spawned_worker():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            return
        for sig in SIGNALS:
            signal.signal(sig, handler)
    except ValueError:  # not the main thread: signals are the main thread's business
        pass


install_interrupt_handlers(_record_interrupt)

import click  # noqa: E402

from sphcli.errors import EXIT_INTERRUPTED, SphcliError  # noqa: E402


class StopFlag:
    """SIGINT/SIGTERM during a run: the first asks the run to stop after the current chunk
    of steps (`stop()` is true; the run flushes its frames and a checkpoint), a second
    one stops it at once (KeyboardInterrupt). A request the body never looked at (it came
    after the run's last check, or a library swallowed an earlier interrupt) is not
    swallowed: leaving the block raises KeyboardInterrupt (exit 130)."""

    def __init__(self):
        self.stop = False
        self.seen = False
        self._old = {}

    def __enter__(self):
        self.stop = _Interrupts.requested
        for sig in SIGNALS:
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread
                pass
        return self

    def _handle(self, signum, frame):
        _Interrupts.requested = True
        if self.stop:
            raise KeyboardInterrupt
        self.stop = True

    def __exit__(self, exc_type, exc, tb):
        for sig, old in self._old.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)
        self._old.clear()
        if exc_type is None and self.stop and not self.seen:
            raise KeyboardInterrupt
        return False

    def __call__(self) -> bool:
        if self.stop:
            self.seen = True
        return self.stop


def _interrupted() -> int:
    """The way out after an interrupt: one line, exit 130, not interrupted again."""
    try:
        for sig in SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
    except ValueError:
        pass
    try:
        click.echo("interrupted", err=True)
    except Exception:  # stderr closed: the exit code still says it
        pass
    return EXIT_INTERRUPTED


def _late_interrupt(signum, frame):
    """After the command has ended (interpreter shutdown: atexit, thread pools): flush what
    was printed, say so and leave with 130 rather than a traceback or exit 0."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    try:
        os.write(2, b"interrupted\n")
    finally:
        os._exit(EXIT_INTERRUPTED)


def _exit_code(exc: SystemExit) -> int:
    """SystemExit's code as the process would exit with it (a message is printed)."""
    if exc.code is None or type(exc.code) is int:
        return exc.code or 0
    click.echo(str(exc.code), err=True)
    return 1


class SphcliGroup(click.Group):
    """Turns library errors into one line per problem on stderr and the error's exit code,
    and any interrupt into "interrupted" and exit 130."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            install_interrupt_handlers()
            return super().main(args, prog_name, complete_var, False, **extra)
        # click's standalone mode would turn a KeyboardInterrupt into "Aborted!" and exit 1:
        # its other outcomes (messages, exit codes) are reproduced here around that one
        try:
            try:
                install_interrupt_handlers()
                if _Interrupts.requested:  # arrived while the commands were imported
                    raise KeyboardInterrupt
                rv = super().main(args, prog_name, complete_var, False, **extra)
                code = rv if type(rv) is int else 0
            except click.exceptions.Abort as exc:
                if isinstance(exc.__cause__, KeyboardInterrupt):
                    raise KeyboardInterrupt from None
                click.echo("Aborted!", err=True)
                code = 1
            except click.ClickException as exc:
                exc.show()
                code = exc.exit_code
            except SystemExit as exc:
                code = _exit_code(exc)
        except KeyboardInterrupt:
            code = _interrupted()
        if code == 0 and _Interrupts.requested:  # an interrupt something swallowed
            code = _interrupted()
        _Interrupts.requested = False  # reported
        if getattr(sys.modules.get("__main__"), "main", None) is self:  # the program: ends
            install_interrupt_handlers(signal.SIG_IGN if code == EXIT_INTERRUPTED
                                       else _late_interrupt)
        else:  # a process running commands in turn (tests): as after the import
            install_interrupt_handlers()
        sys.exit(code)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except SphcliError as exc:
            for line in str(exc).splitlines() or [type(exc).__name__]:
                click.echo(f"error: {line}", err=True)
            ctx.exit(exc.exit_code)


def _print_version(ctx, param, value):
    if not value or ctx.resilient_parsing:
        return
    from sphcli import __version__  # importlib.metadata: only when asked

    click.echo(f"sphcli, version {__version__}")
    ctx.exit()


@click.group(cls=SphcliGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True,
              callback=_print_version, help="Show the version and exit.")
def main():
    """Batch simulator for 2D particle fluids: TOML scenario -> HDF5 (H5MD) trajectories.

    \b
    Example:
      sphcli run scenarios/thesis.toml -o out/thesis.h5
      sphcli inspect out/thesis.h5

    Exit codes: 0 success, 1 comparison or batch member failed, 2 bad input,
    3 simulation diverged, 130 interrupted.
    """


from sphcli.cli import core_cmds  # noqa: E402,F401  (registers commands)
from sphcli.cli.export_cmds import export_command  # noqa: E402
from sphcli.cli.render_cmds import plot_command, render_command  # noqa: E402
from sphcli.cli.scenario_cmds import scenarios_command  # noqa: E402
from sphcli.cli.sweep_cmds import sweep_command  # noqa: E402
from sphcli.cli.trade_cmds import stability_command, tradeoff_command  # noqa: E402

main.add_command(render_command)
main.add_command(plot_command)
main.add_command(sweep_command)
main.add_command(export_command)
main.add_command(tradeoff_command)
main.add_command(stability_command)
main.add_command(scenarios_command)

install_interrupt_handlers()  # imported: from here on an interrupt raises KeyboardInterrupt


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
