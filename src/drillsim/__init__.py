"""drillsim — drilling-system dynamics with a positive displacement motor.

The model of Tikhonov, Baldenko, Bukashkina & Liapidevskii (2019): compressible mud in pipe and
annulus, axial and torsional drill-string waves, the PDM characteristic, PDC bit–rock interaction
and the drawworks, integrated with a Godunov-type finite-volume scheme.
"""

import hashlib as _hashlib
import os as _os
import sys as _sys


_DIGEST = []


def _source_digest():
    """Hash of the package's sources: numba invalidates a cached kernel only when the file that
    defines it changes, not when a function it inlines from another file does, so the cache
    folder is keyed by the whole package (and so is the on-disk steady-state cache of
    drillsim.steady). Computed once per process, and only when needed."""
    if _DIGEST:
        return _DIGEST[0]
    root = _os.path.dirname(_os.path.abspath(__file__))
    digest = _hashlib.sha256()
    for folder, dirs, files in _os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                path = _os.path.join(folder, name)
                digest.update(_os.path.relpath(path, root).encode())
                with open(path, "rb") as f:
                    digest.update(f.read())
    _DIGEST.append(digest.hexdigest()[:16])
    return _DIGEST[0]


# Compiled kernels are cached per user so that a second process (an FMU instance, a sweep
# worker) loads them instead of recompiling. numba reads NUMBA_CACHE_DIR when it is imported;
# where it was imported first, its configuration is set too, before any kernel is defined
# (else it would cache beside the sources, keyed by file, and keep a caller compiled against
# an older version of a function in another file).
if "NUMBA_CACHE_DIR" not in _os.environ:
    _os.environ["NUMBA_CACHE_DIR"] = _os.path.join(
        _os.path.expanduser("~"), ".cache", "drillsim", "numba", _source_digest())
if "numba" in _sys.modules and not getattr(_sys.modules["numba"].config, "CACHE_DIR", ""):
    _sys.modules["numba"].config.CACHE_DIR = _os.environ["NUMBA_CACHE_DIR"]

__version__ = "0.1.0"
