"""A long monolithic run: boundedness, drift and memory over many simulated minutes.

    NUMBA_CACHE_DIR=... python scripts/long_run.py                      # 30 min of fig13
    python scripts/long_run.py --t-end 60 --chunk 5 --out /tmp/lr --json

Runs `scenario` (default fig13) from its steady state through `drillsim.monolithic.Simulation`
in chunks of `--chunk` simulated seconds, streams every results row to `OUT/results.csv`
(drillsim.results.ResultsWriter, RESULT_COLUMNS in drilling units) and, after every chunk,
samples the process's peak RSS (resource.getrusage ru_maxrss) and its current RSS
(/proc/self/statm, where it exists) into `OUT/memory.csv`.

Checks, written to `OUT/long_run.json` (and printed with --json):

* boundedness — every row finite; 0 <= WOB <= W_b, the buoyed weight of the string (the whole
  string resting on the bit cannot press harder); |ROP| and |SRP| <= W_b / Z_min, the speed of
  a simple axial wave in the softest section (Z = A sqrt(E rho_s)) that carries a tension
  change as large as the whole buoyed weight;
* drift — the mean WOB over the first `--window` seconds after the disturbance (from
  `--disturbance`, default 1 s) against the mean over the last `--window` seconds;
* memory — peak and current RSS at start (after the first chunk), middle and end, and the
  growth of the current RSS between the end of the first quarter and the end.

Exit code 0 when bounded (and, with --max-drift / --max-rss-growth-mb given, within those),
1 otherwise. Memory growth itself is a measurement here; tests/test_robustness.py asserts on it.
"""

import argparse
import json
import math
import os
import resource
import sys
import time

import numpy as np

G = 9.81


def rss_now_mb():
    """Current resident set size (MB) from /proc/self/statm; None where there is no /proc."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return None


def rss_peak_mb():
    """Peak resident set size of this process so far (MB); ru_maxrss is KiB on Linux."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (2**20 if sys.platform == "darwin" else 2**10)


def buoyed_string_weight(sc):
    """Weight of the whole string in mud (N): the largest WOB the string can put on the bit."""
    rho_s = sc["steel"]["density"]
    rho_m = sc["mud"]["density"]
    w = 0.0
    for s in sc["string"]["sections"]:
        area = math.pi / 4.0 * (s["outer_diameter"] ** 2 - s["inner_diameter"] ** 2)
        w += area * s["length"] * rho_s * G
    return w * (1.0 - rho_m / rho_s)


def velocity_bound(sc):
    """W_b / Z_min (m/s): the axial speed of a simple wave carrying the whole buoyed weight
    through the section of smallest axial impedance Z = A sqrt(E rho_s)."""
    rho_s, e = sc["steel"]["density"], sc["steel"]["youngs_modulus"]
    z_min = min(math.pi / 4.0 * (s["outer_diameter"] ** 2 - s["inner_diameter"] ** 2) * math.sqrt(e * rho_s)
                for s in sc["string"]["sections"])
    return buoyed_string_weight(sc) / z_min


class Checks:
    """Running boundedness and drift checks over streamed rows (RESULT_COLUMNS order)."""

    def __init__(self, sc, t_end, window, disturbance):
        from drillsim.results import RESULT_COLUMNS
        col = {c: i for i, c in enumerate(RESULT_COLUMNS)}
        self.iw, self.ir, self.isr, self.it = col["wob_kN"], col["rop_m_per_h"], col["srp_m_per_h"], col["time_s"]
        self.wob_max_N = buoyed_string_weight(sc)
        self.rop_max_m_per_h = velocity_bound(sc) * 3600.0
        self.n_rows = 0
        self.n_nonfinite = 0
        self.wob_lo, self.wob_hi = math.inf, -math.inf
        self.rop_lo, self.rop_hi = math.inf, -math.inf
        self.first_win = (disturbance, disturbance + window)
        self.last_win = (t_end - window, t_end)
        self.window = window
        self.sums = {"first": [0.0, 0.0, 0], "last": [0.0, 0.0, 0]}   # sum WOB, sum ROP, count

    def add(self, rows):
        self.n_rows += len(rows)
        fin = np.all(np.isfinite(rows), axis=1)
        self.n_nonfinite += int(np.count_nonzero(~fin))
        good = rows[fin]
        if not len(good):
            return
        self.wob_lo = min(self.wob_lo, float(good[:, self.iw].min()))
        self.wob_hi = max(self.wob_hi, float(good[:, self.iw].max()))
        rr = good[:, [self.ir, self.isr]]
        self.rop_lo = min(self.rop_lo, float(rr.min()))
        self.rop_hi = max(self.rop_hi, float(rr.max()))
        t = good[:, self.it]
        for key, (lo, hi) in (("first", self.first_win), ("last", self.last_win)):
            sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)   # t is k * dt: allow its round-off
            self.sums[key][0] += float(good[sel, self.iw].sum())
            self.sums[key][1] += float(good[sel, self.ir].sum())
            self.sums[key][2] += int(np.count_nonzero(sel))

    def result(self):
        s = self.sums
        mean = lambda k, i: s[k][i] / s[k][2] if s[k][2] else float("nan")  # noqa: E731
        first, last = mean("first", 0), mean("last", 0)
        bounded = (self.n_nonfinite == 0 and self.wob_lo >= 0.0 and self.wob_hi * 1e3 <= self.wob_max_N
                   and max(abs(self.rop_lo), abs(self.rop_hi)) <= self.rop_max_m_per_h)
        bounds = {"nonfinite_rows": self.n_nonfinite, "wob_min_kN": self.wob_lo, "wob_max_kN": self.wob_hi,
                  "wob_bound_kN": self.wob_max_N / 1e3, "rop_min_m_per_h": self.rop_lo,
                  "rop_max_m_per_h": self.rop_hi, "rop_bound_m_per_h": self.rop_max_m_per_h,
                  "bounded": bool(bounded)}
        drift = {"window_s": self.window, "first_window_s": list(self.first_win),
                 "last_window_s": list(self.last_win), "mean_wob_first_kN": first,
                 "mean_wob_last_kN": last, "difference_kN": last - first,
                 "relative": (last - first) / first if first else None,
                 "mean_rop_first_m_per_h": mean("first", 1), "mean_rop_last_m_per_h": mean("last", 1)}
        return bounds, drift


def long_run(*, scenario="fig13", t_end=1800.0, chunk=10.0, out_dir="out/long_run", window=300.0,
             disturbance=1.0, progress=True):
    from drillsim.monolithic import Simulation
    from drillsim.results import ResultsWriter, row_from_output
    from drillsim.scenario import load_scenario

    os.makedirs(out_dir, exist_ok=True)
    wall0 = time.perf_counter()
    rss_import = rss_now_mb()
    sc = load_scenario(scenario)
    sim = Simulation(sc)
    m = sim.model
    every = m.out_every
    n_total = int(round(t_end / m.dt))
    n_chunk = max(every, int(round(chunk / m.dt / every)) * every)
    checks = Checks(sc, t_end, window, disturbance)
    samples = []   # (sim time, wall, peak RSS MB, current RSS MB)

    csv_path = os.path.join(out_dir, "results.csv")
    with ResultsWriter(csv_path) as writer:
        first = np.array([row_from_output(sim.last_row)])
        writer.write(first)
        done = 0
        while done < n_total:
            k = min(n_chunk, n_total - done)
            out = sim.advance(k)
            done += k
            if len(out):
                rows = np.array([row_from_output(r) for r in out])
                writer.write(rows)
                checks.add(rows)
            samples.append((sim.time, time.perf_counter() - wall0, rss_peak_mb(), rss_now_mb()))
            if progress:
                s = samples[-1]
                print(f"t = {s[0]:8.1f} s  wall {s[1]:8.1f} s  peak RSS {s[2]:7.1f} MB"
                      + (f"  RSS {s[3]:7.1f} MB" if s[3] is not None else ""),
                      file=sys.stderr, flush=True)

    wall = time.perf_counter() - wall0
    with open(os.path.join(out_dir, "memory.csv"), "w") as f:
        f.write("sim_time_s,wall_s,peak_rss_mb,rss_mb\n")
        for s in samples:
            f.write(",".join("" if x is None else repr(float(x)) for x in s) + "\n")

    def at(frac):
        i = min(len(samples) - 1, max(0, int(math.ceil(frac * len(samples))) - 1))
        s = samples[i]
        return {"sim_time_s": s[0], "wall_s": s[1], "peak_rss_mb": s[2], "rss_mb": s[3]}

    q1, end = at(0.25), at(1.0)
    bounds, drift = checks.result()
    res = {
        "scenario": sc["meta"]["name"],
        "t_end_s": sim.time,
        "time_step_s": m.dt,
        "cells": int(m.n_cells),
        "steps": int(done),
        "rows": checks.n_rows + 1,
        "chunk_s": n_chunk * m.dt,
        "wall_s": wall,
        "realtime_factor": sim.time / wall if wall > 0 else None,
        "rss_after_import_mb": rss_import,
        "memory": {"start": at(0.0), "first_quarter": q1, "middle": at(0.5), "end": end,
                   "rss_growth_q1_to_end_mb": (None if end["rss_mb"] is None or q1["rss_mb"] is None
                                               else end["rss_mb"] - q1["rss_mb"]),
                   "peak_growth_q1_to_end_mb": end["peak_rss_mb"] - q1["peak_rss_mb"]},
        "bounds": bounds,
        "drift": drift,
        "steady_wob_kN": sim.steady.point["wob_N"] / 1e3,
        "results_csv": csv_path,
    }
    with open(os.path.join(out_dir, "long_run.json"), "w") as f:
        json.dump(res, f, indent=2)
    return res


def recheck(out_dir, *, scenario="fig13", window=300.0, disturbance=1.0):
    """Re-evaluate bounds and drift from OUT/results.csv of a finished run (no simulation), e.g.
    after a change of the bounds; the measured wall time and memory in long_run.json stay."""
    import csv

    from drillsim.scenario import load_scenario
    sc = load_scenario(scenario)
    path = os.path.join(out_dir, "results.csv")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        next(reader)
        first = next(reader)  # the initial (steady) row, as in long_run
        rows = list(reader)
    data = np.array(rows, dtype=float)
    t_end = round(float(data[-1, 0]) if len(data) else float(first[0]), 6)
    checks = Checks(sc, t_end, window, disturbance)
    for i in range(0, len(data), 10000):
        checks.add(data[i:i + 10000])
    bounds, drift = checks.result()
    jpath = os.path.join(out_dir, "long_run.json")
    res = json.load(open(jpath)) if os.path.exists(jpath) else {"scenario": sc["meta"]["name"]}
    res.update({"bounds": bounds, "drift": drift, "rows": checks.n_rows + 1, "rechecked": True})
    with open(jpath, "w") as f:
        json.dump(res, f, indent=2)
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="fig13")
    ap.add_argument("--t-end", type=float, default=1800.0, help="simulated seconds (default 1800)")
    ap.add_argument("--chunk", type=float, default=10.0, help="simulated seconds per chunk")
    ap.add_argument("--window", type=float, default=300.0, help="drift window (s), default 300")
    ap.add_argument("--disturbance", type=float, default=1.0, help="time of the disturbance (s)")
    ap.add_argument("--out", default="out/long_run")
    ap.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    ap.add_argument("--quiet", action="store_true", help="no per-chunk progress on stderr")
    ap.add_argument("--recheck", metavar="DIR", default=None,
                    help="no run: re-evaluate bounds and drift of DIR/results.csv into DIR/long_run.json")
    ap.add_argument("--max-drift", type=float, default=None,
                    help="fail if |relative WOB drift| exceeds this")
    ap.add_argument("--max-rss-growth-mb", type=float, default=None,
                    help="fail if the current RSS grows more than this from the first quarter to the end")
    a = ap.parse_args(argv)
    if not (a.t_end > 0 and math.isfinite(a.t_end)) or not (a.chunk > 0 and math.isfinite(a.chunk)):
        ap.error("--t-end and --chunk must be finite numbers > 0")
    win = min(a.window, max(a.t_end - a.disturbance, 0.0) / 2.0)
    if a.recheck:
        res = recheck(a.recheck, scenario=a.scenario, window=a.window, disturbance=a.disturbance)
        print(json.dumps({k: res[k] for k in ("bounds", "drift", "rows")}, indent=2))
        return 0 if res["bounds"]["bounded"] else 1
    res = long_run(scenario=a.scenario, t_end=a.t_end, chunk=a.chunk, out_dir=a.out, window=win,
                   disturbance=a.disturbance, progress=not a.quiet)
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        b, d, mem = res["bounds"], res["drift"], res["memory"]
        print(f"{res['scenario']}: {res['t_end_s']:.0f} s simulated in {res['wall_s']:.1f} s wall; "
              f"bounded={b['bounded']}; mean WOB {d['mean_wob_first_kN']:.3f} -> "
              f"{d['mean_wob_last_kN']:.3f} kN; peak RSS {mem['start']['peak_rss_mb']:.1f} / "
              f"{mem['middle']['peak_rss_mb']:.1f} / {mem['end']['peak_rss_mb']:.1f} MB")
    ok = res["bounds"]["bounded"]
    if a.max_drift is not None and not (abs(res["drift"]["relative"]) <= a.max_drift):
        ok = False
    g = res["memory"]["rss_growth_q1_to_end_mb"]
    if a.max_rss_growth_mb is not None and g is not None and g > a.max_rss_growth_mb:
        ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
