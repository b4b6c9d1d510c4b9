"""The [dfsph] table: the DFSPH solver's own keys, with type, unit and default.

The keys it shares with wcsph mean the same there and are read from their tables:
simulation.spacing, t_end, output.interval, [reference], and of [sph] the kernel, h_factor,
rest_density, alpha, gravity and walls (spec.SHARED_SPH)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from sphcli.scenario.schema import F, Finite, Strict

# The smoothing length h / dx when the scene gives no sph.h_factor, for every kernel (the
# table's own default is wcsph's, Wendland 2 dx, which dfsph does not hold: at dx 0.02 the
# dam break leaked 4 particles and the tank's wall rows ran away; docs/models/dfsph.md,
# "Smoothing length"). 1.3 dx is what every dfsph figure was measured at.
H_FACTOR = 1.3


class DFSPH(Strict):
    """Divergence-free SPH (model = "dfsph"; Bender & Koschier 2015, 2017): a constant-density
    solve and a divergence-free solve per step, a time step from the flow speed."""

    tolerance: Finite = F(0.0001, "Constant-density solve: iterate until the mean predicted compression mean_i max(rho*_i / rho0 - 1, 0) is at most this (0.0001 = 0.01 %: the dam break at dx 0.02 is then 10.8x less compressed than wcsph's default and 3.8x faster per simulated second, benchmarks/bench_dfsph.py; Bender & Koschier use 0.05 %, 2.8x less compressed there).", "-", gt=0, lt=1)
    divergence_tolerance: Finite = F(0.001, "Divergence-free solve: iterate until the mean compression rate over one step mean_i dt max(Drho_i/Dt, 0) / rho0 is at most this (0.001 = 0.1 %, as SPlisHSPlasH).", "-", gt=0, lt=1)
    max_iterations: int = F(1000, "Most iterations of each solve in one step (a solve that reaches it stops there; the observables report the error it left). The tank at rest at dx 0.02 needs 96 per step on average at the default tolerance; a cap of 100 stopped 348 of its 433 steps short and doubled its pressure error.", "-", ge=1, le=100000)
    min_iterations: int = F(2, "Fewest iterations of the constant-density solve (Bender & Koschier: 2); the divergence solve does at least 1.", "-", ge=1, le=100)
    cfl: Finite = F(0.4, "Time step on particle speed: dt = cfl dx / |v|max (Bender & Koschier 2017 eq. 14, factor 0.4), also <= cfl sqrt(dx / |a|max) of the non-pressure acceleration and <= h / (alpha c) with viscosity.", "-", gt=0, le=1)
    dt_max: Finite = F(0.0025, "Upper bound of the time step (the tank at rest at dx 0.02 and the default tolerance: 0.005 let the density solve burst to 263 iterations and 11.5 J/m of kinetic energy near t = 1 s; 0.0025 held it, with fewer iterations in all: 835 steps x 37 against 433 x 95). The dam break's flow-speed step is about half of it.", "s", gt=0)
    dt: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Fixed time step instead of the adaptive one.", "s")
    dt_min: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Floor of the adaptive time step: a step below it stops the run as diverged (exit 3), since a solve that blows up shrinks dt without bound and the run would never end; none = dt_max / 1000. Not used with a fixed dt.", "s")
    relaxation: Finite = F(0.5, "Relaxation omega of the constant-density solve's Jacobi update beta_i += omega e_i rho0 / (dt^2 A_i) (Ihmsen et al. 2014: 0.5; 1 is plain Jacobi: fewer iterations in the dam break, but the tank at rest moved 10x more).", "-", gt=0, le=1)
    momentum: Finite = F(0.8, "Heavy-ball momentum mu of the constant-density solve (Polyak 1964): each Jacobi increment adds mu times the previous one, which carries a pressure through a deep column in fewer iterations (tank at dx 0.02: 30 instead of 68 iterations per step; 0.9 diverged there). 0 = plain relaxed Jacobi.", "-", ge=0, lt=1)
    warm_start: bool = F(True, "Start each solve from half the previous step's pressure (Bender & Koschier 2017 sec. 4.4; SPlisHSPlasH's one half: the full pressure made the tank at rest oscillate).")
    density_correction: Finite = F(1.0, "Fraction gamma of the density error the constant-density solve removes in one step: it drives gamma (rho_i - rho0) + dt Drho_i/Dt to 0 (1 = Bender & Koschier; below 1 Asai et al. 2012's relaxed density invariance). A compression epsilon left over the depth H costs a pressure of about gamma epsilon rho0 H^2 / (pi^2 dt^2) to undo in one step, so gamma < 1 keeps it out of the pressure; the solve then stops at a compression of tolerance / gamma, so lower the tolerance with it (tank at rest, dx 0.02: gamma 0.1 with tolerance 1e-5 gave a per-row pressure error of 4.1 % against 7.1 % at the defaults, at 170 instead of 37 iterations per step).", "-", gt=0, le=1)
    divergence_solve: bool = F(True, "Run the divergence-free solve (off: the constant-density solve alone, which is then the only pressure; for measuring what the solve buys).")
    max_velocity: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = F(None, "Velocity scale c = 10 max_velocity of the artificial viscosity (as wcsph's sound speed, so sph.alpha damps alike); none = sqrt(2 |g| H), H the highest fluid top.", "m/s")
