"""Parameter sweeps: one scenario run over a grid of scenario values, the runs spread over Dask.

A sweep file (TOML, format in docs/sweeps.md) names a base scenario, the keys to vary, the run
length and the window the metrics are taken over::

    base = "paper"
    run_length = 10.0        # s simulated; 0 = steady state only
    metrics_window = 5.0     # s at the end
    [vary]
    "bit.wob_initial" = {start = 30e3, stop = 50e3, num = 3}
    "surface.rotary_speed" = [8.0, 12.0, 16.0]

>>> from drillsim.sweep import load_sweep, run_sweep
>>> sw = load_sweep("fig8")                                   # doctest: +SKIP
>>> result = run_sweep(sw, "out/fig8", workers=2)             # doctest: +SKIP

Every run of the grid becomes one row of ``DIR/sweep.csv`` (its parameter values, the metrics of
:func:`run_metrics` and an ``error`` column), appended and flushed as each run finishes. A run is
identified by the text of its parameter values, so a rerun into the same folder skips the rows
already there. Runs whose scenario is invalid, or that fail on a worker, are recorded with their
error; the other runs are not affected.

One module per role: ``spec`` (the sweep file and :class:`Sweep`), ``metrics`` (one run on a
worker), ``table`` (sweep.csv), ``cluster`` (the Dask client), ``running`` (:func:`run_sweep`),
``plots`` (the figures, in drilling units) and ``command`` (``drillsim sweep``). Dask and
matplotlib are imported only when a sweep is run or drawn, so that ``drillsim --help`` stays fast.
"""

from drillsim.sweep.command import sweep_command
from drillsim.sweep.metrics import dominant_period, run_metrics
from drillsim.sweep.plots import plot_sweep
from drillsim.sweep.running import SweepResult, run_sweep
from drillsim.sweep.spec import (DEFAULT_METRICS, SWEEP_DIR, SWEEP_KEYS, Sweep, SweepError,
                                 load_sweep, shipped_sweeps)
from drillsim.sweep.table import read_sweep_csv

__all__ = [
    "SWEEP_DIR",
    "SWEEP_KEYS",
    "DEFAULT_METRICS",
    "SweepError",
    "Sweep",
    "SweepResult",
    "shipped_sweeps",
    "load_sweep",
    "run_metrics",
    "dominant_period",
    "run_sweep",
    "read_sweep_csv",
    "plot_sweep",
    "sweep_command",
]
