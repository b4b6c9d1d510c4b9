"""XDMF sidecar so ParaView opens an H5MD trajectory: a temporal collection of Polyvertex
grids, each pointing at one frame (a hyperslab) of the HDF5 datasets."""

from __future__ import annotations

import contextlib
import errno
import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

from sphcli.errors import OutputError
from sphcli.io.reader import Trajectory


def sidecar_path(h5_path: str | os.PathLike) -> Path:
    return Path(h5_path).with_suffix(".xdmf")


def _frame_item(h5name: str, dataset: str, frame: int, shape: tuple, dtype) -> str:
    """A DataItem holding frame `frame` of a [frames, ...] dataset, in Xdmf3's subset form
    `file:/path|start:stride:count:dataspace` (what ParaView's default XDMF reader,
    Xdmf3ReaderS/T, reads; its HyperSlab items came out empty: "Skipping unrecognized
    array type [None]", measured with pvpython 5.11)."""
    rest = list(shape[1:])
    start = " ".join(str(v) for v in [frame] + [0] * len(rest))
    stride = " ".join("1" for _ in shape)
    count = " ".join(str(d) for d in [1] + rest)
    space = " ".join(str(d) for d in shape)
    kind = "Float" if dtype.kind == "f" else "Int"
    dims = " ".join(str(d) for d in rest)
    return (f'<DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{dtype.itemsize}" '
            f'Format="HDF">{h5name}:{dataset}|{start}:{stride}:{count}:{space}</DataItem>')


def write_xdmf(h5_path: str | os.PathLike) -> Path:
    """Write `<file>.xdmf` next to the trajectory, covering its committed frames."""
    h5_path = Path(h5_path)
    out = sidecar_path(h5_path)
    with Trajectory(h5_path) as tr:
        n_frames = tr.n_frames
        times = tr.times()
        lines = ['<?xml version="1.0" ?>', '<Xdmf Version="3.0">', "<Domain>",
                 '<Grid Name="trajectory" GridType="Collection" CollectionType="Temporal">']
        for k in range(n_frames):
            lines.append(f'<Grid Name="frame{k}" GridType="Collection" CollectionType="Spatial">')
            lines.append(f'<Time Value="{float(times[k])!r}"/>')
            for group in tr.groups:
                g = tr.file["particles"][group]
                if tr.is_static(group):  # time-independent positions (wall particles)
                    pos = g["position"]
                    n = pos.shape[0]
                    lines.append(f"<Grid Name={quoteattr(group)} GridType=\"Uniform\">")
                    lines.append(f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>')
                    lines.append(f'<Geometry GeometryType="XYZ"><DataItem Dimensions="{n} 3" '
                                 f'NumberType="Float" Precision="{pos.dtype.itemsize}" '
                                 f'Format="HDF">{h5_path.name}:/particles/{group}/position'
                                 '</DataItem></Geometry>')
                    lines.append("</Grid>")
                    continue
                pos = g["position"]["value"]
                n = pos.shape[1]
                lines.append(f"<Grid Name={quoteattr(group)} GridType=\"Uniform\">")
                lines.append(f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>')
                lines.append('<Geometry GeometryType="XYZ">' + _frame_item(
                    h5_path.name, f"/particles/{group}/position/value", k, pos.shape,
                    pos.dtype) + "</Geometry>")
                for name in tr.fields(group):
                    if name == "position":
                        continue
                    ds = g[name]["value"]
                    kind = "Vector" if ds.ndim == 3 else "Scalar"
                    lines.append(f'<Attribute Name={quoteattr(name)} AttributeType="{kind}" '
                                 f'Center="Node">' + _frame_item(
                                     h5_path.name, f"/particles/{group}/{name}/value", k,
                                     ds.shape, ds.dtype) + "</Attribute>")
                lines.append("</Grid>")
            lines.append("</Grid>")
        lines += ["</Grid>", "</Domain>", "</Xdmf>"]
    _write_atomically(out, "\n".join(lines) + "\n", h5_path)
    return out


def _write_atomically(out: Path, text: str, h5_path: Path) -> None:
    """Write the sidecar under a temporary name, then rename it into place: a full disk or
    an unwritable folder leaves no truncated sidecar (and no stale one, which would
    describe another state of the file), and is one OutputError line; the trajectory
    itself is not touched."""
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, out)
    except OSError as exc:
        for stale in (tmp, out):
            with contextlib.suppress(OSError):
                stale.unlink(missing_ok=True)
        err = OutputError(f"{out}: cannot write the ParaView sidecar ({exc.strerror or exc}); "
                          f"{h5_path} itself is unaffected (`--no-xdmf` skips the sidecar)")
        err.disk_full = exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
        raise err from None
