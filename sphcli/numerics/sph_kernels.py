"""2D SPH smoothing kernels, chosen by an integer id that is constant over a run.

Every kernel is written with q = r / h and a support radius `support_factor * h`:

- cubic spline (Monaghan 1992): sigma = 10 / (7 pi h^2),
  W = sigma (1 - 3/2 q^2 + 3/4 q^3) for q < 1, sigma (2 - q)^3 / 4 for 1 <= q < 2.
- Wendland C2 (Wendland 1995; Dehnen & Aly 2012): sigma = 7 / (4 pi h^2),
  W = sigma (1 - q/2)^4 (2 q + 1) for q < 2; dW/dr = -5 sigma q (1 - q/2)^3 / h.
- Gaussian truncated at q = 3 and shifted to vanish there (continuous), renormalised:
  W = sigma (exp(-q^2) - exp(-9)), sigma = 1 / (pi h^2 (1 - 10 exp(-9))).
- poly6 / spiky (Mueller, Charypar, Gross 2003) with radius R = 2 h:
  W = 4 / (pi R^8) (R^2 - r^2)^3 for density; the pressure gradient uses the spiky kernel,
  dW/dr = -30 / (pi R^5) (R - r)^2 (the 2D constant; 3D is -45 / (pi R^6)).
- quintic spline (Morris 1996; Morris, Fox & Zhu 1997), support 3h: sigma = 7 / (478 pi h^2),
  W = sigma ((3 - q)+^5 - 6 (2 - q)+^5 + 15 (1 - q)+^5), (s)+ = max(s, 0);
  dW/dr = -5 sigma ((3 - q)+^4 - 6 (2 - q)+^4 + 15 (1 - q)+^4) / h. The kernel of Adami,
  Hu & Adams 2013 (at h = dx), PySPH and JAX-SPH.

`kernel_value(kid, r, inv_h, sigma)` and `kernel_slope(kid, r, inv_h, sigma_d)` (dW/dr) are
the scalar forms used
inside the pair loops; `W` and `dW` are numpy conveniences for tests and set-up.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CUBIC, WENDLAND, GAUSSIAN, POLY6_SPIKY, QUINTIC = 0, 1, 2, 3, 4
KERNEL_IDS = {"cubic": CUBIC, "wendland": WENDLAND, "gaussian": GAUSSIAN,
              "poly6_spiky": POLY6_SPIKY, "quintic": QUINTIC}
SUPPORT_FACTOR = {CUBIC: 2.0, WENDLAND: 2.0, GAUSSIAN: 3.0, POLY6_SPIKY: 2.0, QUINTIC: 3.0}
_EXP9 = math.exp(-9.0)


@njit(cache=True, inline="always")
def kernel_value(kid, r, inv_h, sigma):
    """W(r), exactly 0 outside the support, without branches on r (max/min instead of
    cases); `kid` is the same for every pair, so its test is hoisted out of the loops."""
    q = r * inv_h
    if kid == WENDLAND:
        t = max(0.0, 1.0 - 0.5 * q)
        t2 = t * t
        return sigma * t2 * t2 * (2.0 * q + 1.0)
    elif kid == CUBIC:
        a = max(0.0, 2.0 - q)
        b = max(0.0, 1.0 - q)
        return sigma * 0.25 * (a * a * a - 4.0 * b * b * b)
    elif kid == QUINTIC:
        a = max(0.0, 3.0 - q)
        b = max(0.0, 2.0 - q)
        c = max(0.0, 1.0 - q)
        a2, b2, c2 = a * a, b * b, c * c
        return sigma * (a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c)
    elif kid == GAUSSIAN:
        inside = 1.0 if q < 3.0 else 0.0
        return inside * sigma * (np.exp(-q * q) - _EXP9)
    else:  # poly6 with R = 2h
        t = max(0.0, 4.0 / (inv_h * inv_h) - r * r)
        return sigma * t * t * t


@njit(cache=True, inline="always")
def kernel_slope(kid, r, inv_h, sigma_d):
    """dW/dr (<= 0), exactly 0 outside the support. sigma_d from normalisation()."""
    q = r * inv_h
    if kid == WENDLAND:
        t = max(0.0, 1.0 - 0.5 * q)
        return -5.0 * sigma_d * q * t * t * t
    elif kid == GAUSSIAN:
        inside = 1.0 if q < 3.0 else 0.0
        return -2.0 * inside * sigma_d * q * np.exp(-q * q)
    elif kid == CUBIC:
        a = max(0.0, 2.0 - q)
        b = max(0.0, 1.0 - q)
        return sigma_d * (-0.75 * a * a + 3.0 * b * b)
    elif kid == QUINTIC:
        a = max(0.0, 3.0 - q)
        b = max(0.0, 2.0 - q)
        c = max(0.0, 1.0 - q)
        a2, b2, c2 = a * a, b * b, c * c
        return -5.0 * sigma_d * (a2 * a2 - 6.0 * b2 * b2 + 15.0 * c2 * c2)
    else:  # spiky with R = 2h: sigma_d already holds -30 / (pi R^5)
        t = max(0.0, 2.0 / inv_h - r)
        return sigma_d * t * t


@njit(cache=True, inline="always")
def kernel_slope_over_r(kid, r, inv_h, sigma_d):
    """(dW/dr) / r, the factor of grad W = (dW/dr / r) (x_i - x_j). Wendland and Gaussian
    need no division: Wendland -5 sigma_d (1 - q/2)^3 / h, Gaussian -2 sigma_d exp(-q^2) / h.
    At r = 0 the cubic, quintic and spiky forms divide by 1 instead (the pair vector is 0
    there)."""
    q = r * inv_h
    if kid == WENDLAND:
        t = max(0.0, 1.0 - 0.5 * q)
        return -5.0 * sigma_d * inv_h * t * t * t
    elif kid == GAUSSIAN:
        inside = 1.0 if q < 3.0 else 0.0
        return -2.0 * inside * sigma_d * inv_h * np.exp(-q * q)
    safe_r = r if r > 0.0 else 1.0
    return kernel_slope(kid, r, inv_h, sigma_d) / safe_r  # cubic, quintic, spiky


@njit(cache=True)
def normalisation(kid, h):
    """(sigma of W, sigma of dW/dr) for a kernel id and smoothing length h."""
    if kid == CUBIC:
        s = 10.0 / (7.0 * np.pi * h * h)
        return s, s / h
    if kid == WENDLAND:
        s = 7.0 / (4.0 * np.pi * h * h)
        return s, s / h
    if kid == GAUSSIAN:
        s = 1.0 / (np.pi * h * h * (1.0 - 10.0 * _EXP9))
        return s, s / h
    if kid == QUINTIC:
        s = 7.0 / (478.0 * np.pi * h * h)
        return s, s / h
    big_r = 2.0 * h
    return 4.0 / (np.pi * big_r**8), -30.0 / (np.pi * big_r**5)


@njit(cache=True)
def _eval(kid, r, h, slope, out):
    s, sd = normalisation(kid, h)
    inv_h = 1.0 / h
    for i in range(r.shape[0]):
        if slope:
            out[i] = kernel_slope(kid, r[i], inv_h, sd)
        else:
            out[i] = kernel_value(kid, r[i], inv_h, s)


def W(kid: int, r, h: float) -> np.ndarray:
    """Kernel values at distances r (numpy array in, float64 array out)."""
    r = np.ascontiguousarray(np.asarray(r, np.float64).ravel())
    out = np.empty_like(r)
    _eval(kid, r, float(h), False, out)
    return out


def dW(kid: int, r, h: float) -> np.ndarray:
    """dW/dr at distances r."""
    r = np.ascontiguousarray(np.asarray(r, np.float64).ravel())
    out = np.empty_like(r)
    _eval(kid, r, float(h), True, out)
    return out


def lattice_sum(kid: int, h: float, dx: float) -> float:
    """sum_j W(|x_i - x_j|) over an infinite square lattice of spacing dx (self included):
    the value that makes m = rho0 / lattice_sum give rho = rho0 exactly in the interior."""
    gx, gy = _lattice_offsets(kid, h, dx)
    return float(W(kid, np.hypot(gx, gy), h).sum())


def _lattice_offsets(kid: int, h: float, dx: float, without_self: bool = False):
    """(gx, gy): the offsets of an infinite square lattice of spacing dx from one of its
    sites, every site within the kernel's support and a row beyond (flattened; the site
    itself left out with `without_self`)."""
    reach = int(math.ceil(SUPPORT_FACTOR[kid] * h / dx)) + 1
    k = np.arange(-reach, reach + 1) * dx
    gx, gy = (a.ravel() for a in np.meshgrid(k, k))
    if without_self:
        keep = np.hypot(gx, gy) > 0.0
        gx, gy = gx[keep], gy[keep]
    return gx, gy


def hexagonal_lattice_offsets(kid: int, h: float, a: float, b: float,
                              without_self: bool = False):
    """(gx, gy): the offsets of an infinite triangular lattice (rows b apart, sites a apart
    along a row, every other row offset by a/2) from one of its sites, every site within
    the kernel's support and two rows beyond (flattened; the site itself left out with
    `without_self`)."""
    reach = int(math.ceil(SUPPORT_FACTOR[kid] * h / min(a, b))) + 2
    j, i = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1),
                       indexing="ij")
    gx, gy = ((i + 0.5 * (j % 2)) * a).ravel(), (j * b).ravel().astype(float)
    if without_self:
        keep = np.hypot(gx, gy) > 0.0
        gx, gy = gx[keep], gy[keep]
    return gx, gy


def hexagonal_lattice_sum(kid: int, h: float, a: float, b: float) -> float:
    """lattice_sum for the triangular lattice of hexagonal_lattice_offsets."""
    gx, gy = hexagonal_lattice_offsets(kid, h, a, b)
    return float(W(kid, np.hypot(gx, gy), h).sum())


def _laminar_weights(kid: int, h: float, dx: float, eta2: float):
    """The lattice neighbours' offsets (gx, gy) from a particle (itself left out) and the
    laminar term's weights V 2 F r^2 / (r^2 + eta2) (laminar_lattice_factor)."""
    gx, gy = _lattice_offsets(kid, h, dx, without_self=True)
    r = np.hypot(gx, gy)
    r2 = r * r
    weight = 2.0 * dW(kid, r, h) / r * r2 / (r2 + eta2) / lattice_sum(kid, h, dx)
    return gx, gy, weight


def laminar_lattice_factor(kid: int, h: float, dx: float, eta2: float) -> float:
    """The Morris, Fox & Zhu 1997 laminar term's sum on an infinite square lattice over the
    exact Laplacian, for u = y^2 (Laplacian 2) at a particle of the lattice:
        sum_j V 2 F_ij r_ij^2 / (r_ij^2 + eta2) (u_i - u_j) / 2,   F = (dW/dr) / r,
    V = 1 / lattice_sum (the volume the mass normalisation gives, m / rho0), eta2 the
    regularisation (the model's 0.01 h^2). A steady viscous flow whose Laplacian this scales
    (plane Poiseuille) runs 1 / factor - 1 fast."""
    _, gy, weight = _laminar_weights(kid, h, dx, eta2)
    return float(np.sum(weight * -(gy ** 2)) / 2.0)


def pressure_lattice_moment(kid: int, h: float, dx: float, tensile_eps: float = 0.0,
                            hexagonal: tuple[float, float] | None = None) -> float:
    """The symmetric pressure term's gradient moment on an infinite square lattice:
        sum_j V x_ij^2 F_ij (1 + eps (W_ij / W(dx))^4),   F = (dW/dr) / r,
    V = 1 / lattice_sum. For a linear pressure field the momentum sum
    -m sum_j (p_i + p_j) / rho^2 (1 + eps (W_ij / W(dx))^4) F x_ij is -grad p / rho times
    -moment (the p_i part cancels on the lattice; with eps, Monaghan 2000's artificial
    pressure at p > 0), so the exact gradient has moment -1 (the integral of x dW/dx is -1).
    A moment -(1 - e) makes a hydrostatic profile e too steep (Wendland at 1.3 dx -0.964,
    the cubic spline -1.011). With `hexagonal` = (a, b) the triangular lattice of
    hexagonal_lattice_offsets instead, x_ij^2 replaced by (x_ij^2 + y_ij^2) / 2 (its x and
    y moments differ by the rounding of a and b to the block)."""
    if hexagonal is None:
        gx, gy = _lattice_offsets(kid, h, dx, without_self=True)
        second, norm = gx * gx, lattice_sum(kid, h, dx)
    else:
        gx, gy = hexagonal_lattice_offsets(kid, h, *hexagonal, without_self=True)
        second, norm = 0.5 * (gx * gx + gy * gy), hexagonal_lattice_sum(kid, h, *hexagonal)
    r = np.hypot(gx, gy)
    weight = 1.0 + tensile_eps * (W(kid, r, h) / W(kid, np.array([dx]), h)[0]) ** 4
    return float(np.sum(second * dW(kid, r, h) / r * weight) / norm)


def laminar_mode_factor(kid: int, h: float, dx: float, eta2: float, kx: float,
                        ky: float) -> float:
    """The same sum for the Fourier mode u = cos(kx x) cos(ky y) at a lattice particle where
    u = 1, over the exact Laplacian -(kx^2 + ky^2): the decay rate of that viscous mode is
    factor x the exact one (the Taylor-Green mode: kx = ky = 2 pi / L; laminar_lattice_factor
    is its k -> 0 limit)."""
    gx, gy, weight = _laminar_weights(kid, h, dx, eta2)
    du = 1.0 - np.cos(kx * gx) * np.cos(ky * gy)
    return float(np.sum(weight * du) / -(kx * kx + ky * ky))
