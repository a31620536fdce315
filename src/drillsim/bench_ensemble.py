"""What ensembles (solver.ensemble) buy: run-cell-steps per second per core for K runs advanced
together, and a 256-run sweep's wall time with and without them on the same Dask workers."""

import tempfile
import time
from pathlib import Path

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver.ensemble import Ensemble

ENSEMBLE_SIZES = (1, 8, 16, 32, 64)


def _runs(k):
    """k runs of fig9 with weights on bit from 30 to 50 kN (one steady state each)."""
    return [load_scenario("fig9", overrides={"bit.wob_initial": 30e3 + 20e3 * i / max(1, k - 1)})
            for i in range(k)]


def ensemble_throughput(span, repeat, sizes=ENSEMBLE_SIZES):
    """{K: run-cell-steps per wall second} of K fig9 runs advanced together over `span`
    simulated seconds (after a few warm-up steps; the fastest of `repeat`), and the single run's
    own (Simulation.advance) over the same span, measured alternately with the K = 1 ensemble."""
    scenarios = _runs(max(sizes))
    sims = [Simulation(sc) for sc in scenarios]
    cells = sims[0].model.n_cells
    n = max(1, int(round(span / sims[0].dt)))
    out, single = {}, []
    for k in sizes:
        walls = []
        for _ in range(repeat):
            ensemble = Ensemble([Simulation(sc, steady=s.steady) for sc, s in zip(scenarios[:k], sims)])
            ensemble.advance(6)
            t0 = time.perf_counter()
            ensemble.advance(n)
            walls.append(time.perf_counter() - t0)
            if k == 1:
                sim = Simulation(scenarios[0], steady=sims[0].steady)
                sim.advance(6)
                t0 = time.perf_counter()
                sim.advance(n)
                single.append(time.perf_counter() - t0)
        out[k] = k * cells * n / min(walls)
    single_rate = cells * n / min(single) if single else None
    return out, single_rate


_SWEEP = """
description = "bench: WOB × rotary speed on a {n} × {n} grid, {t:g} s runs"
base = "paper"
run_length = {t!r}
metrics_window = {w!r}
[set]
"formation.intrinsic_energy" = {{ time = [0.0, 0.5, 0.5, 0.6, 0.6], value = [120e6, 120e6, 126e6, 126e6, 120e6] }}
[vary]
"bit.wob_initial" = {{ start = 30e3, stop = 80e3, num = {n} }}
"surface.rotary_speed" = {{ start = 6.0, stop = 16.0, num = {n} }}
"""


def sweep_walls(grid, run_length, workers):
    """(wall s with ensembles, wall s with single runs, runs) of the wob-rpm sweep on a
    grid × grid grid of run_length runs, both on one LocalCluster of `workers` (started first, so
    that neither pays for it), the ensembles first and the single runs after. The steady-state
    cache is off in the workers: each sweep computes its steady states, as a new sweep does."""
    import logging
    import os

    from distributed import LocalCluster

    from drillsim.sweep.running import run_sweep
    from drillsim.sweep.spec import load_sweep

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench-wob-rpm.toml"
        path.write_text(_SWEEP.format(n=grid, t=float(run_length), w=float(run_length) / 2))
        sweep = load_sweep(path)
        saved = os.environ.get("DRILLSIM_STEADY_CACHE")
        os.environ["DRILLSIM_STEADY_CACHE"] = "0"   # the workers inherit it
        try:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
        finally:
            if saved is None:
                os.environ.pop("DRILLSIM_STEADY_CACHE")
            else:
                os.environ["DRILLSIM_STEADY_CACHE"] = saved
        try:
            walls = {}
            for ensembles in (True, False):
                res = run_sweep(sweep, Path(tmp) / f"out-{ensembles}", scheduler=cluster.scheduler_address,
                                plots=False, ensembles=ensembles)
                if res.failed or res.lost:
                    raise RuntimeError(f"bench sweep: {res.failed} runs failed, {res.lost} lost")
                walls[ensembles] = res.wall_s
        finally:
            cluster.close()
    return walls[True], walls[False], grid * grid
