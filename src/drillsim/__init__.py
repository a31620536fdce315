"""drillsim — drilling-system dynamics with a positive displacement motor.

The model of Tikhonov, Baldenko, Bukashkina & Liapidevskii (2019): compressible mud in pipe and
annulus, axial and torsional drill-string waves, the PDM characteristic, PDC bit–rock interaction
and the drawworks, integrated with a Godunov-type finite-volume scheme.
"""

import os as _os

# Compiled kernels are cached per user so that a second process (an FMU instance, a sweep
# worker) loads them instead of recompiling. Set before numba is imported anywhere.
_os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    _os.path.join(_os.path.expanduser("~"), ".cache", "drillsim", "numba"),
)

__version__ = "0.1.0"
