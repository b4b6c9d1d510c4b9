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
    help="Members run at once (local worker processes).")
# sweep alone runs members on dask too
sweep_jobs_option = click.option(
    "--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True,
    help="Members run at once (local worker processes, or --dask local workers).")

member_threads_option = click.option(
    "--threads", type=click.IntRange(min=1), default=None,
    help="Numba threads per member (default: cores // jobs). Results do not depend on it.")

no_guard_option = click.option(
    "--no-guard", is_flag=True,
    help="Run even when the estimated cost is absurd (the cost guard refuses a peak "
         "memory over 80 % of physical RAM, more than 24 h, or output that does not fit "
         "the free disk space; see `sphcli run --dry-run` and docs/cost.md).")


def parse_int_list(text: str, option: str, what: str, lo: int, hi: int) -> list[int]:
    """A comma-separated list of integers in [lo, hi] (`1e5` notation allowed when it is a
    whole number); anything else is one line of bad input (exit 2)."""
    from sphcli.errors import InputError

    def short(t: str) -> str:
        return t if len(t) <= 40 else t[:37] + "..."

    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise InputError(f"{option} {text!r}: expected comma-separated {what}, got none")
    out = []
    for s in items:
        if not s:
            continue
        try:
            v = float(s) if not s.lstrip("+-").isdigit() else int(s)
        except (ValueError, OverflowError):
            v = None
        if isinstance(v, float):
            v = int(v) if v.is_integer() else None  # inf and nan are not integers
        if v is None or not lo <= v <= hi:
            raise InputError(f"{option} {short(text)}: expected comma-separated {what} from "
                             f"{lo} to {hi}, got {short(s)}")
        out.append(v)
    return out
