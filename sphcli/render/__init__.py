"""Rendering of trajectories: numba rasteriser (raster), colour maps, a tiny font, image
and animation writers, and the library API the CLI uses (api, plot)."""

from sphcli.render.api import (
                               FrameRenderer,
                               RenderResult,
                               contact_sheet,
                               render_file,
                               render_last_frame,
                               render_last_frame_array,
)
from sphcli.render.plot import plot_observables

__all__ = ["FrameRenderer", "RenderResult", "contact_sheet", "plot_observables",
           "render_file", "render_last_frame", "render_last_frame_array"]
