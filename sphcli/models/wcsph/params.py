"""The [sph] table and [reference]: the WCSPH model's scenario keys, with type, unit and default."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from sphcli.scenario.schema import F, Finite, Rect, Strict, Vec2

_Strict = Strict


# The default smoothing length h / dx of each kernel (docs/validation.md, "WCSPH terms and
# the tank at rest"; tank at rest, continuity density, delta-SPH 0.1, gravity ramp 0.5 s,
# dx 0.02, drift from 2 to 10 s). Wendland: 2 dx holds it (drift 0.144 dx, per-row pressure
# error 0.35 %); at 1.5 and 1.7 dx the lattice reorganised (0.56 / 1.41 dx). The cubic
# spline keeps 1.3 dx and the quintic takes 1.3 dx (support 3.9 dx) with the terms of
# KERNEL_TERMS, which hold the tank there. The Gaussian (1.3 dx) and poly6/spiky (1.5 dx) hold
# it on the hexagonal lattice with HEXAGONAL_TERMS (on the square one no h measured held
# either: the Gaussian grew a smooth mode, poly6/spiky's square lattice turned hexagonal).
H_FACTOR = {"wendland": 2.0, "cubic": 1.3, "gaussian": 1.3, "poly6_spiky": 1.5,
            "quintic": 1.3}
# The keys each kernel's tank at rest needs beyond the table's defaults, applied when not
# given (docs/validation.md, "The pressure term normalised by its lattice moment"; dx 0.02,
# 10 s): without them the square lattice of the cubic and the quintic reorganises (drift
# 1.48 / 1.50 dx). Level side-wall rows remove the start-up circulation the wall lattice
# sets off, Monaghan's artificial pressure holds the compressed lattice still, the lattice
# pressure correction takes the profile error of both (the kernel's gradient moment and the
# term's) out, and alpha = 0.2 damps the slosh that bounced the kinetic energy: cubic 1.71x
# its running minimum, drift 0.069 dx, 0.27 % per row; quintic at 1.3 dx 1.16x, 0.173 dx,
# 0.31 %.
HOLDING_TERMS = {"alpha": 0.2, "artificial_pressure": 0.01, "wall_rows": "hydrostatic",
                 "pressure_correction": "lattice"}
# The Gaussian and poly6/spiky (docs/validation.md, "The Gaussian and poly6/spiky on the
# hexagonal lattice"; dx 0.02, 10 s): the fluid and the box walls on one triangular lattice
# (the square walls made the hexagonal fluid beside them creep 0.35 dx), the holding terms,
# and alpha 0.5 to damp the slosh of the start-up, which on the stiller lattice otherwise
# kept bouncing the kinetic energy (poly6/spiky alpha 0.2 / 0.3: 5.2 / 3.7x, 0.5: 1.5x;
# the Gaussian at 0.2: drift 0.201 dx). Gaussian 1.3 dx: 1.01x its running minimum, drift
# 0.133 dx, 0.33 % per row; poly6/spiky 1.5 dx: 1.47x, 0.029 dx, 0.32 %.
HEXAGONAL_TERMS = {**HOLDING_TERMS, "alpha": 0.5, "lattice": "hexagonal"}
KERNEL_TERMS = {"wendland": {}, "cubic": HOLDING_TERMS, "quintic": HOLDING_TERMS,
                "gaussian": HEXAGONAL_TERMS, "poly6_spiky": HEXAGONAL_TERMS}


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


class BodyForce(_Strict):
    """A body acceleration added to gravity for the fluid particles inside a region."""

    region: Rect = F(..., "Region [x0, y0, x1, y1] (half-open: x0 <= x < x1, y0 <= y < y1) in which the acceleration acts, by each particle's current position.", "m")
    acceleration: Vec2 = F(..., "Acceleration added to sph.gravity inside the region.", "m/s^2")


class SPH(_Strict):
    """Weakly compressible SPH (model = "wcsph"): Tait EOS, summation or continuity density
    (with delta-SPH diffusion), Monaghan artificial and Morris laminar viscosity, Adami 2012
    wall particles, kick-drift-kick leapfrog."""

    @model_validator(mode="after")
    def _kernel_h_factor(self):
        """h_factor and the KERNEL_TERMS keys not given: the kernel's defaults, so --set
        sph.kernel=X alone gives X at its own default h and terms; delta not given with
        summation density: 0. Set in place (the table is frozen) and not marked as given, so
        the foreign-key checks see them as defaults."""
        if "h_factor" not in self.model_fields_set:
            object.__setattr__(self, "h_factor", H_FACTOR[self.kernel])
        for key, value in KERNEL_TERMS[self.kernel].items():
            if key not in self.model_fields_set:
                object.__setattr__(self, key, value)
        # the default delta goes with the default continuity density: 0 with summation
        # (so a resolved scenario, written out and read back, stays valid)
        if self.density == "summation" and "delta" not in self.model_fields_set:
            object.__setattr__(self, "delta", 0.0)
        return self

    kernel: Literal["wendland", "cubic", "gaussian", "poly6_spiky", "quintic"] = F("wendland", "Smoothing kernel: Wendland C2, cubic spline (Monaghan 1992), Gaussian truncated at 3h and renormalised, poly6 density with spiky gradient (Mueller 2003), or the quintic spline (Morris 1996). Support 2h (Gaussian and quintic 3h).")
    h_factor: Finite = F(2.0, "Smoothing length h = h_factor * simulation.spacing. Not given: the model's default; wcsph: the kernel's, wendland 2.0 (holds a tank at rest), cubic and quintic 1.3 (with their KERNEL_TERMS they hold a tank at rest), gaussian 1.3 and poly6_spiky 1.5 (with theirs, on the hexagonal lattice; docs/validation.md); a model whose page documents another default resolves its own.", "-", gt=0.5, le=4)
    rest_density: Finite = F(1000.0, "Rest density rho0 (masses per metre of depth: m = rho0 / sum_j W on the initial lattice).", "kg/m^3", gt=0)
    gamma: Finite = F(7.0, "Tait exponent: p = rho0 c0^2 / gamma ((rho/rho0)^gamma - 1).", "-", ge=1)
    max_velocity: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Expected maximum flow speed; none = sqrt(2 |g| H), H = the highest fluid top above the floor.", "m/s")
    sound_speed: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Artificial speed of sound c0; none = 10 max_velocity (density varies about 1 %).", "m/s")
    alpha: Finite = F(0.1, "Monaghan 1992 artificial viscosity alpha (0 = the term is compiled out). Not given: 0.1, 0.2 for the cubic and quintic splines and 0.5 for the Gaussian and poly6/spiky (their tank at rest; docs/validation.md).", "-", ge=0)
    gravity: Vec2 = F([0.0, -9.81], "Body acceleration.", "m/s^2")
    gravity_ramp: Finite = F(0.0, "Gravity rises smoothly from 0 over this time (damps the start-up transient of a tank at rest).", "s", ge=0)
    cfl: Finite = F(0.3, "Time-step factor: dt = min(cfl h / (c0 + |v|max), cfl sqrt(h / |a|max), h / (alpha c0)). 0.3 as Monaghan 1992 and PySPH: measured flat: the dam break's surge front from 0.1 to 0.4, the hydrostatic error from 0.25 to 0.4, the wall penetration from 0.25 to 0.3 (docs/benchmarks.md).", "-", gt=0)
    dt: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Fixed time step instead of the adaptive one.", "s")
    density: Literal["summation", "continuity"] = F("continuity", "summation: rho_i = m sum_j W_ij (Monaghan 1992 eq. 2.6); continuity: drho_i/dt = rho_i sum_j m/rho_j v_ij . grad W_ij (Monaghan 1992 eq. 2.9), started from the hydrostatic density of each block under g(0).")
    delta: Finite = F(0.1, "delta-SPH density diffusion coefficient (Molteni & Colagrossi 2009; 0 = the term is compiled out; used with density = \"continuity\" only, and set explicitly it needs it). 0.1, the usual value, holds the tank at rest (docs/validation.md).", "-", ge=0, le=1)
    delta_form: Literal["antuono", "molteni", "fourtakas"] = F("antuono", "Density diffusion psi_ij: antuono (Antuono et al. 2010: 2 (rho_j - rho_i) x_ji / r^2 minus the sum of the two renormalised density gradients, zero for a hydrostatic profile), molteni (the first part only; diffuses the hydrostatic profile at a free surface) or fourtakas (molteni's with rho_j - rho_i less its hydrostatic part rho0 ((1 + rho0 g.x_ji / B)^(1/gamma) - 1) under the current gravity: Fourtakas et al. 2019, DualSPHysics' DDT2; no renormalised gradient).")
    artificial_pressure: Finite = F(0.0, "eps of Monaghan 2000's artificial pressure in the momentum equation: R_ij (W_ij / W(dx))^4 added to p_i/rho_i^2 + p_j/rho_j^2, R_ij = eps (|p_i|/rho_i^2 + |p_j|/rho_j^2) (Gray, Monaghan & Swift 2001: 0.2 for tension, 0.01 for compression; 0 = the term is compiled out). Not given: 0, and 0.01 for the cubic, quintic, Gaussian and poly6/spiky kernels (it holds their lattice still in a tank at rest; docs/validation.md).", "-", ge=0, le=1)
    viscosity: Finite = F(0.0, "Kinematic viscosity nu of the laminar term (Morris, Fox & Zhu 1997), fluid-fluid pairs and, with sph.wall_slip = \"no_slip\", fluid-wall pairs (0 = the term is compiled out). Water: 1e-6.", "m^2/s", ge=0)
    pressure_correction: Literal["none", "lattice"] = F("none", "Normalisation of the momentum equation's pressure term: none; lattice: the term (with the artificial pressure, if any) divided by minus its gradient moment on the square lattice of spacing dx (pressure_lattice_moment: sum_j V x_ij^2 F_ij (1 + eps (W_ij / W(dx))^4); -1 for the exact gradient; the cubic spline at 1.3 dx -1.011, Wendland -0.964 at 1.3 dx and -0.998 at 2 dx), so a hydrostatic lattice carries the exact pressure gradient (docs/validation.md). With sph.lattice = \"hexagonal\" the moment of the triangular lattice, (x_ij^2 + y_ij^2) / 2 in place of x_ij^2. A constant per run: it costs nothing. Not given: none, and lattice for the cubic, quintic, Gaussian and poly6/spiky kernels.")
    laminar_correction: Literal["none", "lattice", "particle"] = F("none", "Normalisation of the laminar term (sph.viscosity): none; lattice: nu divided by the term's sum on the square lattice of spacing dx over the exact Laplacian for u = y^2 (laminar_lattice_factor; Wendland at h = 2 dx 0.984), so the discrete operator is exact for quadratic fields on the lattice (the kernel/h pair's Laplacian factor; docs/validation.md); particle: each step every particle's factor g_i (the same sum for |x - x_i|^2 on the actual neighbours, over 4) and each pair weighted by 2 / (g_i + g_j), which takes the isotropic part of the operator's error on a disordered distribution out (exact for |x|^2, not for y^2 alone: on a 0.2 dx noisy lattice the median error for y^2 falls from 8.4 % to 5.1 %; one more pair pass; meant for internal flows: g is floored at 0.5 at a free surface).")
    negative_pressure: Literal["clamp", "allow"] = F("clamp", "clamp: p = max(p, 0) (summation density is deficient at a free surface, which would pull it into clumps), and with continuity density rho = max(rho, rho0) (else a splash's density drifts down and it meets a wall with no pressure); allow: the EOS as is.")
    wall_rows: Literal["lattice", "hydrostatic"] = F("lattice", "Rows of the left and right walls' particles: lattice (every dx from the floor) or hydrostatic (moved with the fluid block that touches the side to its compression at rest under the full gravity, so that the fluid rows and the wall rows are level in a tank at rest: a fluid row offset from the wall rows feels a tangential force from the wall lattice, which drives a circulation of the cubic's tank; docs/validation.md). With sph.lattice = \"hexagonal\" the walls continue the fluid's triangular lattice, whose rows are level already, and hydrostatic only lifts them. Not given: lattice, and hydrostatic for the cubic, quintic, Gaussian and poly6/spiky kernels.")
    walls: list[Literal["left", "right", "bottom", "top"]] = F(["left", "right", "bottom", "top"], "Box sides lined with wall particles (others are open).")
    wall_slip: Literal["free", "no_slip"] = F("free", "Walls in the laminar term (sph.viscosity): free (no wall term: free-slip) or no_slip (fluid-wall pairs with the wall velocity extrapolated as 2 v_wall - the Shepard-interpolated fluid velocity, Adami, Hu & Adams 2012 eq. 23; needs sph.viscosity > 0). Free by default: with the default sph.viscosity = 0 it has no effect, and the shipped free-surface scenes keep their results.")
    wall_velocity: WallVelocity = F(WallVelocity(), "Velocities of the box sides' wall particles, which stay in place ([sph.wall_velocity]).")
    wall_motion: WallMotion = F(WallMotion(), "A prescribed oscillation of the whole tank ([sph.wall_motion]; sloshing).")
    dataset_walls: Literal["all", "first_layer"] = F("all", "Wall particles a dataset export (sphcli export) writes: all (every layer) or first_layer (the layer next to the fluid, corners included, and the whole first row of a side with a wall_velocity: LagrangeBench's 2D LDC and DAM keep these, 208 and 740 particles). Sides with a wall_velocity are exported as moving walls (LagrangeBench type 2).")
    body_force: list[BodyForce] = F([], "Body-force fields beyond uniform gravity ([[sph.body_force]]): each adds its acceleration inside its region (the reverse Poiseuille flow: +F in one half of the box, -F in the other). Empty = the term is compiled out.", max_length=64)
    body_force_mean: Literal["kept", "removed"] = F("kept", "The net part of [[sph.body_force]]: kept (each particle gets its region's acceleration, as JAX-SPH's reverse Poiseuille flow) or removed (minus the mean over the fluid particles, every step, so the body force adds no net momentum: in a fully periodic box the regions' particle counts drift apart and their imbalance drives a mean flow nothing damps).")
    transport_velocity: bool = F(False, "Transport-velocity formulation (Adami, Hu & Adams 2013): particles drift with v + dt/2 a_b, a_b = -p_b m sum_j (1/rho_i^2 + 1/rho_j^2) grad W_ij, which keeps internal flows from clumping (false = compiled out).")
    background_pressure: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = F(None, "Background pressure p_b of the transport velocity; none = rho0 c0^2 / gamma (Adami 2013: p_b = p0).", "Pa")
    taylor_green: Finite = F(0.0, "Amplitude U of the Taylor-Green initial velocity u = -U cos(2 pi x / W) sin(2 pi y / H), v = U sin(2 pi x / W) cos(2 pi y / H) (W x H the domain), added to the blocks' velocities (0 = none).", "m/s", ge=0)
    taylor_green_pressure: bool = F(False, "With sph.taylor_green, in a square box (W = H): lay the vortex's pressure p = -rho0 U^2/4 (cos(4 pi x / W) + cos(4 pi y / H)) on at t = 0 (after the relaxation), so the start has no acoustic transient: with summation density the positions are displaced by xi = U^2 / (8 c0^2) (W sin(4 pi x / W), H sin(4 pi y / H)) / (2 pi), whose compression -div xi is p / (rho0 c0^2) (first order); with continuity density rho = rho0 (1 + p / B)^(1/gamma). false = none.")
    shifting: Literal["none", "fickian"] = F("none", "Particle shifting after each step (compiled out when none): fickian moves each particle by -D sum_j V_j (1 + R (W_ij / W(dx))^4) grad W_ij, D = shifting_coefficient h U dt, R = shifting_tensile (U the expected maximum speed), tangentially only near a free surface and not at all at it (Lind et al. 2012; Sun et al. 2017 delta+-SPH; docs/models/wcsph.md).")
    shifting_coefficient: Finite = F(4.0, "A of the shifting coefficient D = A h U dt (4: Sun et al. 2017's CFL Ma (2h)^2).", "-", gt=0, le=100)
    shifting_tensile: Finite = F(0.0, "R of the shifting's tensile-instability factor 1 + R (W_ij / W(dx))^4 (Monaghan 2000; Lind et al. 2012 and Sun et al. 2017 use 0.2). 0: on the compressed lattice of a tank at rest the term is not zero (it weighs the closer, deeper neighbours more) and lifts the liquid by 1e-5 dx per step, which the continuity density turns into a growing pressure error (1.0 % per row at dx 0.05 after 3 s; 0.19 % with 0; docs/validation.md).", "-", ge=0, le=1)
    lattice: Literal["square", "hexagonal"] = F("square", "Initial lattice of the fluid blocks: square (spacing dx) or hexagonal (triangular, about dx^2 per particle, rows about 0.93 dx apart, every other row offset by half a spacing, each row dx/2 - a/4 from one side of its block and dx/2 + a/4 from the other), and the box walls' particles on the first block's lattice continued behind the sides (the right side's mirrored, so a block spanning the box meets both without a seam; obstacles keep theirs). Not given: square, and hexagonal for the Gaussian and poly6/spiky, which hold a tank at rest on it (docs/validation.md).")
    position_noise: Finite = F(0.0, "Initial positions: the lattice displaced by Gaussian noise of this standard deviation in units of dx (JAX-SPH's r0_noise_factor; 0.25 for LagrangeBench), drawn from its own stream of simulation.seed, then relaxed (relax_steps).", "dx", ge=0, le=1)
    relax_steps: int = F(0, "Steps of overdamped relaxation of the initial positions before the run (the velocity is reset to 0 after every step; no gravity or body force): a noisy lattice becomes a uniform, disordered distribution. 0 = none.", "step", ge=0, le=100_000)


class Reference(_Strict):
    """A validation case's analytic reference; its error measure becomes an observable."""

    case: Literal["hydrostatic", "dam_break", "cavity", "taylor_green", "reverse_poiseuille", "poiseuille"] = F(..., "hydrostatic: pressure vs rho0 |g| (H - y) in the interior, relative to rho0 |g| H: observable hydrostatic_error (the largest error of a particle row's mean) and hydrostatic_error_max (of a single particle); dam_break: surge front vs the shallow-water bound x - a <= 2 sqrt(|g| H) t (observable front_excess, <= 0); cavity: a lid-driven square cavity at Re = U L / nu = 100 (U = sph.wall_velocity.top) vs Ghia, Ghia & Shin 1982: observables ghia_u_error (max over their Table I points of |u(L/2, y) - u_Ghia| / U) and ghia_v_error (Table II, v(x, L/2)); taylor_green: the largest speed vs U exp(-8 pi^2 nu t / W^2) (observable tgv_error = max|v| / that - 1); reverse_poiseuille: the x velocity per row of particles vs the steady piecewise parabola of sph.body_force (observable rpf_error = max over rows |u_row - u_exact| / max u_exact); poiseuille: plane Poiseuille start-up between the bottom and top walls, periodic in x, driven by sph.gravity = [F, 0] (Morris, Fox & Zhu 1997): observable poiseuille_error (the largest |mean u of a particle row - the series solution u(y, t)| / (F L^2 / (8 nu))).")
