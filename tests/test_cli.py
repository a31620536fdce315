"""The command line: the monolithic run's files, its interruption, its errors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from drillsim.results import RESULT_COLUMNS, read_results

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
