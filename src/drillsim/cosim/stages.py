"""The units' steps, compiled: the two stages of a drawworks, motor or bit step in one call each,
over flat arrays of the unit's named values, and what the string publishes after its step
(docs/cosimulation.md).

Each unit reads its inputs and state in the order of a name tuple (`*_INPUTS`) into one float64
array and gets its outputs and new state back in the order of another (`*_OUTPUTS`); the laws
are the shared solver's (drillsim.solver.boundary). What a stage does is told in the units'
docstrings (drillsim.cosim.units); here it is the same arithmetic, compiled, so that a
co-simulated step costs one call per unit instead of a few hundred Python operations.
"""

import math

import numpy as np

from drillsim.jit import jit
from drillsim.physics.bit import cutting_coefficients
from drillsim.solver.boundary import (
    NEWTON_ITERATIONS, bit_on_bottom, bit_response, fluid_at_bit, motor_admittances, nozzle_law, rotor_solve,
    rotor_speed_torque_slope,
)
from drillsim.solver.layout import (
    B_BLOCK, B_BRAKE, B_DRUM_U, B_TD_FILTERED, B_TD_INTEGRAL, B_TD_SPEED, B_TD_TORQUE, IN_BWG, IN_OMG, N_BSTATE, N_INPUT, BL_LINEAR, BL_OMEGA0, BL_ON_BOTTOM, BL_SLOPE, BL_TOB0, D_BHP, D_HOOK, D_SPP, D_SURF_TORQUE, K_AREA_IN,
    K_AREA_OUT, K_CA, K_CI, K_CO, K_CT, K_DEPTH, K_RHO_IN, K_RHO_OUT, K_ZA, K_ZI, K_ZO, K_ZT, N_BITLAW,
    N_CONTEXT, N_NOZZLE, NZ_DP0, NZ_LINEAR, NZ_Q0, NZ_SLOPE, P_JR, P_KAPPA, P_KP, P_MUG, P_QNOM, P_RB,
    P_WEAR, P_ZETA,
)
from drillsim.solver.heun import heun_state, predicted, predictor
from drillsim.solver.ports import drum_law, rotary_table_law, top_drive_law
from drillsim.solver.layout import KIND_DEPTH, S_E
from drillsim.solver.stepper import end_contexts, schedule_value

TWO_PI = 2.0 * math.pi



def _positions(names, of):
    """Where each of `names` stands in `of`."""
    return tuple(of.index(n) for n in names)


# the string's waves at its two ends as it publishes them, and where each stands in a context
# (layout K_*): what the partners read
STRING_TOP = (("top_axial_invariant", K_CA), ("top_axial_impedance", K_ZA),
              ("top_torsional_invariant", K_CT), ("top_torsional_impedance", K_ZT))
STRING_BOTTOM = (("pipe_invariant", K_CI), ("annulus_invariant", K_CO), ("pipe_impedance", K_ZI),
                 ("annulus_impedance", K_ZO), ("axial_invariant", K_CA), ("axial_impedance", K_ZA),
                 ("torsional_invariant", K_CT), ("torsional_impedance", K_ZT),
                 ("bit_bore_area", K_AREA_IN), ("bit_annulus_area", K_AREA_OUT), ("bit_tvd", K_DEPTH),
                 ("bit_pipe_density", K_RHO_IN))


# ----------------------------------------------------------------------------- drawworks

DRAWWORKS_WAVES = ("top_axial_invariant", "top_axial_impedance")
DRAWWORKS_STATE = ("state.drum_velocity", "brake_torque", "block_position")
DRAWWORKS_INPUTS = DRAWWORKS_WAVES + predicted(DRAWWORKS_WAVES) + DRAWWORKS_STATE
DRAWWORKS_LAW = ("surface_velocity", "surface_velocity_slope", "surface_velocity_invariant")
# the drum's law for the step that follows (what a string stepped beside the drawworks takes)
DRAWWORKS_NEXT = tuple(n + "_next" for n in DRAWWORKS_LAW)
DRAWWORKS_OUTPUTS = (DRAWWORKS_LAW + predictor(DRAWWORKS_LAW) + ("hook_load",) + DRAWWORKS_STATE + DRAWWORKS_NEXT
                     + predictor(DRAWWORKS_NEXT))


@jit
def _drawworks_stage(invariant, impedance, u_old, brake_old, block_old, target, h, params):
    """One stage of the drum's port law (ports.drum_law) against the top waves (C, Z). Returns
    the new velocity, brake torque and block position, the velocity's slope against C, and the
    hook load."""
    bstate = np.zeros(N_BSTATE)
    bstate[B_DRUM_U] = u_old
    bstate[B_BRAKE] = brake_old
    bstate[B_BLOCK] = block_old
    inputs = np.zeros(N_INPUT)
    inputs[IN_BWG] = target
    new = np.empty(N_BSTATE)
    u, slope = drum_law(invariant, impedance, bstate, new, inputs, params, h)
    return u, new[B_BRAKE], new[B_BLOCK], slope, invariant - impedance * u


# positions in DRAWWORKS_INPUTS and DRAWWORKS_OUTPUTS (compile-time constants)
_DW_C, _DW_Z, _DW_C1, _DW_Z1, _DW_U, _DW_BRAKE, _DW_BLOCK = _positions(
    DRAWWORKS_WAVES + predicted(DRAWWORKS_WAVES) + DRAWWORKS_STATE, DRAWWORKS_INPUTS)
(_DW_OUT_U, _DW_OUT_SLOPE, _DW_OUT_REF, _DW_OUT_U1, _DW_OUT_SLOPE1, _DW_OUT_REF1, _DW_OUT_HOOK,
 _DW_OUT_STATE_U, _DW_OUT_BRAKE, _DW_OUT_BLOCK, _DW_OUT_NEXT, _DW_OUT_NEXT1) = _positions(
    DRAWWORKS_LAW + predictor(DRAWWORKS_LAW) + ("hook_load",) + DRAWWORKS_STATE + DRAWWORKS_NEXT[:1]
    + predictor(DRAWWORKS_NEXT)[:1], DRAWWORKS_OUTPUTS)


@jit
def _drawworks_heun(c, z, c1, z1, u0, brake0, block0, target, h, params, out, law, law1, state):
    """The drum's two stages against the waves (c, z) and at the predicted state (c1, z1): the
    corrector's law (u, du/dC, C) at out[law:], the predictor's at out[law1:], the state moved to
    the mean of start and corrector at out[state:] (if state ≥ 0). Returns the hook load."""
    u1, brake1, block1, slope1, _hook = _drawworks_stage(c, z, u0, brake0, block0, target, h, params)
    u2, brake2, block2, slope2, hook = _drawworks_stage(c1, z1, u1, brake1, block1, target, h, params)
    out[law], out[law + 1], out[law + 2] = u2, slope2, c1
    out[law1], out[law1 + 1], out[law1 + 2] = u1, slope1, c
    if state >= 0:
        out[state] = heun_state(u0, u2)
        out[state + 1] = heun_state(brake0, brake2)
        out[state + 2] = heun_state(block0, block2)
    return hook


@jit
def drawworks_step(x, params, target, target_next, h, look_ahead, out):
    """A drawworks step from x (DRAWWORKS_INPUTS) with control torque `target`: out
    (DRAWWORKS_OUTPUTS) gets the corrector's law, the predictor's, the hook load and the state
    moved to the mean of start and corrector. `look_ahead`: the law of the step that follows
    (DRAWWORKS_NEXT) is its two stages from the state reached with control torque target_next,
    against the waves at the predicted state (its start, U¹ ≈ U(t + h)) and those extrapolated a
    step further (2 U¹ − U(t): its end); else this step's own."""
    out[_DW_OUT_HOOK] = _drawworks_heun(x[_DW_C], x[_DW_Z], x[_DW_C1], x[_DW_Z1], x[_DW_U], x[_DW_BRAKE],
                                        x[_DW_BLOCK], target, h, params, out, _DW_OUT_U, _DW_OUT_U1, _DW_OUT_STATE_U)
    if look_ahead:
        _drawworks_heun(x[_DW_C1], x[_DW_Z1], 2.0 * x[_DW_C1] - x[_DW_C], 2.0 * x[_DW_Z1] - x[_DW_Z],
                        out[_DW_OUT_STATE_U], out[_DW_OUT_BRAKE], out[_DW_OUT_BLOCK], target_next, h, params, out,
                        _DW_OUT_NEXT, _DW_OUT_NEXT1, -1)
        return
    for j in range(len(DRAWWORKS_LAW)):
        out[_DW_OUT_NEXT + j] = out[_DW_OUT_U + j]
        out[_DW_OUT_NEXT1 + j] = out[_DW_OUT_U1 + j]


# ----------------------------------------------------------------------------- top drive

TOP_DRIVE_WAVES = ("top_torsional_invariant", "top_torsional_impedance")
TOP_DRIVE_STATE = ("state.top_drive_speed", "state.integral_torque", "state.motor_torque", "state.filtered_torque")
TOP_DRIVE_INPUTS = TOP_DRIVE_WAVES + predicted(TOP_DRIVE_WAVES) + TOP_DRIVE_STATE
TOP_DRIVE_LAW = ("top_drive_speed", "top_drive_speed_slope", "top_drive_speed_invariant")
TOP_DRIVE_OUTPUTS = TOP_DRIVE_LAW + predictor(TOP_DRIVE_LAW) + ("top_drive_motor_torque",) + TOP_DRIVE_STATE

_TD_STATE = (B_TD_SPEED, B_TD_INTEGRAL, B_TD_TORQUE, B_TD_FILTERED)
_TD_C, _TD_Z, _TD_C1, _TD_Z1 = _positions(TOP_DRIVE_WAVES + predicted(TOP_DRIVE_WAVES), TOP_DRIVE_INPUTS)
_TD_AT = len(TOP_DRIVE_WAVES) * 2
_TD_OUT_AT = len(TOP_DRIVE_OUTPUTS) - len(TOP_DRIVE_STATE)
(_TD_OUT_W, _TD_OUT_SLOPE, _TD_OUT_REF, _TD_OUT_W1, _TD_OUT_SLOPE1, _TD_OUT_REF1, _TD_OUT_TORQUE) = _positions(
    TOP_DRIVE_LAW + predictor(TOP_DRIVE_LAW) + ("top_drive_motor_torque",), TOP_DRIVE_OUTPUTS)


@jit
def _top_drive_stage(invariant, impedance, bstate, speed_set, drive, h, params, new):
    """One stage of the top torsion port's law (ports.top_drive_law, or the rotary table's when
    not `drive`) against the top waves (C_t, Z_t) from bstate into new. Returns ω(0), dω(0)/dC_t
    and the motor torque T_m (the rotary table's: the surface torque T_s = Z_t ω(0) − C_t)."""
    inputs = np.zeros(N_INPUT)
    inputs[IN_OMG] = speed_set
    for j in range(N_BSTATE):
        new[j] = bstate[j]
    if drive:
        omega, slope = top_drive_law(invariant, impedance, bstate, new, inputs, params, h)
        return omega, slope, new[B_TD_TORQUE]
    omega, slope = rotary_table_law(inputs)
    torque = impedance * omega - invariant
    new[B_TD_SPEED] = omega
    new[B_TD_TORQUE] = torque
    return omega, slope, torque


@jit
def top_drive_step(x, params, speed_set, drive, h, out):
    """A top-drive step from x (TOP_DRIVE_INPUTS) at the set speed ω_g: out (TOP_DRIVE_OUTPUTS)
    gets the corrector's law, the predictor's, the corrector's motor torque (what the monolithic
    diagnostics hold) and the state moved to the mean of start and corrector."""
    b0 = np.zeros(N_BSTATE)
    for j in range(len(_TD_STATE)):
        b0[_TD_STATE[j]] = x[_TD_AT + j]
    b1 = np.empty(N_BSTATE)
    b2 = np.empty(N_BSTATE)
    w1, slope1, _torque1 = _top_drive_stage(x[_TD_C], x[_TD_Z], b0, speed_set, drive, h, params, b1)
    w2, slope2, torque = _top_drive_stage(x[_TD_C1], x[_TD_Z1], b1, speed_set, drive, h, params, b2)
    out[_TD_OUT_W], out[_TD_OUT_SLOPE], out[_TD_OUT_REF] = w2, slope2, x[_TD_C1]
    out[_TD_OUT_W1], out[_TD_OUT_SLOPE1], out[_TD_OUT_REF1] = w1, slope1, x[_TD_C]
    out[_TD_OUT_TORQUE] = torque
    for j in range(len(_TD_STATE)):
        out[_TD_OUT_AT + j] = heun_state(b0[_TD_STATE[j]], b2[_TD_STATE[j]])


# ----------------------------------------------------------------------------- motor

# the string's waves at the bit the motor needs (all it publishes there but the axial
# impedance), and where each goes in a context
PDM_CONTEXT = tuple(entry for entry in STRING_BOTTOM if entry[0] != "axial_impedance")
PDM_WAVES = tuple(n for n, _k in PDM_CONTEXT)
# the bit's linearised laws, in this order in each of the two blocks of the input
PDM_BIT_LAW = ("bit_on_bottom", "bit_torque", "bit_torque_slope", "bit_torque_speed", "bit_torque_invariant",
               "bit_torque_invariant_slope", "bit_torque_next", "bit_torque_time",
               "nozzle_pressure_drop", "nozzle_slope", "nozzle_flow", "bit_torque_after_next")
PDM_INPUTS = (PDM_WAVES + predicted(PDM_WAVES) + predictor(PDM_BIT_LAW) + PDM_BIT_LAW
              + ("state.rotor_speed", "motor_torque"))
# what a stage gives, and of it what the predictor stage publishes
PDM_STAGE = ("bit_speed", "motor_torque", "transmitted_torque", "stator_speed", "motor_mass_flow",
             "motor_flow", "motor_flow_rel", "pdm_pressure_drop", "motor_density", "stalled",
             "motor_mass_flow_slope", "motor_mass_flow_invariant", "stator_speed_slope",
             "stator_speed_invariant")
PDM_PREDICTOR = ("bit_speed", "transmitted_torque", "stator_speed", "motor_mass_flow", "motor_flow",
                 "motor_density", "stalled", "motor_mass_flow_slope", "motor_mass_flow_invariant",
                 "stator_speed_slope", "stator_speed_invariant")
# the motor's laws for the step that follows, each stage's: its law in the bit torque, a point of
# it and its slope dΩ/dB_c (what a bit stepped beside the motor, a step late, closes its own law
# on), and its velocity laws for the string (what a string stepped beside it takes)
PDM_NEXT_FOR_BIT = ("bit_speed_next", "transmitted_torque_next", "bit_speed_torque_slope")
PDM_STRING_LAWS = ("motor_mass_flow", "motor_mass_flow_slope", "motor_mass_flow_invariant", "stator_speed",
                   "stator_speed_slope", "stator_speed_invariant")
PDM_NEXT_FOR_STRING = tuple(n + "_next" for n in PDM_STRING_LAWS)
PDM_NEXT = PDM_NEXT_FOR_BIT + PDM_NEXT_FOR_STRING
PDM_OUTPUTS = PDM_STAGE + predictor(PDM_PREDICTOR) + PDM_NEXT + predictor(PDM_NEXT) + ("state.rotor_speed",)

_PDM_SLOTS = tuple(k for _n, k in PDM_CONTEXT)
_PDM_PREDICTOR_OF_STAGE = _positions(PDM_PREDICTOR, PDM_STAGE)
_N_WAVES = len(PDM_WAVES)
_N_LAW = len(PDM_BIT_LAW)
# where each of the bit's laws stands in a block of PDM_BIT_LAW (compile-time constants)
(_LAW_ON_BOTTOM, _LAW_TORQUE, _LAW_SLOPE, _LAW_SPEED, _LAW_INVARIANT, _LAW_INVARIANT_SLOPE, _LAW_NEXT,
 _LAW_TIME, _LAW_NOZZLE_DP, _LAW_NOZZLE_SLOPE, _LAW_NOZZLE_FLOW, _LAW_AFTER_NEXT) = _positions(
    ("bit_on_bottom", "bit_torque", "bit_torque_slope", "bit_torque_speed", "bit_torque_invariant",
     "bit_torque_invariant_slope", "bit_torque_next", "bit_torque_time", "nozzle_pressure_drop",
     "nozzle_slope", "nozzle_flow", "bit_torque_after_next"), PDM_BIT_LAW)
_PDM_ROTOR = 2 * (_N_WAVES + _N_LAW)


@jit
def _pdm_stage(x, waves, law, omega_old, bm_guess, t, h, params):
    """One backward-Euler stage of the rotor against the waves at x[waves:] and the bit's laws
    at x[law:]. Returns the stage's values in PDM_STAGE order and after them dΩ/dB_c, the
    rotor's answer as a law in the bit torque (0 while stuck: Ω = 0 whatever the bit holds)."""
    ctx = np.zeros(N_CONTEXT)
    for j in range(_N_WAVES):
        ctx[_PDM_SLOTS[j]] = x[waves + j]
    bitlaw = np.zeros(N_BITLAW)
    bitlaw[BL_LINEAR] = 1.0
    bitlaw[BL_ON_BOTTOM] = 1.0 if x[law + _LAW_ON_BOTTOM] >= 0.5 else 0.0
    # the bit's law moved to this step's rock (if it was made in an earlier step: the step
    # before, or two before for the look-ahead of a motor stepped beside the bit) and to this
    # stage's axial wave: exact at a converged exchange, and in a single Gauss–Seidel pass a
    # one-step lag of second order instead of first
    earlier = x[law + _LAW_TIME] + 0.5 * h <= t
    tob0 = x[law + _LAW_NEXT] if earlier else x[law + _LAW_TORQUE]
    if x[law + _LAW_TIME] + 1.5 * h <= t:
        tob0 = x[law + _LAW_AFTER_NEXT]
    bitlaw[BL_TOB0] = tob0 + x[law + _LAW_INVARIANT_SLOPE] * (ctx[K_CA] - x[law + _LAW_INVARIANT])
    bitlaw[BL_SLOPE] = x[law + _LAW_SLOPE]
    bitlaw[BL_OMEGA0] = x[law + _LAW_SPEED]
    nozzle = np.zeros(N_NOZZLE)
    nozzle[NZ_LINEAR] = 1.0
    nozzle[NZ_DP0] = x[law + _LAW_NOZZLE_DP]
    nozzle[NZ_SLOPE] = x[law + _LAW_NOZZLE_SLOPE]
    nozzle[NZ_Q0] = x[law + _LAW_NOZZLE_FLOW]
    omega, bm, stuck = rotor_solve(omega_old, h, bm_guess, ctx, bitlaw, nozzle, params)
    w, rho, q, dpi, _dph = fluid_at_bit(bm, ctx, nozzle, params)
    dw, domega = motor_admittances(omega, bm, ctx, nozzle, params)
    dspeed = 0.0 if stuck else rotor_speed_torque_slope(omega, bm, h, ctx, nozzle, params)
    return (omega, bm, bm - params[P_JR] * (omega - omega_old) / h, (-bm - ctx[K_CT]) / ctx[K_ZT], w,
            q, q / params[P_QNOM], dpi + params[P_KP] * bm, rho, 1.0 if stuck else 0.0,
            dw, ctx[K_CI] - ctx[K_CO], domega, ctx[K_CT], dspeed)


_N_STAGE = len(PDM_STAGE)
_PDM_NEXT_AT = _N_STAGE + len(PDM_PREDICTOR)
_PDM_STRING_LAWS_OF_STAGE = _positions(PDM_STRING_LAWS, PDM_STAGE)


@jit
def _pdm_next(stage, out, at):
    """A stage's laws (its point of the law in the bit torque and its slope, its velocity laws),
    in PDM_NEXT order at out[at:]."""
    out[at] = stage[0]
    out[at + 1] = stage[2]
    out[at + 2] = stage[_N_STAGE]
    for j in range(len(_PDM_STRING_LAWS_OF_STAGE)):
        out[at + len(PDM_NEXT_FOR_BIT) + j] = stage[_PDM_STRING_LAWS_OF_STAGE[j]]


@jit
def pdm_step(x, params, t, h, look_ahead, out):
    """A motor step from x (PDM_INPUTS): out (PDM_OUTPUTS) gets the corrector stage's values,
    the predictor's laws and the rotor speed moved to the mean of start and corrector. The
    predictor starts from the last corrector's motor torque.

    `look_ahead`: the law of the step that follows (PDM_NEXT) is its two stages taken from the
    state reached, against the waves at the predicted state (its start, U¹ ≈ U(t + h)) and those
    extrapolated a step further (2 U¹ − U(t): its end), with the bit's laws at hand — the points
    lie on the laws of that step, which move with the bit's new laws only through the bit torque.
    Else this step's own."""
    omega0 = x[_PDM_ROTOR]
    first = _pdm_stage(x, 0, 2 * _N_WAVES, omega0, x[_PDM_ROTOR + 1], t, h, params)
    second = _pdm_stage(x, _N_WAVES, 2 * _N_WAVES + _N_LAW, first[0], first[1], t, h, params)
    for j in range(_N_STAGE):
        out[j] = second[j]
    for j in range(len(_PDM_PREDICTOR_OF_STAGE)):
        out[_N_STAGE + j] = first[_PDM_PREDICTOR_OF_STAGE[j]]
    omega = heun_state(omega0, second[0])
    out[_PDM_NEXT_AT + 2 * len(PDM_NEXT)] = omega
    if not look_ahead:
        _pdm_next(second, out, _PDM_NEXT_AT)
        _pdm_next(first, out, _PDM_NEXT_AT + len(PDM_NEXT))
        return
    ahead = x.copy()
    for j in range(_N_WAVES):
        ahead[j] = x[_N_WAVES + j]
        ahead[_N_WAVES + j] = 2.0 * x[_N_WAVES + j] - x[j]
    next_first = _pdm_stage(ahead, 0, 2 * _N_WAVES, omega, second[1], t + h, h, params)
    next_second = _pdm_stage(ahead, _N_WAVES, 2 * _N_WAVES + _N_LAW, next_first[0], next_first[1], t + h, h,
                             params)
    total = next_first[0] + next_first[2] + next_first[_N_STAGE] + next_second[0] + next_second[2]
    if math.isfinite(total + next_second[_N_STAGE]):
        first, second = next_first, next_second
    # else (no solution against the waves carried a step on): this step's own, the step not refused
    _pdm_next(second, out, _PDM_NEXT_AT)
    _pdm_next(first, out, _PDM_NEXT_AT + len(PDM_NEXT))


# ----------------------------------------------------------------------------- bit

BIT_WAVES = ("axial_invariant", "axial_impedance")
# the motor's answers: the bit speed and the torque it transmits, the stuck flag, the flow, and
# the motor's law in the bit torque for the step that follows (PDM_NEXT)
BIT_MOTOR = ("bit_speed", "transmitted_torque", "stalled", "motor_flow", "motor_density") + PDM_NEXT_FOR_BIT
BIT_STATE = ("bit_depth", "hole_depth")
BIT_INPUTS = (BIT_WAVES + predicted(BIT_WAVES) + predictor(BIT_MOTOR) + BIT_MOTOR + BIT_STATE
              + ("intrinsic_energy",))
# what the bit's laws give at a bit speed (bit_linearisation), and of it what the predictor
# stage publishes
BIT_LINEARISATION = ("bit_torque", "bit_torque_next", "bit_torque_time", "bit_torque_slope", "bit_torque_speed",
                     "bit_torque_invariant", "bit_torque_invariant_slope", "bit_on_bottom",
                     "nozzle_pressure_drop", "nozzle_slope", "nozzle_flow", "wob", "tob", "bit_velocity",
                     "bit_velocity_slope", "bit_velocity_invariant", "rop", "depth_of_cut", "bit_velocity_next",
                     "bit_velocity_slope_next", "bit_torque_after_next")
BIT_PREDICTOR = ("bit_torque", "bit_torque_slope", "bit_torque_speed", "bit_torque_invariant",
                 "bit_torque_invariant_slope", "bit_torque_next", "bit_torque_time", "bit_on_bottom",
                 "bit_velocity", "bit_velocity_slope", "bit_velocity_invariant", "nozzle_pressure_drop",
                 "nozzle_slope", "nozzle_flow", "bit_velocity_next", "bit_velocity_slope_next", "bit_torque_after_next")
BIT_OUTPUTS = BIT_LINEARISATION + predictor(BIT_PREDICTOR) + BIT_STATE

_N_LIN = len(BIT_LINEARISATION)
_BIT_PREDICTOR_OF_LIN = _positions(BIT_PREDICTOR, BIT_LINEARISATION)
# where each value stands in BIT_LINEARISATION (compile-time constants)
(_LIN_TORQUE, _LIN_NEXT, _LIN_TIME, _LIN_SLOPE, _LIN_SPEED, _LIN_INVARIANT, _LIN_INVARIANT_SLOPE,
 _LIN_ON_BOTTOM, _LIN_NOZZLE_DP, _LIN_NOZZLE_SLOPE, _LIN_NOZZLE_FLOW, _LIN_WOB, _LIN_TOB, _LIN_VELOCITY,
 _LIN_VELOCITY_SLOPE, _LIN_VELOCITY_INVARIANT, _LIN_ROP, _LIN_DEPTH_OF_CUT, _LIN_VELOCITY_NEXT,
 _LIN_VELOCITY_SLOPE_NEXT, _LIN_AFTER_NEXT) = _positions(
    ("bit_torque", "bit_torque_next", "bit_torque_time", "bit_torque_slope", "bit_torque_speed",
     "bit_torque_invariant", "bit_torque_invariant_slope", "bit_on_bottom", "nozzle_pressure_drop",
     "nozzle_slope", "nozzle_flow", "wob", "tob", "bit_velocity", "bit_velocity_slope",
     "bit_velocity_invariant", "rop", "depth_of_cut", "bit_velocity_next", "bit_velocity_slope_next",
     "bit_torque_after_next"), BIT_LINEARISATION)
_BIT_MOTOR_AT = 2 * len(BIT_WAVES)
_MOTOR_NEXT_SPEED, _MOTOR_NEXT_TORQUE, _MOTOR_SPEED_SLOPE = _positions(PDM_NEXT_FOR_BIT, BIT_MOTOR)
_BIT_DEPTH = _BIT_MOTOR_AT + 2 * len(BIT_MOTOR)


@jit
def bit_linearisation(ctx, omega, on_bottom, stuck, e, transmitted_torque, q, rho, params, out, at):
    """The bit's outputs for the motor, in BIT_LINEARISATION order at out[at:]: the cutting law's
    TOB and its slope at Ω against the axial wave (at Ω → 0⁺ while stuck: the torque that would
    start the bit), and the nozzle loss with its slope at Q. Stuck, the reported TOB is the
    torque the rotor transmits."""
    h, u, wob, tob, dtob = bit_response(max(omega, 0.0) if stuck else omega, False, on_bottom, ctx, e, params)
    law_tob = tob
    dtob_dc = 0.0
    a1 = 0.0
    w = 0.0
    if on_bottom and -ctx[K_CA] > 0.0:
        a1, _a2, b1, _b2 = cutting_coefficients(h, params[P_RB], e, params[P_ZETA], params[P_KAPPA],
                                                params[P_WEAR], params[P_MUG])
        w = max(omega, 0.0) / TWO_PI
        dtob_dc = -b1 / (a1 + ctx[K_ZA] * w)   # h = (−C_a − a2)/(a1 + ZΩ/2π)
    if not on_bottom:
        du = -1.0 / ctx[K_ZA]
    elif stuck:
        h, u, wob, tob, du = 0.0, 0.0, -ctx[K_CA], transmitted_torque, 0.0
    else:
        du = -w / (a1 + ctx[K_ZA] * w) if -ctx[K_CA] > 0.0 else 0.0
    nz = np.zeros(N_NOZZLE)
    dph, dph_dq = nozzle_law(q, rho, nz, params)
    out[at + _LIN_TORQUE] = law_tob
    out[at + _LIN_NEXT] = law_tob
    out[at + _LIN_AFTER_NEXT] = law_tob
    out[at + _LIN_TIME] = 0.0
    out[at + _LIN_SLOPE] = dtob
    out[at + _LIN_SPEED] = omega
    out[at + _LIN_INVARIANT] = ctx[K_CA]
    out[at + _LIN_INVARIANT_SLOPE] = dtob_dc
    out[at + _LIN_ON_BOTTOM] = 1.0 if on_bottom else 0.0
    out[at + _LIN_NOZZLE_DP] = dph
    out[at + _LIN_NOZZLE_SLOPE] = dph_dq
    out[at + _LIN_NOZZLE_FLOW] = q
    out[at + _LIN_WOB] = wob
    out[at + _LIN_TOB] = tob
    out[at + _LIN_VELOCITY] = u
    out[at + _LIN_VELOCITY_SLOPE] = du
    out[at + _LIN_VELOCITY_INVARIANT] = ctx[K_CA]
    out[at + _LIN_ROP] = u if on_bottom else 0.0
    out[at + _LIN_DEPTH_OF_CUT] = h
    out[at + _LIN_VELOCITY_NEXT] = u
    out[at + _LIN_VELOCITY_SLOPE_NEXT] = du


@jit
def _axial_context(x, waves):
    ctx = np.zeros(N_CONTEXT)
    ctx[K_CA] = x[waves]
    ctx[K_ZA] = x[waves + 1]
    return ctx


@jit
def motor_bit_speed(ctx, on_bottom, e, speed, torque, speed_slope, params):
    """The bit speed where the bit's torque law B_c(Ω) (eq. 27 against the axial wave ctx, rock
    e) meets the motor's law in the bit torque, Ω = Ω_m + (dΩ/dB_c)(B_c − B_m,t) through a point
    of it (speed Ω_m, transmitted torque B_m,t): the two laws the monolithic bottom closure
    solves together, by Newton on g(Ω) = B_c(Ω) − B_m,t − (Ω − Ω_m)/(dΩ/dB_c). g rises with Ω
    (−1/(dΩ/dB_c) = J_r/Δt + 1/m exceeds |dB_c/dΩ|, the rotor solve's own condition). NaN where
    the motor's law does not move with the torque (stuck, no flow), where Newton fails or would
    need Ω ≤ 0 on bottom (a stall is the motor's to decide)."""
    if not speed_slope < 0.0:
        return math.nan
    omega = speed
    for _ in range(2 * NEWTON_ITERATIONS):
        if on_bottom and not omega > 0.0:
            return math.nan
        _h, _u, _wob, tob, dtob = bit_response(omega, False, on_bottom, ctx, e, params)
        step = (tob - torque - (omega - speed) / speed_slope) / (dtob - 1.0 / speed_slope)
        if not math.isfinite(step):
            return math.nan
        omega -= step
        if abs(step) <= 1e-13 * (abs(omega) + 1.0):
            return omega if omega > 0.0 or not on_bottom else math.nan
    return math.nan


@jit
def _bit_stage(x, waves, motor, depth, hole, e, h, params, out, at, lagged, speed_shift):
    """One stage of the bit from (depth, hole) against the axial wave at x[waves:] and the
    motor's answers at x[motor:]: its linearisation at out[at:]. Returns the new depth and hole,
    and the bit speed and contact its torque law was made for. `lagged`: the motor's answers are
    of the step before (a master that steps the bit beside the motor), extrapolated; the bit
    speed is then where the bit's law meets the motor's law for this step (PDM_NEXT_FOR_BIT, its speed
    moved by speed_shift; motor_bit_speed), the extrapolated speed where they do not meet."""
    ctx = _axial_context(x, waves)
    on_bottom = bit_on_bottom(ctx, depth, hole, h)
    omega = x[motor]
    stuck = on_bottom and x[motor + 2] >= 0.5
    if lagged and not stuck:
        met = motor_bit_speed(ctx, on_bottom, e, x[motor + _MOTOR_NEXT_SPEED] + speed_shift,
                              x[motor + _MOTOR_NEXT_TORQUE], x[motor + _MOTOR_SPEED_SLOPE], params)
        if met == met:
            omega = met
    bit_linearisation(ctx, omega, on_bottom, stuck, e, x[motor + 1], x[motor + 3], x[motor + 4], params, out, at)
    new = depth + h * out[at + _LIN_VELOCITY]
    return new, max(hole, new), max(omega, 0.0) if stuck else omega, on_bottom, stuck


@jit
def _velocity_law_next(x, waves, motor, omega, on_bottom, stuck, e_next, lagged, speed_shift, params, lin):
    """A stage's velocity law (u, du/dC_a) at the next step's rock e_next into lin (BIT_LINEARISATION):
    at the stage's bit speed, or (`lagged`) where that rock's torque law meets the motor's law
    (motor_bit_speed), as the speed of a bit stepped beside the motor moves with the rock."""
    ctx = _axial_context(x, waves)
    if lagged and on_bottom and not stuck:
        met = motor_bit_speed(ctx, on_bottom, e_next, x[motor + _MOTOR_NEXT_SPEED] + speed_shift,
                              x[motor + _MOTOR_NEXT_TORQUE], x[motor + _MOTOR_SPEED_SLOPE], params)
        if met == met:
            omega = met
    law = np.empty(_N_LIN)
    bit_linearisation(ctx, omega, on_bottom, stuck, e_next, x[motor + 1], x[motor + 3], x[motor + 4], params, law, 0)
    lin[_LIN_VELOCITY_NEXT] = law[_LIN_VELOCITY]
    lin[_LIN_VELOCITY_SLOPE_NEXT] = law[_LIN_VELOCITY_SLOPE]


@jit
def rock_energy(sched_keys, sched_values, sched_len, sched_kind, follow, fixed, t, hole_depth):
    """The intrinsic specific energy e at time t and hole depth: the scenario's table (by time
    or by depth) when `follow`, else the input `fixed`."""
    if not follow:
        return fixed
    x = hole_depth if sched_kind[S_E] == KIND_DEPTH else t
    return schedule_value(sched_keys, sched_values, sched_len, S_E, x)


@jit
def bit_step(x, params, sched_keys, sched_values, sched_len, sched_kind, follow, lagged, t, h, out):
    """A bit step from x (BIT_INPUTS), the rock from the scenario's table when `follow` (else
    x's intrinsic_energy): out (BIT_OUTPUTS) gets the corrector stage's linearisation, the
    predictor's laws and the bit depth moved to the mean of start and corrector. Both stages'
    torque laws are stamped with the step's start t and offered again at the rock of the step
    that follows (bit_torque_next), for a motor that steps before the bit, and so are its velocity
    laws (bit_velocity_next, bit_velocity_slope_next), for a string that steps beside the bit;
    the torque laws also at the rock of the step after that (bit_torque_after_next), for the
    look-ahead of a motor that steps beside the bit.
    `lagged`: the motor's answers are of the step before (_bit_stage)."""
    depth0, hole0 = x[_BIT_DEPTH], x[_BIT_DEPTH + 1]
    fixed = x[_BIT_DEPTH + 2]
    e = rock_energy(sched_keys, sched_values, sched_len, sched_kind, follow, fixed, t, hole0)
    first = np.empty(_N_LIN)
    depth1, hole1, omega1, on1, stuck1 = _bit_stage(x, 0, _BIT_MOTOR_AT, depth0, hole0, e, h, params, first, 0,
                                                    lagged, 0.0)
    # the corrector's motor law starts from the predictor's speed: moved by where the bit's
    # predictor met it, ∂Ω²/∂Ω¹ = (J_r/Δt)/(J_r/Δt + 1/m) = −(J_r/Δt) dΩ²/dB_c
    corrector = _BIT_MOTOR_AT + len(BIT_MOTOR)
    shift = (-params[P_JR] / h * x[corrector + _MOTOR_SPEED_SLOPE]
             * (omega1 - x[_BIT_MOTOR_AT + _MOTOR_NEXT_SPEED])) if lagged else 0.0
    depth2, _hole2, omega2, on2, stuck2 = _bit_stage(x, 2, corrector, depth1, hole1, e, h, params, out, 0, lagged,
                                                     shift)
    depth = heun_state(depth0, depth2)
    hole = max(hole0, depth)
    e_next = rock_energy(sched_keys, sched_values, sched_len, sched_kind, follow, fixed, t + h, hole)
    first[_LIN_TIME] = t
    out[_LIN_TIME] = t
    if e_next != e:
        first[_LIN_NEXT] = bit_response(omega1, False, on1, _axial_context(x, 0), e_next, params)[3]
        out[_LIN_NEXT] = bit_response(omega2, False, on2, _axial_context(x, 2), e_next, params)[3]
        _velocity_law_next(x, 0, _BIT_MOTOR_AT, omega1, on1, stuck1, e_next, lagged, 0.0, params, first)
        _velocity_law_next(x, 2, corrector, omega2, on2, stuck2, e_next, lagged, shift, params, out)
    # and at the rock of the step after that, for the look-ahead of a motor stepped beside the bit
    e_after = rock_energy(sched_keys, sched_values, sched_len, sched_kind, follow, fixed, t + 2.0 * h, hole)
    first[_LIN_AFTER_NEXT] = first[_LIN_NEXT]
    out[_LIN_AFTER_NEXT] = out[_LIN_NEXT]
    if e_after != e_next:
        first[_LIN_AFTER_NEXT] = bit_response(omega1, False, on1, _axial_context(x, 0), e_after, params)[3]
        out[_LIN_AFTER_NEXT] = bit_response(omega2, False, on2, _axial_context(x, 2), e_after, params)[3]
    for j in range(len(_BIT_PREDICTOR_OF_LIN)):
        out[_N_LIN + j] = first[_BIT_PREDICTOR_OF_LIN[j]]
    out[_N_LIN + len(_BIT_PREDICTOR_OF_LIN)] = depth
    out[_N_LIN + len(_BIT_PREDICTOR_OF_LIN) + 1] = hole


# ----------------------------------------------------------------------------- string

# the bottom annulus density and the surface readings, beside the waves (STRING_TOP,
# STRING_BOTTOM; each also at its predicted state U¹)
STRING_ANNULUS_DENSITY = ("bit_annulus_density", K_RHO_OUT)
STRING_READINGS = (("hook_load", D_HOOK), ("standpipe_pressure", D_SPP), ("surface_torque", D_SURF_TORQUE),
                   ("bottomhole_pressure", D_BHP))
_ENDS = STRING_TOP + STRING_BOTTOM + (STRING_ANNULUS_DENSITY,)
# in this order: the end contexts at the state reached (what a unit starts from too), the
# readings, the contexts at the last predicted state
STRING_PUBLISHED = (tuple(n for n, _k in _ENDS) + tuple(n for n, _k in STRING_READINGS)
                    + predicted(n for n, _k in STRING_TOP + STRING_BOTTOM))
STRING_ENDS = len(_ENDS)

_TOP_SLOTS = tuple(k for _n, k in STRING_TOP)
_BOTTOM_SLOTS = tuple(k for _n, k in STRING_BOTTOM) + (STRING_ANNULUS_DENSITY[1],)
_READING_SLOTS = tuple(k for _n, k in STRING_READINGS)


@jit
def _end_values(ctx_top, ctx_bottom, n_bottom, out, at):
    for j in range(len(_TOP_SLOTS)):
        out[at + j] = ctx_top[_TOP_SLOTS[j]]
    for j in range(n_bottom):
        out[at + len(_TOP_SLOTS) + j] = ctx_bottom[_BOTTOM_SLOTS[j]]


@jit
def publish_string_ends(U, rho, cells, faces, params, diag, ctx_top, ctx_bottom, out):
    """What the string publishes after a step, into out in STRING_PUBLISHED order: the contexts
    the last corrector stage left in ctx_top / ctx_bottom (those of the predicted state U¹), the
    surface readings of diag, and the contexts of the state reached (end_contexts, written into
    ctx_top / ctx_bottom)."""
    readings = STRING_ENDS
    predicted = readings + len(_READING_SLOTS)
    _end_values(ctx_top, ctx_bottom, len(STRING_BOTTOM), out, predicted)
    for j in range(len(_READING_SLOTS)):
        out[readings + j] = diag[_READING_SLOTS[j]]
    end_contexts(U, rho, cells, faces, params, ctx_top, ctx_bottom)
    _end_values(ctx_top, ctx_bottom, len(_BOTTOM_SLOTS), out, 0)
