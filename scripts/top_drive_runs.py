"""Fig. 9 and Fig. 13 with three tops of the string, run against the linear analysis
(docs/control.md, "The three tops in the runs").

    .venv/bin/python scripts/top_drive_runs.py --out out/top-drive-runs [--figures docs/figures]

For each of fig9 and fig13 and each top — the prescribed speed (rotary table), a stiff PI drive
(k_p = k_i = 10⁶) and the impedance-matching drive (the scenario's defaults) — this runs
`drillsim run CASE --set … --t-end 60 --out OUT/CASE_TOP` (skipped when OUT/CASE_TOP/results.csv
already holds 60 s) and prints, as markdown:

- the linear prediction (drillsim.stability.stability_report, the Python API of
  `drillsim stability`) about the point the run oscillates about: fig9 after the hardening
  (`paper --set formation.intrinsic_energy=180e6`), fig13 at the WOB the drawworks step leads to
  (docs/model.md R10: the hook load falls by 4.5 kN·m / r_w = 13.8 kN, which goes to the bit:
  `paper --set bit.wob_initial=50846`); σ of the 3 s, 1.5 s and 0.57 s modes and their energy
  shares; beside them the largest σ at the run's initial steady state (`drillsim stability CASE`,
  the paper's point for both);
- the growth fitted from the run's first 15 s, two ways, over t = 2 s … t_fit, t_fit = 15 s or
  1 s before the bit first leaves the bottom or stalls, if earlier (the run is no longer linear
  after that):
  * envelope: the bit-speed oscillation's amplitude, half the peak-to-peak of bit_rpm after
    removing its linear trend, in windows of 1.6 s (longer than the 1.5 s mode's period) every
    0.2 s; σ_env is the slope of a least-squares line through ln(amplitude) against the windows'
    centres. One number: the growth of whatever dominates the oscillation;
  * matrix pencil (drillsim.modal.pencil, Hua–Sarkar, bit_rpm resampled every 0.05 s, order 30):
    the σ of the strongest pole within ±8 % of each predicted period;
- over 40–60 s: bit-speed peak-to-peak (rpm), the fraction of the output samples the bit is off
  bottom (WOB = 0: results.csv writes an exact 0) and stalled on bottom (bit speed = 0), mean ROP.

A third table: which boundary the growing modes need. At the paper's point, with the prescribed
top and with the impedance drive, the four least damped modes of the coupled lines
(drillsim.modal.coupled_line_stability, the band and grids of drillsim stability) with one of the
linearisation's boundaries of the string's top changed: the drum's top held (top_axial="fixed"),
the pump made a pressure source (top_pipe="open"), no pressure end force on the string's top
(shoulders={"joints", "bit"}), none anywhere (shoulders=False), and a drum ten times heavier
(drawworks.drum_inertia = 6000 kg·m², a scenario value). Analysis options, not the model:
they say where the modes' loop closes.

--figures DIR writes DIR/top_drive_runs_<case>.png (the three tops over the first 20 s: bit
speed, the bit-speed envelope on a log scale with the fitted and predicted growth, top-drive speed,
surface torque) and copies the impedance runs' transients.png to
DIR/top_drive_<case>_impedance_transients.png (the prescribed runs' are docs/figures/fig9_ and
fig13_transients.png, bit for bit; the stiff PI's look the same).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np

CASES = ("fig9", "fig13")
TOPS = {
    "prescribed": ("top_drive.mode=prescribed",),
    "stiff_pi": ("top_drive.mode=pi", "top_drive.kp=1e6", "top_drive.ki=1e6"),
    "impedance": ("top_drive.mode=impedance",),
}
TOP_LABELS = {"prescribed": "prescribed speed", "stiff_pi": "stiff PI (k_p = k_i = 10⁶)",
              "impedance": "impedance (defaults)"}
#: The operating point each run oscillates about, for the linear analysis: fig9 after the
#: hardening; fig13 at 37 kN + 4.5 kN·m / 0.325 m of WOB (docs/model.md R10).
POINTS = {"fig9": ("paper", ("formation.intrinsic_energy=180e6",)),
          "fig13": ("paper", (f"bit.wob_initial={37e3 + 4500.0 / 0.325:.0f}",))}
PERIODS = (3.05, 1.505, 0.568)        # s: the 3 s pair's growing branch, the 1.5 s and 0.57 s modes
T_END = 60.0
FIT_START, FIT_END = 2.0, 15.0
ENV_WINDOW, ENV_STEP = 1.6, 0.2
WINDOW = (40.0, 60.0)
TORQUE_LIMIT_KNM = 50.0               # the schema's top_drive.torque_limit, kN·m


def read(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def run_case(case, top, out):
    folder = os.path.join(out, f"{case}_{top}")
    csv = os.path.join(folder, "results.csv")
    if os.path.exists(csv):
        try:
            if read(csv)["time_s"][-1] >= T_END - 1e-6 and os.path.exists(os.path.join(folder, "transients.png")):
                return folder
        except (ValueError, IndexError):
            pass
    cmd = [sys.executable, "-m", "drillsim.cli", "run", case]
    for s in TOPS[top]:
        cmd += ["--set", s]
    from drillsim.scenario import load_scenario
    description = load_scenario(case)["meta"]["description"]
    cmd += ["--set", f"meta.description={description}; top: {TOP_LABELS[top]}"]
    cmd += ["--t-end", f"{T_END:g}", "--out", folder]
    print("$ drillsim " + " ".join(cmd[3:]), file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)
    return folder


def predicted(case, top):
    from drillsim.scenario import load_scenario
    from drillsim.stability import stability_report

    base, point = POINTS[case]
    sc = load_scenario(base, overrides=point + TOPS[top])
    rep = stability_report(sc, n_modes=6)
    rep["initial_max_growth_rate_per_s"] = stability_report(
        load_scenario(case, overrides=TOPS[top]), n_modes=1)["max_growth_rate_per_s"]
    modes = {}
    for p in PERIODS:
        near = [m for m in rep["modes"] if abs(m["period_s"] / p - 1.0) < 0.08]
        modes[p] = max(near, key=lambda m: m["growth_rate_per_s"]) if near else None
    return rep, modes


def nonlinear_from(d):
    """The first time after the start the bit is off bottom or stalled (inf: never)."""
    bad = (d["wob_kN"] <= 0.0) | (d["bit_rpm"] <= 0.0)
    return float(d["time_s"][np.argmax(bad)]) if bad.any() else math.inf


def envelope_growth(t, x, t0, t1):
    centres, amps = [], []
    a = t0
    while a + ENV_WINDOW <= t1 + 1e-9:
        m = (t >= a) & (t < a + ENV_WINDOW)
        y = x[m] - np.polyval(np.polyfit(t[m], x[m], 1), t[m])
        centres.append(a + 0.5 * ENV_WINDOW)
        amps.append(0.5 * np.ptp(y))
        a += ENV_STEP
    centres, amps = np.array(centres), np.array(amps)
    slope, _ = np.polyfit(centres, np.log(amps), 1)
    return float(slope), centres, amps


def pencil_growth(t, x, t0, t1):
    from drillsim.modal.pencil import matrix_pencil

    poles = matrix_pencil(t, x, t0=t0, t1=t1, dt=0.05, order=30)
    out = {}
    for p in PERIODS:
        near = [(lam, a) for lam, a in poles if abs(2 * math.pi / lam.imag / p - 1.0) < 0.08]
        out[p] = max(near, key=lambda q: q[1])[0] if near else None
    return out


def measure(folder):
    d = read(os.path.join(folder, "results.csv"))
    t, bit = d["time_s"], d["bit_rpm"]
    t_nl = nonlinear_from(d)
    t_fit = min(FIT_END, t_nl - 1.0)
    sigma_env, _c, _a = envelope_growth(t, bit, FIT_START, t_fit)
    poles = pencil_growth(t, bit, FIT_START, t_fit)
    w = (t >= WINDOW[0]) & (t <= WINDOW[1])
    return {
        "t_nonlinear_s": t_nl, "t_fit_s": t_fit, "sigma_envelope": sigma_env,
        "pencil": {p: (None if z is None else (2 * math.pi / z.imag, z.real)) for p, z in poles.items()},
        "bit_rpm_ptp": float(np.ptp(bit[w])),
        "off_bottom": float(np.mean(d["wob_kN"][w] <= 0.0)),
        "stalled": float(np.mean((d["wob_kN"][w] > 0.0) & (bit[w] <= 0.0))),
        "rop_mean": float(np.mean(d["rop_m_per_h"][w])),
        "top_drive_rpm": (float(d["top_drive_rpm"][w].min()), float(d["top_drive_rpm"][w].max())),
        "surface_torque_kNm": (float(d["surface_torque_kNm"][w].min()), float(d["surface_torque_kNm"][w].max())),
        "at_torque_limit": float(np.mean(np.abs(d["top_drive_motor_torque_kNm"][w]) >= 0.9999 * TORQUE_LIMIT_KNM)),
    }


def plot_case(case, folders, results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True, layout="constrained")
    colours = dict(zip(TOPS, ("C0", "C3", "C2")))
    for top, folder in folders.items():
        d = read(os.path.join(folder, "results.csv"))
        t = d["time_s"]
        m = t <= 20.0
        rep, _modes, meas = results[(case, top)]
        c, label = colours[top], TOP_LABELS[top]
        lw = 2.2 if top == "prescribed" else 0.7      # drawn wide: the stiff PI lies on it
        axs[0, 0].plot(t[m], d["bit_rpm"][m], c, lw=lw, label=label)
        axs[1, 0].plot(t[m], d["top_drive_rpm"][m], c, lw=lw, label=label)
        axs[1, 1].plot(t[m], d["surface_torque_kNm"][m], c, lw=lw, label=label)
        sigma, centres, amps = envelope_growth(t, d["bit_rpm"], FIT_START, 20.0 - ENV_WINDOW)
        axs[0, 1].semilogy(centres, amps, c, lw=2.2 if top == "prescribed" else 1.0, label=label)
        s_env, fc, fa = envelope_growth(t, d["bit_rpm"], FIT_START, meas["t_fit_s"])
        a0 = math.exp(np.mean(np.log(fa)) - s_env * np.mean(fc))
        axs[0, 1].semilogy(fc, a0 * np.exp(s_env * fc), c, ls="--", lw=1.0,
                           label=f"fit {FIT_START:g}–{meas['t_fit_s']:.1f} s: σ = {s_env:+.3f} 1/s")
        sp = rep["max_growth_rate_per_s"]
        axs[0, 1].semilogy(fc, a0 * np.exp(s_env * fc[0]) * np.exp(sp * (fc - fc[0])), c, ls=":", lw=1.0,
                           label=f"predicted max σ = {sp:+.3f} 1/s")
    axs[0, 0].set_ylabel("bit speed (rpm)")
    axs[0, 1].set_ylabel("bit-speed amplitude (rpm)")
    axs[0, 1].set_title("½ peak-to-peak of the detrended bit speed in 1.6 s windows", fontsize=9)
    axs[1, 0].set_ylabel("top-drive speed (rpm)")
    axs[1, 1].set_ylabel("surface torque (kN·m)")
    for ax in axs.ravel():
        ax.grid(alpha=0.3)
    for ax in axs[1]:
        ax.set_xlabel("time (s)")
    axs[0, 0].legend(fontsize=8)
    axs[0, 1].legend(fontsize=7, ncol=1)
    from drillsim.scenario import load_scenario
    fig.suptitle(f"{case}: {load_scenario(case)['meta']['description']} — three tops of the string, "
                 f"first 20 s", fontsize=10)
    fig.savefig(path, dpi=100)
    plt.close(fig)


BOUNDARY_SWITCHES = (
    ("the model", {}, ()),
    ("drum's top held (δu(0) = 0)", {"top_axial": "fixed"}, ()),
    ("pump as a pressure source (δp_i(0) = 0)", {"top_pipe": "open"}, ()),
    ("no pressure end force at the string's top", {"shoulders": {"joints", "bit"}}, ()),
    ("no shoulder or end forces", {"shoulders": False}, ()),
    ("drum × 10 (J_w = 6000 kg·m²)", {}, ("drawworks.drum_inertia=6000",)),
)


def boundaries():
    """(top, switch, [(period, σ, shares)] of the four least damped modes)."""
    from drillsim.modal import coupled_line_stability
    from drillsim.scenario import load_scenario
    from drillsim.stability import GRIDS, OMEGA_RANGE, top_torsion
    from drillsim.steady import steady_state

    rows = []
    for top in ("prescribed", "impedance"):
        for label, options, overrides in BOUNDARY_SWITCHES:
            sc = load_scenario("paper", overrides=TOPS[top] + overrides)
            st = steady_state(sc)
            res = coupled_line_stability(st, omega_range=OMEGA_RANGE, hs=GRIDS,
                                         top_torsion=top_torsion(sc, st), **options)
            m = res.modes
            order = sorted(range(len(m.eigenvalues)), key=lambda i: -m.eigenvalues[i].real)[:4]
            rows.append((top, label, [(2 * math.pi / m.eigenvalues[i].imag, m.eigenvalues[i].real,
                                       dict(zip(m.SHARES, m.shares[i]))) for i in order]))
    return rows


def fmt_sigma(x):
    return "—" if x is None else f"{x:+.3f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/top-drive-runs")
    ap.add_argument("--figures", default=None, help="copy transients.png here as top_drive_<case>_<top>.png")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    results = {}
    for case in CASES:
        folders = {}
        for top in TOPS:
            folders[top] = folder = run_case(case, top, args.out)
            rep, modes = predicted(case, top)
            results[(case, top)] = (rep, modes, measure(folder))
        if args.figures:
            os.makedirs(args.figures, exist_ok=True)
            plot_case(case, folders, results, os.path.join(args.figures, f"top_drive_runs_{case}.png"))
            shutil.copy(os.path.join(folders["impedance"], "transients.png"),
                        os.path.join(args.figures, f"top_drive_{case}_impedance_transients.png"))

    print("| run | top | max σ at t = 0 | σ predicted: 3 s / 1.5 s / 0.57 s (1/s) | max σ predicted | "
          "fit window | σ envelope (bit rpm) | σ pencil: 3 s / 1.5 s / 0.57 s | "
          "bit rpm p-p, 40–60 s | off bottom | stalled | mean ROP (m/h) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (case, top), (rep, modes, m) in results.items():
        pred = " / ".join(fmt_sigma(None if modes[p] is None else modes[p]["growth_rate_per_s"]) for p in PERIODS)
        pen = " / ".join(fmt_sigma(None if m["pencil"][p] is None else m["pencil"][p][1]) for p in PERIODS)
        print(f"| {case} | {TOP_LABELS[top]} | {rep['initial_max_growth_rate_per_s']:+.3f} | {pred} | {rep['max_growth_rate_per_s']:+.3f} | "
              f"2–{m['t_fit_s']:.1f} s | {m['sigma_envelope']:+.3f} | {pen} | {m['bit_rpm_ptp']:.0f} | "
              f"{m['off_bottom']:.0%} | {m['stalled']:.0%} | {m['rop_mean']:.1f} |")

    print()
    print("| run | top | bit rpm p-p | off bottom | stalled | mean ROP (m/h) | top-drive speed (rpm) | "
          "surface torque (kN·m) | drive at its torque limit |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (case, top), (_rep, _modes, m) in results.items():
        (v0, v1), (q0, q1) = m["top_drive_rpm"], m["surface_torque_kNm"]
        print(f"| {case} | {TOP_LABELS[top]} | {m['bit_rpm_ptp']:.0f} | {m['off_bottom']:.0%} | {m['stalled']:.0%} | "
              f"{m['rop_mean']:.1f} | {v0:.0f} … {v1:.0f} | {q0:.1f} … {q1:.1f} | {m['at_torque_limit']:.0%} |")

    print()
    print("| run | top | mode | period (s) | σ (1/s) | torsion | axial | pipe mud | annulus mud | rotor |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (case, top), (rep, modes, m) in results.items():
        for p in PERIODS:
            md = modes[p]
            if md is None:
                continue
            s = md["energy_shares"]
            print(f"| {case} | {TOP_LABELS[top]} | {p:g} s | {md['period_s']:.3f} | {md['growth_rate_per_s']:+.3f} | "
                  f"{s['torsion']:.0%} | {s['axial']:.0%} | {s['pipe_mud']:.0%} | {s['annulus_mud']:.0%} | "
                  f"{s['rotor']:.0%} |")

    print()
    print("| top | linearisation | least damped modes: period, σ (1/s) [torsion / axial / pipe mud / annulus mud] |")
    print("|---|---|---|")
    for top, label, modes in boundaries():
        text = "; ".join(f"{p:.3f} s {g:+.3f} [{s['torsion']:.0%}/{s['axial']:.0%}/{s['pipe_mud']:.0%}/"
                         f"{s['annulus_mud']:.0%}]" for p, g, s in modes)
        print(f"| {TOP_LABELS[top]} | {label} | {text} |")

    dump = {f"{c}/{t}": {"predicted": r, "measured": {**m, "pencil": {str(k): v for k, v in m["pencil"].items()}}}
            for (c, t), (r, _md, m) in results.items()}
    with open(os.path.join(args.out, "top_drive_runs.json"), "w") as f:
        json.dump(dump, f, indent=1, default=float)
    print(f"\n(details: {os.path.join(args.out, 'top_drive_runs.json')})")


if __name__ == "__main__":
    main()
