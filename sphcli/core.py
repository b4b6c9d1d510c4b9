"""Plain types passed between the layers (models -> run -> io/render): no behaviour, no
imports beyond numpy, so any layer may use them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Frame:
    """One output frame, particles in id order."""

    step: int
    time: float
    position: np.ndarray  # [N, 2]
    fields: dict[str, np.ndarray]  # name -> [N] or [N, 2]
    observables: dict[str, float]


@dataclass
class Divergence:
    """Why a run stopped as diverged: the step, the criterion and its measured value and
    limit, the particles that crossed it (up to 1000) and the one-line message."""

    step: int
    criterion: str
    value: float
    limit: float
    particle_ids: list[int]
    message: str

    def as_dict(self) -> dict:
        return {"step": self.step, "criterion": self.criterion, "value": self.value,
                "limit": self.limit, "particle_ids": self.particle_ids, "message": self.message}
