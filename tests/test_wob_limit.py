"""A weight on bit the string cannot give: above its buoyed weight below the hook the hook load
would be negative (the hook pushing the string down). Refused naming the key, not taken as a
stalled steady state."""

import subprocess
import sys
from pathlib import Path

import pytest

from drillsim.scenario import load_scenario
from drillsim.steady import SteadyStateError, steady_state

DRILLSIM = str(Path(sys.executable).parent / "drillsim")


def test_the_hook_carries_the_buoyed_weight_less_the_wob():
    """Vertical well, no wall friction: hook load + WOB is the string's buoyed weight (with the
    mud's pressure and flow forces), the same at 37 kN and at 400 kN within the flow's change."""
    a = steady_state(load_scenario("paper")).point
    b = steady_state(load_scenario("paper", overrides=["bit.wob_initial=400e3"])).point
    weight_a = a["hook_load_N"] + a["wob_N"]
    weight_b = b["hook_load_N"] + b["wob_N"]
    assert b["hook_load_N"] > 0.0
    assert weight_b == pytest.approx(weight_a, rel=0.02)


def test_a_wob_above_the_buoyed_weight_is_refused_naming_the_key():
    with pytest.raises(SteadyStateError, match=r"bit.wob_initial = 1e\+09 N: more than the string can put on the bit"):
        steady_state(load_scenario("paper", overrides=["bit.wob_initial=1e9"]))
    proc = subprocess.run([DRILLSIM, "steady", "paper", "--set", "bit.wob_initial=1e9"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "bit.wob_initial" in proc.stderr and "buoyed weight" in proc.stderr


def test_mud_that_lifts_the_string_by_itself_is_refused_as_such():
    """A mud 67 times as consistent pumped at 30 L/s: its friction and pressure forces on the
    string exceed the string's buoyed weight, so even off bottom the hook would have to push;
    the refusal says the mud, not the WOB, is the cause."""
    with pytest.raises(SteadyStateError, match=r"no steady state for these values: the mud's pressure forces "
                                               r"lift the string \(off bottom the hook would carry -\d"):
        steady_state(load_scenario("paper", overrides=["mud.consistency=20", "surface.pump_rate=0.03"]))
