"""Running a sweep: the grid points not yet in sweep.csv, their scenarios validated here, the
runs sent to Dask workers and each row written as its run comes back."""

from __future__ import annotations

import itertools
import math
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from drillsim.scenario import ScenarioError
from drillsim.sweep.cluster import Cluster
from drillsim.sweep.metrics import run_metrics, run_metrics_ensemble
from drillsim.sweep.spec import CSV_NAME, Sweep, load_sweep, one_line
from drillsim.sweep.table import CsvLog, grid_rows


def run_task(sc, run_length, metrics_window, metrics, period_of):
    """What a worker runs: (metrics dict or None, error text, wall seconds). Exceptions of the
    run are returned as text, so that one failing run is a row, not a failed sweep."""
    t0 = time.perf_counter()
    try:
        res = run_metrics(sc, run_length, metrics_window, metrics, period_of)
        return res, "", time.perf_counter() - t0
    except Exception as err:  # noqa: BLE001 - any failure of one run is that run's result
        return None, one_line(err), time.perf_counter() - t0


def run_ensemble_task(scenarios, run_length, metrics_window, metrics, period_of):
    """What a worker runs for runs that share a grid: [(metrics dict or None, error text, wall
    seconds)] per run, advanced together (solver.ensemble); each run's wall is its share of the
    ensemble's."""
    t0 = time.perf_counter()
    try:
        results = run_metrics_ensemble(scenarios, run_length, metrics_window, metrics, period_of)
    except Exception as err:  # noqa: BLE001 - any failure is every run's result
        results = [(None, one_line(err))] * len(scenarios)
    wall = (time.perf_counter() - t0) / len(scenarios)
    return [(m, e, wall) for m, e in results]


#: doubles in one SIMD register (AVX-512); an ensemble holds a multiple of it
SIMD_WIDTH = 8
#: the runs one ensemble holds (the last of a group the rest): an ensemble's run costs about the
#: same for K = 2 … 32 (docs/performance.md, "Ensembles"), and the smallest multiple of the
#: SIMD width gives the most tasks to spread over the workers
MAX_LANES = SIMD_WIDTH


def pack_jobs(jobs, ensembles=True):
    """The jobs [(params, scenario)] as tasks [[(params, scenario), ...]]: the runs that share a
    grid (solver.ensemble.grid_key) in ensembles of MAX_LANES runs, the others one per task
    (a sweep over the geometry runs them singly). Grid order is kept inside each group."""
    if not ensembles:
        return [[job] for job in jobs]
    from drillsim.solver.ensemble import grid_key
    from drillsim.solver.model import build_model

    groups: dict = {}
    for job in jobs:
        try:
            key = grid_key(build_model(job[1]))
        except Exception:  # noqa: BLE001 - the worker reports the run's error
            key = object()
        groups.setdefault(key, []).append(job)
    tasks = []
    for group in groups.values():
        tasks += [group[i:i + MAX_LANES] for i in range(0, len(group), MAX_LANES)]
    return tasks


@dataclass
class SweepResult:
    """What run_sweep did."""
    csv_path: str
    planned: int            # runs of the grid
    skipped: int            # already in sweep.csv
    executed: int           # recorded by this call (sent to workers + invalid scenarios)
    submitted: int          # sent to workers
    failed: int             # rows of the grid with an error (all of sweep.csv)
    lost: int               # runs that did not come back (worker died): not recorded
    lost_error: str
    wall_s: float
    workers: int
    rows: list = field(default_factory=list)    # the grid's rows (typed), in grid order
    plots: list = field(default_factory=list)

    @property
    def runs_per_s(self) -> float:
        return self.submitted / self.wall_s if self.wall_s > 0 else math.nan


class _Dispatch:
    """The runs of one call on a Dask client: submitted, collected as they finish, each
    recorded through `record`; runs that never come back are counted as lost."""

    def __init__(self, sweep: Sweep, client, record):
        self.sweep = sweep
        self.client = client
        self.record = record
        self.args = (sweep.run_length, sweep.metrics_window, tuple(sweep.metrics), sweep.period_of)
        self.futures: dict = {}
        self.executed = self.lost = 0
        self.lost_error = ""
        self._tag = uuid.uuid4().hex[:12]
        self._counter = itertools.count()

    def submit(self, task, ensemble=None):
        """One task: a single run, or an ensemble of runs that share a grid (ensemble: whether
        to run it as one; default, when it holds more than one run)."""
        key = f"drillsim-sweep-{self.sweep.name}-{self._tag}-{next(self._counter)}"
        if ensemble is None:
            ensemble = len(task) > 1
        if not ensemble:
            f = self.client.submit(run_task, task[0][1], *self.args, pure=False, key=key)
        else:
            f = self.client.submit(run_ensemble_task, [sc for _p, sc in task], *self.args, pure=False,
                                   key=key)
        self.futures[f] = task
        return f

    def collect(self, futures):
        from distributed import as_completed

        for f in as_completed(futures, loop=self.client.loop):
            task = self.futures.pop(f)
            try:
                answer = f.result()
            except Exception as err:  # noqa: BLE001 - the worker or the transport failed
                self.lost += len(task)
                self.lost_error = self.lost_error or one_line(err)
                continue
            answers = answer if isinstance(answer, list) else [answer]
            for (params, _sc), (metrics, error, wall) in zip(task, answers):
                self.record(params, metrics, error, wall)
                self.executed += 1

    def run(self, tasks):
        # one run alone first (as an ensemble of one where ensembles follow): it compiles (or
        # loads) the kernels into the numba cache once, and the other workers then load them
        # instead of all writing it at once
        first, rest = tasks[0], tasks[1:]
        ensemble = len(first) > 1
        if ensemble:
            first, rest = first[:1], [first[1:]] + rest
        self.collect([self.submit(first, ensemble)])
        self.collect([self.submit(task) for task in rest])

    def cancel(self):
        if self.futures:
            try:
                self.client.cancel(list(self.futures))
            except Exception:  # noqa: BLE001 - closing anyway
                pass


def _pending(sweep: Sweep, log: CsvLog, max_runs: int | None) -> tuple:
    """(grid, the grid points not yet in sweep.csv, at most max_runs of them, how many are)."""
    log.load(sweep)
    grid = sweep.runs()
    pending = [p for p in grid if sweep.run_id(p) not in log.rows]
    skipped = len(grid) - len(pending)
    if max_runs is not None:
        pending = pending[:max(0, max_runs)]
    return grid, pending, skipped


def _jobs(sweep: Sweep, pending: list, record) -> tuple:
    """([(params, scenario)] of the pending runs whose scenario is valid, how many were not:
    those are recorded at once with their error)."""
    jobs, invalid = [], 0
    for params in pending:
        try:
            jobs.append((params, sweep.scenario(params)))
        except ScenarioError as err:  # a bad value of this run: its row says so
            record(params, None, one_line(err), 0.0)
            invalid += 1
    return jobs, invalid


def run_sweep(sweep: Sweep | str, out_dir, *, scheduler: str | None = None, workers: int | None = None,
              max_runs: int | None = None, plots: bool = True,
              on_result: Callable[[dict], None] | None = None,
              on_start: Callable[[int, int], None] | None = None, ensembles: bool = True) -> SweepResult:
    """Run every grid point of sweep not yet in out_dir/sweep.csv on Dask and append its row.

    scheduler: address of an existing Dask scheduler (tcp://HOST:PORT); default a LocalCluster
    of ``workers`` processes (default: the cores of this machine), one thread each.
    max_runs: run at most this many of the missing grid points (the rest on a later call).
    ensembles: runs that share a grid advance together, MAX_LANES to a task (solver.ensemble;
    the same rows as single runs, 1.18× faster end to end on the 256-run wob-rpm sweep,
    docs/performance.md "Ensembles"); False: each run alone.
    on_start(planned, already_done) is called once before the runs; on_result(row) after each
    row is written. Plots of the grid's rows go to out_dir (see plot_sweep) unless plots=False.
    Raises SweepError when the sweep cannot start; KeyboardInterrupt leaves the rows written.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = CsvLog(out / CSV_NAME, sweep.columns())
    cluster = dispatch = None
    workers_seen = 0

    def record(params, metrics, error, wall):
        row = log.write(sweep, params, metrics, error, wall)
        if on_result is not None:
            on_result(row)

    try:
        grid, pending, skipped = _pending(sweep, log, max_runs)
        if on_start is not None:
            on_start(len(grid), skipped)
        jobs, invalid = _jobs(sweep, pending, record)
        if jobs:
            cluster = Cluster(scheduler, workers)
            workers_seen = cluster.n_workers
            dispatch = _Dispatch(sweep, cluster.client, record)
            dispatch.run(pack_jobs(jobs, ensembles))
    except BaseException:
        if dispatch is not None:
            dispatch.cancel()
        raise
    finally:
        log.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - t0
    rows = grid_rows(sweep, out / CSV_NAME)
    result = SweepResult(
        csv_path=str(out / CSV_NAME), planned=len(grid), skipped=skipped,
        executed=invalid + (dispatch.executed if dispatch else 0),
        submitted=len(jobs) if dispatch else 0, failed=sum(1 for r in rows if r.get("error")),
        lost=dispatch.lost if dispatch else 0, lost_error=dispatch.lost_error if dispatch else "",
        wall_s=wall, workers=workers_seen, rows=rows)
    if plots:
        from drillsim.sweep.plots import plot_sweep
        result.plots = plot_sweep(sweep, rows, out)
    return result
