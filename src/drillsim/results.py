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
    "bottomhole_pressure_MPa", "surface_torque_kNm", "bit_depth_m", "top_drive_rpm",
    "top_drive_motor_torque_kNm", "autodriller_offset_kNm",
)

RPM = 30.0 / math.pi

#: Each column as a figure or table names it, in its drilling unit.
COLUMN_LABELS = {
    "time_s": "time (s)", "rop_m_per_h": "ROP (m/h)", "srp_m_per_h": "SRP (m/h)",
    "hook_load_kN": "hook load (kN)", "wob_kN": "WOB (kN)", "bit_rpm": "bit speed (rpm)",
    "stator_rpm": "stator speed (rpm)", "tob_kNm": "TOB (kN·m)", "motor_flow_rel": "motor flow Q̄",
    "pdm_dp_MPa": "PDM Δp (MPa)", "standpipe_pressure_MPa": "standpipe pressure (MPa)",
    "bottomhole_pressure_MPa": "bottom-hole pressure (MPa)",
    "surface_torque_kNm": "surface torque (kN·m)", "bit_depth_m": "bit depth (m)",
    "top_drive_rpm": "top-drive speed (rpm)", "top_drive_motor_torque_kNm": "top-drive motor torque (kN·m)",
    "autodriller_offset_kNm": "autodriller ΔB_wg (kN·m)",
}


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
        d[L.D_TOP_SPEED] * RPM,
        d[L.D_TD_TORQUE] / 1e3,
        b[L.B_AD_OUTPUT] / 1e3,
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


def scenario_title(sc) -> str:
    """A figure title for scenario sc: "NAME: DESCRIPTION", or the description alone when it
    already names the scenario (a derived scenario's "NAME (from BASE)")."""
    name, description = sc["meta"]["name"], sc["meta"]["description"]
    if not description:
        return name
    return description if description.startswith(name) else f"{name}: {description}"


# The paper's panels: each one or two y-axes (the second on the right, for a quantity of
# another magnitude), an axis as (y label, drilling unit, ((column, legend name), ...)).
PANELS = (
    (("ROP (m/h)", "m/h", (("rop_m_per_h", "ROP"),)),  # SRP swings 15× wider in stick-slip
     ("SRP (m/h)", "m/h", (("srp_m_per_h", "SRP"),))),
    (("hook load (kN)", "kN", (("hook_load_kN", "hook load"),)),),
    (("WOB (kN)", "kN", (("wob_kN", "WOB"),)),),
    (("bit, stator speed (rpm)", "rpm", (("bit_rpm", "bit"), ("stator_rpm", "stator"))),),
    (("TOB (kN·m)", "kN·m", (("tob_kNm", "TOB"),)),),
    (("relative motor flow Q̄", "1", (("motor_flow_rel", "Q̄"),)),),
    (("PDM Δp (MPa)", "MPa", (("pdm_dp_MPa", "PDM Δp"),)),),
    (("standpipe pressure (MPa)", "MPa", (("standpipe_pressure_MPa", "standpipe"),)),
     ("bottom-hole pressure (MPa)", "MPa", (("bottomhole_pressure_MPa", "bottom-hole"),))),
)


def _draw_axis(ax, spec, first_colour, series, others, labels):
    """One y-axis of a panel: its columns (and the others' dashed, in the next colour), its
    floor, its label. Returns the next free colour index."""
    from drillsim.plotting import floor_ylim, span_floor

    ylabel, unit, cols = spec
    colour = first_colour
    drawn = []
    for c, name in cols:
        tag = "" if others is None else f" ({labels[0]})"
        ax.plot(series["time_s"], series[c], lw=1.0, color=f"C{colour}", label=name + tag)
        drawn.append(series[c])
        colour += 1
        if others is not None:
            ax.plot(others["time_s"], others[c], lw=1.0, ls="--", color=f"C{colour}",
                    label=f"{name} ({labels[1]})")
            drawn.append(others[c])
            colour += 1
    values = np.concatenate([np.asarray(v, dtype=float) for v in drawn])
    floor_ylim(ax, values, span_floor(values, unit))
    ax.set_ylabel(ylabel)
    return colour


def transients_figure(series, title="", others=None, labels=("monolithic", "co-simulated")):
    """The paper's panels in drilling units as a matplotlib Figure. series: dict column → array;
    others: a second set drawn dashed on the same axes (for comparisons). Each y-axis spans at
    least its floor (drillsim.plotting.span_floor): a run holding its steady state is drawn flat,
    not as its round-off."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 2, figsize=(12, 12), sharex=True)
    for ax, panel in zip(axes.ravel(), PANELS):
        colour = _draw_axis(ax, panel[0], 0, series, others, labels)
        handles, names = ax.get_legend_handles_labels()
        top = ax
        for spec in panel[1:]:  # a label in the colour of its line tells the two axes apart
            twin = top = ax.twinx()
            ax.yaxis.label.set_color("C0")
            twin.yaxis.label.set_color(f"C{colour}")
            colour = _draw_axis(twin, spec, colour, series, others, labels)
            more = twin.get_legend_handles_labels()
            handles, names = handles + more[0], names + more[1]
        ax.grid(alpha=0.3)
        # two axes are told apart by their labels' colours; a legend (on the axes drawn last)
        # for several lines on one axis and for the two runs' line styles
        if (top is ax and len(names) > 1) or others is not None:
            top.legend(handles, names, fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_transients(path, series, title="", others=None, labels=("monolithic", "co-simulated")):
    """transients_figure saved as a PNG at path."""
    import matplotlib.pyplot as plt

    fig = transients_figure(series, title=title, others=others, labels=labels)
    fig.savefig(path, dpi=110)
    plt.close(fig)
