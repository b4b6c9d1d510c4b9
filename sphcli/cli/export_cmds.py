"""`sphcli export`: a sweep folder -> a LagrangeBench or GNS dataset; a trajectory -> a VTU
series for ParaView."""

from __future__ import annotations

import click


@click.command("export")
@click.argument("sweep_dir", metavar="SOURCE", type=click.Path())
@click.option("--format", "fmt", type=click.Choice(["lagrangebench", "gns", "vtu"]),
              required=True,
              help="lagrangebench: <OUT>/2D_<CASE>_<N>_<T>every<W>/ with train/valid/test.h5, "
                   "metadata.json, force.py; gns: <OUT>/ with train/valid/test.npz, "
                   "metadata.json (SOURCE a sweep folder); vtu: <OUT>/ with a .vtu per frame, "
                   "the walls and a .pvd series (SOURCE a trajectory file).")
@click.option("-o", "--output", type=click.Path(), required=True,
              help="Output folder (lagrangebench: the dataset folder is created inside it).")
@click.option("--split", default="2:1:1", show_default=True, metavar="TRAIN:VALID:TEST",
              help="Ratio of member seeds per split (sorted seeds, cut in this ratio).")
@click.option("--case", default=None, metavar="ABC",
              help="LagrangeBench case name, three capital letters (default: from the model, "
                   "DDR for the thesis model).")
@click.option("--skip-frames", default=0, show_default=True, type=click.IntRange(min=0),
              metavar="N", help="Leave out the first N frames of every trajectory (a burn-in; "
                                "LagrangeBench's skip_first_n_frames).")
@click.option("--name", default=None, metavar="NAME",
              help="lagrangebench: the dataset folder's name instead of "
                   "2D_<CASE>_<N>_<T>every<W> (LagrangeBench's own names, e.g. "
                   "2D_TGV_2500_10kevery100, 2D_LDC_2708_10kevery100).")
@click.option("--force", is_flag=True, help="Replace an existing sphcli dataset at the output.")
@click.option("--allow-sparse-frames", is_flag=True,
              help="Export even when the fluid moves a median of more than 0.5 connectivity "
                   "radii per frame (refused by default: a learned simulator cannot follow "
                   "particles that far; write frames closer instead).")
@click.option("--quiet", "-q", is_flag=True, help="No summary line (excluded members are "
              "still listed on stderr).")
def export_command(sweep_dir, fmt, output, split, case, skip_frames, name, force,
                   allow_sparse_frames, quiet):
    """Export the completed members of a sweep as a dataset for learned simulators, or a
    trajectory as a VTU series (--format vtu: one zlib-compressed .vtu per frame with every
    field, one for the wall particles, a .pvd that ParaView opens as a time series).

    Members that diverged, failed or are incomplete are left out and listed (on stderr and
    in the dataset card README.md). Splits are by member seed. Every position is checked
    (finite, inside the bounds); statistics are computed as LagrangeBench's generator does.
    Walls and obstacles are exported as static wall particles (the solver's own, or, for
    the thesis model, layers the export lays along every surface). The fluid's median
    displacement per frame must stay under 0.5 connectivity radii (--allow-sparse-frames).
    Exit 0 on success, 2 on bad input (nothing is written then).

    \b
    Example:
      sphcli sweep scenarios/datasets/ddr_pool.toml --seeds 40 -o out/pool
      sphcli export out/pool --format lagrangebench -o out/datasets
      sphcli export out/pool --format gns -o out/datasets_gns --split 8:1:1
      sphcli export out/db.h5 --format vtu -o out/db_vtu
    """
    if fmt == "vtu":
        from pathlib import Path

        from sphcli.errors import InputError
        from sphcli.export.vtu import export_vtu

        if Path(sweep_dir).is_dir():
            raise InputError(f"{sweep_dir}: is a folder; --format vtu takes a trajectory file "
                             f"(.h5)")
        from sphcli.cost.estimate import human_bytes

        res = export_vtu(sweep_dir, output, force=force)
        if not quiet:
            walls = f" + {res.walls} wall particles" if res.walls else ""
            click.echo(f"wrote vtu series {res.path}: {res.frames} frames, {res.particles} "
                       f"particles{walls}, {human_bytes(res.bytes)}")
        return
    from sphcli.export import export_sweep

    result = export_sweep(sweep_dir, fmt, output, split=split, force=force, case=case,
                          allow_sparse_frames=allow_sparse_frames, skip_frames=skip_frames,
                          name=name)
    for e in result.excluded:
        click.echo(f"excluded {e.run_id} (seed {e.seed}, {e.status}): {e.reason}", err=True)
    if not quiet:
        counts = ", ".join(f"{name} {len(ms)}" for name, ms in result.splits.items())
        members = [m for ms in result.splits.values() for m in ms]
        n = sorted({m.n_particles for m in members})
        particles = f"{n[0]}" if len(n) == 1 else f"{n[0]}-{n[-1]}"
        frames = sorted({m.n_frames for m in members})
        tail = f"; {len(result.excluded)} excluded" if result.excluded else ""
        click.echo(f"wrote {fmt} dataset {result.path}: {counts} trajectories of "
                   f"{'/'.join(map(str, frames))} frames, {particles} particles, "
                   f"{result.bytes / 1e6:.1f} MB{tail}")
