"""Lane-structured pair sums, shared by the models' gather passes.

A row span of candidates (contiguous in cell order) is visited in chunks of LANES
consecutive slots; the term of lane k of every chunk is added to accumulator k, lanes past
the span's end add 0, and the LANES accumulators are summed in index order at the end
(`lane_total`). The summation order is fixed by the source - not by the compiler, the
vector width or the thread count - and the chunk loop has no loop-carried dependence, so
LLVM's loop vectoriser turns it into plain vector arithmetic with no scalar remainder.

Conditions, each measured (2026-12-13, 1e5 viscous thesis pool, 1 thread):
- 16 lanes: LLVM fully unrolls an 8-trip loop into scalar code before it vectorises
  (no gain); 32 lanes doubled the padding and was slower.
- Chunk loads index a 1-D array with an unsigned index (`np.uint64(j0) + np.uint64(k)`):
  numba's wraparound test for a signed index, or a slice's bounds normalisation, each
  made the loads non-contiguous to LLVM (slices: 27 vs 20 ms for the displacement pass).
- Structure-of-arrays, padded by LANES slots (`padded_rows`): an (n, 2) array's row stride
  is a run-time value, which turns every load into a gather.
- Counters inside the chunk loop in the compute dtype: an int64 counter halves the float32
  vector width.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

LANES = 16
BLOCK = 64  # particles per parallel work item (each item owns its accumulator arrays)
# the first rows of every model's lanes scratch: sorted positions and velocities
ROW_X, ROW_Y, ROW_VX, ROW_VY = 0, 1, 2, 3


def padded_rows(rows: int, n: int, dtype) -> np.ndarray:
    """A zeroed (rows, n + LANES) scratch; the padding slots are read only by masked lanes."""
    return np.zeros((rows, n + LANES), dtype)


@njit(cache=True, inline="always")
def lane_total(acc):
    """Sum of the LANES accumulators in index order."""
    total = acc[0]
    for k in range(1, LANES):
        total += acc[k]
    return total


@njit(cache=True, parallel=True)
def fill_lanes(x, v, lanes):
    """Copy the sorted positions and velocities into rows ROW_X .. ROW_VY of the scratch."""
    for i in prange(x.shape[0]):
        lanes[ROW_X, i] = x[i, 0]
        lanes[ROW_Y, i] = x[i, 1]
        lanes[ROW_VX, i] = v[i, 0]
        lanes[ROW_VY, i] = v[i, 1]
