"""render and plot: thin click commands over sphcli.render (registered by sphcli.cli).

Library errors (SphcliError) propagate to the main group, which prints them as
"error: ..." lines and exits with their code (2 for bad input).
"""

from __future__ import annotations

from pathlib import Path

import click


def _parsed_by(parser_name: str):
    """A click callback that parses the option with sphcli.render.api.<parser_name>."""

    def callback(ctx, param, value):
        if value is None:
            return None
        from sphcli.render import api

        try:
            return getattr(api, parser_name)(value)
        except ValueError as exc:
            raise click.BadParameter(str(exc), ctx=ctx, param=param) from None

    return callback


_size = _parsed_by("parse_size")
_range = _parsed_by("parse_range")


@click.command("render")
@click.argument("trajectory", type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(),
              help="Output: NAME.gif (animated, loops), NAME.mp4 (needs imageio-ffmpeg), "
                   "NAME.png (one frame), or a directory with --format png (one PNG per "
                   "frame: frame_00000.png, ...).")
@click.option("--format", "fmt", type=click.Choice(["png", "gif", "mp4"], case_sensitive=False),
              default=None, help="Output format (default: from the -o suffix).")
@click.option("--frame", type=int, default=None,
              help="Render only this frame (negative counts from the end: -1 is the last).")
@click.option("--every", type=click.IntRange(min=1), default=None,
              help="Render every N-th frame (GIF default: at most 300 frames).")
@click.option("--color-by", default="uniform", show_default=True,
              help="uniform, group, speed, or any per-particle field of the file "
                   "(density, pressure, ...; vectors -> magnitude).")
@click.option("--size", default="640x480", show_default=True, callback=_size,
              metavar="WxH", help="Image size in pixels (the domain is letterboxed).")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=20.0,
              show_default=True, help="Frames per second (GIF, MP4).")
@click.option("--range", "value_range", default=None, callback=_range, metavar="LO,HI",
              help="Fixed colour range (default: min/max over the rendered frames).")
@click.option("--radius", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Particle radius in world units (default: the file's particle_radius).")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no summary line.")
def render_command(trajectory, output, fmt, frame, every, color_by, size, fps, value_range,
                   radius, force, quiet):
    """Render a trajectory file to a GIF, MP4 or PNG image(s).

    \b
    Examples:
      sphcli render out/thesis.h5 -o out/thesis.gif
      sphcli render out/thesis.h5 -o out/frames/ --format png
      sphcli render out/thesis.h5 -o out/last.png --frame -1
      sphcli render out/thesis.h5 -o out/speed.gif --color-by speed --size 640x480 --fps 30 --every 2
    """
    from sphcli.render.api import render_file

    if frame is not None and every is not None:
        raise click.UsageError("--frame and --every cannot be combined")
    result = render_file(trajectory, output, fmt=fmt, frame=frame, every=every,
                         color_by=color_by, size=size, fps=fps, value_range=value_range,
                         radius=radius, force=force, progress=not quiet)
    if not quiet:
        click.echo(result.summary())


@click.command("plot")
@click.argument("trajectories", nargs=-1, required=True, type=click.Path(path_type=Path),
                metavar="TRAJECTORY...")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output PNG.")
@click.option("--observable", "names", multiple=True,
              help="Plot only this observable (repeatable; default: all).")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--quiet", "-q", is_flag=True, help="No summary line.")
def plot_command(trajectories, output, names, force, quiet):
    """Plot the observables of trajectories (kinetic energy, density, ...) vs time.

    One panel per observable; several files are overlaid, one line per file, with a
    legend of the file names. Axes carry the units the files record (time in s, or in
    steps for screen units).

    \b
    Examples:
      sphcli plot out/thesis.h5 -o out/thesis_observables.png
      sphcli plot a.h5 b.h5 c.h5 -o out/compare.png --observable kinetic_energy
    """
    from sphcli.render.plot import plot_observables

    out = plot_observables(list(trajectories), output, force=force, names=list(names) or None)
    if not quiet:
        click.echo(f"wrote {out}")
