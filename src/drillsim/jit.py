"""One decorator for every compiled kernel: cached on disk, numpy error model (no exceptions
for division by zero inside kernels; callers validate inputs before calling)."""

import numba

jit = numba.njit(cache=True, error_model="numpy", fastmath=False)
