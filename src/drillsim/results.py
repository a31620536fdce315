"""One results schema for every run: the columns of results.csv (drilling units), a streamed CSV
writer, the run summary and the paper's transient panels."""

import csv
import json
import math
import os

import numpy as np

from drillsim.solver import layout as L

RESULT_COLUMNS = (
    "time_s", "rop_m_per_h", "srp_m_per_h", "hook_load_kN", "wob_kN", "bit_rpm", "stator_rpm",
    "tob_kNm", "motor_flow_rel", "pdm_dp_MPa", "standpipe_pressure_MPa",
    "bottomhole_pressure_MPa", "surface_torque_kNm", "bit_depth_m",
)

RPM = 30.0 / math.pi


def row_from_output(out_row):
    """A results row (RESULT_COLUMNS order) from a stepper output row (t, diag, bstate)."""
    t, d, b = L.split_row(out_row)
    return (
        t,
        d[L.D_ROP] * 3600.0,
        d[L.D_SRP] * 3600.0,
        d[L.D_HOOK] / 1e3,
        d[L.D_WOB] / 1e3,
        d[L.D_BIT_SPEED] * RPM,
        d[L.D_STATOR] * RPM,
        d[L.D_TOB] / 1e3,
        d[L.D_QREL],
        d[L.D_PDM_DP] / 1e6,
        d[L.D_SPP] / 1e6,
        d[L.D_BHP] / 1e6,
        d[L.D_SURF_TORQUE] / 1e3,
        b[L.B_BIT_DEPTH],
    )


class ResultsWriter:
    """results.csv, written row by row and flushed per chunk: an interrupted run keeps its rows."""

    def __init__(self, path):
        self.path = path
        self._file = open(path, "w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(RESULT_COLUMNS)
        self._file.flush()

    def write(self, rows):
        for r in rows:
            self._csv.writerow([repr(float(x)) for x in r])
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self):
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_results(path):
    """results.csv → dict of column name → float array."""
    data = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
    return {name: np.atleast_1d(data[name]) for name in data.dtype.names}


def write_summary(path, summary):
    with open(path, "w") as f:
        json.dump(summary, f, indent=2, default=_jsonable)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")


PANELS = (
    ("ROP, SRP (m/h)", ("rop_m_per_h", "srp_m_per_h")),
    ("Hook load (kN)", ("hook_load_kN",)),
    ("WOB (kN)", ("wob_kN",)),
    ("Bit, stator speed (rpm)", ("bit_rpm", "stator_rpm")),
    ("TOB (kN·m)", ("tob_kNm",)),
    ("Relative motor flow Q̄", ("motor_flow_rel",)),
    ("PDM Δp (MPa)", ("pdm_dp_MPa",)),
    ("Standpipe, bottom-hole pressure (MPa)", ("standpipe_pressure_MPa", "bottomhole_pressure_MPa")),
)


def plot_transients(path, series, title="", others=None, labels=("monolithic", "co-simulated")):
    """The paper's panels in drilling units. series: dict column → array; others: a second set
    drawn dashed on the same axes (for comparisons)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 2, figsize=(12, 12), sharex=True)
    t = series["time_s"]
    for ax, (ylabel, cols) in zip(axes.ravel(), PANELS):
        for c in cols:
            ax.plot(t, series[c], lw=1.0, label=c if others is None else f"{c} ({labels[0]})")
            if others is not None:
                ax.plot(others["time_s"], others[c], lw=1.0, ls="--", label=f"{c} ({labels[1]})")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if len(cols) > 1 or others is not None:
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
