"""Physics models. Numba kernels are pure functions of arrays and scalars; no I/O here.

(LLVM's -force-ordered-reductions was set here while the pair sums were per-span scalar
sums: +27 % then. With the lane-structured sums of lanes.py it measured no difference, and
a process-wide LLVM option also reaches a user's own numba code, so it was removed.)
"""
