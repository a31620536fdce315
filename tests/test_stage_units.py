"""The partner units' pieces of the stage-exact coupling (docs/cosimulation.md): the laws they
hand each other are the derivatives they claim to be, the torque the rotor transmits closes the
rotor balance, a slave's fast input path keeps the rules of Unit.set, and each unit's step is
the solver's Heun structure."""

import math

import numpy as np
import pytest

from drillsim.cosim import stages
from drillsim.cosim.subsystems import UNITS
from drillsim.cosim.units import BitUnit, UnitError
from drillsim.physics.bit import cutting_coefficients
from drillsim.solver import layout as L
from drillsim.solver.boundary import bit_response


def _bit():
    unit = UNITS["Bit"]()
    unit.initialise()
    return unit


@pytest.mark.parametrize("scale", [1.0, 1.3, 3.0])  # sharp branch, near and past wear-flat contact
def test_bit_torque_sensitivity_to_the_axial_wave_is_its_derivative(scale):
    """bit_torque_invariant_slope = ∂B_c/∂C_a at fixed Ω against a central difference of the
    bit law itself (relative 1e-6)."""
    unit = _bit()
    params = unit.steady.model.params
    e = unit.steady.point["intrinsic_energy_Pa"]
    ctx = np.zeros(L.N_CONTEXT)
    ctx[L.K_CA] = unit.get("axial_invariant") * scale
    ctx[L.K_ZA] = unit.get("axial_impedance")
    omega = unit.get("bit_speed")
    out = BitUnit.linearisation(ctx, omega, True, False, e, 0.0, unit.get("motor_flow"),
                                unit.get("motor_density"), params)
    step = 1e-4 * abs(ctx[L.K_CA])
    up, down = ctx.copy(), ctx.copy()
    up[L.K_CA] += step
    down[L.K_CA] -= step
    fd = (bit_response(omega, False, True, up, e, params)[3]
          - bit_response(omega, False, True, down, e, params)[3]) / (2 * step)
    assert out["bit_torque_invariant"] == ctx[L.K_CA]
    assert fd < 0.0  # a harder push (C_a more negative) cuts deeper
    assert abs(out["bit_torque_invariant_slope"] - fd) <= 1e-6 * abs(fd)


def test_stuck_bit_reports_the_transmitted_torque_and_offers_the_starting_law():
    """Stuck: u = 0, WOB = −C_a, TOB = the torque the rotor transmits; the law the motor sees
    is the cutting law at Ω → 0⁺ (the torque that would start the bit)."""
    unit = _bit()
    params = unit.steady.model.params
    e = unit.steady.point["intrinsic_energy_Pa"]
    ctx = np.zeros(L.N_CONTEXT)
    ctx[L.K_CA] = unit.get("axial_invariant")
    ctx[L.K_ZA] = unit.get("axial_impedance")
    out = BitUnit.linearisation(ctx, 0.0, True, True, e, 1234.5, unit.get("motor_flow"),
                                unit.get("motor_density"), params)
    re, push = params[L.P_RB] * e, -ctx[L.K_CA]
    h0 = push / (re * (params[L.P_ZETA] + params[L.P_KAPPA]))     # sharp branch, Ω = 0
    if h0 >= params[L.P_WEAR] / params[L.P_KAPPA]:                # wear flats in contact
        h0 = (push - re * params[L.P_WEAR]) / (re * params[L.P_ZETA])
    _a1, _a2, b1, b2 = cutting_coefficients(h0, params[L.P_RB], e, params[L.P_ZETA], params[L.P_KAPPA],
                                            params[L.P_WEAR], params[L.P_MUG])
    assert out["bit_velocity"] == 0.0 and out["rop"] == 0.0 and out["depth_of_cut"] == 0.0
    assert out["wob"] == -ctx[L.K_CA]
    assert out["tob"] == 1234.5
    assert math.isclose(out["bit_torque"], b1 * h0 + b2, rel_tol=1e-12)


def test_pdm_transmitted_torque_closes_the_rotor_balance():
    """J_r (Ω − Ωⁿ)/h = B_m − B_transmitted in each stage: the corrector's from the predictor's
    speed, the predictor's from the step's start."""
    unit = UNITS["Pdm"]()
    unit.initialise()
    h = unit.dt
    jr = unit.steady.model.params[L.P_JR]
    unit.set("torsional_invariant", unit.get("torsional_invariant") + 400.0)
    unit.set("torsional_invariant_predicted", unit.get("torsional_invariant_predicted") + 500.0)
    start = unit.values["state.rotor_speed"]
    unit.step(0.0, h)
    v = unit.values
    # the predictor's own motor torque is not an output: recover it from its balance
    first = v["bit_speed_predictor"]
    assert first != start
    second_balance = v["motor_torque"] - v["transmitted_torque"]
    assert math.isclose(second_balance, jr * (v["bit_speed"] - first) / h, rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(v["state.rotor_speed"], 0.5 * (start + v["bit_speed"]), rel_tol=1e-15)


def test_drawworks_step_is_the_heun_step_of_the_drum():
    """State to the mean of start and corrector; outputs the corrector's; the predictor's
    velocity and admittance under _predictor."""
    unit = UNITS["Drawworks"]()
    unit.initialise()
    h = unit.dt
    u0, brake0 = unit.values["state.drum_velocity"], unit.get("brake_torque")
    unit.set("top_axial_invariant_predicted", unit.get("top_axial_invariant") + 3e4)
    unit.step(0.0, h)
    v = unit.values
    assert v["surface_velocity_predictor"] == pytest.approx(u0, rel=1e-12)  # same waves, same state
    assert v["surface_velocity"] != v["surface_velocity_predictor"]  # the corrector saw other waves
    assert v["state.drum_velocity"] == pytest.approx(0.5 * (u0 + v["surface_velocity"]), rel=1e-15)
    assert v["brake_torque"] == pytest.approx(brake0, rel=1e-12)
    assert v["hook_load"] == pytest.approx(v["top_axial_invariant_predicted"]
                                           - v["top_axial_impedance_predicted"] * v["surface_velocity"], rel=1e-12)


def test_calculated_solver_step_cannot_be_set():
    unit = UNITS["StringHydraulics"]()
    assert unit.get("solver_step") == pytest.approx(1.0 / 600.0, rel=1e-12)
    with pytest.raises(UnitError, match="calculated"):
        unit.set("solver_step", 0.01)


def test_bit_offers_its_torque_law_at_the_next_steps_rock():
    """Fig. 9's rock hardens ×1.5 at t = 1 s. After the step that ends there, bit_torque_next is
    the same law at the new rock (bit_response at e(1 s)); bit_torque stays at the rock of the
    step it was made in, stamped with that step's start."""
    unit = UNITS["Bit"]()
    unit.set("scenario", "fig9")
    unit.initialise()
    dt = unit.dt
    params = unit.steady.model.params
    e0 = unit._energy(0.0)
    e1 = unit._energy(1.0)
    assert e1 == pytest.approx(1.5 * e0)
    t = 1.0 - dt
    unit.step(t, dt)
    v = unit.values
    ctx = np.zeros(L.N_CONTEXT)
    ctx[L.K_CA], ctx[L.K_ZA] = v["axial_invariant_predicted"], v["axial_impedance_predicted"]
    assert v["bit_torque_time"] == t
    assert v["bit_torque"] == pytest.approx(bit_response(v["bit_speed"], False, True, ctx, e0, params)[3], rel=1e-14)
    assert v["bit_torque_next"] == pytest.approx(bit_response(v["bit_speed"], False, True, ctx, e1, params)[3], rel=1e-14)
    assert v["bit_torque_next"] > 1.05 * v["bit_torque"]  # harder rock, same push: cuts shallower but costlier
    unit.step(1.0, dt)
    assert unit.values["bit_torque_next"] == unit.values["bit_torque"]  # no change of rock ahead


def test_pdm_takes_the_next_rock_law_only_from_an_earlier_step():
    """A law stamped with an earlier step is moved to the next step's rock (a Gauss–Seidel pass
    that steps the motor first); a law of the current step (an iterated exchange) is taken as
    it is, whatever bit_torque_next says."""
    def stepped(stamp, next_torque):
        unit = UNITS["Pdm"]()
        unit.initialise()
        dt = unit.dt
        for sfx in ("", "_predictor"):
            unit.set("bit_torque_time" + sfx, stamp * dt)
            unit.set("bit_torque_next" + sfx, next_torque)
        unit.step(10 * dt, dt)
        return unit.values["bit_speed"]

    pdm = UNITS["Pdm"]()
    base = pdm.get("bit_torque")
    assert stepped(10, 0.5 * base) == stepped(10, 2.0 * base)    # current step: bit_torque
    assert stepped(9, 2.0 * base) < stepped(9, 0.5 * base)       # earlier step: the next-rock law
    assert stepped(9, base) == stepped(10, 0.5 * base)           # ... and nothing else changes


@pytest.mark.parametrize("name, inputs, outputs, unmoved", [
    ("Drawworks", stages.DRAWWORKS_INPUTS, stages.DRAWWORKS_OUTPUTS, {"brake_torque"}),  # follows its control
    ("Pdm", stages.PDM_INPUTS, stages.PDM_OUTPUTS, {"stalled", "stalled_predictor"}),  # the bit still turns
    ("Bit", stages.BIT_INPUTS, stages.BIT_OUTPUTS, {"bit_on_bottom", "bit_on_bottom_predictor"}),
])
def test_a_compiled_step_reads_the_units_inputs_and_writes_every_output(name, inputs, outputs, unmoved):
    """The flat layouts of drillsim.cosim.stages against the unit's declared variables: a step
    reads inputs, outputs and its own state only, and writes every declared Real output (one it
    missed would stay at its start value): against other waves, speeds and flows than the steady
    ones every output moves but the flags that stay."""
    unit_class = UNITS[name]
    declared = {v.name: v for v in unit_class.VARIABLES}
    for n in inputs:
        assert n.startswith("state.") or declared[n].causality in ("input", "output"), n
    assert len(set(outputs)) == len(outputs)
    written = {n for n in outputs if not n.startswith("state.")}
    stamps = set(unit_class.STAMPS)  # written by the unit itself after the compiled step
    assert not written & stamps
    assert written | stamps == {n for n, v in declared.items() if v.causality == "output" and v.kind == "real"}
    unit = unit_class()
    unit.set("scenario", "fig9")
    unit.initialise()
    before = dict(unit.values)
    for n, v in declared.items():  # other waves and laws than the steady ones
        if v.causality == "input" and ("invariant" in n or "speed" in n or "flow" in n):
            unit.set(n, unit.get(n) * 1.01 + 1e-4)
    unit.step(0.0, unit.dt)
    moved = {n for n in written | stamps if unit.values[n] != before[n]}
    assert (written | stamps) - moved == unmoved
    assert all(math.isfinite(unit.values[n]) for n in outputs)


def test_the_string_publishes_every_output_once():
    """stages.STRING_PUBLISHED, what the string writes after every step, is its declared Real
    outputs, each once; the end contexts it starts from come first."""
    declared = {v.name for v in UNITS["StringHydraulics"].VARIABLES if v.causality == "output" and v.kind == "real"}
    assert len(set(stages.STRING_PUBLISHED)) == len(stages.STRING_PUBLISHED)
    assert set(stages.STRING_PUBLISHED) == declared
    unit = UNITS["StringHydraulics"]()
    unit.initialise()
    ends = stages.STRING_PUBLISHED[:stages.STRING_ENDS]
    assert all(not n.endswith("_predicted") for n in ends) and "hook_load" not in ends
    for n in ends:  # at the steady state the predicted waves are the waves
        if n + "_predicted" in declared:
            assert unit.get(n + "_predicted") == unit.get(n)


def _pdm_stage_at_bit_torque(unit, torque):
    """The Pdm's corrector stage from its steady state with the bit holding `torque` (a flat
    bit law): the rotor speed it reaches."""
    from drillsim.solver.boundary import rotor_solve

    v = unit.values
    ctx = np.zeros(L.N_CONTEXT)
    for name, k in stages.PDM_CONTEXT:
        ctx[k] = v[name]
    bitlaw = np.zeros(L.N_BITLAW)
    bitlaw[L.BL_LINEAR], bitlaw[L.BL_ON_BOTTOM], bitlaw[L.BL_TOB0] = 1.0, 1.0, torque
    nozzle = np.zeros(L.N_NOZZLE)
    nozzle[L.NZ_LINEAR] = 1.0
    nozzle[L.NZ_DP0], nozzle[L.NZ_SLOPE], nozzle[L.NZ_Q0] = (v["nozzle_pressure_drop"], v["nozzle_slope"],
                                                             v["nozzle_flow"])
    omega, _bm, stuck = rotor_solve(v["state.rotor_speed"], unit.dt, v["motor_torque"], ctx, bitlaw, nozzle,
                                    unit.steady.model.params)
    assert not stuck
    return omega


def test_motor_law_in_the_bit_torque_is_its_derivative():
    """bit_speed_torque_slope = dΩ/dB_c of the rotor's backward-Euler step, motor and fluid jump
    included, against a central difference of the rotor solve itself (relative 1e-6); the law
    passes through the steady point (to the steady state's own solve, 1e-6)."""
    unit = UNITS["Pdm"]()
    unit.initialise()
    torque = unit.get("transmitted_torque_next")
    step = 1e-4 * torque
    fd = (_pdm_stage_at_bit_torque(unit, torque + step) - _pdm_stage_at_bit_torque(unit, torque - step)) / (2 * step)
    assert fd < 0.0  # a harder bit slows the rotor
    assert abs(unit.get("bit_speed_torque_slope") - fd) <= 1e-6 * abs(fd)
    assert _pdm_stage_at_bit_torque(unit, torque) == pytest.approx(unit.get("bit_speed_next"), rel=1e-6)


def test_bit_meets_the_motor_law_where_both_laws_hold():
    """stages.motor_bit_speed: at the speed it returns the bit's own torque law equals the motor's
    linear law in the bit torque; at the rock of fig. 9 after its hardening the bit turns slower
    and takes more torque; a motor law that does not move with the torque is no law (NaN)."""
    unit = _bit()
    params = unit.steady.model.params
    e = unit.steady.point["intrinsic_energy_Pa"]
    ctx = np.zeros(L.N_CONTEXT)
    ctx[L.K_CA], ctx[L.K_ZA] = unit.get("axial_invariant"), unit.get("axial_impedance")
    pdm = UNITS["Pdm"]()
    speed, torque, slope = (pdm.get("bit_speed_next"), pdm.get("transmitted_torque_next"),
                            pdm.get("bit_speed_torque_slope"))
    steady = stages.motor_bit_speed(ctx, True, e, speed, torque, slope, params)
    assert steady == pytest.approx(speed, rel=1e-9)
    harder = stages.motor_bit_speed(ctx, True, 1.5 * e, speed, torque, slope, params)
    tob = bit_response(harder, False, True, ctx, 1.5 * e, params)[3]
    assert tob == pytest.approx(torque + (harder - speed) / slope, rel=1e-12)
    assert harder < speed and tob > torque
    assert math.isnan(stages.motor_bit_speed(ctx, True, e, speed, torque, 0.0, params))


def test_pdm_looks_ahead_only_when_predicting():
    """The Pdm's laws for the step that follows are that step's stages from the state reached
    with predict_lagged_inputs (they differ from this step's after a change of the waves), and
    this step's own without it (nothing computed)."""
    def stepped(predict):
        unit = UNITS["Pdm"]()
        unit.set("predict_lagged_inputs", predict)
        unit.initialise()
        unit.set("torsional_invariant_predicted", unit.get("torsional_invariant_predicted") + 500.0)
        unit.step(0.0, unit.dt)
        return unit.values

    own, ahead = stepped(False), stepped(True)
    for sfx in ("", "_predictor"):
        assert own["bit_speed_next" + sfx] == own["bit_speed" + sfx]
        assert own["stator_speed_next" + sfx] == own["stator_speed" + sfx]
        assert ahead["bit_speed_next" + sfx] != ahead["bit_speed" + sfx]
    assert ahead["bit_speed"] == own["bit_speed"]  # the step itself is the same
