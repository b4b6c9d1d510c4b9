"""`sphcli scenarios`: the scenarios shipped with sphcli, by name."""

from __future__ import annotations

import click


@click.command("scenarios")
@click.option("--paths", is_flag=True, help="Print the file of each (for copying one).")
def scenarios_command(paths):
    """List the shipped scenarios; any command that takes a SCENARIO also takes one of
    these names, from any directory (an installed wheel carries them).

    \b
    Example:
      sphcli scenarios
      sphcli run thesis -o out/thesis.h5
      cp "$(sphcli scenarios --paths | grep validation/dam_break)" my_dam.toml
    """
    from sphcli.scenario.bundled import bundled

    items = bundled()
    if paths:
        for b in items:
            click.echo(str(b.path))
        return
    width = max((len(b.name) for b in items), default=0)
    for b in items:
        click.echo(f"{b.name:<{width}}  {b.summary}")
