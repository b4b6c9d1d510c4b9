"""Physics models. Numba kernels are pure functions of arrays and scalars; no I/O here.

(LLVM's -force-ordered-reductions was set here while the pair sums were per-span scalar
sums: +27 % then. With the lane-structured sums of lanes.py it measured no difference, and
a process-wide LLVM option also reaches a user's own numba code, so it was removed.)
"""

from sphcli.jit_cache import make_numba_cache_process_safe

make_numba_cache_process_safe()  # before any kernel loads or saves (jit_cache.py)
