"""Small last frames of runs and a labelled grid of them (sweep contact sheets)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sphcli.errors import InputError, SphcliError
from sphcli.io.reader import Trajectory
from sphcli.render import raster, text
from sphcli.render.file import (
    _colouring,
    _read_frame,
    static_offsets,
)
from sphcli.render.options import (
    _finite_minmax,
    _widen,
    check_size,
    note,
)
from sphcli.render.scene import (
    SURROUND,
    TEXT_COLOR,
    _Painter,
    font_px,
    trajectory_scene,
)
from sphcli.render.writer import PngSink


def render_last_frame_array(path, size=(320, 240), *, color_by: str = "uniform",
                            show_label: bool = True) -> np.ndarray:
    """The last frame of a trajectory as uint8 [H, W, 3] (field range from that frame)."""
    size = check_size(size)
    with Trajectory(path) as traj:
        n, groups, per_fields, mode, field_name = _colouring(traj, color_by)
        k = n - 1
        offsets = static_offsets(traj)
        data = _read_frame(traj, k, groups, per_fields, field_name, offsets)
        vr = None
        if mode == "field":
            allv = [d[2] for d in data if d[2] is not None]
            mm = _finite_minmax(np.concatenate(allv)) if allv else None
            vr = (0.0, 1.0) if mm is None else _widen(*mm)
        scene = trajectory_scene(traj, size=size, mode=mode, field_name=field_name,
                                 value_range=vr, show_label=show_label,
                                 static_offsets=offsets)
        return scene.frame(int(traj.steps()[k]), float(traj.times()[k]),
                           _Painter(mode, field_name, groups).layers(scene, data))


def render_last_frame(path, out_png, size=(320, 240), *, color_by: str = "uniform",
                      force: bool = False) -> Path:
    """Render the last frame of `path` into the PNG `out_png`."""
    sink = PngSink(out_png, force=force)
    try:
        sink.append(render_last_frame_array(path, size, color_by=color_by))
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return sink.path


def contact_sheet(paths: list, labels: list[str], out_png, tile=(200, 150), *,
                  columns: int | None = None, color_by: str = "uniform",
                  force: bool = False) -> Path:
    """A labelled grid of last frames (one tile per path, label above each picture).

    A member that cannot be read (diverged before its first frame, missing, ...) gets a
    "no data" tile and a note on stderr instead of failing the whole sheet.
    """
    paths = list(paths)
    labels = [str(x) for x in labels]
    if len(paths) != len(labels):
        raise InputError(f"{out_png}: {len(paths)} files but {len(labels)} labels")
    if not paths:
        raise InputError(f"{out_png}: no files for the contact sheet")
    tw, th = int(tile[0]), int(tile[1])
    # the tile label: the font of a frame this size (at least the smallest legible one)
    px = max(text.MIN_PX, font_px((tw, th)))
    pad = max(2, px // 4)
    strip = text.line_height(px) + 2 * pad
    check_size((tw, th - strip))
    cols = columns or math.ceil(math.sqrt(len(paths)))
    rows = math.ceil(len(paths) / cols)
    gap = pad
    sheet = np.empty((rows * th + (rows + 1) * gap, cols * tw + (cols + 1) * gap, 3),
                     dtype=np.float32)
    raster.fill_background(sheet, np.array([0.75, 0.75, 0.75]))
    sink = PngSink(out_png, force=force)
    try:
        for idx, (p, label) in enumerate(zip(paths, labels)):
            r, c = divmod(idx, cols)
            x = gap + c * (tw + gap)
            y = gap + r * (th + gap)
            raster.fill_rect(sheet, x, y, x + tw, y + strip, np.array([1.0, 1.0, 1.0]), 1.0)
            text.draw(sheet, text.text_mask(text.fit_text(label, tw - 2 * pad, px), px),
                      x + pad, y + pad, TEXT_COLOR)
            try:
                img = render_last_frame_array(p, (tw, th - strip), color_by=color_by)
                sheet[y + strip:y + th, x:x + tw] = img.astype(np.float32) / 255.0
            except SphcliError as exc:
                note(f"{str(exc).splitlines()[0]} (contact sheet tile left empty)")
                raster.fill_rect(sheet, x, y + strip, x + tw, y + th, SURROUND, 1.0)
                msg = "no data"
                mw, mh = text.text_size(msg, px)
                text.draw(sheet, text.text_mask(msg, px), x + (tw - mw) // 2,
                          y + strip + (th - strip - mh) // 2, TEXT_COLOR)
        out = np.empty(sheet.shape, dtype=np.uint8)
        raster.to_rgb8(sheet, out)
        sink.append(out)
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return sink.path
