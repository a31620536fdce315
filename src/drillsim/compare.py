"""Monolithic against co-simulated: the same scenario through the one-loop solver and through
the four FMUs (or a system file holding them, e.g. with the surface controls), with per-output
differences.

nRMS of an output = RMS(co-simulated − monolithic) / RMS(monolithic − its initial value), over
the output rows of the run (every 0.01 s); max_abs = the largest |co-simulated − monolithic|, in
the column's drilling unit. A column whose monolithic signal never leaves its initial value has
nRMS null.

The monolithic run's own round-off floor: the same run started from its steady state with every
state value multiplied by (1 + 1e-14 ζ), ζ standard normal (two seeds, the larger difference per
output kept). A co-simulation that is the monolithic scheme differs from it by round-off, and
where the run enters stick-slip round-off grows by orders of magnitude within seconds (Fig. 9
after ≈ 16 s, docs/cosimulation.md), so that floor — not zero — is what its nRMS is measured
against.
"""

import math
import time

import numpy as np

from drillsim.cosim.coordinator import CosimError, cosimulate
from drillsim.monolithic import Simulation
from drillsim.results import RESULT_COLUMNS, row_from_output

KEY_OUTPUTS = ("rop_m_per_h", "wob_kN", "tob_kNm", "bit_rpm", "stator_rpm", "pdm_dp_MPa",
               "hook_load_kN", "standpipe_pressure_MPa")


def _rows(sim, t_end):
    """Results rows of `sim` from its current state (the first row) to t_end."""
    first = row_from_output(sim.last_row)
    out = sim.advance(int(round(t_end / sim.dt)))
    return np.array([first] + [row_from_output(r) for r in out])


def monolithic_rows(sc, t_end):
    t0 = time.perf_counter()
    sim = Simulation(sc)
    rows = _rows(sim, t_end)
    return rows, time.perf_counter() - t0, sim.dt


def differences(mono, cosim):
    """{column: {"nrms", "max_abs"}} with the co-simulated rows interpolated onto the monolithic
    times (they coincide when the communication step divides the output interval)."""
    result = {}
    for j, name in enumerate(RESULT_COLUMNS[1:], start=1):
        got = np.interp(mono[:, 0], cosim[:, 0], cosim[:, j])
        diff = got - mono[:, j]
        dev = np.sqrt(np.mean((mono[:, j] - mono[0, j]) ** 2))
        rms = float(np.sqrt(np.mean(diff ** 2)))
        result[name] = {"nrms": rms / dev if dev > 0 else None, "max_abs": float(np.max(np.abs(diff)))}
    return result


def observed_order(steps, errors):
    """Least-squares slope of log(error) against log(step)."""
    h = np.log(np.asarray(steps, dtype=float))
    e = np.log(np.asarray(errors, dtype=float))
    return float(np.polyfit(h, e, 1)[0])


def fmu_parameters(overrides):
    """`--set` overrides as FMU parameter values (list indices in FMI's structured form)."""
    import re

    from drillsim.scenario.loader import _parse_value

    params = {}
    for text in overrides:
        key, _, value = text.partition("=")
        name = re.sub(r"\.(\d+)(?=\.|$)", r"[\1]", key.strip())
        params[name] = _parse_value(value)  # the loader's reading of a --set value (tomllib or tomli)
    return params


#: A surface control a scenario switches on, and the FMU a system must hold to run it.
CONTROL_FMUS = {"top_drive": ("mode", "prescribed", "TopDrive"), "autodriller": ("mode", "off", "Autodriller")}


def system_models(ssd_path):
    """The model identifiers of a system file's components."""
    from drillsim.cosim.ssp import component_models, read_system

    desc = read_system(ssd_path)
    try:
        return set(component_models(desc).values())
    finally:
        desc.close()


def refuse_missing_controls(sc, models, ssd_path):
    """A scenario whose top drive or autodriller is on, against a system without that FMU, would
    compare two different systems: refused, naming the key and a system that holds it."""
    for table, (key, off, fmu) in CONTROL_FMUS.items():
        value = sc[table][key]
        if value != off and fmu not in models:
            raise CosimError(f"{table}.{key} = {value!r}: {ssd_path} has no {fmu} FMU, so its co-simulation would "
                             f"leave it out; compare with --system models/DrillingSystemControlled.ssd (the drilling "
                             f"FMUs, Autodriller and TopDrive), or with {table}.{key} = {off!r}")


ROUNDOFF_RELATIVE = 1e-14
ROUNDOFF_SEEDS = (1, 2)


def roundoff_floor(sc, t_end, mono, *, relative=ROUNDOFF_RELATIVE, seeds=ROUNDOFF_SEEDS):
    """{column: {"nrms", "max_abs"}}: how far the monolithic run moves from `mono` when its
    initial state is perturbed by `relative` round-off (the largest over `seeds`)."""
    floor = None
    for seed in seeds:
        sim = Simulation(sc)
        noise = np.random.default_rng(seed).standard_normal(sim.U.shape)
        sim.U *= 1.0 + relative * noise
        d = differences(mono, _rows(sim, t_end))
        if floor is None:
            floor = d
            continue
        for name, v in d.items():
            f = floor[name]
            f["max_abs"] = max(f["max_abs"], v["max_abs"])
            if v["nrms"] is not None and (f["nrms"] is None or v["nrms"] > f["nrms"]):
                f["nrms"] = v["nrms"]
    return floor


def compare(scenario, sc, *, ssd_path, t_end, steps, algorithm="gauss-seidel", extrapolation="linear",
            overrides=(), roundoff=True, models=None):
    """Run scenario sc (loaded from `scenario` with `overrides`) monolithic once and co-simulated
    once per communication step. Returns (mono rows, [cosim rows per step], [result per step]);
    with roundoff, every result also carries the monolithic run's round-off floor
    ("roundoff_floor", the same for every step). `models`: the model identifiers of the system's
    components, when the caller has read them."""
    refuse_missing_controls(sc, system_models(ssd_path) if models is None else models, ssd_path)
    mono, wall_mono, _dt = monolithic_rows(sc, t_end)
    floor = roundoff_floor(sc, t_end, mono) if roundoff else None
    runs, results = [], []
    for h in steps:
        rows = []
        summary = cosimulate(ssd_path, scenario=scenario, t_end=t_end, step=h, algorithm=algorithm,
                             extrapolation=extrapolation, parameters=fmu_parameters(overrides),
                             output_interval=sc["numerics"]["output_interval"], on_rows=rows.extend)
        rows = np.array(rows)
        runs.append(rows)
        results.append({"step_s": summary["step_s"], "wall_monolithic_s": wall_mono,
                        "wall_cosim_s": summary["wall_time_s"], "algorithm": algorithm,
                        "extrapolation": extrapolation,
                        "outputs": differences(mono, rows)})
        if floor is not None:
            results[-1]["roundoff_floor"] = floor
    return mono, runs, results


def summary_error(result):
    """One number per run for the convergence study: the median nRMS of the key outputs."""
    values = [result["outputs"][k]["nrms"] for k in KEY_OUTPUTS if result["outputs"][k]["nrms"] is not None]
    return float(np.median(values)) if values else math.nan


ROUNDOFF_BAND = "monolithic round-off floor"


def differences_figure(mono, cosim, title="", floor=None):
    """co-simulated − monolithic of the key outputs against time, in drilling units, as a
    matplotlib Figure. floor: the monolithic run's round-off floor (roundoff_floor): each panel
    spans at least ± its largest difference and shades it, so that a co-simulation within
    round-off reads as such. Without it a panel spans at least ± 1e-12 of the output's magnitude
    (double-precision round-off)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drillsim.plotting import floor_ylim
    from drillsim.results import COLUMN_LABELS

    fig, axes = plt.subplots(4, 2, figsize=(12, 11), sharex=True)
    t = mono[:, 0]
    for ax, name in zip(axes.ravel(), KEY_OUTPUTS):
        j = RESULT_COLUMNS.index(name)
        diff = np.interp(t, cosim[:, 0], cosim[:, j]) - mono[:, j]
        ax.plot(t, diff, lw=0.8, label="co-simulated − monolithic")
        if floor is not None:
            band = floor[name]["max_abs"]
            ax.axhspan(-band, band, color="0.85", zorder=0, label=ROUNDOFF_BAND)
        else:
            band = 1e-12 * float(np.max(np.abs(mono[:, j])))
        floor_ylim(ax, diff, 2.0 * band, symmetric=True)
        ax.set_ylabel(f"Δ {COLUMN_LABELS[name]}")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper left")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title or "co-simulated − monolithic")
    fig.tight_layout()
    return fig


def plot_differences(path, mono, cosim, title="", floor=None):
    """differences_figure saved as a PNG at path."""
    import matplotlib.pyplot as plt

    fig = differences_figure(mono, cosim, title=title, floor=floor)
    fig.savefig(path, dpi=110)
    plt.close(fig)
