"""One run, scenario to file: the library entry point behind `sphcli run` (and each sweep
member). Composes the driver with the H5MD writer, the XDMF sidecar and an optional renderer."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from sphcli import driver
from sphcli.errors import InputError
from sphcli.io.h5md import H5MDWriter, RunInfo
from sphcli.io.xdmf import write_xdmf
from sphcli.physics.ddr import nominal_spacing
from sphcli.scenario.loader import LoadedScenario


class _WriterObserver:
    def __init__(self, writer: H5MDWriter):
        self.writer = writer

    def on_frame(self, frame):
        self.writer.write(frame)

    def on_progress(self, step, total):
        pass


class _RenderObserver:
    def __init__(self, renderer):
        self.renderer = renderer

    def on_frame(self, frame):
        self.renderer.add(frame.step, frame.time, frame.position, frame.fields)

    def on_progress(self, step, total):
        pass


def parse_range(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--range {text}: expected LO,HI (two numbers)") from None
    if not hi > lo:
        raise InputError(f"--range {text}: expected LO < HI")
    return lo, hi


def run_info(loaded: LoadedScenario, threads: int) -> RunInfo:
    sc = loaded.scenario
    rects = [o.region for o in sc.obstacles if o.shape == "rectangle"]
    circles = [[*o.center, o.radius] for o in sc.obstacles if o.shape == "circle"]
    import numpy as np

    if sc.simulation.model == "wcsph":
        spacing = sc.simulation.spacing
        extra = {"kernel": sc.sph.kernel, "spacing": spacing}
    else:
        spacing = nominal_spacing(sc)
        extra = {"substeps": sc.simulation.substeps}
    return RunInfo(model=sc.simulation.model, scenario_toml=loaded.toml, seed=sc.simulation.seed,
                   threads=threads, domain_size=tuple(sc.domain.size),
                   particle_radius=0.5 * spacing,
                   rectangles=np.array(rects, float).reshape(-1, 4),
                   circles=np.array(circles, float).reshape(-1, 3),
                   extra={**extra, "precision": sc.simulation.precision,
                          "source": loaded.source})


def expected_frames(sc, model) -> int:
    """Frames a complete run writes (for renderers that size their output up front)."""
    value, total, unit = model.progress()
    if unit == "s" and sc.output.interval:
        return int(total / sc.output.interval) + 2
    return int(total) // sc.simulation.output_every + 2


def run_to_file(loaded: LoadedScenario, out: str | Path, *, threads: int | None = None,
                force: bool = False, should_stop: Callable[[], bool] = lambda: False,
                progress_factory=None, xdmf: bool = True, render: str | None = None,
                render_range: str | None = None, render_color_by: str | None = None):
    """Run `loaded` and write `out`; returns driver.RunResult. Existing output is refused
    unless `force` (checked before any computation)."""
    sc = loaded.scenario
    out = Path(out)
    if out.exists() and not force:
        raise InputError(f"{out}: output exists; pass --force to overwrite it")
    if out.suffix.lower() not in (".h5", ".hdf5", ".h5md"):
        raise InputError(f"{out}: expected an output file ending in .h5 (or .hdf5, .h5md)")
    rng = parse_range(render_range)
    used_threads = driver.set_threads(threads)
    model = driver.build_model(sc)
    info = run_info(loaded, used_threads)
    renderer = None
    if render is not None:
        from sphcli.render.api import FrameRenderer

        color = render_color_by or ("speed" if "velocity" in sc.output.fields else "uniform")
        if rng is None:
            rng = natural_range(sc, color)
        renderer = FrameRenderer(render, domain_size=info.domain_size, rectangles=info.rectangles,
                                 circles=info.circles, particle_radius=info.particle_radius,
                                 color_by=color, value_range=rng, force=force,
                                 fields=list(sc.output.fields),
                                 expected_frames=expected_frames(sc, model))
    static = {"walls": model.wall_positions()} if hasattr(model, "wall_positions") else {}
    writer = H5MDWriter(out, info, model.n, list(sc.output.fields),
                        driver.observable_names(sc), precision=sc.output.precision,
                        compression=sc.output.compression,
                        compression_level=sc.output.compression_level, units=model.units,
                        static_groups=static, force=force)
    observers = [_WriterObserver(writer)]
    if renderer is not None:
        observers.append(_RenderObserver(renderer))
    progress = None
    if progress_factory is not None:
        progress = progress_factory(model)
        observers.append(progress)
    result = None
    try:
        result = driver.run(sc, observers, should_stop=should_stop, model=model)
    finally:
        status = result.status if result is not None else "interrupted"
        writer.finish(status, divergence=result.divergence.as_dict()
                      if result is not None and result.divergence else None,
                      summary=result.summary() if result is not None else None)
        if renderer is not None:
            renderer.close()
        if xdmf:
            write_xdmf(out)
    return result


def natural_range(sc, color_by: str) -> tuple[float, float]:
    """A model's natural colour range for live rendering (no file to scan)."""
    p = sc.ddr
    if color_by in ("density",):
        return 0.0, 1.5 * p.rest_density
    if color_by in ("speed", "velocity"):
        return 0.0, max(1e-9, p.radius / 4)
    if color_by in ("pressure",):
        return -p.stiffness * p.rest_density, p.stiffness * p.rest_density
    return 0.0, 1.0
