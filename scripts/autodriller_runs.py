"""Fig. 13 with the fixed brake schedule against each autodriller mode (docs/control.md, "The
autodriller in fig13").

    .venv/bin/python scripts/autodriller_runs.py [--t-end 60] [--figures docs/figures]

Four monolithic runs from the paper's steady state:
- fixed brake: fig13 as shipped, the control torque dropped by 4.5 kN·m at 1 s;
- wob: fig13-autodriller, the WOB estimate's set point raised by 15 kN at 1 s (no brake step);
- differential_pressure: the same step as the motor's differential pressure: the set point goes
  from the steady state's value to the one at the steady state with WOB 37 + 15 = 52 kN;
- rop: likewise for the block speed (the steady ROP at 52 kN).
Printed as markdown: the step's settling time and overshoot on the controlled signal (its 0.5 s
moving mean over 1.6 s, longer than the 1.5 s and 0.57 s modes' periods) up to when the bit first leaves the
bottom or stalls; and over 40–60 s the WOB and bit-speed peak-to-peak, the fraction of samples
off bottom (WOB = 0) and stalled on bottom (bit speed 0), the mean ROP and the mean error of the
controlled signal against its set point. --figures writes autodriller_fig13.png (the four runs
over 0–60 s) and autodriller_fig13_first_15s.png.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from drillsim.monolithic import Simulation
from drillsim.physics.autodriller import MODES, measured_signal
from drillsim.results import RESULT_COLUMNS, row_from_output
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.steady import steady_state

STEP_TIME, WOB_STEP = 1.0, 15e3
MEAN_WINDOW = 1.6   # s: the controlled signal averaged over more than the 1.5 s mode's period
UNITS = {"wob": ("kN", 1e-3), "differential_pressure": ("MPa", 1e-6), "rop": ("m/h", 3600.0)}


def equivalent_set_points():
    """{mode: (before, after)} in SI: each mode's signal at the paper's steady state and at the
    steady state with 15 kN more WOB."""
    out = {}
    for mode in ("wob", "differential_pressure", "rop"):
        values = []
        for wob in (37e3, 37e3 + WOB_STEP):
            st = steady_state(load_scenario("paper", overrides=(f'autodriller.mode="{mode}"', f"bit.wob_initial={wob}")))
            values.append(st.point["autodriller_signal"])
        out[mode] = tuple(values)
    return out


def cases(set_points):
    """{name: (scenario, overrides, mode whose signal is measured)}."""
    out = {"fixed brake": ("fig13", (), "wob")}
    for mode, (before, after) in set_points.items():
        schedule = f"{{time=[0, {STEP_TIME}, {STEP_TIME}], value=[{before!r}, {before!r}, {after!r}]}}"
        out[mode] = ("fig13", ("surface.control_torque_offset=0", f'autodriller.mode="{mode}"',
                               f"autodriller.set_point={schedule}"), mode)
    return out


def run(scenario, overrides, mode, t_end):
    """Results rows (RESULT_COLUMNS) and the mode's signal y(t) (SI) of one run."""
    sc = load_scenario(scenario, overrides=overrides)
    sim = Simulation(sc)
    out = np.vstack([sim.last_row[None, :], sim.advance(int(round(t_end / sim.dt)))])
    rows = np.array([row_from_output(r) for r in out])
    if mode == "wob" and sc["autodriller"]["mode"] != "wob":   # the fixed brake: the rig's estimate
        reference = steady_state(load_scenario("paper", overrides=('autodriller.mode="wob"',))).point[
            "off_bottom_hook_load_N"]
    else:
        reference = sim.model.params[L.P_AD_REFERENCE]
    t, d, b = L.split_row(out.T)
    # the rop mode's reading: the block's travel over the last sample interval (u(0) before)
    lag = int(round(sc["autodriller"]["sample_period"] / (t[1] - t[0])))
    speed = d[L.D_SRP].copy()
    speed[lag:] = (b[L.B_BLOCK, lag:] - b[L.B_BLOCK, :-lag]) / (t[lag:] - t[:-lag])
    y = np.array([measured_signal(MODES[mode], h, p, u, reference)
                  for h, p, u in zip(d[L.D_HOOK], d[L.D_SPP], speed)])
    return rows, y


def moving_mean(x, n):
    c = np.cumsum(np.insert(x, 0, 0.0))
    m = (c[n:] - c[:-n]) / n
    return np.concatenate([np.full(n - 1, np.nan), m])


def metrics(rows, y, before, after, t_end):
    col = {c: i for i, c in enumerate(RESULT_COLUMNS)}
    t = rows[:, 0]
    wob, rpm, rop = rows[:, col["wob_kN"]], rows[:, col["bit_rpm"]], rows[:, col["rop_m_per_h"]]
    after_step = t > STEP_TIME
    lost = after_step & ((wob == 0.0) | (rpm == 0.0))
    t_lost = float(t[np.argmax(lost)]) if lost.any() else t_end
    dt_out = t[1] - t[0]
    mean = moving_mean(y, max(1, int(round(MEAN_WINDOW / dt_out))))
    span = after_step & (t < t_lost)
    step = after - before
    inside = np.abs(mean - after) <= 0.1 * abs(step)
    settle = math.nan
    idx = np.where(span)[0]
    for k in idx:
        if np.all(inside[k:idx[-1] + 1]):
            settle = float(t[k] - STEP_TIME)
            break
    overshoot = float(np.nanmax((mean[span] - after) / step)) * 100.0 if span.any() else math.nan
    late = t >= 40.0
    return {"settling_s": settle, "overshoot_pct": overshoot, "bit_leaves_s": t_lost,
            "wob_ptp_kN": float(np.ptp(wob[late])), "bit_rpm_ptp": float(np.ptp(rpm[late])),
            "off_bottom": float(np.mean(wob[late] == 0.0)), "stalled": float(np.mean((rpm[late] == 0.0) & (wob[late] > 0))),
            "rop_mean_m_h": float(np.mean(rop[late])), "wob_mean_kN": float(np.mean(wob[late])),
            "error_pct": float((np.mean(y[late]) - after) / after * 100.0)}


def figure(results, path, t_max):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    col = {c: i for i, c in enumerate(RESULT_COLUMNS)}
    panels = (("wob_kN", "WOB (kN)"), ("bit_rpm", "bit speed (rpm)"), ("hook_load_kN", "hook load (kN)"),
              ("autodriller_offset_kNm", "autodriller ΔB_wg (kN·m)"))
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 9), sharex=True)
    for name, (rows, _y, _m) in results.items():
        keep = rows[:, 0] <= t_max
        for ax, (c, label) in zip(axes, panels):
            ax.plot(rows[keep, 0], rows[keep, col[c]], lw=0.8, label=name)
            ax.set_ylabel(label)
    axes[0].legend(loc="upper right", fontsize=8, ncol=4)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 13: the fixed brake step against the autodriller's modes (set point +15 kN WOB "
                 "or its equivalent at 1 s)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=60.0)
    parser.add_argument("--figures", type=Path)
    args = parser.parse_args(argv)
    set_points = equivalent_set_points()
    results = {}
    for name, (scenario, overrides, mode) in cases(set_points).items():
        rows, y = run(scenario, overrides, mode, args.t_end)
        before, after = set_points[mode]
        results[name] = (rows, y, metrics(rows, y, before, after, args.t_end))
    print("| brake | controlled signal: before → after | settling (±10 %) | overshoot | bit leaves bottom "
          "or stalls | WOB p-p | bit rpm p-p | off bottom | stalled | mean WOB | mean ROP | mean error |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, (_rows, _y, m) in results.items():
        mode = "wob" if name == "fixed brake" else name
        unit, k = UNITS[mode]
        before, after = set_points[mode]
        settle = "—" if math.isnan(m["settling_s"]) else f"{m['settling_s']:.1f} s"
        print(f"| {name} | {mode} {before * k:.4g} → {after * k:.4g} {unit} | {settle} | {m['overshoot_pct']:.0f} % | "
              f"{m['bit_leaves_s']:.2f} s | {m['wob_ptp_kN']:.0f} kN | {m['bit_rpm_ptp']:.0f} | "
              f"{100 * m['off_bottom']:.0f} % | {100 * m['stalled']:.0f} % | {m['wob_mean_kN']:.1f} kN | "
              f"{m['rop_mean_m_h']:.1f} m/h | {m['error_pct']:+.1f} % |")
    if args.figures:
        args.figures.mkdir(parents=True, exist_ok=True)
        figure(results, args.figures / "autodriller_fig13.png", args.t_end)
        figure(results, args.figures / "autodriller_fig13_first_15s.png", 15.0)


if __name__ == "__main__":
    main()
