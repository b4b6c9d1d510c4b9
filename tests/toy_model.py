"""A third model defined outside sphcli: free ballistic particles under gravity that bounce
off the floor. It exists to prove that a model is one package plus one registry line: the
test registers it and drives every command through it with no other file changed."""

from __future__ import annotations

import math

import numpy as np

from sphcli.core import Divergence, Frame
from sphcli.models.base import CostFacts, ExportFacts, Lattice, Model, ModelSpec
from sphcli.scenario.geometry import lattice_shape
from sphcli.scenario.schema import F, Finite, Scenario, Strict


class BallisticParams(Strict):
    gravity: Finite = F(9.81, "Gravity along -y.", "m/s^2", ge=0)
    dt: Finite = F(0.001, "Time step.", "s", gt=0)


class BallisticModel(Model):
    name = "ballistic"

    def __init__(self, sc: Scenario):
        p = sc.ballistic
        self.g, self.dt = p.gravity, p.dt
        pts, vel = [], []
        for b in sc.fluid:
            nx, ny = lattice_shape(b.region, b.spacing)
            gx, gy = np.meshgrid(b.region[0] + (np.arange(nx) + 0.5) * b.spacing,
                                 b.region[1] + (np.arange(ny) + 0.5) * b.spacing)
            pts.append(np.stack([gx.ravel(), gy.ravel()], 1))
            vel.append(np.tile(np.asarray(b.velocity, float), (nx * ny, 1)))
        self.x, self.v = np.concatenate(pts), np.concatenate(vel)
        self.n = len(self.x)
        self.step = 0
        self.total = sc.simulation.steps or 100
        self.every = sc.simulation.output_every

    @property
    def time(self) -> float:
        return self.step * self.dt

    def done(self) -> bool:
        return self.step >= self.total

    def steps_to_next_frame(self) -> int:
        return min(self.total, (self.step // self.every + 1) * self.every) - self.step

    def advance(self, n_steps: int) -> Divergence | None:
        for _ in range(n_steps):  # symplectic Euler; an elastic floor at y = 0
            self.v[:, 1] -= self.g * self.dt
            self.x += self.v * self.dt
            below = self.x[:, 1] < 0
            self.x[below, 1] *= -1.0
            self.v[below, 1] *= -1.0
            self.step += 1
        return None

    def frame_due(self) -> bool:
        return self.step % self.every == 0 or self.done()

    def progress(self) -> tuple[float, float, str]:
        return float(self.step), float(self.total), "step"

    def frame(self, fields: list[str]) -> Frame:
        ke = float(0.5 * np.mean(np.sum(self.v * self.v, axis=1)))
        data = {"velocity": self.v.copy()}
        return Frame(self.step, self.time, self.x.copy(), {k: data[k] for k in fields},
                     {"kinetic_energy": ke})


class BallisticSpec(ModelSpec):
    name = "ballistic"
    summary = "free ballistic particles (a test model)"
    sections = {"ballistic": (BallisticParams, F(BallisticParams(), "Ballistic model."))}
    owned_keys = (("ballistic", None),)
    output_fields = ("velocity",)
    units = {"time": "s", "position": "m", "velocity": "m s-1"}

    def check(self, sc):
        return [(f"fluid.{i}.spacing", "expected a numeric spacing")
                for i, b in enumerate(sc.fluid) if not isinstance(b.spacing, float)]

    def build(self, sc):
        return BallisticModel(sc)

    def lattices(self, sc):
        out = []
        for b in sc.fluid:
            nx, ny = lattice_shape(b.region, b.spacing)
            out.append(Lattice(nx * ny, b.spacing, nx, ny))
        return out

    def reach(self, sc):
        return 2.0 * sc.fluid[0].spacing

    def spacing(self, sc):
        return float(sc.fluid[0].spacing)

    def cost(self, sc, n, n_walls):
        steps = sc.simulation.steps or 100
        return CostFacts(t0=1e-7, t1=0.0, factor=1.0, steps=steps, substeps=1,
                         frames=steps // sc.simulation.output_every + 2, dt=None,
                         open_lattice=False, reach_name="radius",
                         calibration=_calibration(sc), calibration_key=("ballistic",),
                         grid_bytes=0.0)

    def field_range(self, sc, field):
        if field in ("speed", "velocity"):
            top = max(b.region[3] for b in sc.fluid)
            return 0.0, math.sqrt(2.0 * sc.ballistic.gravity * top) or 1.0
        return 0.0, 1.0

    def export_facts(self, sc):
        return ExportFacts("ballistic", self.spacing(sc), (0.0, -sc.ballistic.gravity), 0.0,
                           0.0, "test model: ballistic particles", units="m, s",
                           gravity_note="ballistic.gravity along -y, m/s^2")


def _calibration(sc) -> dict:
    doc = sc.model_dump(mode="python", exclude_none=True)
    doc.pop("randomize", None)
    doc["simulation"]["steps"] = 1
    return doc


SPEC = BallisticSpec()

SCENARIO = """\
[simulation]
model = "ballistic"
steps = 60
output_every = 10

[domain]
size = [1.0, 1.0]

[[fluid]]
region = [0.2, 0.5, 0.4, 0.7]
spacing = 0.05
velocity = [0.5, 0.0]

[output]
fields = ["velocity"]
"""
