"""Parameter sweeps (drillsim.sweep): grids of runs on Dask, one row per run in sweep.csv,
resumable, with the runs' failures recorded as rows; the `drillsim sweep` command."""

import csv
import math

import numpy as np
import pytest
from click.testing import CliRunner

from drillsim import sweep as S
from drillsim.results import RESULT_COLUMNS
from drillsim.scenario import load_scenario
from drillsim.steady import steady_state

RPM = 30.0 / math.pi


def _sweep_file(tmp_path, body, name="s.toml"):
    path = tmp_path / name
    path.write_text(body)
    return path


GRID_3x3 = """
base = "paper"
run_length = 0.0
[vary]
"bit.wob_initial" = {start = 30e3, stop = 50e3, num = 3}
"surface.rotary_speed" = [8.0, 12.0, 16.0]
"""


def _csv_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _rel(a, b):
    return abs(a - b) / abs(b)


def test_steady_grid_on_a_local_cluster_matches_steady_state(tmp_path):
    sw = S.load_sweep(_sweep_file(tmp_path, GRID_3x3))
    res = S.run_sweep(sw, tmp_path / "out", workers=2)
    assert res.workers == 2 and res.submitted == 9 and res.failed == 0
    rows = _csv_rows(tmp_path / "out" / "sweep.csv")
    assert len(rows) == 9
    got = {(float(r["bit.wob_initial"]), float(r["surface.rotary_speed"])) for r in rows}
    assert got == {(w, o) for w in (30e3, 40e3, 50e3) for o in (8.0, 12.0, 16.0)}
    for r in rows:
        sc = load_scenario("paper", overrides={"bit.wob_initial": float(r["bit.wob_initial"]),
                                               "surface.rotary_speed": float(r["surface.rotary_speed"])})
        p = steady_state(sc).point
        assert _rel(float(r["rop_m_per_h_mean"]), p["rop_m_per_s"] * 3600.0) < 1e-9
        assert _rel(float(r["bit_rpm_mean"]), p["bit_speed_rad_s"] * RPM) < 1e-9
        assert _rel(float(r["tob_kNm_mean"]), p["tob_Nm"] / 1e3) < 1e-9
        assert _rel(float(r["pdm_dp_MPa_mean"]), p["motor_dp_Pa"] / 1e6) < 1e-9
        assert float(r["wob_kN_mean"]) == pytest.approx(float(r["bit.wob_initial"]) / 1e3, rel=1e-12)
        assert float(r["rop_m_per_h_ptp"]) == 0.0 and math.isnan(float(r["period_s"]))
        assert r["stalled"] == "0" and r["off_bottom"] == "0" and r["error"] == ""
    # ROP grows with WOB and with rotary speed here (the motor runs below its stall torque)
    rop = {(float(r["bit.wob_initial"]), float(r["surface.rotary_speed"])): float(r["rop_m_per_h_mean"])
           for r in rows}
    assert rop[(30e3, 8.0)] < rop[(40e3, 8.0)] < rop[(50e3, 8.0)] < rop[(50e3, 16.0)]
    names = sorted(p.split("/")[-1] for p in res.plots)
    assert names == ["map_rop_mean.png", "rop_vs_bit_rpm.png"]
    for p in res.plots:
        with open(p, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_a_stopped_sweep_reruns_only_the_missing_runs(tmp_path, scheduler):
    sw = S.load_sweep(_sweep_file(tmp_path, GRID_3x3))
    out = tmp_path / "out"
    # stopped after 4 runs (a limit), then rerun: 5 more
    first = S.run_sweep(sw, out, scheduler=scheduler, max_runs=4, plots=False)
    assert (first.submitted, first.skipped) == (4, 0)
    assert len(_csv_rows(out / "sweep.csv")) == 4
    second = S.run_sweep(sw, out, scheduler=scheduler, plots=False)
    assert (second.submitted, second.skipped, second.executed) == (5, 4, 5)
    rows = _csv_rows(out / "sweep.csv")
    assert len(rows) == 9 and len({(r["bit.wob_initial"], r["surface.rotary_speed"]) for r in rows}) == 9
    third = S.run_sweep(sw, out, scheduler=scheduler, plots=False)
    assert (third.submitted, third.skipped) == (0, 9)

    # a sweep.csv written by hand: 3 finished rows with a marker value no run gives, then a
    # row cut short by the stop; the rerun keeps the 3 rows as they are and runs the other 6
    out2 = tmp_path / "out2"
    out2.mkdir()
    cols = sw.columns()
    done = rows[:3]
    with open(out2 / "sweep.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in done:
            w.writerow([("-1.0" if c == "rop_m_per_h_mean" else r[c]) for c in cols])
        f.write(rows[3]["bit.wob_initial"] + "," + rows[3]["surface.rotary_speed"] + ",12.3")  # no newline
    res = S.run_sweep(sw, out2, scheduler=scheduler, plots=False)
    assert (res.submitted, res.skipped) == (6, 3)
    again = _csv_rows(out2 / "sweep.csv")
    assert len(again) == 9
    marked = [r for r in again if r["rop_m_per_h_mean"] == "-1.0"]
    assert [(r["bit.wob_initial"], r["surface.rotary_speed"]) for r in marked] == \
        [(r["bit.wob_initial"], r["surface.rotary_speed"]) for r in done]
    assert all(float(r["rop_m_per_h_mean"]) > 0 for r in again if r not in marked)


def test_failing_runs_are_recorded_and_the_others_finish(tmp_path, scheduler):
    # a negative WOB fails validation (before it is sent); a yield stress of 1 MPa passes
    # validation but the steady state fails on the worker
    path = _sweep_file(tmp_path, """
base = "paper"
run_length = 0
[vary]
"bit.wob_initial" = [-1000.0, 30e3, 40e3]
"mud.yield_stress" = [0.8, 1e6]
""")
    res = S.run_sweep(S.load_sweep(path), tmp_path / "out", scheduler=scheduler)
    rows = {(float(r["bit.wob_initial"]), float(r["mud.yield_stress"])): r
            for r in _csv_rows(tmp_path / "out" / "sweep.csv")}
    assert len(rows) == 6 and res.failed == 4 and res.submitted == 4
    for tau in (0.8, 1e6):
        err = rows[(-1000.0, tau)]["error"]
        assert err.startswith("ScenarioError: bit.wob_initial = -1000.0: must be > 0"), err
        assert rows[(-1000.0, tau)]["rop_m_per_h_mean"] == ""
    for w in (30e3, 40e3):
        bad = rows[(w, 1e6)]
        assert bad["error"] and "must be" not in bad["error"] and bad["rop_m_per_h_mean"] == ""
        ok = rows[(w, 0.8)]
        assert ok["error"] == "" and float(ok["rop_m_per_h_mean"]) > 0
    # the rerun does not try the failed runs again
    again = S.run_sweep(S.load_sweep(path), tmp_path / "out", scheduler=scheduler, plots=False)
    assert (again.submitted, again.skipped) == (0, 6)


def test_short_transient_sweep_gives_finite_metrics_and_a_period(tmp_path, scheduler):
    # the rock hardens 50 % at t = 0.5 s (as in Fig. 9): at 30 kN the bit slows and keeps
    # turning, at 60 kN and 8 rad/s it sticks at times; both oscillate
    path = _sweep_file(tmp_path, """
base = "paper"
run_length = 2.0
metrics_window = 1.0
[set]
"surface.rotary_speed" = 8.0
"formation.intrinsic_energy" = {time = [0.0, 0.5, 0.5], value = [120e6, 120e6, 180e6]}
[vary]
"bit.wob_initial" = [30e3, 60e3]
""")
    sw = S.load_sweep(path)
    res = S.run_sweep(sw, tmp_path / "out", scheduler=scheduler)
    assert res.submitted == 2 and res.failed == 0
    rows = {float(r["bit.wob_initial"]): r for r in _csv_rows(tmp_path / "out" / "sweep.csv")}
    metric_cols = [c for c in sw.columns() if c.endswith("_mean") or c.endswith("_ptp")]
    assert len(metric_cols) == 10
    for w, r in rows.items():
        assert all(math.isfinite(float(r[c])) for c in metric_cols)
        assert all(float(r[c]) > 0 for c in metric_cols if c.endswith("_ptp"))
        assert 0.0 < float(r["period_s"]) <= 1.0
        assert float(r["wob_kN_mean"]) == pytest.approx(w / 1e3, rel=0.1)
    slow, stuck = rows[30e3], rows[60e3]
    p = steady_state(load_scenario("paper", overrides={"bit.wob_initial": 30e3,
                                                       "surface.rotary_speed": 8.0})).point
    assert float(slow["rop_m_per_h_mean"]) < p["rop_m_per_s"] * 3600.0   # harder rock
    assert (slow["stalled"], slow["off_bottom"]) == ("0", "0")
    assert stuck["stalled"] == "1"
    assert float(stuck["bit_rpm_ptp"]) >= float(stuck["bit_rpm_mean"])     # down to 0 rpm
    assert not any(p.endswith("map_bit_rpm_ptp.png") for p in res.plots)  # one key varies
    assert any(p.endswith("rop_vs_bit_rpm.png") for p in res.plots)


def test_dominant_period_of_a_known_signal():
    t = np.arange(0.0, 3.0, 0.01)
    x = 100.0 + 5.0 * t + 2.0 * np.sin(2 * np.pi * t / 0.37) + 0.5 * np.sin(2 * np.pi * t / 0.11)
    assert S.dominant_period(t, x) == pytest.approx(0.37, rel=0.01)
    assert math.isnan(S.dominant_period(t, 100.0 + 1e-9 * np.sin(2 * np.pi * t / 0.37)))
    assert math.isnan(S.dominant_period(t, 100.0 + 3.0 * t))   # a trend is no oscillation
    assert math.isnan(S.dominant_period(t[:5], x[:5]))


def test_cli_runs_a_tiny_sweep_and_reruns_nothing(tmp_path, scheduler):
    path = _sweep_file(tmp_path, """
base = "paper"
description = "tiny"
run_length = 0.0
[vary]
bit.wob_initial = [30e3, 40e3]       # an unquoted dotted key is the same key
""")
    out = tmp_path / "out"
    runner = CliRunner()
    r = runner.invoke(S.sweep_command, [str(path), "--out", str(out), "--scheduler", scheduler])
    assert r.exit_code == 0, r.output
    assert "2 runs: 0 already in sweep.csv, 2 run now" in r.output
    assert len(_csv_rows(out / "sweep.csv")) == 2
    r = runner.invoke(S.sweep_command, [str(path), "--out", str(out), "--scheduler", scheduler, "--no-plot"])
    assert r.exit_code == 0, r.output
    assert "2 already in sweep.csv, 0 run now" in r.output


@pytest.mark.parametrize("body, message", [
    ('base = "paper"\nrun_length = 0\nrun_lenght = 1\n[vary]\n"bit.wob_initial" = [1e4]\n',
     "unknown key 'run_lenght' (did you mean run_length?)"),
    ('base = "paper"\nrun_length = 0\n[vary]\n"bit.wob_intial" = [1e4, 2e4]\n',
     'vary."bit.wob_intial": unknown key bit.wob_intial (did you mean wob_initial?)'),
    ('base = "paper"\nrun_length = 0\n[vary\n"bit.wob_initial" = [1e4]\n', "malformed TOML"),
    ('base = "paper"\nrun_length = 5\nmetrics_window = 9\n[vary]\n"bit.wob_initial" = [1e4]\n',
     "metrics_window = 9.0: longer than run_length = 5.0"),
    ('base = "nope"\nrun_length = 0\n[vary]\n"bit.wob_initial" = [1e4]\n', "unknown scenario"),
])
def test_cli_bad_sweep_file_exits_2_with_one_line(tmp_path, body, message):
    path = _sweep_file(tmp_path, body)
    r = CliRunner().invoke(S.sweep_command, [str(path), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("drillsim: error: ") and message in lines[0], r.output
    assert not (tmp_path / "out").exists()


def test_shipped_sweeps_load():
    assert {"fig8", "wob-rpm"} <= set(S.shipped_sweeps())
    fig8 = S.load_sweep("fig8")
    assert fig8.steady_only and fig8.vary["bit.wear_flat_width"] == [0.0, 2.1e-3]
    assert len(fig8.vary["bit.wob_initial"]) > 10
    wr = S.load_sweep("wob-rpm")
    assert wr.keys == ("bit.wob_initial", "surface.rotary_speed")
    assert (wr.run_length, wr.metrics_window) == (10.0, 5.0)
    assert set(wr.metrics) <= set(RESULT_COLUMNS)


def test_registered_as_drillsim_sweep():
    from drillsim.cli import main

    assert main.commands.get("sweep") is S.sweep_command
