"""The metrics of one run of a sweep, in drilling units: means and peak-to-peak values over
the end of a run from the steady state, the dominant period, stall and lift-off flags."""

from __future__ import annotations

import math

from drillsim.sweep.spec import DEFAULT_METRICS, STABILITY_METRIC

#: An oscillation whose peak-to-peak (after removing a linear trend) is below this fraction of
#: the signal's magnitude is no oscillation: its period is NaN.
FLAT_TOLERANCE = 1e-6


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
    STABILITY_METRIC among metrics: ``max_growth_rate``, the largest growth rate σ (1/s) of the
    steady state's modes (drillsim.stability; no time stepping).
    Raises what the solver raises (SteadyStateError, SolverDiverged, ...)."""
    sim, out = _start(sc, metrics)
    metrics = tuple(m for m in metrics if m != STABILITY_METRIC)
    if run_length == 0.0:
        return _steady_metrics(sim, metrics, out)
    n_before, n_window, every = _plan(sim, run_length, metrics_window)
    if n_before:
        sim.advance(n_before, out_every=NO_OUTPUT)
    raw = sim.advance(n_window, out_every=every)
    return _window_metrics(sim, raw, metrics, period_of, out)


def run_metrics_ensemble(scenarios, run_length: float, metrics_window: float,
                         metrics=DEFAULT_METRICS, period_of: str = "bit_rpm") -> list:
    """run_metrics of several scenarios, those that share a grid advanced together
    (solver.ensemble: the same results, run by run). Returns [(metrics dict or None, error
    text)] in the order of scenarios: one run's failure is that run's entry."""
    from drillsim.monolithic import SolverDiverged
    from drillsim.solver.ensemble import Ensemble, grid_key
    from drillsim.sweep.spec import one_line

    results: list = [None] * len(scenarios)
    started = {}
    for i, sc in enumerate(scenarios):
        try:
            started[i] = _start(sc, metrics)
        except Exception as err:  # noqa: BLE001 - one run's failure is its row
            results[i] = (None, one_line(err))
    metrics = tuple(m for m in metrics if m != STABILITY_METRIC)
    groups: dict = {}
    for i, (sim, _out) in started.items():
        groups.setdefault(grid_key(sim.model), []).append(i)
    for members in groups.values():
        sims = [started[i][0] for i in members]
        try:
            if run_length == 0.0:
                rows = [None] * len(sims)
            else:
                ensemble = Ensemble(sims)
                n_before, n_window, every = _plan(sims[0], run_length, metrics_window)
                if n_before:
                    ensemble.advance(n_before, out_every=NO_OUTPUT)
                rows = ensemble.advance(n_window, out_every=every)
        except Exception as err:  # noqa: BLE001 - the group failed as a whole
            for i in members:
                results[i] = (None, one_line(err))
            continue
        for k, i in enumerate(members):
            sim, out = started[i]
            try:
                if run_length == 0.0:
                    results[i] = (_steady_metrics(sim, metrics, out), "")
                    continue
                if ensemble.failed_at[k] is not None:
                    raise SolverDiverged(f"non-finite state near t = {ensemble.failed_at[k]:.6g} s")
                results[i] = (_window_metrics(sim, rows[k], metrics, period_of, out), "")
            except Exception as err:  # noqa: BLE001 - one run's failure is its row
                results[i] = (None, one_line(err))
    return results


#: out_every for a stretch without output rows (no step index reaches a multiple of it)
NO_OUTPUT = 10 ** 12


def _start(sc, metrics):
    """(the run's Simulation at its steady state, its metrics dict so far: the stability metric
    when asked for)."""
    from drillsim.monolithic import Simulation
    from drillsim.steady import steady_state

    st = steady_state(sc)
    sim = Simulation(sc, steady=st)
    out: dict = {}
    if STABILITY_METRIC in metrics:
        from drillsim.stability import stability_report
        out[STABILITY_METRIC] = stability_report(sc, n_modes=1, steady=st)["max_growth_rate_per_s"]
    return sim, out


def _plan(sim, run_length, metrics_window):
    """(steps before the window, steps of the window, output every): the window's rows at the
    output interval, at least 16 of them."""
    n_total = max(1, int(round(run_length / sim.dt)))
    n_window = min(n_total, max(1, int(round(metrics_window / sim.dt))))
    every = max(1, min(sim.model.out_every, n_window // 16))
    return n_total - n_window, n_window, every


def _steady_metrics(sim, metrics, out):
    from drillsim.results import RESULT_COLUMNS, row_from_output

    index = {c: i for i, c in enumerate(RESULT_COLUMNS)}
    row = row_from_output(sim.last_row)
    for m in metrics:
        out[f"{m}_mean"] = float(row[index[m]])
        out[f"{m}_ptp"] = 0.0
    out["period_s"] = math.nan
    out["stalled"] = 1 if sim.steady.point["regime"] == "stalled" else 0
    out["off_bottom"] = 0
    return out


def _window_metrics(sim, raw, metrics, period_of, out):
    """The metrics from the window's output rows (t, diag, bstate)."""
    import numpy as np

    from drillsim.results import RESULT_COLUMNS, row_from_output
    from drillsim.solver import layout as L

    index = {c: i for i, c in enumerate(RESULT_COLUMNS)}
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
