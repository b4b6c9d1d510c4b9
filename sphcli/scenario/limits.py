"""Semantic checks at the extremes: values the kernels cannot represent, obstacles that
leave no room, fluid blocks that hold no particle.

A value is accepted only if every quantity derived from it is finite where it is computed
(simulation.precision) and where it is stored (output.precision, for the fields written):
otherwise a run would write inf or NaN into its file, or fail with an overflow, instead of
running or stopping cleanly. The bounds are worst cases (ddr: a density of N, every
particle within the radius), so they only reject absurd values.
"""

from __future__ import annotations

import math
import sys

FLOAT_MAX = {"float32": 3.4028234663852886e38, "float64": sys.float_info.max}
WCSPH_DENSITY_MARGIN = 2.0  # stored density up to 2 rho0 (far beyond weak compression)


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def obstacle_errors(sc) -> list[tuple[str, str]]:
    """An obstacle that covers the whole box leaves the liquid nowhere to be."""
    w, h = sc.domain.size
    out = []
    for i, o in enumerate(sc.obstacles):
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            covers = x0 <= 0 and y0 <= 0 and x1 >= w and y1 >= h
        else:
            cx, cy = o.center
            covers = all(math.hypot(px - cx, py - cy) <= o.radius
                         for px in (0.0, w) for py in (0.0, h))
        if covers:
            out.append((f"obstacles.{i}", f"expected an obstacle that leaves room in the "
                        f"domain [0, 0, {w:g}, {h:g}], but it covers all of it"))
    return out


def _ddr_parameters(sc):
    """(key, value) of every number the ddr kernels take."""
    for name, v in sc.ddr.model_dump().items():
        yield f"ddr.{name}", v
    yield "domain.size", max(abs(v) for v in sc.domain.size)
    for i, b in enumerate(sc.fluid):
        yield f"fluid.{i}.region", max(abs(v) for v in b.region)
        yield f"fluid.{i}.velocity", max(abs(v) for v in b.velocity)
        if b.jitter is not None:
            yield f"fluid.{i}.jitter", b.jitter
    for i, o in enumerate(sc.obstacles):
        vals = o.region if o.shape == "rectangle" else [*o.center, o.radius]
        yield f"obstacles.{i}", max(abs(v) for v in vals)
    for i, it in enumerate(sc.interactions):
        yield f"interactions.{i}", max(abs(v) for v in [*it.center, it.radius, it.strength,
                                                         *it.velocity])


def magnitude_errors(sc, n_particles: int) -> list[tuple[str, str]]:
    """Values whose derived quantities overflow their compute or storage precision."""
    sim, outp = sc.simulation, sc.output
    fields = set(outp.fields)
    out = []

    def limit(field: str | None) -> float:
        lim = FLOAT_MAX[sim.precision]
        if field is None or field in fields:
            lim = min(lim, FLOAT_MAX[outp.precision]) if field is not None else lim
        return lim

    if sim.model == "ddr":
        if sim.precision == "float32":
            lim = FLOAT_MAX["float32"]
            for key, v in _ddr_parameters(sc):
                if abs(v) > lim:
                    out.append((key, f"expected |value| <= {_fmt(lim)} (simulation.precision "
                                f"= \"float32\"), got {_fmt(v)}"))
            if out:
                return out
        p = sc.ddr
        worst = max(p.rest_density, float(n_particles))
        for field, key, value, what in (
                ("pressure", "ddr.stiffness", p.stiffness * worst, "k x max(rho0, N)"),
                ("near_pressure", "ddr.near_stiffness", p.near_stiffness * n_particles,
                 "kn x N")):
            where = _where(sim.precision, outp.precision, field in fields)
            if value > limit(field):
                out.append((key, f"expected pressures that fit {where} ({what} <= "
                            f"{_fmt(limit(field))}), got {what} = {_fmt(value)}"))
        return out
    from sphcli.physics.wcsph import sound_speed

    p = sc.sph
    c0, v_max = sound_speed(sc)
    scale = p.rest_density * c0 * c0 / p.gamma
    driver = ("sph.sound_speed" if p.sound_speed is not None else
              "sph.max_velocity" if p.max_velocity is not None else
              "sph.rest_density" if p.rest_density > 1e150 else "sph.gravity")
    if not math.isfinite(scale):
        out.append((driver, f"expected a pressure scale rho0 c0^2 / gamma within float64 "
                    f"range, got {_fmt(p.rest_density)} x {_fmt(c0)}^2 / {_fmt(p.gamma)}"))
        return out
    if "density" in fields and WCSPH_DENSITY_MARGIN * p.rest_density > limit("density"):
        out.append(("sph.rest_density", f"expected densities that fit output.precision = "
                    f"\"{outp.precision}\" ({WCSPH_DENSITY_MARGIN:g} rho0 <= "
                    f"{_fmt(limit('density'))}), got rho0 = {_fmt(p.rest_density)}"))
    if "pressure" in fields and scale > limit("pressure"):
        out.append((driver, f"expected pressures that fit output.precision = "
                    f"\"{outp.precision}\" (rho0 c0^2 / gamma <= {_fmt(limit('pressure'))}), "
                    f"got {_fmt(scale)}"))
    return out


def _where(compute: str, storage: str, stored: bool) -> str:
    if stored and FLOAT_MAX[storage] < FLOAT_MAX[compute]:
        return f"output.precision = \"{storage}\""
    return f"simulation.precision = \"{compute}\""


def wcsph_site_errors(sc, chunk: int = 1_000_000) -> list[tuple[str, str]]:
    """A wcsph block whose every lattice site lies in an obstacle (the model drops the sites
    within dx/2 of one) would start with no particle."""
    if not sc.obstacles:
        return []
    import numpy as np

    from sphcli.physics.wcsph import inside_obstacles
    from sphcli.scenario.loader import lattice_shape

    dx = sc.simulation.spacing
    out = []
    for i, b in enumerate(sc.fluid):
        x0, y0, _, _ = b.region
        nx, ny = lattice_shape(b.region, dx)
        kept = 0
        for start in range(0, nx * ny, chunk):
            k = np.arange(start, min(nx * ny, start + chunk))
            pts = np.stack([x0 + (k % nx + 0.5) * dx, y0 + (k // nx + 0.5) * dx], axis=1)
            kept += int(np.count_nonzero(~inside_obstacles(sc, pts, 0.5 * dx)))
            if kept:
                break
        if nx * ny and not kept:
            out.append((f"fluid.{i}.region", f"expected a block with lattice sites outside "
                        f"the obstacles, but all {nx * ny} lie within simulation.spacing / 2 "
                        f"of an obstacle"))
    return out
