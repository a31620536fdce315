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
:data:`METRIC_COLUMNS` and an ``error`` column), appended and flushed as each run finishes. A
run is identified by the text of its parameter values, so a rerun into the same folder skips the
rows already there. Runs whose scenario is invalid, or that fail on a worker, are recorded with
their error; the other runs are not affected.

This module imports Dask and matplotlib only when a sweep is run, so that ``drillsim --help``
stays fast.
"""

from __future__ import annotations

import csv
import difflib
import io
import itertools
import json
import math
import numbers
import os
import re
import sys
import textwrap
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import click

from drillsim.cli_errors import fail

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from drillsim.scenario import SCHEMA, ScenarioError, load_scenario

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

#: Directory of the shipped sweep files.
SWEEP_DIR = Path(__file__).resolve().parent / "scenario" / "sweeps"

#: Keys a sweep file may have at its top level.
SWEEP_KEYS = ("base", "description", "run_length", "metrics_window", "vary", "set", "metrics",
              "period_of")

#: Results columns whose mean and peak-to-peak are extracted by default.
DEFAULT_METRICS = ("rop_m_per_h", "bit_rpm", "wob_kN", "tob_kNm", "pdm_dp_MPa")

#: Columns after the metrics, in every sweep.csv.
TAIL_COLUMNS = ("period_s", "stalled", "off_bottom", "wall_s", "error")

#: An oscillation whose peak-to-peak (after removing a linear trend) is below this fraction of
#: the signal's magnitude is no oscillation: its period is NaN.
FLAT_TOLERANCE = 1e-6

CSV_NAME = "sweep.csv"


class SweepError(Exception):
    """A sweep file could not be read or is invalid, or a sweep could not start. ``problems``
    holds one line per problem."""

    def __init__(self, problems):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = [str(p) for p in problems]
        super().__init__("\n".join(self.problems))

    def __str__(self):
        return "\n".join(self.problems)


# ---------------------------------------------------------------------------------------------
# The sweep file


def shipped_sweeps() -> list[str]:
    """Names of the shipped sweeps, sorted."""
    return sorted(p.stem for p in SWEEP_DIR.glob("*.toml"))


def _cell(v: Any) -> str:
    """The text of a parameter value in sweep.csv; two runs are the same run when the texts of
    all their parameters are equal (an int and the equal float are the same value)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Real):
        return repr(float(v))
    if isinstance(v, str):
        return v
    return json.dumps(v, sort_keys=True, separators=(",", ":"))


def _num_text(x: float) -> str:
    return f"{x:.6g}"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base scenario, fixed overrides, the grid and what to extract."""
    name: str
    base: str                       # as load_scenario takes it: a shipped name or a file path
    vary: dict                      # key → list of values (the grid is their product, in order)
    run_length: float               # s simulated; 0: steady state only
    metrics_window: float           # s at the end of each run
    fixed: dict = field(default_factory=dict)     # the [set] table: overrides of every run
    metrics: tuple = DEFAULT_METRICS
    period_of: str = "bit_rpm"
    description: str = ""
    path: str | None = None

    @property
    def keys(self) -> tuple:
        return tuple(self.vary)

    @property
    def steady_only(self) -> bool:
        return self.run_length == 0.0

    def runs(self) -> list[dict]:
        """Every grid point as {key: value}, the first key varying slowest."""
        return [dict(zip(self.keys, combo)) for combo in itertools.product(*self.vary.values())]

    def run_id(self, params: dict) -> tuple:
        return tuple(_cell(params[k]) for k in self.keys)

    def columns(self) -> list[str]:
        cols = list(self.keys)
        for m in self.metrics:
            cols += [f"{m}_mean", f"{m}_ptp"]
        return cols + list(TAIL_COLUMNS)

    def scenario(self, params: dict) -> dict:
        """The validated scenario of one run (raises ScenarioError)."""
        return load_scenario(self.base, overrides={**self.fixed, **params})


def _locate(ref) -> Path:
    if isinstance(ref, os.PathLike):
        return Path(ref)
    ref = str(ref)
    if ref.endswith(".toml") or "/" in ref or os.sep in ref:
        return Path(ref)
    if ref in shipped_sweeps():
        return SWEEP_DIR / f"{ref}.toml"
    if Path(ref).is_file():
        return Path(ref)
    close = difflib.get_close_matches(ref, shipped_sweeps(), n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    raise SweepError(f"unknown sweep {ref!r}: not a shipped sweep ({', '.join(shipped_sweeps())}) "
                     f"nor a .toml file{hint}")


def _schema_key(key: str) -> str:
    return re.sub(r"\[\d+\]", "[]", key)


def _flatten(table: dict, leaf: Callable[[str, Any], bool], prefix: str = "") -> dict:
    """{"bit": {"wob_initial": x}} → {"bit.wob_initial": x}: a TOML dotted key written without
    quotes is a nested table. A value is a leaf when its path is a scenario key or when
    leaf(path, value) says so."""
    out = {}
    for k, v in table.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and _schema_key(path) not in SCHEMA and not leaf(path, v):
            out.update(_flatten(v, leaf, path))
        else:
            out[path] = v
    return out


_RANGE_KEYS = ("start", "stop", "num")


def _is_range(v) -> bool:
    return isinstance(v, dict) and bool(v) and set(v) <= set(_RANGE_KEYS)


def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _values(key: str, spec, problems: list, where: str) -> list | None:
    """The values of one vary key: a list, or {start, stop, num} (num evenly spaced values)."""
    label = f'{where}: vary."{key}"'
    if isinstance(spec, dict):
        extra = [k for k in spec if k not in _RANGE_KEYS]
        if extra:
            problems.append(f"{label}: unknown key {extra[0]!r} in a range "
                            "(a range is {start = ..., stop = ..., num = ...})")
            return None
        missing = [k for k in _RANGE_KEYS if k not in spec]
        if missing:
            problems.append(f"{label}: a range needs start, stop and num (missing {', '.join(missing)})")
            return None
        start, stop, num = spec["start"], spec["stop"], spec["num"]
        if not (_real(start) and _real(stop) and math.isfinite(start) and math.isfinite(stop)):
            problems.append(f"{label}: start and stop must be finite numbers")
            return None
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            problems.append(f"{label}: num = {num!r}: must be an integer >= 1")
            return None
        if num == 1:
            return [float(start)]
        import numpy as np
        return [float(x) for x in np.linspace(float(start), float(stop), num)]
    if isinstance(spec, list):
        if not spec:
            problems.append(f"{label}: an empty list")
            return None
        seen = set()
        for v in spec:
            text = _cell(v)
            if text in seen:
                problems.append(f"{label}: the value {text} is listed twice")
                return None
            seen.add(text)
        return list(spec)
    problems.append(f"{label}: must be a list of values or a range {{start = ..., stop = ..., num = ...}}")
    return None


_OVERRIDE_PREFIX = re.compile(r"^override `[^`]*`: ")


def _key_problems(err: ScenarioError) -> list[str]:
    """The problems of a ScenarioError that concern the keys of overrides (not their values)."""
    return [_OVERRIDE_PREFIX.sub("", p) for p in err.problems if p.startswith("override ")]


def load_sweep(name_or_path) -> Sweep:
    """Read and validate a sweep file (a shipped name or a path). Raises SweepError naming every
    problem of the file, one line each: unknown keys, malformed TOML, bad scenario keys in
    ``vary`` or ``set``, a bad ``set`` value or base. A bad *value* in ``vary`` is not a file
    error: the runs with that value are recorded with their error when the sweep runs."""
    path = _locate(name_or_path)
    where = str(path)
    try:
        raw = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise SweepError(f"{where}: no such sweep file") from None
    except IsADirectoryError:
        raise SweepError(f"{where}: is a directory, not a sweep file") from None
    except OSError as exc:
        raise SweepError(f"{where}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise SweepError(f"{where}: malformed TOML: not UTF-8 ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{where}: malformed TOML: {str(exc).splitlines()[0]}") from None

    problems: list[str] = []
    for k in raw:
        if k not in SWEEP_KEYS:
            close = difflib.get_close_matches(k, SWEEP_KEYS, n=1)
            hint = f" (did you mean {close[0]}?)" if close else f" (allowed: {', '.join(SWEEP_KEYS)})"
            problems.append(f"{where}: unknown key {k!r}{hint}")

    base = raw.get("base")
    if base is None:
        problems.append(f"{where}: base: missing (the scenario to sweep, e.g. base = \"paper\")")
    elif not isinstance(base, str):
        problems.append(f"{where}: base = {base!r}: must be a scenario name or a path")
    elif base.endswith(".toml") or "/" in base or os.sep in base:
        base = str(path.parent / base) if not Path(base).is_absolute() else base

    description = raw.get("description", "")
    if not isinstance(description, str):
        problems.append(f"{where}: description must be a string")
        description = ""

    def _seconds(name, default, allow_zero):
        v = raw.get(name, default)
        if v is None:
            problems.append(f"{where}: {name}: missing (s simulated; 0 = steady state only)")
            return None
        if not _real(v) or not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
            problems.append(f"{where}: {name} = {v!r}: must be a finite number "
                            f"{'>= 0' if allow_zero else '> 0'} (seconds)")
            return None
        return float(v)

    run_length = _seconds("run_length", None, True)
    window = None
    if run_length is not None:
        if run_length == 0.0:
            window = 0.0
            if "metrics_window" in raw:
                _seconds("metrics_window", None, True)  # still a number, though unused
        else:
            window = _seconds("metrics_window", run_length, False)
            if window is not None and window > run_length:
                problems.append(f"{where}: metrics_window = {window!r}: longer than run_length = "
                                f"{run_length!r}")
                window = None

    from drillsim.results import RESULT_COLUMNS
    columns = [c for c in RESULT_COLUMNS if c != "time_s"]
    metrics = raw.get("metrics", list(DEFAULT_METRICS))
    if (not isinstance(metrics, list) or not metrics
            or not all(isinstance(m, str) for m in metrics)):
        problems.append(f"{where}: metrics must be a non-empty list of results columns "
                        f"({', '.join(columns)})")
        metrics = list(DEFAULT_METRICS)
    for m in metrics:
        if m not in columns:
            close = difflib.get_close_matches(m, columns, n=1)
            problems.append(f"{where}: metrics: unknown column {m!r}"
                            + (f" (did you mean {close[0]}?)" if close else f" (one of {', '.join(columns)})"))
    if len(set(metrics)) != len(metrics):
        problems.append(f"{where}: metrics: a column is listed twice")
    period_of = raw.get("period_of", "bit_rpm")
    if period_of not in columns:
        problems.append(f"{where}: period_of = {period_of!r}: must be a results column "
                        f"({', '.join(columns)})")

    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        problems.append(f"{where}: set must be a table of scenario keys and values")
        fixed = {}
    fixed = _flatten(fixed, lambda p, v: False)

    vary_raw = raw.get("vary")
    vary: dict = {}
    if vary_raw is None:
        problems.append(f"{where}: vary: missing (the table of scenario keys to vary)")
    elif not isinstance(vary_raw, dict) or not vary_raw:
        problems.append(f"{where}: vary must be a non-empty table of scenario keys")
    else:
        for key, spec in _flatten(vary_raw, lambda p, v: _is_range(v)).items():
            if key in fixed:
                problems.append(f'{where}: vary."{key}": also in [set]')
                continue
            values = _values(key, spec, problems, where)
            if values is not None:
                vary[key] = values

    # the scenario keys: the base and [set] must load; each vary key must be a key the
    # scenario has (its values are checked run by run)
    loads = isinstance(base, str)
    if loads:
        try:
            load_scenario(base)
        except ScenarioError as err:
            problems += [f"{where}: base = {raw['base']!r}: {p}" for p in err.problems]
            loads = False
    if loads:
        try:
            load_scenario(base, overrides=fixed)
        except ScenarioError as err:
            problems += [f"{where}: set: {_OVERRIDE_PREFIX.sub('', p)}" for p in err.problems]
            loads = False
    if loads:
        for key, values in vary.items():
            try:
                load_scenario(base, overrides={**fixed, key: values[0]})
            except ScenarioError as err:
                problems += [f'{where}: vary."{key}": {p}' for p in _key_problems(err)]
    if problems:
        raise SweepError(problems)
    name = path.stem
    return Sweep(name=name, base=base, vary=vary, run_length=run_length, metrics_window=window,
                 fixed=fixed, metrics=tuple(metrics), period_of=period_of,
                 description=description, path=str(path))


# ---------------------------------------------------------------------------------------------
# One run (on a worker)


def dominant_period(t, x) -> float:
    """Period (s) of the strongest spectral line of x(t), uniformly sampled: linear trend
    removed, Hann window, zero-padded ×16, parabolic interpolation of the peak. Only periods up
    to the length of the record are considered (at least one cycle in it). NaN for fewer than 8
    samples or a flat signal (peak-to-peak of the detrended signal below FLAT_TOLERANCE times
    max |x|)."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 8 or not np.all(np.isfinite(x)):
        return math.nan
    dt = (t[-1] - t[0]) / (n - 1)
    if not dt > 0:
        return math.nan
    s = t - t[0]
    y = x - np.polyval(np.polyfit(s, x, 1), s)
    if np.ptp(y) <= FLAT_TOLERANCE * max(float(np.max(np.abs(x))), 1e-300):
        return math.nan
    pad = 16
    spec = np.abs(np.fft.rfft(y * np.hanning(n), pad * n))
    freq = np.fft.rfftfreq(pad * n, dt)
    k0 = pad  # f >= 1/(n dt): at least one cycle in the record
    if len(spec) < k0 + 3:
        return math.nan
    k = int(np.argmax(spec[k0:-1])) + k0
    a, b, c = spec[k - 1], spec[k], spec[k + 1]
    shift = 0.0
    if a > 0 and b > 0 and c > 0:
        la, lb, lc = math.log(a), math.log(b), math.log(c)
        den = la - 2.0 * lb + lc
        if den != 0.0:
            shift = max(-0.5, min(0.5, 0.5 * (la - lc) / den))
    return float(1.0 / (freq[k] + shift * (freq[1] - freq[0])))


def run_metrics(sc: dict, run_length: float, metrics_window: float,
                metrics=DEFAULT_METRICS, period_of: str = "bit_rpm") -> dict:
    """The metrics of one run of the validated scenario sc, in drilling units: for each results
    column c of metrics, ``c_mean`` and ``c_ptp`` over the last metrics_window seconds of a run
    of run_length seconds from the steady state; ``period_s`` (dominant period of period_of in
    the window), ``stalled`` (1 if the bit is stuck on bottom at some output sample of the
    window) and ``off_bottom`` (1 if the bit is off bottom at some sample).

    run_length = 0: the steady state only: the mean is the steady value, peak-to-peak 0, period
    NaN, stalled = 1 when the steady regime is "stalled", off_bottom = 0.
    Raises what the solver raises (SteadyStateError, SolverDiverged, ...)."""
    import numpy as np

    from drillsim.monolithic import Simulation
    from drillsim.results import RESULT_COLUMNS, row_from_output
    from drillsim.solver import layout as L
    from drillsim.steady import steady_state

    index = {c: i for i, c in enumerate(RESULT_COLUMNS)}
    st = steady_state(sc)
    sim = Simulation(sc, steady=st)
    out: dict = {}
    if run_length == 0.0:
        row = row_from_output(sim.last_row)
        for m in metrics:
            out[f"{m}_mean"] = float(row[index[m]])
            out[f"{m}_ptp"] = 0.0
        out["period_s"] = math.nan
        out["stalled"] = 1 if st.point["regime"] == "stalled" else 0
        out["off_bottom"] = 0
        return out
    n_total = max(1, int(round(run_length / sim.dt)))
    n_window = min(n_total, max(1, int(round(metrics_window / sim.dt))))
    every = max(1, min(sim.model.out_every, n_window // 16))
    if n_total > n_window:
        sim.advance(n_total - n_window, out_every=10 ** 12)  # no output before the window
    raw = sim.advance(n_window, out_every=every)
    if len(raw) == 0:
        raw = np.array([sim.last_row])
    rows = np.array([row_from_output(r) for r in raw], dtype=float)
    if not np.all(np.isfinite(rows[:, [index[m] for m in metrics]])):
        raise FloatingPointError("non-finite outputs in the metrics window")
    for m in metrics:
        col = rows[:, index[m]]
        out[f"{m}_mean"] = float(np.mean(col))
        out[f"{m}_ptp"] = float(np.ptp(col))
    out["period_s"] = dominant_period(rows[:, 0], rows[:, index[period_of]])
    diag = raw[:, 1:1 + L.N_DIAG]
    on_bottom = diag[:, L.D_ON_BOTTOM] != 0.0
    out["stalled"] = int(np.any(on_bottom & (diag[:, L.D_BIT_SPEED] <= 0.0)))
    out["off_bottom"] = int(np.any(~on_bottom))
    return out


def _one_line(err: BaseException) -> str:
    text = str(err) if not isinstance(err, ScenarioError) else "; ".join(err.problems)
    text = " ".join(text.split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _task(sc, run_length, metrics_window, metrics, period_of):
    """What a worker runs: (metrics dict or None, error text, wall seconds). Exceptions of the
    run are returned as text, so that one failing run is a row, not a failed sweep."""
    t0 = time.perf_counter()
    try:
        res = run_metrics(sc, run_length, metrics_window, metrics, period_of)
        return res, "", time.perf_counter() - t0
    except Exception as err:  # noqa: BLE001 - any failure of one run is that run's result
        return None, _one_line(err), time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------
# sweep.csv


def _fmt_value(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return "" if v is None else str(v)


class _CsvLog:
    """sweep.csv, appended one row per finished run and flushed (and fsynced) at once."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = path
        self.columns = columns
        self.rows: dict[tuple, dict] = {}   # run id → row (text), the rows already there
        self.foreign = 0                    # rows of other grid points (kept)
        self._existing: list[list[str]] = []
        data = path.read_bytes() if path.exists() else b""
        complete = data[: data.rfind(b"\n") + 1]  # a row cut short by a stop is dropped
        try:
            lines = list(csv.reader(io.StringIO(complete.decode("utf-8"), newline="")))
        except (UnicodeDecodeError, csv.Error) as err:
            raise SweepError(f"{path}: not a sweep table ({_one_line(err)}): use another --out "
                             "folder or remove the file") from None
        if lines and lines[0] != columns:
            raise SweepError(f"{path}: written by a different sweep (its columns are not those of "
                             "this one): use another --out folder or remove the file")
        if len(complete) != len(data):
            with open(path, "r+b") as f:
                f.truncate(len(complete))
        self._file = open(path, "a", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file)
        if lines:
            self._existing = [r for r in lines[1:] if len(r) == len(columns)]
        else:
            self._file.truncate(0)
            self._csv.writerow(columns)
            self._sync()

    def load(self, sweep: Sweep) -> None:
        ids = {sweep.run_id(p) for p in sweep.runs()}
        n = len(sweep.keys)
        for r in self._existing:
            rid = tuple(r[:n])
            if rid in ids:
                self.rows[rid] = dict(zip(self.columns, r))
            else:
                self.foreign += 1

    def _sync(self):
        self._file.flush()
        os.fsync(self._file.fileno())

    def write(self, sweep: Sweep, params: dict, metrics: dict | None, error: str, wall: float) -> dict:
        row = {k: _cell(params[k]) for k in sweep.keys}
        for c in self.columns[len(sweep.keys):]:
            row[c] = ""
        if metrics:
            row.update({k: _fmt_value(v) for k, v in metrics.items() if k in row})
        row["wall_s"] = f"{wall:.4f}"
        row["error"] = error
        self._csv.writerow([row[c] for c in self.columns])
        self._sync()
        self.rows[sweep.run_id(params)] = row
        return row

    def close(self):
        if not self._file.closed:
            self._file.close()


def read_sweep_csv(path) -> list[dict]:
    """sweep.csv → list of rows {column: value}: parameter columns as text, metric columns as
    floats (NaN where empty), ``error`` as text."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return [_typed(r) for r in rows]


def _typed(row: dict) -> dict:
    out = {}
    metric_cols = {"period_s", "stalled", "off_bottom", "wall_s"}
    for k, v in row.items():
        if k in metric_cols or k.endswith("_mean") or k.endswith("_ptp"):
            out[k] = float(v) if v not in ("", None) else math.nan
        else:
            out[k] = v
    return out


# ---------------------------------------------------------------------------------------------
# Running a sweep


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


class _Cluster:
    """A Dask client: on an existing scheduler, or on a LocalCluster started (and closed) here."""

    def __init__(self, scheduler=None, workers=None):
        import logging

        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="10s", set_as_default=False)
            except (OSError, ValueError, TypeError) as err:
                raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {_one_line(err)}") from None
            try:
                self.client.wait_for_workers(1, timeout=30)
            except (TimeoutError, OSError):
                self.client.close()
                raise SweepError(f"the Dask scheduler at {scheduler} has no workers") from None
        else:
            n = workers
            if not n:
                n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster, set_as_default=False)

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def run_sweep(sweep: Sweep | str, out_dir, *, scheduler: str | None = None, workers: int | None = None,
              max_runs: int | None = None, plots: bool = True,
              on_result: Callable[[dict], None] | None = None,
              on_start: Callable[[int, int], None] | None = None) -> SweepResult:
    """Run every grid point of sweep not yet in out_dir/sweep.csv on Dask and append its row.

    scheduler: address of an existing Dask scheduler (tcp://HOST:PORT); default a LocalCluster
    of ``workers`` processes (default: the cores of this machine), one thread each.
    max_runs: run at most this many of the missing grid points (the rest on a later call).
    on_start(planned, already_done) is called once before the runs; on_result(row) after each
    row is written. Plots of the grid's rows go to out_dir (see plot_sweep) unless plots=False.
    Raises SweepError when the sweep cannot start; KeyboardInterrupt leaves the rows written.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = _CsvLog(out / CSV_NAME, sweep.columns())
    cluster = None
    futures: dict = {}
    submitted = executed = lost = 0
    lost_error = ""
    try:
        log.load(sweep)
        grid = sweep.runs()
        pending = [p for p in grid if sweep.run_id(p) not in log.rows]
        skipped = len(grid) - len(pending)
        if max_runs is not None:
            pending = pending[:max(0, max_runs)]
        if on_start is not None:
            on_start(len(grid), skipped)

        def record(params, metrics, error, wall):
            row = log.write(sweep, params, metrics, error, wall)
            if on_result is not None:
                on_result(row)

        args = (sweep.run_length, sweep.metrics_window, tuple(sweep.metrics), sweep.period_of)
        jobs = []
        for params in pending:
            try:
                jobs.append((params, sweep.scenario(params)))
            except ScenarioError as err:  # a bad value of this run: its row says so
                record(params, None, _one_line(err), 0.0)
                executed += 1
        workers_seen = 0
        if jobs:
            from distributed import as_completed

            cluster = _Cluster(scheduler, workers)
            workers_seen = cluster.n_workers
            client = cluster.client

            tag = uuid.uuid4().hex[:12]
            counter = itertools.count()

            def submit(params, sc):
                f = client.submit(_task, sc, *args, pure=False,
                                  key=f"drillsim-sweep-{sweep.name}-{tag}-{next(counter)}")
                futures[f] = params
                return f

            def collect(f):
                nonlocal lost, lost_error
                params = futures.pop(f)
                try:
                    metrics, error, wall = f.result()
                except Exception as err:  # noqa: BLE001 - the worker or the transport failed
                    lost += 1
                    lost_error = lost_error or _one_line(err)
                    return False
                record(params, metrics, error, wall)
                return True

            # the first run alone: it compiles (or loads) the kernels into the numba cache
            # once, and the other workers then load them instead of all writing it at once
            first = submit(*jobs[0])
            for f in as_completed([first], loop=client.loop):
                if collect(f):
                    executed += 1
            queue = as_completed([submit(p, sc) for p, sc in jobs[1:]], loop=client.loop)
            for f in queue:
                if collect(f):
                    executed += 1
            submitted = len(jobs)
    except BaseException:
        if cluster is not None and futures:
            try:
                cluster.client.cancel(list(futures))
            except Exception:  # noqa: BLE001 - closing anyway
                pass
        raise
    finally:
        log.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - t0
    rows = _grid_rows(sweep, out / CSV_NAME)
    failed = sum(1 for r in rows if r.get("error"))
    result = SweepResult(csv_path=str(out / CSV_NAME), planned=len(grid), skipped=skipped,
                         executed=executed, submitted=submitted, failed=failed, lost=lost,
                         lost_error=lost_error, wall_s=wall, workers=workers_seen, rows=rows)
    if plots:
        result.plots = plot_sweep(sweep, rows, out)
    return result


def _grid_rows(sweep: Sweep, csv_path) -> list[dict]:
    """The rows of sweep.csv that belong to the grid, in grid order (the last row of a run wins)."""
    by_id = {}
    for r in read_sweep_csv(csv_path):
        by_id[tuple(r[k] for k in sweep.keys)] = r
    return [by_id[rid] for rid in (sweep.run_id(p) for p in sweep.runs()) if rid in by_id]


# ---------------------------------------------------------------------------------------------
# Plots


def _label(key: str) -> str:
    f = SCHEMA.get(_schema_key(key))
    return f"{key} ({f.unit})" if f is not None and f.unit and f.unit != "1" else key


def _value_text(text: str) -> str:
    try:
        return _num_text(float(text))
    except ValueError:
        return text


def _axis_order(sweep: Sweep, key: str) -> list[str]:
    """The grid values of key as text, sorted numerically when they are numbers."""
    texts = [_cell(v) for v in sweep.vary[key]]
    try:
        return sorted(texts, key=float)
    except ValueError:
        return texts


def plot_sweep(sweep: Sweep, rows: list[dict], out_dir) -> list[str]:
    """The sweep's figures (PNG, matplotlib Agg) in out_dir; returns their paths.

    - ``rop_vs_bit_rpm.png`` when bit.wob_initial is varied: mean ROP against mean bit speed,
      one curve (WOB increasing along it) per combination of the other varied keys — from steady
      states this is the paper's Fig. 8 (sharp and blunt cutters for bit.wear_flat_width).
    - ``map_rop_mean.png`` and, for transient sweeps, ``map_bit_rpm_ptp.png`` when at least two
      keys take two or more values: maps over the first two of them (one panel per combination
      of the other varied keys, at most 12).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out = Path(out_dir)
    paths: list[str] = []
    ok = [r for r in rows if not r.get("error")]
    if not ok:
        return paths
    title = textwrap.shorten(f"{sweep.name}" + (f": {sweep.description}" if sweep.description else ""),
                             110, placeholder="…")
    kind = "steady states" if sweep.steady_only else (
        f"last {sweep.metrics_window:g} s of {sweep.run_length:g} s runs from the steady state")
    blank = "; blank: failed run" if len(ok) < len(rows) else ""

    def groups(exclude):
        others = [k for k in sweep.keys if k not in exclude and len(sweep.vary[k]) > 1]
        combos = list(itertools.product(*[[_cell(v) for v in sweep.vary[k]] for k in others]))
        return others, combos

    wob = "bit.wob_initial"
    if wob in sweep.keys and len(sweep.vary[wob]) > 1 and "rop_m_per_h" in sweep.metrics \
            and "bit_rpm" in sweep.metrics:
        others, combos = groups([wob])
        fig, ax = plt.subplots(figsize=(8, 5.5))
        for combo in combos:
            sel = [r for r in ok if all(r[k] == v for k, v in zip(others, combo))]
            sel.sort(key=lambda r: float(r[wob]))
            if not sel:
                continue
            x = [r["bit_rpm_mean"] for r in sel]
            y = [r["rop_m_per_h_mean"] for r in sel]
            parts = []
            for k, v in zip(others, combo):
                text = f"{k} = {_value_text(v)}"
                if k == "bit.wear_flat_width":
                    text += " (sharp)" if float(v) == 0.0 else " (blunt)"
                parts.append(text)
            line, = ax.plot(x, y, "o-", ms=3.5, lw=1.2, label=", ".join(parts) or None)
            for r in (sel[0], sel[-1]):
                ax.annotate(f"{float(r[wob]) / 1e3:.4g} kN", (r["bit_rpm_mean"], r["rop_m_per_h_mean"]),
                            textcoords="offset points", xytext=(4, 4), fontsize=7, color=line.get_color())
        ax.set_xlabel("bit speed (rpm)")
        ax.set_ylabel("ROP (m/h)")
        ax.set_title(f"{title}\nROP against bit speed as WOB varies ({kind}"
                     f"{'; failed runs left out' if blank else ''})", fontsize=9)
        ax.grid(alpha=0.3)
        if others:
            ax.legend(fontsize=8)
        fig.tight_layout()
        p = out / "rop_vs_bit_rpm.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p))

    axes_keys = [k for k in sweep.keys if len(sweep.vary[k]) > 1][:2]
    if len(axes_keys) == 2:
        kx, ky = axes_keys
        xs, ys = _axis_order(sweep, kx), _axis_order(sweep, ky)
        others, combos = groups(axes_keys)
        maps = [("rop_m_per_h_mean", "mean ROP (m/h)", "map_rop_mean.png")]
        if not sweep.steady_only:
            maps.append(("bit_rpm_ptp", "bit-speed oscillation, peak-to-peak (rpm)", "map_bit_rpm_ptp.png"))
        if len(combos) <= 12:
            for col, what, fname in maps:
                if col not in ok[0]:
                    continue
                ncol = min(3, len(combos))
                nrow = math.ceil(len(combos) / ncol)
                fig, axs = plt.subplots(nrow, ncol, figsize=(5.2 * ncol + 1, 4.2 * nrow + 0.6),
                                        squeeze=False, layout="constrained")
                grids = []
                for combo in combos:
                    z = np.full((len(ys), len(xs)), np.nan)
                    for r in ok:
                        if all(r[k] == v for k, v in zip(others, combo)) and r[kx] in xs and r[ky] in ys:
                            z[ys.index(r[ky]), xs.index(r[kx])] = r[col]
                    grids.append(z)
                finite = [g[np.isfinite(g)] for g in grids]
                vals = np.concatenate(finite) if finite else np.array([])
                vmin, vmax = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
                if vmax == vmin:
                    vmax = vmin + 1.0
                for i, (combo, z) in enumerate(zip(combos, grids)):
                    ax = axs[i // ncol][i % ncol]
                    im = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, z,
                                       vmin=vmin, vmax=vmax, cmap="viridis", shading="flat")
                    if len(xs) <= 12 and len(ys) <= 12:
                        for iy in range(len(ys)):
                            for ix in range(len(xs)):
                                if np.isfinite(z[iy, ix]):
                                    ax.text(ix, iy, f"{z[iy, ix]:.3g}", ha="center", va="center",
                                            fontsize=7, color="w" if z[iy, ix] < 0.5 * (vmin + vmax) else "k")
                    step_x = max(1, math.ceil(len(xs) / 8))
                    step_y = max(1, math.ceil(len(ys) / 12))
                    ax.set_xticks(range(0, len(xs), step_x))
                    ax.set_xticklabels([_value_text(v) for v in xs[::step_x]], fontsize=8,
                                       rotation=30 if len(xs) > 4 else 0)
                    ax.set_yticks(range(0, len(ys), step_y))
                    ax.set_yticklabels([_value_text(v) for v in ys[::step_y]], fontsize=8)
                    ax.set_xlabel(_label(kx))
                    ax.set_ylabel(_label(ky))
                    if others:
                        ax.set_title(", ".join(f"{k} = {_value_text(v)}" for k, v in zip(others, combo)),
                                     fontsize=9)
                for j in range(len(combos), nrow * ncol):
                    axs[j // ncol][j % ncol].axis("off")
                fig.colorbar(im, ax=axs.ravel().tolist(), label=what)
                fig.suptitle(f"{title}\n{what}: {kind}{blank}", fontsize=9)
                p = out / fname
                fig.savefig(p, dpi=110)
                plt.close(fig)
                paths.append(str(p))
    return paths


# ---------------------------------------------------------------------------------------------
# The command


@click.command("sweep", context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("sweep")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output folder: sweep.csv (a row per run, appended as runs finish) and the plots.")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Address of an existing Dask scheduler, e.g. tcp://HOST:8786. "
                   "Default: a LocalCluster on this machine.")
@click.option("--workers", type=click.IntRange(min=1), default=None, metavar="N",
              help="Workers of the LocalCluster, one thread each. Default: the cores of this machine.")
@click.option("--no-plot", is_flag=True, help="Skip the plots.")
def sweep_command(sweep, out_dir, scheduler, workers, no_plot):
    """Run the parameter sweep SWEEP (a shipped name or a TOML file) on Dask.

    A rerun into the same --out folder runs only the grid points not yet in sweep.csv."""
    from tqdm import tqdm

    if scheduler and workers:
        fail("--workers is for the LocalCluster; with --scheduler the cluster has its own workers")
    try:
        sw = load_sweep(sweep)
    except SweepError as err:
        fail(err.problems)
    bar = None

    def on_start(planned, done):
        nonlocal bar
        bar = tqdm(total=planned, initial=done, unit="run", disable=not sys.stderr.isatty(),
                   desc=sw.name)

    def on_result(row):
        bar.update(1)
        if row.get("error"):
            bar.set_postfix_str("last failed: " + row["error"][:60])

    csv_path = os.path.join(out_dir, CSV_NAME)
    try:
        res = run_sweep(sw, out_dir, scheduler=scheduler, workers=workers, plots=False,
                        on_result=on_result, on_start=on_start)
    except SweepError as err:
        if bar is not None:
            bar.close()
        fail(err.problems)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        click.echo(f"interrupted: the finished runs are in {csv_path}; rerun the same command to "
                   "run the others", err=True)
        sys.exit(130)
    if bar is not None:
        bar.close()
    if not no_plot:
        res.plots = plot_sweep(sw, res.rows, out_dir)
    rate = f", {res.runs_per_s:.2f} runs/s" if res.submitted else ""
    on = f" on {res.workers} worker{'s' if res.workers != 1 else ''}" if res.submitted else ""
    click.echo(f"{sw.name}: {res.planned} runs: {res.skipped} already in {CSV_NAME}, {res.executed} run now"
               f"{on} in {res.wall_s:.1f} s wall{rate}; {res.failed} failed → {out_dir}")
    for p in res.plots:
        click.echo(f"  {p}")
    if res.lost:
        raise click.ClickException(
            f"{res.lost} runs did not come back from the workers ({res.lost_error}); the others are "
            f"in {csv_path}: rerun to retry them")
