"""The sweep file: its keys, the validated :class:`Sweep` it becomes, and the text of a
parameter value that identifies a run."""

from __future__ import annotations

import difflib
import itertools
import json
import math
import numbers
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from drillsim.scenario import SCHEMA, ScenarioError, load_scenario

#: Directory of the shipped sweep files.
SWEEP_DIR = Path(__file__).resolve().parent.parent / "scenario" / "sweeps"

#: Keys a sweep file may have at its top level.
SWEEP_KEYS = ("base", "description", "run_length", "metrics_window", "vary", "set", "metrics",
              "period_of")

#: Results columns whose mean and peak-to-peak are extracted by default.
DEFAULT_METRICS = ("rop_m_per_h", "bit_rpm", "wob_kN", "tob_kNm", "pdm_dp_MPa")

#: The metric from the linearisation, no time stepping (drillsim.stability): the largest growth
#: rate σ (1/s) of the operating point's modes, one column of that name.
STABILITY_METRIC = "max_growth_rate"

#: Columns after the metrics, in every sweep.csv.
TAIL_COLUMNS = ("period_s", "stalled", "off_bottom", "wall_s", "error")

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


def one_line(err: BaseException) -> str:
    """An exception as one line of text, its type first (a sweep.csv error cell)."""
    text = str(err) if not isinstance(err, ScenarioError) else "; ".join(err.problems)
    text = " ".join(text.split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def shipped_sweeps() -> list[str]:
    """Names of the shipped sweeps, sorted."""
    return sorted(p.stem for p in SWEEP_DIR.glob("*.toml"))


def cell_text(v: Any) -> str:
    """The text of a parameter value in sweep.csv; two runs are the same run when the texts of
    all their parameters are equal (an int and the equal float are the same value)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Real):
        return repr(float(v))
    if isinstance(v, str):
        return v
    return json.dumps(v, sort_keys=True, separators=(",", ":"))


def schema_key(key: str) -> str:
    """The SCHEMA key of a dotted scenario key (list indices as ``[]``)."""
    return re.sub(r"\[\d+\]", "[]", key)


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
        return tuple(cell_text(params[k]) for k in self.keys)

    def columns(self) -> list[str]:
        cols = list(self.keys)
        for m in self.metrics:
            cols += [m] if m == STABILITY_METRIC else [f"{m}_mean", f"{m}_ptp"]
        return cols + list(TAIL_COLUMNS)

    def scenario(self, params: dict) -> dict:
        """The validated scenario of one run (raises ScenarioError)."""
        return load_scenario(self.base, overrides={**self.fixed, **params})


# ---------------------------------------------------------------------------------------------
# Reading and validating a sweep file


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


def _read(path: Path) -> dict:
    where = str(path)
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8"))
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


def _flatten(table: dict, leaf: Callable[[str, Any], bool], prefix: str = "") -> dict:
    """{"bit": {"wob_initial": x}} → {"bit.wob_initial": x}: a TOML dotted key written without
    quotes is a nested table. A value is a leaf when its path is a scenario key or when
    leaf(path, value) says so."""
    out = {}
    for k, v in table.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and schema_key(path) not in SCHEMA and not leaf(path, v):
            out.update(_flatten(v, leaf, path))
        else:
            out[path] = v
    return out


_RANGE_KEYS = ("start", "stop", "num")


def _is_range(v) -> bool:
    return isinstance(v, dict) and bool(v) and set(v) <= set(_RANGE_KEYS)


def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _range_values(label: str, spec: dict, problems: list) -> list | None:
    """{start, stop, num}: num evenly spaced values."""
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


def _values(key: str, spec, problems: list, where: str) -> list | None:
    """The values of one vary key: a list, or {start, stop, num} (num evenly spaced values)."""
    label = f'{where}: vary."{key}"'
    if isinstance(spec, dict):
        return _range_values(label, spec, problems)
    if isinstance(spec, list):
        if not spec:
            problems.append(f"{label}: an empty list")
            return None
        seen = set()
        for v in spec:
            text = cell_text(v)
            if text in seen:
                problems.append(f"{label}: the value {text} is listed twice")
                return None
            seen.add(text)
        return list(spec)
    problems.append(f"{label}: must be a list of values or a range {{start = ..., stop = ..., num = ...}}")
    return None


OVERRIDE_PREFIX = re.compile(r"^override `[^`]*`: ")


def _key_problems(err: ScenarioError) -> list[str]:
    """The problems of a ScenarioError that concern the keys of overrides (not their values)."""
    return [OVERRIDE_PREFIX.sub("", p) for p in err.problems if p.startswith("override ")]


def _check_top_keys(raw: dict, where: str, problems: list) -> None:
    for k in raw:
        if k not in SWEEP_KEYS:
            close = difflib.get_close_matches(k, SWEEP_KEYS, n=1)
            hint = f" (did you mean {close[0]}?)" if close else f" (allowed: {', '.join(SWEEP_KEYS)})"
            problems.append(f"{where}: unknown key {k!r}{hint}")


def _base(raw: dict, path: Path, problems: list):
    """The base scenario as load_scenario takes it (a path relative to the sweep file made
    relative to the working directory); not a string when it is missing or wrong."""
    where = str(path)
    base = raw.get("base")
    if base is None:
        problems.append(f"{where}: base: missing (the scenario to sweep, e.g. base = \"paper\")")
    elif not isinstance(base, str):
        problems.append(f"{where}: base = {base!r}: must be a scenario name or a path")
    elif base.endswith(".toml") or "/" in base or os.sep in base:
        base = str(path.parent / base) if not Path(base).is_absolute() else base
    return base


def _durations(raw: dict, where: str, problems: list) -> tuple:
    """(run_length, metrics_window) in seconds; None where invalid."""
    def seconds(name, default, allow_zero):
        v = raw.get(name, default)
        if v is None:
            problems.append(f"{where}: {name}: missing (s simulated; 0 = steady state only)")
            return None
        if not _real(v) or not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
            problems.append(f"{where}: {name} = {v!r}: must be a finite number "
                            f"{'>= 0' if allow_zero else '> 0'} (seconds)")
            return None
        return float(v)

    run_length = seconds("run_length", None, True)
    window = None
    if run_length is not None:
        if run_length == 0.0:
            window = 0.0
            if "metrics_window" in raw:
                seconds("metrics_window", None, True)  # still a number, though unused
        else:
            window = seconds("metrics_window", run_length, False)
            if window is not None and window > run_length:
                problems.append(f"{where}: metrics_window = {window!r}: longer than run_length = "
                                f"{run_length!r}")
                window = None
    return run_length, window


def _metrics(raw: dict, where: str, problems: list) -> tuple:
    """(metrics, period_of): results columns, and STABILITY_METRIC."""
    from drillsim.results import RESULT_COLUMNS
    columns = [c for c in RESULT_COLUMNS if c != "time_s"] + [STABILITY_METRIC]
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
    if period_of not in columns or period_of == STABILITY_METRIC:
        problems.append(f"{where}: period_of = {period_of!r}: must be a results column "
                        f"({', '.join(columns)})")
    return tuple(metrics), period_of


def _grid(raw: dict, where: str, problems: list) -> tuple:
    """(fixed, vary): the [set] overrides and the values of each [vary] key."""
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
    return fixed, vary


def _check_scenario_keys(raw: dict, base, fixed: dict, vary: dict, where: str, problems: list) -> None:
    """The base and [set] must load; each vary key must be a key the scenario has (its values
    are checked run by run)."""
    if not isinstance(base, str):
        return
    try:
        load_scenario(base)
    except ScenarioError as err:
        problems += [f"{where}: base = {raw['base']!r}: {p}" for p in err.problems]
        return
    try:
        load_scenario(base, overrides=fixed)
    except ScenarioError as err:
        problems += [f"{where}: set: {OVERRIDE_PREFIX.sub('', p)}" for p in err.problems]
        return
    for key, values in vary.items():
        try:
            load_scenario(base, overrides={**fixed, key: values[0]})
        except ScenarioError as err:
            problems += [f'{where}: vary."{key}": {p}' for p in _key_problems(err)]


def load_sweep(name_or_path) -> Sweep:
    """Read and validate a sweep file (a shipped name or a path). Raises SweepError naming every
    problem of the file, one line each: unknown keys, malformed TOML, bad scenario keys in
    ``vary`` or ``set``, a bad ``set`` value or base. A bad *value* in ``vary`` is not a file
    error: the runs with that value are recorded with their error when the sweep runs."""
    path = _locate(name_or_path)
    where = str(path)
    raw = _read(path)
    problems: list[str] = []
    _check_top_keys(raw, where, problems)
    base = _base(raw, path, problems)
    description = raw.get("description", "")
    if not isinstance(description, str):
        problems.append(f"{where}: description must be a string")
        description = ""
    run_length, window = _durations(raw, where, problems)
    metrics, period_of = _metrics(raw, where, problems)
    fixed, vary = _grid(raw, where, problems)
    _check_scenario_keys(raw, base, fixed, vary, where, problems)
    if problems:
        raise SweepError(problems)
    return Sweep(name=path.stem, base=base, vary=vary, run_length=run_length, metrics_window=window,
                 fixed=fixed, metrics=metrics, period_of=period_of,
                 description=description, path=str(path))
