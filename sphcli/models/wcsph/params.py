"""The [sph] table and [reference]: the WCSPH model's scenario keys, with type, unit and default."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from sphcli.scenario.schema import F, Finite, Rect, Strict, Vec2

_Strict = Strict


class BodyForce(_Strict):
    """A body acceleration added to gravity for the fluid particles inside a region."""

    region: Rect = F(..., "Region [x0, y0, x1, y1] (half-open: x0 <= x < x1, y0 <= y < y1) in which the acceleration acts, by each particle's current position.", "m")
    acceleration: Vec2 = F(..., "Acceleration added to sph.gravity inside the region.", "m/s^2")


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
    viscosity: Finite = F(0.0, "Kinematic viscosity nu of the laminar term (Morris, Fox & Zhu 1997), fluid-fluid pairs; walls are free-slip for it (0 = the term is compiled out). Water: 1e-6.", "m^2/s", ge=0)
    negative_pressure: Literal["clamp", "allow"] = F("clamp", "clamp: p = max(p, 0) (summation density is deficient at a free surface, which would pull it into clumps); allow: the EOS as is.")
    walls: list[Literal["left", "right", "bottom", "top"]] = F(["left", "right", "bottom", "top"], "Box sides lined with wall particles (others are open).")
    body_force: list[BodyForce] = F([], "Body-force fields beyond uniform gravity ([[sph.body_force]]): each adds its acceleration inside its region (the reverse Poiseuille flow: +F in one half of the box, -F in the other). Empty = the term is compiled out.", max_length=64)
    transport_velocity: bool = F(False, "Transport-velocity formulation (Adami, Hu & Adams 2013): particles drift with v + dt/2 a_b, a_b = -p_b m sum_j (1/rho_i^2 + 1/rho_j^2) grad W_ij, which keeps internal flows from clumping (false = compiled out).")
    background_pressure: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = F(None, "Background pressure p_b of the transport velocity; none = rho0 c0^2 / gamma (Adami 2013: p_b = p0).", "Pa")
    taylor_green: Finite = F(0.0, "Amplitude U of the Taylor-Green initial velocity u = -U cos(2 pi x / W) sin(2 pi y / H), v = U sin(2 pi x / W) cos(2 pi y / H) (W x H the domain), added to the blocks' velocities (0 = none).", "m/s", ge=0)
    position_noise: Finite = F(0.0, "Initial positions: the lattice displaced by Gaussian noise of this standard deviation in units of dx (JAX-SPH's r0_noise_factor; 0.25 for LagrangeBench), drawn from its own stream of simulation.seed, then relaxed (relax_steps).", "dx", ge=0, le=1)
    relax_steps: int = F(0, "Steps of overdamped relaxation of the initial positions before the run (the velocity is reset to 0 after every step; no gravity or body force): a noisy lattice becomes a uniform, disordered distribution. 0 = none.", "step", ge=0, le=100_000)


class Reference(_Strict):
    """A validation case's analytic reference; its error measure becomes an observable."""

    case: Literal["hydrostatic", "dam_break", "taylor_green", "reverse_poiseuille"] = F(..., "hydrostatic: pressure vs rho0 |g| (H - y) in the interior, relative to rho0 |g| H: observable hydrostatic_error (the largest error of a particle row's mean) and hydrostatic_error_max (of a single particle); dam_break: surge front vs the shallow-water bound x - a <= 2 sqrt(|g| H) t (observable front_excess, <= 0); taylor_green: the largest speed vs U exp(-8 pi^2 nu t / W^2) (observable tgv_error = max|v| / that - 1); reverse_poiseuille: the x velocity per row of particles vs the steady piecewise parabola of sph.body_force (observable rpf_error = max over rows |u_row - u_exact| / max u_exact).")
