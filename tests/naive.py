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
