"""Physics models. Numba kernels are pure functions of arrays and scalars; no I/O here."""
