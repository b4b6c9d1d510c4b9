"""SPH boundaries shared by the SI models (wcsph, dfsph): the layers of static wall
particles behind the box sides in `sph.walls` and inside obstacles, on the fluid lattice
spacing, as many layers as fill the kernel support (sph.kernel, sph.h_factor). What a
model does with them is its own: wcsph extrapolates their pressure (Adami, Hu & Adams
2012), dfsph mirrors the fluid pressure onto them (Akinci et al. 2012)."""

from __future__ import annotations

import math

import numpy as np

from sphcli.numerics.sph_kernels import KERNEL_IDS, SUPPORT_FACTOR
from sphcli.scenario.schema import Scenario


def wall_layers(sc: Scenario) -> int:
    p = sc.sph
    kid = KERNEL_IDS[p.kernel]
    return int(math.ceil(SUPPORT_FACTOR[kid] * p.h_factor - 1e-9))


def _along(a: float, b: float, dx: float) -> np.ndarray:
    """Points at (i + 1/2) ds in [a, b], ds the spacing nearest dx that fits exactly."""
    n = max(1, int(round((b - a) / dx)))
    ds = (b - a) / n
    return a + (np.arange(n) + 0.5) * ds


# what each wall particle belongs to (wall_particles_labelled): a box side or an obstacle
SIDES = ("left", "right", "bottom", "top")
OBSTACLE = len(SIDES)


def wall_particles(sc: Scenario) -> np.ndarray:
    """Layers of static boundary particles behind the box sides in `sph.walls` (corners
    filled) and inside obstacles (a band `layers` deep under their surface)."""
    return wall_particles_labelled(sc)[0]


def wall_particles_labelled(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(positions, label): wall_particles and, per particle, the index in SIDES of the box
    side it lines (the corner squares belong to the bottom and top rows) or OBSTACLE."""
    dx = sc.simulation.spacing
    w, h = sc.domain.size
    n_layers = wall_layers(sc)
    sides = set(sc.sph.walls)
    depth = (np.arange(n_layers) + 0.5) * dx
    pts, labels = [], []
    xs = np.concatenate([-depth[::-1] if "left" in sides else [], _along(0.0, w, dx),
                         w + depth if "right" in sides else []])
    ys = _along(0.0, h, dx)
    if "bottom" in sides:
        pts.append(np.array([(x, -d) for d in depth for x in xs]))
        labels.append(SIDES.index("bottom"))
    if "top" in sides:
        pts.append(np.array([(x, h + d) for d in depth for x in xs]))
        labels.append(SIDES.index("top"))
    if "left" in sides:
        pts.append(np.array([(-d, y) for d in depth for y in ys]))
        labels.append(SIDES.index("left"))
    if "right" in sides:
        pts.append(np.array([(w + d, y) for d in depth for y in ys]))
        labels.append(SIDES.index("right"))
    band = n_layers * dx
    for o in sc.obstacles:
        if o.shape == "rectangle":
            x0, y0, x1, y1 = o.region
            gx, gy = np.meshgrid(_along(x0, x1, dx), _along(y0, y1, dx))
            inside = np.minimum.reduce([gx - x0, x1 - gx, gy - y0, y1 - gy])
            keep = inside <= band
            pts.append(np.stack([gx[keep], gy[keep]], 1))
            labels.append(OBSTACLE)
        else:
            cx, cy = o.center
            ring = []
            for d in depth:
                r = o.radius - d
                if r <= 0:
                    break
                m = max(1, int(round(2 * math.pi * r / dx)))
                ang = 2 * math.pi * (np.arange(m) + 0.5) / m
                ring.append(np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], 1))
            if o.radius - n_layers * dx > 0.5 * dx and o.radius <= band:
                ring.append(np.array([[cx, cy]]))
            if not ring:
                ring.append(np.array([[cx, cy]]))
            pts.append(np.concatenate(ring))
            labels.append(OBSTACLE)
    pts = [p.reshape(-1, 2) for p in pts]
    label = [np.full(len(p), k, np.int64) for p, k in zip(pts, labels)]
    if not pts:
        return np.zeros((0, 2)), np.zeros(0, np.int64)
    return np.concatenate(pts), np.concatenate(label)


def wall_particle_count(sc: Scenario, layers: int) -> int:
    """How many wall particles `layers` layers give: built and counted when few, else the
    box sides' count by formula (obstacles left out: a cost estimate's figure)."""
    dx = sc.simulation.spacing
    w, h = sc.domain.size
    if (w + h) / dx * layers < 2e6 and not any(
            o.shape == "rectangle" and (o.region[2] - o.region[0])
            * (o.region[3] - o.region[1]) / dx**2 > 4e6 for o in sc.obstacles):
        return int(wall_particles(sc).shape[0])
    sides = set(sc.sph.walls)
    nx, ny = max(1, round(w / dx)), max(1, round(h / dx))
    row = nx + layers * (("left" in sides) + ("right" in sides))
    n = layers * row * (("bottom" in sides) + ("top" in sides))
    return int(n + layers * ny * (("left" in sides) + ("right" in sides)))
