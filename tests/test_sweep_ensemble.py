"""`drillsim sweep` through ensembles (solver.ensemble): runs that share a grid packed into
ensembles, the others single; the same sweep.csv as single runs."""

import csv

import numpy as np
import pytest

from drillsim import sweep as S
from drillsim.monolithic import Simulation
from drillsim.sweep.metrics import _plan, _window_metrics, NO_OUTPUT
from drillsim.sweep.running import MAX_LANES, SIMD_WIDTH, pack_jobs


def _rows_by_run(path, keys):
    with open(path, newline="") as f:
        return {tuple(r[k] for k in keys): r for r in csv.DictReader(f)}


def test_ensembles_hold_a_multiple_of_the_simd_width():
    assert MAX_LANES % SIMD_WIDTH == 0
    sw = S.load_sweep("wob-rpm")
    jobs = [(p, sw.scenario(p)) for p in sw.runs()[:20]]
    assert [len(t) for t in pack_jobs(jobs)] == [MAX_LANES, MAX_LANES, 20 - 2 * MAX_LANES]


def test_runs_that_share_a_grid_are_packed_and_a_geometry_sweep_runs_singly():
    sw = S.load_sweep("wob-rpm")
    jobs = [(p, sw.scenario(p)) for p in sw.runs()]
    tasks = pack_jobs(jobs)
    assert [len(t) for t in tasks] == [8, 8, 8, 8, 4]
    assert [p for t in tasks for p, _sc in t] == [p for p, _sc in jobs]   # grid order kept
    geometry = [({"numerics.cell_length": ds}, sw.scenario({"numerics.cell_length": ds}))
                for ds in (8.0, 10.0, 12.0)]
    assert [len(t) for t in pack_jobs(geometry)] == [1, 1, 1]
    assert [len(t) for t in pack_jobs(jobs, ensembles=False)] == [1] * len(jobs)


def _round_off_spread(sc, run_length, metrics_window, metrics, period_of):
    """How far one run's metrics move when its initial state moves by 1e-14 (relative): what
    round-off alone does to a run in stick-slip."""
    out = {}
    for scale in (0.0, 1e-14):
        sim = Simulation(sc)
        sim.U *= 1.0 + scale
        n_before, n_window, every = _plan(sim, run_length, metrics_window)
        sim.advance(n_before, out_every=NO_OUTPUT)
        out[scale] = _window_metrics(sim, sim.advance(n_window, out_every=every), metrics, period_of, {})
    return {k: abs(out[0.0][k] - out[1e-14][k]) for k in out[0.0]}


@pytest.mark.slow
def test_the_wob_rpm_sweep_through_ensembles_gives_the_single_runs_sweep_csv(tmp_path, scheduler):
    sw = S.load_sweep("wob-rpm")
    packed = S.run_sweep(sw, tmp_path / "ensembles", scheduler=scheduler, plots=False)   # the default
    single = S.run_sweep(sw, tmp_path / "single", scheduler=scheduler, plots=False, ensembles=False)
    assert packed.planned == single.planned == 36 and packed.failed == single.failed == 0
    a = _rows_by_run(packed.csv_path, sw.keys)
    b = _rows_by_run(single.csv_path, sw.keys)
    assert a.keys() == b.keys() and len(a) == 36
    columns = [c for c in sw.columns() if c != "wall_s"]
    in_stick_slip = []
    for run, row in a.items():
        for c in columns:
            if row[c] == b[run][c]:
                continue
            x, y = float(row[c]), float(b[run][c])
            if np.isnan(y):
                assert np.isnan(x), (run, c)
                continue
            assert abs(x - y) <= 1e-9 * max(abs(y), 1e-300), (run, c, x, y)
        if int(row["stalled"]) or int(row["off_bottom"]):
            in_stick_slip.append(run)
    assert in_stick_slip, "the map should reach stick-slip somewhere"
    # the runs in stick-slip: round-off alone moves their metrics by this much; the ensemble's
    # rows are its single runs' to the bit, inside any such spread
    run = in_stick_slip[0]
    params = dict(zip(sw.keys, (float(v) for v in run)))
    spread = _round_off_spread(sw.scenario(params), sw.run_length, sw.metrics_window,
                               tuple(sw.metrics), sw.period_of)
    assert max(spread.values()) > 0.0
    for c in columns:
        if c in spread and b[run][c] not in ("", "nan"):
            assert abs(float(a[run][c]) - float(b[run][c])) <= spread[c]


def test_the_cli_runs_ensembles_by_default_with_the_rows_of_single_runs(tmp_path, scheduler):
    """`drillsim sweep` (ensembles): the same sweep.csv (but wall_s) as `--single-runs`, over a
    short transient."""
    from click.testing import CliRunner

    path = tmp_path / "short.toml"
    path.write_text('base = "paper"\nrun_length = 0.2\nmetrics_window = 0.1\n'
                    '[vary]\n"bit.wob_initial" = [30e3, 40e3, 50e3]\n')
    runner = CliRunner()
    rows = {}
    for flag in (["--single-runs"], []):
        out = tmp_path / ("s" if flag else "e")
        r = runner.invoke(S.sweep_command, [str(path), "--out", str(out), "--scheduler", scheduler, "--no-plot",
                                            *flag])
        assert r.exit_code == 0, r.output
        rows[not flag] = _rows_by_run(out / "sweep.csv", ["bit.wob_initial"])   # True: ensembles
    assert rows[True].keys() == rows[False].keys() and len(rows[True]) == 3
    for run, row in rows[True].items():
        assert {k: v for k, v in row.items() if k != "wall_s"} == {
            k: v for k, v in rows[False][run].items() if k != "wall_s"}
