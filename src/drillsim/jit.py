"""One decorator for every compiled kernel: cached on disk, numpy error model (no exceptions
for division by zero inside kernels; callers validate inputs before calling)."""

import sys

import numba


def _defer_blas_probe():
    """Keep numba from importing scipy.linalg when it loads its first kernel.

    The first kernel a process compiles or loads from the cache makes numba import its array
    implementations, and numba.np.arraymath probes for BLAS at import time by importing
    scipy.linalg (≈ 0.1–0.2 s, a third of a warm FMU start-up), only to decide later how
    np.convolve / np.correlate of float arrays are lowered. No drillsim kernel uses either.
    Here that probe is answered by an object that runs numba's own probe the first time its
    answer is read, so numba behaves exactly as before for any code that needs it (and scipy is
    then imported there), and a process that never does imports no scipy. Anything unexpected
    (scipy or the arraymath module already imported, a numba without these names) leaves numba
    untouched."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    try:
        from numba.np import linalg as _linalg
        real_ensure_blas = _linalg.ensure_blas
    except (ImportError, AttributeError):
        return

    class _Deferred(ImportError):
        pass

    def _not_now():
        raise _Deferred

    _linalg.ensure_blas = _not_now
    try:
        from numba.np import arraymath
    except _Deferred:  # pragma: no cover - a numba that probes differently
        return
    finally:
        _linalg.ensure_blas = real_ensure_blas
    if getattr(arraymath, "ensure_blas", None) is _not_now:
        arraymath.ensure_blas = real_ensure_blas
    if arraymath.__dict__.get("_HAVE_BLAS") is not False:
        return  # pragma: no cover - the probe did not go through ensure_blas
    if not callable(getattr(arraymath, "_check_blas", None)):  # pragma: no cover - other layout
        try:  # put numba's own answer back, now
            real_ensure_blas()
            arraymath._HAVE_BLAS = True
        except ImportError:
            pass
        return

    class _BlasProbe:
        """numba's `_HAVE_BLAS`, evaluated (and replaced by its value) when first read."""

        def __bool__(self):
            value = arraymath._check_blas()
            arraymath._HAVE_BLAS = value
            return value

    arraymath._HAVE_BLAS = _BlasProbe()


_defer_blas_probe()

jit = numba.njit(cache=True, error_model="numpy", fastmath=False)
# for a kernel that takes many arrays and is called from one place per stage: inlined into its
# caller (numba IR), so that passing its arrays costs no reference counts
jit_inline = numba.njit(cache=True, error_model="numpy", fastmath=False, inline="always")
