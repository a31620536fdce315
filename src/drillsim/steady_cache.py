"""The on-disk cache of steady states (drillsim.steady.steady_state reads and fills it).

A steady state is a deterministic function of the scenario dict, dt and max_iterations, given
the package's sources and the compiled kernels (Python, numpy, numba and llvmlite versions,
the target CPU numba compiles for). The cache file is named by a hash of all of these and
holds the full key text, compared on reading, so a collision or a stale file can only miss.
It lives in the numba cache folder (NUMBA_CACHE_DIR, which drillsim sets to a per-user folder
keyed by the same source hash unless the user set it): emptying or replacing that folder
empties both caches together. Failed steady states (SteadyStateError) are never stored.
DRILLSIM_STEADY_CACHE=0 turns the cache off; so does NUMBA_DISABLE_JIT (the interpreted
kernels are not bit-identical to the compiled ones). At most _DISK_ENTRIES files are kept.
"""

import hashlib
import json
import os
import pickle
import sys
import threading

import numpy as np

_DISK_FOLDER = "drillsim-steady"
_DISK_ENTRIES = 64
_ENVIRONMENT = []


def _environment():
    if not _ENVIRONMENT:
        import llvmlite
        import llvmlite.binding as llb
        import numba

        import drillsim

        cfg = numba.config
        _ENVIRONMENT.append([
            drillsim._source_digest(), sys.version, sys.platform, np.__version__, numba.__version__,
            llvmlite.__version__, llb.get_process_triple(),
            cfg.CPU_NAME or llb.get_host_cpu_name(), cfg.CPU_FEATURES or llb.get_host_cpu_features().flatten(),
            str(cfg.OPT),
        ])
    return _ENVIRONMENT[0]


def cache_file(sc, dt, max_iterations):
    """(path, key text) of the cache file for these arguments, or None when not cached."""
    folder = os.environ.get("NUMBA_CACHE_DIR")
    if not folder or os.environ.get("DRILLSIM_STEADY_CACHE", "1").strip() in ("0", "false", "no", "off"):
        return None
    import numba
    if numba.config.DISABLE_JIT:
        return None
    try:
        key = json.dumps({"environment": _environment(), "scenario": sc, "dt": dt,
                          "max_iterations": max_iterations}, sort_keys=True)
    except (TypeError, ValueError):  # not a plain JSON-able dict: compute, do not cache
        return None
    name = hashlib.sha256(key.encode()).hexdigest()[:32] + ".pkl"
    return os.path.join(folder, _DISK_FOLDER, name), key


def load(cached, sc, steady_class):
    path, key = cached
    try:
        with open(path, "rb") as f:
            stored_key, st = pickle.load(f)
    except Exception:  # absent, unreadable, truncated, from another version: a miss
        return None
    if stored_key != key or not isinstance(st, steady_class):
        return None
    st.model.scenario = sc  # as a computed one: the caller's own dict
    return st


def store(cached, st):
    path, key = cached
    folder = os.path.dirname(path)
    tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.tmp"
    try:
        os.makedirs(folder, exist_ok=True)
        with open(tmp, "wb") as f:
            pickle.dump((key, st), f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
        entries = [os.path.join(folder, n) for n in os.listdir(folder) if n.endswith(".pkl")]
        if len(entries) > _DISK_ENTRIES:
            entries.sort(key=lambda p: os.stat(p).st_mtime)
            for old in entries[:len(entries) - _DISK_ENTRIES]:
                os.remove(old)
    except Exception:  # read-only or full disk, a concurrent prune: the cache is optional
        try:
            os.remove(tmp)
        except OSError:
            pass
