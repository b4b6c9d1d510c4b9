"""The [sph] table and [reference]: the WCSPH model's scenario keys, with type, unit and default."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from sphcli.scenario.schema import F, Finite, Strict, Vec2

_Strict = Strict


class WallVelocity(_Strict):
    """Velocities carried by the wall particles of each box side while they stay in place
    (a driven cavity's lid): tangential to the side."""

    left: Vec2 = F([0.0, 0.0], "Velocity of the left wall's particles (tangential: [0, vy]).", "m/s")
    right: Vec2 = F([0.0, 0.0], "Velocity of the right wall's particles (tangential: [0, vy]).", "m/s")
    bottom: Vec2 = F([0.0, 0.0], "Velocity of the bottom wall's particles (tangential: [vx, 0]).", "m/s")
    top: Vec2 = F([0.0, 0.0], "Velocity of the top wall's particles (tangential: [vx, 0]; the lid of a driven cavity).", "m/s")


class WallMotion(_Strict):
    """A prescribed motion of the whole tank: every wall particle (box sides and obstacles)
    moves rigidly by d(t) = amplitude sin(2 pi frequency t)."""

    amplitude: Vec2 = F([0.0, 0.0], "Amplitude A of the tank's displacement d(t) = A sin(2 pi f t) ([0, 0] = the tank stays in place).", "m")
    frequency: Finite = F(0.0, "Frequency f of the tank's oscillation (0 = none).", "Hz", ge=0)


class SPH(_Strict):
    """Weakly compressible SPH (model = "wcsph"): Tait EOS, summation or continuity density
    (with delta-SPH diffusion), Monaghan artificial and Morris laminar viscosity, Adami 2012
    wall particles, kick-drift-kick leapfrog."""

    kernel: Literal["wendland", "cubic", "gaussian", "poly6_spiky"] = F("wendland", "Smoothing kernel: Wendland C2, cubic spline (Monaghan 1992), Gaussian truncated at 3h and renormalised, or poly6 density with spiky gradient (Mueller 2003). Support 2h (Gaussian 3h).")
    h_factor: Finite = F(1.3, "Smoothing length h = h_factor * simulation.spacing.", "-", gt=0.5, le=4)
    rest_density: Finite = F(1000.0, "Rest density rho0 (masses per metre of depth: m = rho0 / sum_j W on the initial lattice).", "kg/m^3", gt=0)
    gamma: Finite = F(7.0, "Tait exponent: p = rho0 c0^2 / gamma ((rho/rho0)^gamma - 1).", "-", ge=1)
    max_velocity: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Expected maximum flow speed; none = sqrt(2 |g| H), H = the highest fluid top above the floor.", "m/s")
    sound_speed: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Artificial speed of sound c0; none = 10 max_velocity (density varies about 1 %).", "m/s")
    alpha: Finite = F(0.1, "Monaghan 1992 artificial viscosity alpha (0 = the term is compiled out).", "-", ge=0)
    gravity: Vec2 = F([0.0, -9.81], "Body acceleration.", "m/s^2")
    gravity_ramp: Finite = F(0.0, "Gravity rises smoothly from 0 over this time (damps the start-up transient of a tank at rest).", "s", ge=0)
    cfl: Finite = F(0.3, "Time-step factor: dt = min(cfl h / (c0 + |v|max), cfl sqrt(h / |a|max), h / (alpha c0)). 0.3 as Monaghan 1992 and PySPH: measured flat: the dam break's surge front from 0.1 to 0.4, the hydrostatic error from 0.25 to 0.4, the wall penetration from 0.25 to 0.3 (docs/benchmarks.md).", "-", gt=0)
    dt: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Fixed time step instead of the adaptive one.", "s")
    density: Literal["summation", "continuity"] = F("summation", "summation: rho_i = m sum_j W_ij (Monaghan 1992 eq. 2.6); continuity: drho_i/dt = rho_i sum_j m/rho_j v_ij . grad W_ij (Monaghan 1992 eq. 2.9), started from the hydrostatic density of each block under g(0).")
    delta: Finite = F(0.0, "delta-SPH density diffusion coefficient (Molteni & Colagrossi 2009; 0 = the term is compiled out; needs density = \"continuity\"). 0.1 is the usual value.", "-", ge=0, le=1)
    delta_form: Literal["antuono", "molteni"] = F("antuono", "Density diffusion psi_ij: antuono (Antuono et al. 2010: 2 (rho_j - rho_i) x_ji / r^2 minus the sum of the two renormalised density gradients, zero for a hydrostatic profile) or molteni (the first part only; diffuses the hydrostatic profile at a free surface).")
    viscosity: Finite = F(0.0, "Kinematic viscosity nu of the laminar term (Morris, Fox & Zhu 1997), fluid-fluid pairs and, with sph.wall_slip = \"no_slip\", fluid-wall pairs (0 = the term is compiled out). Water: 1e-6.", "m^2/s", ge=0)
    negative_pressure: Literal["clamp", "allow"] = F("clamp", "clamp: p = max(p, 0) (summation density is deficient at a free surface, which would pull it into clumps); allow: the EOS as is.")
    walls: list[Literal["left", "right", "bottom", "top"]] = F(["left", "right", "bottom", "top"], "Box sides lined with wall particles (others are open).")
    wall_slip: Literal["free", "no_slip"] = F("free", "Walls in the laminar term (sph.viscosity): free (no wall term: free-slip) or no_slip (fluid-wall pairs with the wall velocity extrapolated as 2 v_wall - the Shepard-interpolated fluid velocity, Adami, Hu & Adams 2012 eq. 23; needs sph.viscosity > 0). Free by default: with the default sph.viscosity = 0 it has no effect, and the shipped free-surface scenes keep their results.")
    wall_velocity: WallVelocity = F(WallVelocity(), "Velocities of the box sides' wall particles, which stay in place ([sph.wall_velocity]).")
    wall_motion: WallMotion = F(WallMotion(), "A prescribed oscillation of the whole tank ([sph.wall_motion]; sloshing).")
    dataset_walls: Literal["all", "first_layer"] = F("all", "Wall particles a dataset export (sphcli export) writes: all (every layer) or first_layer (the layer next to the fluid, corners included, and the whole first row of a side with a wall_velocity: LagrangeBench's 2D LDC and DAM keep these, 208 and 740 particles). Sides with a wall_velocity are exported as moving walls (LagrangeBench type 2).")


class Reference(_Strict):
    """A validation case's analytic reference; its error measure becomes an observable."""

    case: Literal["hydrostatic", "dam_break", "cavity", "poiseuille"] = F(..., "hydrostatic: pressure vs rho0 |g| (H - y) in the interior, relative to rho0 |g| H: observable hydrostatic_error (the largest error of a particle row's mean) and hydrostatic_error_max (of a single particle); dam_break: surge front vs the shallow-water bound x - a <= 2 sqrt(|g| H) t (observable front_excess, <= 0); cavity: a lid-driven square cavity at Re = U L / nu = 100 (U = sph.wall_velocity.top) vs Ghia, Ghia & Shin 1982: observables ghia_u_error (max over their Table I points of |u(L/2, y) - u_Ghia| / U) and ghia_v_error (Table II, v(x, L/2)); poiseuille: plane Poiseuille start-up between the bottom and top walls, periodic in x, driven by sph.gravity = [F, 0] (Morris, Fox & Zhu 1997): observable poiseuille_error (the largest |mean u of a particle row - the series solution u(y, t)| / (F L^2 / (8 nu))).")
