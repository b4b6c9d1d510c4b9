"""Rendering library functions (the CLI commands in sphcli/cli/render_cmds.py are thin
wrappers over these).

* `render_file`      a trajectory file -> GIF / MP4 / one PNG / a directory of PNGs,
                     streaming one frame at a time from the file.
* `FrameRenderer`    push frames as a simulation produces them (``sphcli run --render``).
* `render_last_frame`, `contact_sheet`   small last frames and a labelled grid of them.

Picture: the domain [0, Lx] x [0, Ly] (y up) is letterboxed into the image keeping the
aspect ratio (with a colour-bar strip on the right when colouring by a field), drawn
white on a light-grey surround, with obstacles in grey, the box outline in near-black,
particles as anti-aliased discs (`raster.splat_discs`), and a "step N t=T" label.

Colour modes (`color_by`): "uniform" (fluid water blue, other groups grey), "group"
(categorical palette per particle group), "speed" (|velocity|), or any per-particle
field of the file (vector fields -> magnitude). Field colouring uses one fixed range for
the whole animation: min/max over the rendered frames (a first streaming pass), unless
`value_range` is given. Groups that lack the field are drawn grey.

The library API, one module per job: options.py (sizes, ranges, colour fields, output
paths), scene.py (one frame's picture), file.py (render_file), live.py (FrameRenderer),
sheet.py (last frames, contact sheets). This module gathers the public names.
"""

from sphcli.render.file import RenderResult, render_file
from sphcli.render.live import FrameRenderer
from sphcli.render.options import (
    DEFAULT_SIZE,
    GIF_MAX_FRAMES,
    check_size,
    color_choices,
    parse_range,
    parse_size,
    resolve_color_by,
    resolve_output,
)
from sphcli.render.scene import (
    BOX_COLOR,
    DOMAIN_BG,
    OBSTACLE_COLOR,
    SURROUND,
    Layout,
    Scene,
    make_layout,
)
from sphcli.render.sheet import contact_sheet, render_last_frame, render_last_frame_array

__all__ = ["BOX_COLOR", "DEFAULT_SIZE", "DOMAIN_BG", "GIF_MAX_FRAMES", "OBSTACLE_COLOR",
           "SURROUND", "FrameRenderer", "Layout", "RenderResult", "Scene", "check_size",
           "color_choices", "contact_sheet", "make_layout", "parse_range", "parse_size",
           "render_file", "render_last_frame", "render_last_frame_array", "resolve_color_by",
           "resolve_output"]
