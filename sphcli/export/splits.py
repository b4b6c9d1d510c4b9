"""Train / valid / test splits by member seed.

The distinct seeds of the usable members are sorted and cut in the given ratio (largest
remainder: each split gets floor(n r_i / sum r) seeds, the seeds left over go to the splits
with the largest fractional parts, train first on ties; a split that would be empty takes one
seed from the largest). Members sharing a seed (a sweep that varies a parameter too) always
land in the same split, so no initial scene is in two splits. Within a split trajectories are
ordered by (seed, run id).
"""

from __future__ import annotations

import math
import re

from sphcli.errors import InputError

SPLITS = ("train", "valid", "test")
_RATIO = re.compile(r"^\s*(\d+)\s*:\s*(\d+)\s*:\s*(\d+)\s*$")


def parse_split(text: str) -> tuple[int, int, int]:
    """"2:1:1" -> (2, 1, 1); every part a positive integer."""
    m = _RATIO.match(text or "")
    parts = tuple(int(g) for g in m.groups()) if m else ()
    if not parts or min(parts) < 1:
        raise InputError(f"--split {text}: expected three positive integers TRAIN:VALID:TEST, "
                         f"such as 2:1:1")
    return parts


def seed_counts(n: int, ratio: tuple[int, int, int]) -> list[int]:
    """How many of n sorted seeds each split gets (each at least 1; needs n >= 3)."""
    total = sum(ratio)
    quotas = [n * r / total for r in ratio]
    counts = [math.floor(q) for q in quotas]
    order = sorted(range(3), key=lambda i: (-(quotas[i] - counts[i]), i))
    for i in order[: n - sum(counts)]:
        counts[i] += 1
    for i in range(3):
        if counts[i] == 0:
            donor = max(range(3), key=lambda j: (counts[j], -j))
            counts[donor] -= 1
            counts[i] += 1
    return counts


def split_by_seed(members: list, ratio: tuple[int, int, int]) -> dict[str, list]:
    """{"train": [...], "valid": [...], "test": [...]} of members (objects with .seed and
    .run_id)."""
    seeds = sorted({m.seed for m in members})
    if len(seeds) < 3:
        raise InputError(f"--split {':'.join(map(str, ratio))}: needs at least 3 distinct seeds "
                         f"among the usable members (one per split), got {len(seeds)}")
    counts = seed_counts(len(seeds), ratio)
    bounds = [0, counts[0], counts[0] + counts[1], len(seeds)]
    where = {}
    for k, name in enumerate(SPLITS):
        for s in seeds[bounds[k]:bounds[k + 1]]:
            where[s] = name
    out: dict[str, list] = {name: [] for name in SPLITS}
    for m in sorted(members, key=lambda m: (m.seed, m.run_id)):
        out[where[m.seed]].append(m)
    return out
