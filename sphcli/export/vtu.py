"""A trajectory as a VTK series: one compressed VTU file per frame (the fluid, with every
per-particle field) and one for the wall particles, tied together by a ParaView .pvd
collection (each timestep: part 0 the fluid frame, part 1 the walls). Written with meshio.

    export_vtu("out/db.h5", "out/db_vtu")  ->  out/db_vtu/db.pvd, db_00000.vtu, ..., db_walls.vtu
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from sphcli.errors import InputError
from sphcli.io.reader import Trajectory

MARKER = ".sphcli-vtu"  # marks a folder this module wrote (so --force may replace it)
WALL_GROUPS = ("walls",)


@dataclass
class VtuResult:
    path: Path       # the .pvd collection
    frames: int
    particles: int
    walls: int
    bytes: int


def _points(xy: np.ndarray) -> np.ndarray:
    """[N, 3] float points with z = 0 (VTK points are 3D)."""
    out = np.zeros((len(xy), 3), dtype=np.float64 if xy.dtype == np.float64 else np.float32)
    out[:, :2] = xy
    return out


def _mesh(xy: np.ndarray, data: dict[str, np.ndarray]) -> meshio.Mesh:
    n = len(xy)
    point_data = {}
    for name, v in data.items():
        v = np.asarray(v)
        point_data[name] = _points(v) if v.ndim == 2 and v.shape[1] == 2 else v
    return meshio.Mesh(_points(xy), [("vertex", np.arange(n, dtype=np.int64)[:, None])],
                       point_data=point_data)


def _write(path: Path, mesh: meshio.Mesh) -> None:
    meshio.write(path, mesh, file_format="vtu", binary=True, compression="zlib")


def _check_target(target: Path, force: bool) -> None:
    if target.exists() or target.is_symlink():
        if not force:
            raise InputError(f"{target}: output exists; pass --force to replace it")
        if not (target.is_dir() and (target / MARKER).exists()):
            raise InputError(f"{target}: exists and is not a VTU series written by sphcli; "
                             f"refusing to replace it")


def export_vtu(source: str | Path, out: str | Path, *, force: bool = False) -> VtuResult:
    """Write the committed frames of trajectory `source` as a VTU series in folder `out`."""
    source, target = Path(source), Path(out)
    _check_target(target, force)
    stem = source.stem
    tmp = target.with_name(f".{target.name}.creating-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir(parents=True)
        with Trajectory(source) as tr:
            n_frames = tr.n_frames
            if n_frames == 0:
                raise InputError(f"{source}: the file holds no frames")
            times = tr.times()
            groups = tr.groups
            fluid = groups[0]
            fields = [f for f in tr.fields(fluid) if f != "position"]
            walls = [g for g in groups if g in WALL_GROUPS and tr.is_static(g)]
            n_walls = 0
            static_files = []
            for g in walls:
                xw = tr.positions(0, g)
                n_walls += len(xw)
                name = f"{stem}_{g}.vtu"
                _write(tmp / name, _mesh(xw, {}))
                static_files.append(name)
            frame_files = []
            n = 0
            for k in range(n_frames):
                xy = tr.positions(k, fluid)
                n = len(xy)
                name = f"{stem}_{k:05d}.vtu"
                _write(tmp / name, _mesh(xy, {f: tr.read(f, k, fluid) for f in fields}))
                frame_files.append(name)
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "<Collection>"]
        for t, name in zip(times, frame_files):
            parts = [name] + static_files
            for part, file in enumerate(parts):
                lines.append(f'<DataSet timestep="{float(t)!r}" part="{part}" '
                             f'file={quoteattr(file)}/>')
        lines += ["</Collection>", "</VTKFile>"]
        (tmp / f"{stem}.pvd").write_text("\n".join(lines) + "\n")
        (tmp / MARKER).write_text(f"{source}\n")
        size = sum(p.stat().st_size for p in tmp.iterdir())
        old = None
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise InputError(f"{target}: cannot write output ({exc.strerror or exc})") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return VtuResult(target / f"{stem}.pvd", n_frames, n, n_walls, size)
