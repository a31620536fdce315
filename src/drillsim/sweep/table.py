"""sweep.csv: one row per finished run, appended and flushed as the run comes back, read back
as typed rows."""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from drillsim.sweep.spec import Sweep, SweepError, cell_text, one_line


def _fmt_value(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return "" if v is None else str(v)


class CsvLog:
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
            raise SweepError(f"{path}: not a sweep table ({one_line(err)}): use another --out "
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
        row = {k: cell_text(params[k]) for k in sweep.keys}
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



def grid_rows(sweep: Sweep, csv_path) -> list[dict]:
    """The rows of sweep.csv that belong to the grid, in grid order (the last row of a run wins)."""
    by_id = {}
    for r in read_sweep_csv(csv_path):
        by_id[tuple(r[k] for k in sweep.keys)] = r
    return [by_id[rid] for rid in (sweep.run_id(p) for p in sweep.runs()) if rid in by_id]
