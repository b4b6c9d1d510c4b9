"""Option decorators shared by commands, so a flag means the same thing everywhere."""

from __future__ import annotations

import click

vary_option = click.option(
    "--vary", "varies", multiple=True, metavar="KEY=V1,V2,...",
    help="One axis: the values of one key, e.g. --vary ddr.rest_density=5,10,25 or "
         "--vary domain.size=[100.0,100.0],[200.0,100.0]. Repeatable; axes form a "
         "grid (product) unless --zip.")

jobs_option = click.option(
    "--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True,
    help="Members run at once (local worker processes, or --dask local workers).")

member_threads_option = click.option(
    "--threads", type=click.IntRange(min=1), default=None,
    help="Numba threads per member (default: cores // jobs). Results do not depend on it.")

no_guard_option = click.option(
    "--no-guard", is_flag=True,
    help="Run even when the estimated memory or time is absurd (the cost guard refuses "
         "more than 80 % of physical RAM or 24 h; see `sphcli run --dry-run`).")
