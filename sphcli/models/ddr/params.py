"""The [ddr] table and [[interactions]]: the thesis (ddr) model's scenario keys, with type, unit and default."""

from __future__ import annotations

from typing import Literal

from sphcli.scenario.schema import F, Finite, Strict, Vec2

_Strict = Strict


class DDR(_Strict):
    """Thesis section 8 parameters (SEED_MODEL.md). The thesis contradicts itself on k and G;
    the defaults are thesis values that are stable with the default single sub-step."""

    radius: Finite = F(6.0, "Interaction radius r (thesis: 6).", "length", gt=0)
    rest_density: Finite = F(10.0, "Rest density rho0 (thesis: 10; 5 and 25 in its figures).", "-", ge=0)
    stiffness: Finite = F(0.005, "Pressure stiffness k, P = k (rho - rho0). The thesis states 0.005 (sec. 8) and 0.05 (sec. 8.2 reference); the default is 0.005, the only thesis value stable at 1 sub-step (0.05 needs 4, see scenarios/thesis.toml).", "-", ge=0)
    near_stiffness: Finite = F(0.01, "Near-pressure stiffness kn, Pn = kn rho_near (not stated in the thesis; 2k by default).", "-", ge=0)
    gravity: Finite = F(0.00981, "Gravity G along -y, a displacement per step^2. Thesis: 0.0981 (sec. 8) and 0.00981 (sec. 8.2 reference, taken).", "length/step^2")
    wall_response: Finite = F(1 / 3, "Box wall spring: D += (wall - x) * response for a particle past a wall. 1/30 (thesis's obstacle value) lets a pool sink through the floor; 1/3 holds it.", "1/step^2", ge=0)
    obstacle_response: Finite = F(1 / 30, "Obstacle spring, same form as the wall (thesis: 1/30 for the obstacle top).", "1/step^2", ge=0)
    viscosity_linear: Finite = F(0.0, "Clavet 2005 linear viscosity sigma (0 = the thesis exactly).", "-", ge=0)
    viscosity_quadratic: Finite = F(0.0, "Clavet 2005 quadratic viscosity beta (0 = the thesis exactly).", "step/length", ge=0)
    heating_limit: Finite = F(0.10, "Heating criterion: a run whose energy (the `energy` observable: kinetic + gravity + pair potential + springs) grows by more than this fraction of its first frame's value is heating up (the time step is too coarse for the scene).", "-", ge=0)
    on_heating: Literal["warn", "stop"] = F("warn", "What a heating run does: `warn` prints one line and runs on (exit 0); `stop` stops it like a divergence (exit 3, criterion \"heating\").")


class Interaction(_Strict):
    kind: Literal["attract", "repel"] = F(..., "The thesis's mouse: `attract` D -= (x - a) s, `repel` D += (x - a) s.")
    center: Vec2 = F(..., "Centre a at the start step.", "length")
    radius: Finite = F(..., "Only particles within this distance of the centre are affected.", "length", ge=0)
    strength: Finite = F(1 / 256, "s (thesis: 1/256).", "1/step^2", ge=0)
    start: int = F(0, "First step the interaction is active.", "step", ge=0)
    stop: int | None = F(None, "Step at which it stops (exclusive); none = until the end.", "step", ge=0)
    velocity: Vec2 = F([0.0, 0.0], "Velocity of the centre while active.", "length/step")
