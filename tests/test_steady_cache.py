"""The on-disk steady-state cache and the deferred BLAS probe: a cached steady state is the
computed one bit for bit, a stale, corrupt or foreign file is a miss, failures are not stored,
and a fresh process starts without scipy while numba's own BLAS-backed code still works."""

import os
import subprocess
import sys

import numpy as np
import pytest

from drillsim import steady_cache
from drillsim.scenario import load_scenario
from drillsim.steady import SteadyStateError, steady_state


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("DRILLSIM_STEADY_CACHE", raising=False)
    return tmp_path / steady_cache._DISK_FOLDER


def _same(a, b):
    for name in ("U", "rho", "bstate", "inputs"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.point == b.point
    assert np.array_equal(a.model.cells, b.model.cells) and np.array_equal(a.model.params, b.model.params)


def test_a_cached_steady_state_is_the_computed_one(cache_dir, monkeypatch):
    sc = load_scenario("fig9")
    first = steady_state(sc)
    assert len(list(cache_dir.glob("*.pkl"))) == 1
    again = steady_state(sc)          # read back from the file
    monkeypatch.setenv("DRILLSIM_STEADY_CACHE", "0")
    computed = steady_state(sc)       # computed afresh
    _same(first, again)
    _same(computed, again)
    assert again.model.scenario is sc


def test_off_switch_writes_nothing(cache_dir, monkeypatch):
    monkeypatch.setenv("DRILLSIM_STEADY_CACHE", "off")
    steady_state(load_scenario("paper"))
    assert not cache_dir.exists()


def test_another_scenario_or_step_is_another_entry(cache_dir):
    steady_state(load_scenario("paper"))
    steady_state(load_scenario("paper", ["mud.density=1250"]))
    steady_state(load_scenario("paper"), dt=1.0 / 1200.0)
    assert len(list(cache_dir.glob("*.pkl"))) == 3


def test_corrupt_or_foreign_file_is_a_miss(cache_dir):
    sc = load_scenario("paper")
    computed = steady_state(sc)
    (path,) = cache_dir.glob("*.pkl")
    path.write_bytes(b"not a pickle")
    _same(steady_state(sc), computed)
    # a file under this name whose stored key differs (a hash collision, a stale layout)
    import pickle
    path.write_bytes(pickle.dumps(("another key", computed)))
    _same(steady_state(sc), computed)
    assert pickle.loads(path.read_bytes())[0] != "another key"  # rewritten with the right key


def test_failures_are_not_stored(cache_dir):
    with pytest.raises(SteadyStateError, match="no steady circulation: in the annulus at "):
        steady_state(load_scenario("paper", ["mud.yield_stress=8e5"]))
    assert not list(cache_dir.glob("*.pkl")) if cache_dir.exists() else True


def test_the_folder_is_pruned(cache_dir, monkeypatch):
    monkeypatch.setattr(steady_cache, "_DISK_ENTRIES", 2)
    for density in (1200, 1210, 1220, 1230):
        steady_state(load_scenario("paper", [f"mud.density={density}"]))
    assert len(list(cache_dir.glob("*.pkl"))) == 2


_PROBE = """
import sys
import numba, numpy as np
from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
sim = Simulation(load_scenario("fig9"))
sim.advance(3)
print("scipy imported by the run:", "scipy.linalg" in sys.modules)
@numba.njit
def conv(a, b):
    return np.convolve(a, b)
print("convolve:", conv(np.array([1.0, 2.0]), np.array([1.0, 1.0])).tolist())
"""


def test_a_run_imports_no_scipy_and_numba_keeps_its_blas_paths(tmp_path):
    env = dict(os.environ, DRILLSIM_STEADY_CACHE="0")
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "scipy imported by the run: False" in out.stdout
    assert "convolve: [1.0, 3.0, 2.0]" in out.stdout
