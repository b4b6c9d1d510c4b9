"""Physics models. Numba kernels are pure functions of arrays and scalars; no I/O here."""

import llvmlite.binding as _llvm

# Let LLVM vectorise the pair-span sums with in-order ("strict") reductions: the lanes
# compute the square roots and kernel terms, and the sum still adds one term at a time in
# the scalar order, so results are bit-identical to scalar code (checked with
# `sphcli compare --exact` on thesis.toml in float64 and float32 and on the dam break) -
# unlike fastmath reassociation, which made the last bits depend on the JIT-cache state.
# Measured on the 1e5 viscous pool: 1.26e6 -> 1.60e6 particle-steps/s with 1 thread,
# 2.38e6 -> 2.82e6 with 2 (2026-12-13). The option is process-wide, set before any kernel
# compiles (every kernel module imports this package first).
_llvm.set_option("", "-force-ordered-reductions=true")
