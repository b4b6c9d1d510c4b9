"""Normalisation statistics as the LagrangeBench dataset generator computes them.

Fluid particles only, in per-frame displacement units (not divided by dt): v = x[t+1] - x[t],
a = v[t+1] - v[t], v by the minimum image along periodic axes (a particle that crossed a
periodic side moved by v - L round(v / L), as LagrangeBench's periodic displacement). The mean is the average over
every trajectory of all splits of each trajectory's mean over frames and particles; the std
is the square root of the average over trajectories of each trajectory's mean squared
deviation from that overall mean. A std below 1e-7 is replaced by 1.

One pass: a trajectory contributes its mean m_k and variance var_k (about m_k), and
mean_k[(x - M)^2] = var_k + (m_k - M)^2, so the trajectories need not be read twice.
"""

from __future__ import annotations

import numpy as np

STD_FLOOR = 1e-7  # a std below this is replaced by 1 (as the published generator does)


def minimum_image(d: np.ndarray, period) -> np.ndarray:
    """Displacements d [..., dim] mapped to the nearest image along the axes with a
    period L > 0: d - L round(d / L)."""
    if period is None:
        return d
    d = np.array(d, np.float64)
    for k, length in enumerate(period):
        if length > 0:
            d[..., k] -= length * np.round(d[..., k] / length)
    return d


class Statistics:
    """Accumulates per-trajectory moments of fluid velocities and accelerations."""

    def __init__(self, dim: int = 2):
        self.dim = dim
        self._v: list[tuple[np.ndarray, np.ndarray]] = []
        self._a: list[tuple[np.ndarray, np.ndarray]] = []

    def add(self, fluid_positions: np.ndarray, period=None) -> None:
        """One trajectory's fluid positions [T, N, dim] (T >= 3), as stored; `period`: the
        box length along each periodic axis, 0 along the others (None: no periodic axis)."""
        x = np.asarray(fluid_positions, np.float64)
        v = minimum_image(x[1:] - x[:-1], period)
        a = v[1:] - v[:-1]
        for data, acc in ((v, self._v), (a, self._a)):
            m = data.mean(axis=(0, 1))
            var = np.square(data - m).mean(axis=(0, 1))
            acc.append((m, var))

    @staticmethod
    def _combine(parts) -> tuple[list[float], list[float]]:
        means = np.stack([m for m, _ in parts])
        var = np.stack([v for _, v in parts])
        mean = means.mean(axis=0)
        std = np.sqrt((var + np.square(means - mean)).mean(axis=0))
        std = np.where(std < STD_FLOOR, 1.0, std)
        return mean.tolist(), std.tolist()

    def result(self) -> dict[str, list[float]]:
        vm, vs = self._combine(self._v)
        am, as_ = self._combine(self._a)
        return {"vel_mean": vm, "vel_std": vs, "acc_mean": am, "acc_std": as_}
