"""Slow, obviously-correct reference versions of the fast kernels (the test oracle)."""

import numpy as np


def neighbours_brute_force(x: np.ndarray, radius: float) -> list[set[int]]:
    """All j != i with |x_j - x_i| < radius, by checking every pair."""
    n = x.shape[0]
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    return [set(np.nonzero((d2[i] < radius * radius) & (np.arange(n) != i))[0].tolist())
            for i in range(n)]


def densities_pairwise(x: np.ndarray, radius: float, rest: float, k: float, kn: float):
    """rho_i = sum_j q^2, rho_near_i = sum_j q^3 with q = 1 - d/r over all pairs j != i."""
    n = x.shape[0]
    rho = np.zeros(n)
    rhon = np.zeros(n)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            d = np.hypot(*(x[j] - x[i]))
            if d < radius:
                q = 1.0 - d / radius
                rho[i] += q * q
                rhon[i] += q ** 3
    return rho, rhon, k * (rho - rest), kn * rhon


def spiky_value(r: np.ndarray, h: float) -> np.ndarray:
    """Mueller 2003 spiky kernel in 2D with radius R = 2h: 10 / (pi R^5) (R - r)^3
    (its gradient is what the poly6_spiky kernel uses for pressure)."""
    big_r = 2.0 * h
    return np.where(r < big_r, 10.0 / (np.pi * big_r**5) * (big_r - r) ** 3, 0.0)


def summation_density(x: np.ndarray, xw: np.ndarray, mass: float, w_of_r) -> np.ndarray:
    """rho_i = m sum_j W(|x_i - x_j|) over every fluid and wall particle (self included)."""
    pts = np.concatenate([x, xw])
    d = np.sqrt(((x[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    return mass * w_of_r(d.ravel()).reshape(d.shape).sum(1)
