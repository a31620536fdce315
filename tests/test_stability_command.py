"""`drillsim stability`: the least damped modes of the paper's operating point from the coupled
lines' linearisation, what moves in each, and the verdict (docs/validation.md documents the
modes: the 3.044 s torsional pair at σ = +0.0997 1/s, the 1.50 s and 0.57 s modes)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from drillsim.scenario import load_scenario
from drillsim.stability import stability_report, verdict

DRILLSIM = str(Path(sys.executable).parent / "drillsim")


@pytest.fixture(scope="module")
def paper_report():
    return stability_report(load_scenario("paper"), n_modes=6)


def test_the_paper_point_has_the_documented_growing_modes(paper_report):
    modes = paper_report["modes"]
    rates = [m["growth_rate_per_s"] for m in modes]
    assert rates == sorted(rates, reverse=True)               # least damped first
    assert paper_report["max_growth_rate_per_s"] == rates[0]
    pair = [m for m in modes if 2.9 < m["period_s"] < 3.2 and m["growth_rate_per_s"] > 0]
    assert len(pair) == 1
    assert pair[0]["growth_rate_per_s"] == pytest.approx(0.0997, rel=0.05)
    assert pair[0]["period_s"] == pytest.approx(3.044, rel=0.005)
    assert pair[0]["energy_shares"]["torsion"] > 0.9           # the first torsional mode
    fast = [m for m in modes if 1.45 < m["period_s"] < 1.55]
    assert fast and fast[0]["growth_rate_per_s"] == pytest.approx(0.20, rel=0.05)
    # the 1.5 s mode is shared between the string's torsion and the mud in both conduits
    sh = fast[0]["energy_shares"]
    assert sh["torsion"] > 0.3 and sh["pipe_mud"] > 0.15 and sh["annulus_mud"] > 0.15
    for m in modes:
        assert set(m["energy_shares"]) == {"torsion", "axial", "pipe_mud", "annulus_mud", "rotor"}
        assert math.fsum(m["energy_shares"].values()) == pytest.approx(1.0, abs=1e-12)
        assert all(0.0 <= v <= 1.0 for v in m["energy_shares"].values())


def test_verdict_names_the_worst_mode(paper_report):
    line = verdict(paper_report)
    worst = paper_report["modes"][0]
    assert line.startswith("paper: unstable")
    assert f"σ = {worst['growth_rate_per_s']:+.4f} 1/s" in line
    assert f"{1.0 / worst['growth_rate_per_s']:.3g} s" in line
    stable = {"scenario": "x", "modes": [dict(worst, growth_rate_per_s=-0.05)], "max_growth_rate_per_s": -0.05}
    assert verdict(stable).startswith("x: stable") and "decays at σ = -0.0500 1/s" in verdict(stable)


def test_cli_json_keeps_its_keys_and_bad_input_exits_2():
    proc = subprocess.run([DRILLSIM, "stability", "fig9", "--modes", "3", "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert set(doc) == {"scenario", "modes", "max_growth_rate_per_s"} and doc["scenario"] == "fig9"
    assert len(doc["modes"]) == 3
    assert set(doc["modes"][0]) == {"period_s", "growth_rate_per_s", "energy_shares"}
    for args in (["paper", "--modes", "0"], ["paper", "--set", "bit.wob_initial=-1"], ["no-such-scenario"]):
        proc = subprocess.run([DRILLSIM, "stability", *args], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2, args
        assert "Traceback" not in proc.stderr
