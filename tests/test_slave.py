"""The FMU slave and its units in-process, without building an FMU (docs/robustness.md §3): a
step whose outputs are not finite is discarded and rolled back (F5), the motor's nested
iterations leave on NaN (P1), a long doStep keeps no output rows (P2), and an unknown or
wrong-type value reference is logged, not raised (F6). The same behaviour through fmpy and the
built FMUs is fuzzed in tests/test_fmu_fuzz.py."""

import math
import time
import tracemalloc

import numpy as np
import pytest

from drillsim.cosim.subsystems import UNITS
from drillsim.cosim.units import PdmUnit
from drillsim.monolithic import N_OUT, Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.solver.boundary import fluid_at_bit, motor_torque_at_rotor_speed, rotor_solve

pythonfmu = pytest.importorskip("pythonfmu")
from pythonfmu import Fmi2Slave  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402

from drillsim.cosim.slave import unit_slave  # noqa: E402


def _slave(name, follow_schedules=True):
    cls = unit_slave(UNITS[name])(type(name, (Fmi2Slave,), {}))
    s = cls(instance_name=f"test_{name}")
    if not follow_schedules:
        s.set_boolean([_vr(s, "follow_scenario_schedules")], [False])
    s.exit_initialization_mode()
    return s


def _vr(slave, name):
    return next(vr for vr, v in slave.vars.items() if v.name == name)


def _outputs(slave):
    return {name: slave.unit.get(name) for name in slave.unit.real_outputs()}


def _errors(slave):
    return [m.msg for m in slave.log_queue if m.status == Fmi2Status.error]


# ============================================================================ F5: rollback

# (FMU, inputs set to absurd but in-bounds values, step in solver steps or seconds, schedules)
NONFINITE_STEPS = {
    "Pdm": ({"pipe_invariant": 1e12}, 1, True),
    "StringHydraulics": ({"motor_mass_flow": 1e12}, 1, True),
    "Bit": ({"motor_flow": 1e300}, 1, True),
    "Drawworks": ({"top_axial_invariant": 1e300}, 1e300, True),     # block position → inf
    "DrillingSystem": ({"pump_rate": 1e12}, 1, False),             # the solver diverges
}


@pytest.mark.parametrize("name", list(NONFINITE_STEPS))
def test_step_with_nonfinite_outputs_is_discarded_and_rolled_back(name):
    inputs, h, follow = NONFINITE_STEPS[name]
    s = _slave(name, follow)
    dt = s.unit.dt
    assert s.do_step(0.0, dt)                 # away from the start state
    state, outputs = s.unit.get_state(), _outputs(s)
    old = {k: s.unit.get(k) for k in inputs}
    s.set_real([_vr(s, k) for k in inputs], list(inputs.values()))
    assert not _errors(s)                     # in bounds: accepted as a value
    t0 = time.perf_counter()
    accepted = s.do_step(dt, h * dt if h == 1 else h)
    wall = time.perf_counter() - t0
    assert not accepted                       # fmi2Discard
    (msg,) = _errors(s)
    assert msg.startswith(f"test_{name}: step at t = {dt!r} s")
    if name != "DrillingSystem":              # that one is the solver's own check (SolverDiverged)
        assert "non-finite outputs" in msg and any(f"{k} = " in msg for k in outputs), msg
    assert _outputs(s) == outputs             # nothing of the refused step is kept
    s.set_real([_vr(s, k) for k in inputs], list(old.values()))
    assert s.unit.get_state() == state
    assert s.do_step(dt, dt)                  # and the instance steps on
    assert all(math.isfinite(x) for x in _outputs(s).values())
    if name == "Pdm":
        assert wall < 0.25, f"{wall:.3f} s"    # P1: was about 1 s, now about 0.1 ms


# ============================================================================ P1: NaN leaves at once

def _motor_problem():
    """The Pdm unit's context, bit and nozzle linearisations at its start (as PdmUnit.step)."""
    u = PdmUnit()
    ctx = np.zeros(L.N_CONTEXT)
    for name, k in PdmUnit._CTX:
        ctx[k] = u.values[name]
    bitlaw = np.zeros(L.N_BITLAW)
    bitlaw[L.BL_LINEAR] = bitlaw[L.BL_ON_BOTTOM] = 1.0
    bitlaw[L.BL_TOB0] = u.values["bit_torque"]
    bitlaw[L.BL_SLOPE] = u.values["bit_torque_slope"]
    bitlaw[L.BL_OMEGA0] = u.values["bit_torque_speed"]
    nozzle = np.zeros(L.N_NOZZLE)
    nozzle[L.NZ_LINEAR] = 1.0
    nozzle[L.NZ_DP0] = u.values["nozzle_pressure_drop"]
    nozzle[L.NZ_SLOPE] = u.values["nozzle_slope"]
    nozzle[L.NZ_Q0] = u.values["nozzle_flow"]
    return u, ctx, bitlaw, nozzle, u.steady.model.params


@pytest.mark.parametrize("key, value", [(L.K_CI, math.nan), (L.K_CI, 1e12), (L.K_ZT, math.nan)])
def test_motor_iterations_return_nan_on_a_nonfinite_problem(key, value):
    u, ctx, bitlaw, nozzle, params = _motor_problem()
    omega, bm = u.values["bit_speed"], u.values["motor_torque"]
    good = rotor_solve(omega, u.dt, bm, ctx, bitlaw, nozzle, params)
    assert all(math.isfinite(x) for x in good[:2])
    ctx[key] = value
    assert math.isnan(motor_torque_at_rotor_speed(omega, bm, ctx, nozzle, params))
    w, *_ = fluid_at_bit(math.nan, ctx, nozzle, params)
    assert math.isnan(w)
    omega_new, bm_new, stuck = rotor_solve(omega, u.dt, bm, ctx, bitlaw, nozzle, params)
    assert math.isnan(omega_new) and math.isnan(bm_new) and not stuck


# ============================================================================ P2: no rows kept

def test_advance_last_only_gives_the_last_row_and_the_same_state():
    sc = load_scenario("paper")
    a = Simulation(sc)
    b = Simulation(sc, steady=a.steady)
    a.advance(7, out_every=1)                 # start off a multiple of the step count
    b.advance(7, last_only=True)
    rows = a.advance(500, out_every=1)
    last = b.advance(500, last_only=True)
    assert last.shape == (1, N_OUT)
    np.testing.assert_array_equal(last[0], rows[-1])
    np.testing.assert_array_equal(b.last_row, a.last_row)
    assert b.get_state() == a.get_state()


@pytest.mark.parametrize("name", ["StringHydraulics", "DrillingSystem"])
def test_memory_of_a_dostep_does_not_grow_with_its_length(name):
    u = UNITS[name]()
    u.initialise()
    u.step(0.0, u.dt)
    peaks = {}
    for n in (1, 1200):                       # one solver step; 2 s
        tracemalloc.start()
        u.step(0.0, n * u.dt)
        peaks[n] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    # a row of every solver step would be 1200 × 25 floats = 240 kB more; measured 64 B more
    # (a few Python objects), 10x that
    assert peaks[1200] < peaks[1] + 640, peaks


# ============================================================================ F6: bad references

def test_unknown_or_wrong_type_reference_is_logged_and_not_raised():
    s = _slave("Bit")
    wob = _vr(s, "wob")
    flag = _vr(s, "follow_scenario_schedules")
    value = s.unit.get("wob")
    got = s.get_real([99999, wob, flag])
    assert math.isnan(got[0]) and got[1] == value and math.isnan(got[2])
    assert s.get_integer([99999]) == [0] and s.get_boolean([99999, wob]) == [False, False]
    assert s.get_string([99999]) == [""]
    s.set_real([99999, flag], [1.0, 1.0])
    s.set_integer([99999], [1])
    s.set_boolean([99999], [True])
    s.set_string([wob], ["x"])
    errors = _errors(s)
    assert len(errors) == 11
    assert all(e.startswith("test_Bit: value reference ") for e in errors)
    assert "value reference 99999: no such variable" in errors[0]
    assert f"value reference {flag} (follow_scenario_schedules) is not of type Real" in errors[1]
    assert s.unit.parameters["follow_scenario_schedules"] is True and s.unit.get("wob") == value
    assert s.do_step(0.0, s.unit.dt)          # nothing refused stands


@pytest.mark.parametrize("name", ["StringHydraulics", "DrillingSystem"])
def test_absurdly_long_dostep_is_refused_naming_it(name):
    # no row is allocated any more, so numpy no longer refuses it (P2): the unit does
    s = _slave(name)
    state = s.unit.get_state()
    assert not s.do_step(0.0, 1e20)
    assert "communication step 1e+20 s: 6e+22 solver steps" in _errors(s)[-1]
    assert s.unit.get_state() == state
