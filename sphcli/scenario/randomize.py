"""Per-seed scene diversity: `[randomize]` ranges -> one concrete scenario per seed.

`resolve(sc)` maps a scenario with a `[randomize]` table to the concrete scenario of its
`simulation.seed` (fluid regions, obstacles and block velocities replaced by the drawn ones,
`randomize.applied_seed` set); `range_errors(sc)` checks the ranges and the worst case they
allow at load time, so every seed gives a valid scene. It works on the scenario, not in a
model: whatever a model builds from `fluid` regions and `obstacles` follows.

Draws, per seed s, each quantity from its own stream `numpy.random.default_rng([s, 1, k])`
(k = STREAMS[name]; the model's particle jitter uses `default_rng(s)`, untouched), in item
order: fluid_scale and fluid_offset (x, then y) per fluid block, obstacle_offset (x, then y)
per obstacle, velocity_amplitude then velocity_angle per fluid block. A range [v, v] draws
v (and still advances its stream), so narrowing one range never shifts another draw.

Geometry of a block [x0, y0, x1, y1] (width w, height h) with scale f and shift (dx, dy):
width and height scale by f about the bottom centre, then the block moves:
[x0 - (f - 1) w / 2 + dx, y0 + dy, x1 + (f - 1) w / 2 + dx, y1 + (f - 1) h + dy].
"""

from __future__ import annotations

import math

import numpy as np

from sphcli.scenario.geometry import lattice_shape

RANDOMIZE_STREAM = 1  # second entry of the seed sequence: [seed, RANDOMIZE_STREAM, k]
STREAMS = {"fluid_scale": 1, "fluid_offset": 2, "obstacle_offset": 3, "velocity_amplitude": 4,
           "velocity_angle": 5}
RANGES = ("fluid_offset.x", "fluid_offset.y", "fluid_scale", "obstacle_offset.x",
          "obstacle_offset.y", "velocity_amplitude", "velocity_angle")


def _stream(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([seed, RANDOMIZE_STREAM, STREAMS[name]])


def _draw(rng: np.random.Generator, rng_range) -> float:
    lo, hi = rng_range
    u = float(rng.random())
    return float(lo + (hi - lo) * u) if hi > lo else float(lo)


def _range(r, path: str):
    node = r
    for part in path.split("."):
        node = getattr(node, part)
    return node


def block_region(region, scale: float, dx: float, dy: float) -> list[float]:
    """The block `region` scaled by `scale` about its bottom centre, then shifted."""
    x0, y0, x1, y1 = region
    grow_x, grow_y = 0.5 * (scale - 1.0) * (x1 - x0), (scale - 1.0) * (y1 - y0)
    # written so that scale 1 and no shift give the region back bit for bit
    return [x0 - grow_x + dx, y0 + dy, x1 + grow_x + dx, y1 + grow_y + dy]


def _envelope(region, r) -> list[float]:
    """The smallest rectangle holding the block for every allowed scale and shift."""
    ox, oy = r.fluid_offset.x, r.fluid_offset.y
    big = block_region(region, r.fluid_scale[1], 0.0, 0.0)  # lo <= hi checked before
    return [big[0] + ox[0], big[1] + oy[0], big[2] + ox[1], big[3] + oy[1]]


def _obstacle_envelope(o, r) -> tuple[list[float], float]:
    """(rectangle reachable by the rectangle / the circle centre, circle radius or 0)."""
    ox, oy = r.obstacle_offset.x, r.obstacle_offset.y
    if o.shape == "rectangle":
        x0, y0, x1, y1 = o.region
        return [x0 + ox[0], y0 + oy[0], x1 + ox[1], y1 + oy[1]], 0.0
    cx, cy = o.center
    return [cx + ox[0], cy + oy[0], cx + ox[1], cy + oy[1]], o.radius


def _fmt(rect) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in rect) + "]"


def _can_overlap(block, rect, radius: float) -> bool:
    """Whether a block envelope and an obstacle envelope (a rectangle, or the rectangle of
    reachable circle centres with the circle's radius) share interior points."""
    if radius == 0:
        return block[0] < rect[2] and rect[0] < block[2] and block[1] < rect[3] and rect[1] < block[3]
    gx = max(0.0, block[0] - rect[2], rect[0] - block[2])
    gy = max(0.0, block[1] - rect[3], rect[1] - block[3])
    return math.hypot(gx, gy) < radius


def range_errors(sc, block_spacing) -> list[tuple[str, str]]:
    """Checks of `[randomize]`: (key path, message), the worst case included.
    `block_spacing(block)`: the model's numeric lattice spacing of a block (or None).

    Ranges need lo <= hi, scales lo > 0, amplitudes lo >= 0. For every allowed draw each
    fluid block and obstacle must stay inside the domain, a block given `count` must still
    hold its particles at the smallest scale, and no block may reach an obstacle. A resolved
    scenario (applied_seed set) is concrete: only its seed is checked."""
    r = sc.randomize
    if r is None:
        return []
    out: list[tuple[str, str]] = []
    if r.applied_seed is not None:
        if r.applied_seed != sc.simulation.seed:
            out.append(("randomize.applied_seed", f"expected simulation.seed "
                        f"({sc.simulation.seed}) = the seed this resolved scene was drawn for, "
                        f"got {r.applied_seed}; start from the scenario with the [randomize] "
                        f"ranges to draw another seed"))
        return out
    bad = False
    for path in RANGES:
        lo, hi = _range(r, path)
        if lo > hi:
            out.append((f"randomize.{path}", f"expected [lo, hi] with lo <= hi, got "
                        f"[{lo:g}, {hi:g}]"))
            bad = True
    if r.fluid_scale[0] <= 0:
        out.append(("randomize.fluid_scale", f"expected scales > 0, got lo = {r.fluid_scale[0]:g}"))
        bad = True
    if r.velocity_amplitude[0] < 0:
        out.append(("randomize.velocity_amplitude", f"expected amplitudes >= 0, got lo = "
                    f"{r.velocity_amplitude[0]:g}"))
        bad = True
    if bad:
        return out
    w, h = sc.domain.size
    domain = f"[0, 0, {w:g}, {h:g}]"
    moves_fluid = r.fluid_scale != [1.0, 1.0] or r.fluid_offset.x != [0.0, 0.0] or \
        r.fluid_offset.y != [0.0, 0.0]
    moves_obstacles = r.obstacle_offset.x != [0.0, 0.0] or r.obstacle_offset.y != [0.0, 0.0]
    fluid_env = []
    for i, b in enumerate(sc.fluid):
        env = _envelope(b.region, r)
        fluid_env.append(env)
        if moves_fluid and not (env[0] >= 0 and env[1] >= 0 and env[2] <= w and env[3] <= h):
            out.append(("randomize.fluid_offset", f"expected every drawn fluid block inside "
                        f"the domain {domain}, but fluid.{i} can reach {_fmt(env)}; narrow "
                        f"fluid_offset / fluid_scale or move fluid.{i}.region"))
        if b.count is not None and r.fluid_scale[0] != 1.0:
            out.extend(_count_errors(block_spacing(b), i, b, r.fluid_scale[0]))
    for j, o in enumerate(sc.obstacles):
        rect, rad = _obstacle_envelope(o, r)
        reach = [rect[0] - rad, rect[1] - rad, rect[2] + rad, rect[3] + rad]
        if moves_obstacles and not (reach[0] >= 0 and reach[1] >= 0 and reach[2] <= w
                                    and reach[3] <= h):
            out.append(("randomize.obstacle_offset", f"expected every drawn obstacle inside "
                        f"the domain {domain}, but obstacles.{j} can reach {_fmt(reach)}"))
        if not (moves_fluid or moves_obstacles):
            continue
        for i, env in enumerate(fluid_env):
            if _can_overlap(env, rect, rad):
                out.append(("randomize", f"expected drawn fluid blocks clear of the obstacles, "
                            f"but fluid.{i} (can reach {_fmt(env)}) and obstacles.{j} (can "
                            f"reach {_fmt(reach)}) can overlap; narrow the offsets"))
    return out


def _count_errors(s: float | None, i, b, smallest: float) -> list[tuple[str, str]]:
    region = block_region(b.region, smallest, 0.0, 0.0)
    if s is None:  # spacing chosen to fill the region: any size holds count
        return []
    nx, ny = lattice_shape(region, s)
    if nx * ny >= b.count:
        return []
    return [("randomize.fluid_scale", f"expected a smallest scale at which fluid.{i} still "
             f"holds its {b.count} particles, got {smallest:g} (the region then holds "
             f"{nx} x {ny} at spacing {s:.4g})")]


def resolve(sc):
    """The concrete scenario of `sc`'s seed (itself when there is nothing to draw)."""
    r = sc.randomize
    if r is None or r.applied_seed is not None:
        return sc
    seed = sc.simulation.seed
    scale, shift = _stream(seed, "fluid_scale"), _stream(seed, "fluid_offset")
    amp, ang = _stream(seed, "velocity_amplitude"), _stream(seed, "velocity_angle")
    fluid = []
    for b in sc.fluid:
        f = _draw(scale, r.fluid_scale)
        dx, dy = _draw(shift, r.fluid_offset.x), _draw(shift, r.fluid_offset.y)
        a = _draw(amp, r.velocity_amplitude)
        theta = math.radians(_draw(ang, r.velocity_angle))
        update = {"region": block_region(b.region, f, dx, dy)}
        if hasattr(b, "velocity"):
            vx, vy = b.velocity
            update["velocity"] = [float(vx + a * math.cos(theta)), float(vy + a * math.sin(theta))]
        fluid.append(b.model_copy(update=update))
    move = _stream(seed, "obstacle_offset")
    obstacles = []
    for o in sc.obstacles:
        dx, dy = _draw(move, r.obstacle_offset.x), _draw(move, r.obstacle_offset.y)
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            obstacles.append(o.model_copy(update={"region": [x0 + dx, y0 + dy, x1 + dx, y1 + dy]}))
        else:
            cx, cy = o.center
            obstacles.append(o.model_copy(update={"center": [cx + dx, cy + dy]}))
    return sc.model_copy(update={"fluid": fluid, "obstacles": obstacles,
                                 "randomize": r.model_copy(update={"applied_seed": seed})})
