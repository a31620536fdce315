"""The autodriller (MODEL.md §12): the digital PI in closed form (limits, rate limit,
anti-windup), its signals, the off mode as today's drawworks, the off-bottom reference from the
steady state with the bit off bottom, the solver's samples against the law applied to the
recorded signal, and the [autodriller] table's refusals."""

import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.physics.autodriller import DIFFERENTIAL_PRESSURE, ROP, WOB, measured_signal, pi_sample
from drillsim.scenario import ScenarioError, load_scenario
from drillsim.solver import layout as L
from drillsim.steady import SteadyStateError, off_bottom_scenario, steady_state

KP, KI, PERIOD, LIMIT, RATE = 0.1, 0.1, 0.1, 20e3, 5e3


def _run_pi(errors, kp=KP, ki=KI, limit=LIMIT, rate=RATE):
    out, integral, trace = 0.0, 0.0, []
    for e in errors:
        out, integral = pi_sample(e, integral, out, kp, ki, PERIOD, limit, rate)
        trace.append((out, integral))
    return trace


def test_pi_inside_its_limits_is_the_textbook_law():
    """ΔB_k = −(k_p e_k + k_i Σ_{j≤k} e_j Δt_c) while no limit acts (s = +1)."""
    errors = [1000.0, 800.0, -300.0, 50.0, 0.0]
    trace = _run_pi(errors)
    total = 0.0
    for e, (out, integral) in zip(errors, trace):
        total += e * PERIOD
        assert integral == pytest.approx(total, rel=1e-15)
        assert out == pytest.approx(-(KP * e + KI * total), rel=1e-15)


def test_rate_limit_ramps_the_output_by_r_dt_per_sample():
    """A step of error asking for −50 kN·m at once: the output moves r_max Δt_c = 500 N·m per
    sample until it reaches the law's value (the limit at 20 kN·m is never reached)."""
    trace = _run_pi([500e3] * 5, kp=0.1, ki=0.0, limit=1e9)
    assert [out for out, _ in trace] == pytest.approx([-500.0, -1000.0, -1500.0, -2000.0, -2500.0], rel=1e-15)


def test_output_limit_holds_the_sum_and_releases_it_when_the_error_turns():
    """Past ±ΔB_max the output sits at the limit and the sum stops where e drives it further
    (anti-windup); when e changes sign the sum moves again at once, so the output leaves the
    limit without first unwinding a wound-up sum."""
    kp, ki, limit = 0.0, 1.0, 1000.0
    trace = _run_pi([4000.0] * 5 + [-4000.0], kp=kp, ki=ki, limit=limit, rate=1e12)
    outs = [o for o, _ in trace]
    sums = [s for _, s in trace]
    assert outs[:2] == pytest.approx([-400.0, -800.0])
    assert outs[2:5] == [-limit] * 3
    assert sums[2:5] == pytest.approx([800.0] * 3)          # frozen at the sum before the clip
    assert sums[5] == pytest.approx(400.0)
    assert outs[5] == pytest.approx(-400.0)                  # off the limit the first sample back


def test_a_rate_limited_unwinding_holds_the_sum():
    """Sitting at −3 kN·m with e turned negative (pushing the output up): the rate limit lets it
    rise by r_max Δt_c = 500 N·m only, so the sum is held rather than run down further."""
    out, integral = pi_sample(-1000.0, 2000.0, -3000.0, 0.0, 1.0, PERIOD, 1e9, 5000.0)
    assert out == -2500.0
    assert integral == 2000.0
    # with room to move the same sample runs the sum down
    out, integral = pi_sample(-1000.0, 2000.0, -3000.0, 0.0, 1.0, PERIOD, 1e9, 1e9)
    assert (out, integral) == pytest.approx((-1900.0, 1900.0), rel=1e-15)


def test_at_zero_error_the_sum_stays_and_the_rate_limit_still_acts():
    out, integral = pi_sample(0.0, 2000.0, -3000.0, 0.0, 1.0, PERIOD, 1e9, 5000.0)
    assert (out, integral) == (-2500.0, 2000.0)


def test_off_is_code_zero():
    """A parameter array left at zeros runs no autodriller: off must be code 0, the others
    distinct."""
    from drillsim.physics.autodriller import MODES, OFF

    assert OFF == 0 == MODES["off"]
    assert len(set(MODES.values())) == len(MODES)


@pytest.mark.parametrize("mode, expected", [(WOB, 600e3 - 520e3), (DIFFERENTIAL_PRESSURE, 11e6 - 8.7e6),
                                            (ROP, 0.02)])
def test_signals(mode, expected):
    """wob: off-bottom hook load − hook load; differential_pressure: SPP − its off-bottom value;
    rop: the block speed."""
    reference = 600e3 if mode == WOB else 8.7e6
    assert measured_signal(mode, 520e3, 11e6, 0.02, reference) == pytest.approx(expected, rel=1e-15)


def _rows(sim, seconds, every=None):
    return sim.advance(int(round(seconds / sim.dt)), out_every=every)


def test_off_is_the_drawworks_of_today():
    """mode = "off" whatever the other keys: the same rows as fig13 with no [autodriller], the
    controller's state untouched."""
    plain = Simulation(load_scenario("fig13"))
    other = Simulation(load_scenario("fig13", overrides=(
        'autodriller.mode="off"', "autodriller.wob_kp=7", "autodriller.wob_ki=3", "autodriller.sample_period=0.01",
        "autodriller.output_limit=1", "autodriller.rate_limit=1", "autodriller.set_point=1e4")))
    a, b = _rows(plain, 2.0), _rows(other, 2.0)
    assert np.array_equal(a, b)
    _t, _d, bs = L.split_row(a.T)
    for k in (L.B_AD_OUTPUT, L.B_AD_INTEGRAL, L.B_AD_SAMPLES):
        assert not np.any(bs[k])


@pytest.fixture(scope="module")
def wob_mode():
    return steady_state(load_scenario("paper", overrides=('autodriller.mode="wob"',)))


def test_off_bottom_hook_load_is_the_steady_state_with_the_bit_off_bottom(wob_mode):
    """T_hook,off is the hook load of the steady state with G_b = 0 at the same pump rate; the
    rig's estimate T_hook,off − T_e(0) is the WOB up to the change of the mud's pressure forces
    on the string between on and off bottom (the motor's Δp differs: 212 N, 0.57 % at the
    paper's point), and an absent set point holds that estimate."""
    sc = load_scenario("paper", overrides=('autodriller.mode="wob"',))
    off = steady_state(off_bottom_scenario(sc))
    p = wob_mode.point
    assert off.point["wob_N"] == 0.0 and off.point["rop_m_per_s"] == 0.0
    assert p["off_bottom_hook_load_N"] == off.point["hook_load_N"]
    assert wob_mode.model.params[L.P_AD_REFERENCE] == off.point["hook_load_N"]
    estimate = p["off_bottom_hook_load_N"] - p["hook_load_N"]
    assert p["autodriller_signal"] == estimate
    assert estimate == pytest.approx(p["wob_N"], rel=0.01)
    assert estimate != pytest.approx(p["wob_N"], rel=1e-3)   # the pressure forces do differ
    assert wob_mode.model.sched_values[L.S_AD_SET, 0] == estimate


def test_a_given_off_bottom_reference_is_used():
    st = steady_state(load_scenario("paper", overrides=('autodriller.mode="differential_pressure"',
                                                        "autodriller.off_bottom_standpipe_pressure=8e6")))
    assert st.model.params[L.P_AD_REFERENCE] == 8e6
    assert st.point["autodriller_signal"] == st.point["standpipe_pressure_Pa"] - 8e6


ROP_STEP = ('surface.control_torque_offset=0', 'autodriller.mode="rop"',
            "autodriller.set_point={time=[0, 1, 1], value=[0.017823179293906633, 0.017823179293906633, 0.0203]}")


@pytest.mark.parametrize("scenario, overrides", [("fig13-autodriller", ()), ("fig13", ROP_STEP)],
                         ids=["wob", "rop"])
def test_the_solver_samples_the_law_on_the_recorded_signal(scenario, overrides):
    """Rows of every step with the autodriller: before the step from t_k = k Δt_c the solver
    samples the outputs at t_k (row t_k) and its output holds from then on (row t_k + Δt on);
    the wob mode reads T_hook,off − T_e(0), the rop mode the block's travel since the last sample
    over Δt_c (u(0) at the first). The PI applied to the recorded signal reproduces every
    output to round-off."""
    sim = Simulation(load_scenario(scenario, overrides=overrides))
    rows = np.vstack([sim.last_row[None, :], _rows(sim, 3.0, every=1)])
    t, d, b = L.split_row(rows.T)
    per = int(round(0.1 / sim.dt))
    assert per * sim.dt == pytest.approx(0.1, rel=1e-12)
    params = sim.model.params
    ref = params[L.P_AD_REFERENCE]
    keys, values = sim.model.sched_keys[L.S_AD_SET], sim.model.sched_values[L.S_AD_SET]
    out, integral = 0.0, 0.0
    checked = 0
    for k in range(0, len(rows) - 1, per):
        if params[L.P_AD_MODE] == WOB:
            y = ref - d[L.D_HOOK, k]
        else:
            y = d[L.D_SRP, 0] if k == 0 else (b[L.B_BLOCK, k] - b[L.B_BLOCK, k - per]) / (t[k] - t[k - per])
        y_set = values[0] if t[k] < keys[1] - 1e-9 else values[2]
        out, integral = pi_sample(y_set - y, integral, out, params[L.P_AD_KP], params[L.P_AD_KI], 0.1,
                                  params[L.P_AD_LIMIT], params[L.P_AD_RATE])
        held = b[L.B_AD_OUTPUT, k + 1:k + 1 + per]
        assert np.all(held == held[0])
        assert held[0] == pytest.approx(out, rel=1e-12, abs=1e-9)
        checked += 1
    assert checked == 30
    assert b[L.B_AD_OUTPUT, -1] < -200.0   # the step of set point has moved the brake


@pytest.mark.parametrize("override, key", [
    ('autodriller.mode="wobb"', "autodriller.mode"),
    ("autodriller.sample_period=0", "autodriller.sample_period"),
    ("autodriller.wob_kp=-1", "autodriller.wob_kp"),
    ("autodriller.rate_limit=0", "autodriller.rate_limit"),
    ("autodriller.output_limit=nan", "autodriller.output_limit"),
    ("autodriller.set_point=-5", "autodriller.set_point"),
])
def test_bad_values_are_refused_naming_the_key(override, key):
    with pytest.raises(ScenarioError) as err:
        load_scenario("fig13-autodriller", overrides=(override,))
    assert key in str(err.value)


def test_a_wob_set_point_above_what_the_string_can_give_is_refused():
    """The set point is refused where it exceeds the off-bottom hook load (the buoyed weight
    below the hook): the string cannot put more on the bit."""
    sc = load_scenario("fig13-autodriller", overrides=("autodriller.set_point={time=[0, 5], value=[36.79e3, 1e9]}",))
    with pytest.raises(SteadyStateError, match=r"autodriller\.set_point = 1e\+09 N: more than the string can put"):
        steady_state(sc)


def test_a_differential_pressure_beyond_the_stall_is_refused():
    sc = load_scenario("paper", overrides=('autodriller.mode="differential_pressure"', "autodriller.set_point=5e6"))
    with pytest.raises(SteadyStateError, match=r"autodriller\.set_point = 5e\+06 Pa: at or above the motor's "
                                               r"pressure drop at its stall torque"):
        steady_state(sc)


def test_cli_refuses_a_bad_value_with_exit_2():
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([str(Path(sys.executable).parent / "drillsim"), "steady", "fig13-autodriller", "--set",
                           "autodriller.set_point=1e9"], capture_output=True, text=True)
    assert done.returncode == 2
    assert "autodriller.set_point = 1e+09 N" in done.stderr
