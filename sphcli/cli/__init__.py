"""The command line: thin click commands over the library. The only package importing click."""

from __future__ import annotations

import sys

import click

from sphcli import __version__
from sphcli.errors import EXIT_INTERRUPTED, SphcliError


class SphcliGroup(click.Group):
    """Turns library errors into one line per problem on stderr and the error's exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except SphcliError as exc:
            for line in str(exc).splitlines() or [type(exc).__name__]:
                click.echo(f"error: {line}", err=True)
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)


@click.group(cls=SphcliGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="sphcli")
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
from sphcli.cli.sweep_cmds import sweep_command  # noqa: E402
from sphcli.cli.trade_cmds import stability_command, tradeoff_command  # noqa: E402

main.add_command(render_command)
main.add_command(plot_command)
main.add_command(sweep_command)
main.add_command(export_command)
main.add_command(tradeoff_command)
main.add_command(stability_command)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
