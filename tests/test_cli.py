"""The command line: the monolithic run's files and figure, its interruption, its errors; the
scenarios it lists and shows."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drillsim.plotting import span_floor
from drillsim.results import PANELS, RESULT_COLUMNS, read_results, scenario_title, transients_figure
from drillsim.scenario import load_scenario, shipped_scenarios
from drillsim.sweep import load_sweep, shipped_sweeps

DRILLSIM = str(Path(sys.executable).parent / "drillsim")


def test_run_writes_results_summary_and_plot(tmp_path):
    out = tmp_path / "fig9"
    proc = subprocess.run([DRILLSIM, "run", "fig9", "--t-end", "1.5", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    header = (out / "results.csv").read_text().splitlines()[0]
    assert header == ",".join(RESULT_COLUMNS)
    data = read_results(out / "results.csv")
    assert len(data["time_s"]) == 151 and abs(data["time_s"][-1] - 1.5) < 1e-12
    assert np.all(np.isfinite(np.column_stack(list(data.values()))))
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "wall_time_s", "cells", "steps", "time_step_s"):
        assert key in summary
    assert summary["cells"] == 211 and summary["steps"] == 900
    assert (out / "transients.png").stat().st_size > 10_000


def test_interrupted_run_keeps_its_rows(tmp_path):
    """Ctrl-C during a long run: exit 130, a one-line message, and the rows computed so far.
    The run is far longer than the wait (600 s simulated) so that it is still running when the
    signal comes, and its output goes to files, not pipes nobody reads while it runs. The child
    gets SIGINT's default disposition, as under a terminal: a test run started in the background
    of a non-interactive shell inherits SIGINT ignored, and Python then installs no handler."""
    out = tmp_path / "long"
    with open(tmp_path / "stdout.txt", "w") as so, open(tmp_path / "stderr.txt", "w") as se:
        proc = subprocess.Popen([DRILLSIM, "run", "fig9", "--t-end", "600", "--out", str(out)],
                                stdout=so, stderr=se, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        csv = out / "results.csv"
        deadline = time.time() + 300
        while time.time() < deadline and proc.poll() is None:
            if csv.exists() and len(csv.read_text().splitlines()) > 150:
                break
            time.sleep(0.2)
        assert proc.poll() is None, f"the run ended before it was interrupted: {(tmp_path / 'stderr.txt').read_text()}"
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
    stderr = (tmp_path / "stderr.txt").read_text()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    data = read_results(csv)
    assert 150 <= len(data["time_s"]) < 60001
    assert np.all(np.diff(data["time_s"]) > 0)


def test_bad_input_is_one_line_with_exit_code_2(tmp_path):
    for args, needle in ((["steady", "paper", "--set", "bit.wob_initial=-5"], "bit.wob_initial"),
                         (["run", "nope", "--out", str(tmp_path)], "nope"),
                         (["run", "paper", "--t-end", "nan", "--out", str(tmp_path)], "--t-end")):
        proc = subprocess.run([DRILLSIM, *args], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2, (args, proc.stderr)
        assert needle in proc.stderr and "Traceback" not in proc.stderr


def test_no_steady_state_is_a_one_line_error():
    proc = subprocess.run([DRILLSIM, "steady", "paper", "--set", "mud.yield_stress=1e6"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert "no steady circulation" in proc.stderr and "Traceback" not in proc.stderr


DERIVED = '[meta]\nbase = "paper"\n\n[bit]\nwob_initial = 40e3\n'


@pytest.fixture(scope="module")
def steady_derived_run(tmp_path_factory):
    """A scenario of one's own, derived from the paper's without a description, run 2 s from
    its steady state (which it holds: nothing in it changes)."""
    folder = tmp_path_factory.mktemp("derived")
    path = folder / "heavier.toml"
    path.write_text(DERIVED)
    out = folder / "out"
    proc = subprocess.run([DRILLSIM, "run", str(path), "--t-end", "2", "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    return path, out


def test_a_derived_scenario_is_titled_by_its_name_and_base(steady_derived_run):
    path, out = steady_derived_run
    sc = load_scenario(path)
    assert sc["meta"]["description"] == "heavier (from paper)"
    assert scenario_title(sc) == "heavier (from paper)"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["meta"]["description"] == "heavier (from paper)"
    assert load_scenario("fig9")["meta"]["description"].startswith("Fig. 9")  # its own kept


def test_a_steady_run_is_drawn_flat_not_as_its_roundoff(steady_derived_run):
    """Every y-axis of the steady run's transients spans at least its floor (1 % of the value or
    the unit's floor) around its lines, read back from the figure, with plain tick labels: no
    offset text such as 1e−9+6.39e1."""
    _path, out = steady_derived_run
    series = read_results(out / "results.csv")
    fig = transients_figure(series, title="steady")
    fig.canvas.draw()
    units = {label: unit for panel in PANELS for label, unit, _cols in panel}
    flat = 0
    assert len(fig.axes) == sum(len(panel) for panel in PANELS)
    for ax in fig.axes:
        values = np.concatenate([line.get_ydata() for line in ax.get_lines()])
        floor = span_floor(values, units[ax.get_ylabel()])
        lo, hi = ax.get_ylim()
        assert hi - lo >= floor * (1 - 1e-12), ax.get_ylabel()
        assert lo <= values.min() and values.max() <= hi
        assert ax.yaxis.get_offset_text().get_text() == "", ax.get_ylabel()
        flat += all(np.ptp(line.get_ydata()) < 1e-6 * floor for line in ax.get_lines())
    assert flat >= 7  # the floors were needed: these axes only move by round-off


def test_show_prints_a_scenario_that_runs_back_unchanged(tmp_path):
    """`drillsim show fig9 --set …` → file → `drillsim run FILE` gives the rows of
    `drillsim run fig9 --set …`, and showing the file gives the same TOML again."""
    sets = ["--set", "bit.wob_initial=40e3", "--set", "numerics.t_end=1.2"]
    shown = subprocess.run([DRILLSIM, "show", "fig9", *sets], capture_output=True, text=True, timeout=300)
    assert shown.returncode == 0, shown.stderr
    path = tmp_path / "resolved.toml"
    path.write_text(shown.stdout)
    body = lambda text: text.split("\n\n", 1)[1]  # noqa: E731 - after the header comment
    again = subprocess.run([DRILLSIM, "show", str(path)], capture_output=True, text=True, timeout=300)
    assert body(again.stdout) == body(shown.stdout)
    for args, out in (([str(path)], tmp_path / "from_file"), (["fig9", *sets], tmp_path / "with_set")):
        proc = subprocess.run([DRILLSIM, "run", *args, "--out", str(out), "--no-plot"],
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
    from_file = (tmp_path / "from_file" / "results.csv").read_bytes()
    assert from_file == (tmp_path / "with_set" / "results.csv").read_bytes()
    assert len(from_file.splitlines()) == 122  # header and 0 … 1.2 s every 0.01 s
    a, b = load_scenario(path), load_scenario("fig9", overrides=sets[1::2])
    assert a["meta"]["base"] is None and b["meta"]["base"] == "paper"
    a["meta"].pop("base"), b["meta"].pop("base")
    assert a == b


def test_scenarios_lists_what_ships():
    proc = subprocess.run([DRILLSIM, "scenarios"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for name in shipped_scenarios():
        assert any(line.split()[:1] == [name] and load_scenario(name)["meta"]["description"] in line
                   for line in lines), name
    for name in shipped_sweeps():
        assert any(line.split()[:1] == [name] and load_sweep(name).description in line for line in lines), name
