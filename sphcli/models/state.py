"""Checkpoint states of the models: the checks every `restore_state` shares."""

from __future__ import annotations

import numpy as np


def check_state(mine: dict[str, np.ndarray], state: dict[str, np.ndarray], n: int) -> None:
    """ValueError unless `state` has exactly the entries, shapes and dtypes of `mine` (the
    model's own checkpoint_state()) and its `ids` are a permutation of 0..n-1."""
    if set(state) != set(mine):
        raise ValueError(f"expected state entries {sorted(mine)}, got {sorted(state)}")
    for name, ref in mine.items():
        a = np.asarray(state[name])
        if a.shape != ref.shape or a.dtype != ref.dtype:
            raise ValueError(f"state entry {name}: expected {ref.dtype}{list(ref.shape)}, "
                             f"got {a.dtype}{list(a.shape)}")
    if sorted(np.asarray(state["ids"]).tolist()) != list(range(n)):
        raise ValueError("state entry ids: not a permutation of the particle ids")
