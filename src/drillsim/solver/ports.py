"""Port laws: what closes each end of the string, one law per end and wave family.

A string end exposes, per wave family, the invariant its waves carry to the boundary and the
impedance (drillsim.solver.boundary, layout K_*). A port law takes the invariant C and the
impedance Z (with its own state, the inputs, the parameters and the step) and returns the
velocity it imposes with that velocity's slope against C; it advances its own state into the
stage's new boundary state and writes its diagnostics. The face then follows from the
characteristic relation alone (T_e = C − Z u at the top, …), so the stepper never names a law:
it calls `close_top` / `close_bottom`, which dispatch on the law each end has registered in a
PORTS array (one entry per port, PortSlot order).

    port            laws                                   velocity returned
    top axial       DRUM (drawworks, eqs. 28, 30)          u(0)
                    VELOCITY_LAW (a partner's, linear)
    top torsion     ROTARY_TABLE (ω_g prescribed)          ω(0)
                    DRIVE (top drive, MODEL.md §12)
                    VELOCITY_LAW (a partner's, linear: TopDrive)
    bottom          MOTOR_AND_BIT (eqs. 20–27, 33–35)      W, u(L), ω_s(L) together
                    VELOCITY_LAWS (a partner's, linear)

The top fluid (pump Q_g and choke P_g, eqs. 31–32) has one law. A VELOCITY_LAW is the
co-simulation's: a partner solved its own law against the string's waves and sent the velocity
it found v at the invariant C_ref it solved for, with the slope s = dv/dC; the string
re-evaluates v + s (C − C_ref) against its current waves in every stage (layout BV_*).

Between the string's top rotation and its law may stand a port element (drillsim.solver.elements,
a memoryless torque such as a drag): the law then runs against the characteristic (C', Z') the
element leaves it, the face from the string's own.
"""

from enum import IntEnum

import numpy as np

from drillsim.jit import jit
from drillsim.physics.autodriller import OFF, measured_signal, pi_sample
from drillsim.physics.drawworks import brake_torque_update, drum_velocity_implicit
from drillsim.physics.top_drive import top_drive_stage
from drillsim.solver.boundary import (
    bottom_closure, bottom_faces, bottomhole_pressure, top_axial_from_velocity, top_fluid,
    top_torsion_from_velocity,
)
from drillsim.solver.schedule import schedule_value
from drillsim.solver.layout import (
    B_AD_BLOCK, B_AD_INTEGRAL, B_AD_OUTPUT, B_AD_SAMPLES, B_AD_TIME, B_BLOCK, B_BRAKE, B_DRUM_U,
    B_TD_FILTERED, B_TD_INTEGRAL, B_TD_SPEED, B_TD_TORQUE,
    BV_BOTTOM_OMEGA, BV_BOTTOM_U, BV_BOTTOM_W, BV_TOP_OMEGA, BV_TOP_U, D_BHP, D_SURF_TORQUE, D_TD_TORQUE,
    D_HOOK, D_SPP, D_SRP, D_TOP_ELEMENT_TORQUE, D_TOP_SPEED, IN_BWG, IN_OMG, IN_PG, IN_QG, K_CA, K_CI, K_CO,
    K_CT, K_CT_LAW, K_ZA, K_ZT, K_ZT_LAW, P_BA, P_JW,
    P_RW, P_TD_IMPEDANCE, P_TD_J, P_TD_KI, P_TD_KP, P_TD_TAU_F, P_TD_TAU_M, P_TD_TMAX,
    P_TD_ZREF, P_TW, P_AD_KI, P_AD_KP, P_AD_LIMIT, P_AD_MODE, P_AD_PERIOD, P_AD_RATE, P_AD_REFERENCE,
    S_AD_SET,
)


class PortSlot(IntEnum):
    """Where each port's registered law stands in a PORTS array."""
    TOP_AXIAL = 0
    TOP_TORSION = 1
    BOTTOM = 2


N_PORTS = len(PortSlot)


class TopAxialLaw(IntEnum):
    DRUM = 0
    VELOCITY_LAW = 1


class TopTorsionLaw(IntEnum):
    ROTARY_TABLE = 0
    DRIVE = 1
    VELOCITY_LAW = 2   # a top-drive partner's (the TopDrive FMU solved DRIVE against the string's waves)


#: The law at the top torsion port for each scenario top_drive.mode.
TOP_DRIVE_MODES = {"prescribed": TopTorsionLaw.ROTARY_TABLE, "pi": TopTorsionLaw.DRIVE,
                   "impedance": TopTorsionLaw.DRIVE}


class BottomLaw(IntEnum):
    MOTOR_AND_BIT = 0
    VELOCITY_LAWS = 1


def ports(top_axial=TopAxialLaw.DRUM, top_torsion=TopTorsionLaw.ROTARY_TABLE, bottom=BottomLaw.MOTOR_AND_BIT):
    """A PORTS array: the law registered at each port."""
    p = np.zeros(N_PORTS, dtype=np.int64)
    p[PortSlot.TOP_AXIAL] = top_axial
    p[PortSlot.TOP_TORSION] = top_torsion
    p[PortSlot.BOTTOM] = bottom
    return p


def system_ports(top_torsion=TopTorsionLaw.ROTARY_TABLE):
    """Every law inside the stage: the monolithic system."""
    return ports(top_torsion=top_torsion)


def scenario_ports(sc):
    """The monolithic system with the top torsion law of the scenario's top_drive.mode."""
    return system_ports(top_torsion=TOP_DRIVE_MODES[sc["top_drive"]["mode"]])


def string_alone_ports(top_torsion=TopTorsionLaw.ROTARY_TABLE):
    """The string with its partners' velocity laws at both ends (co-simulation); the surface
    controls (pump, choke) stay inside, and so does the top torsion law unless a top-drive partner
    gives it (top_torsion=VELOCITY_LAW)."""
    return ports(top_axial=TopAxialLaw.VELOCITY_LAW, top_torsion=top_torsion, bottom=BottomLaw.VELOCITY_LAWS)


# ----------------------------------------------------------------------------- the laws

@jit
def velocity_law(bvel, at, invariant):
    """A partner's linear velocity law v + s (C − C_ref) (bvel[at:at + 3] = v, s, C_ref) at the
    invariant C. Returns (velocity, slope)."""
    return bvel[at] + bvel[at + 1] * (invariant - bvel[at + 2]), bvel[at + 1]


@jit
def drum_law(invariant, impedance, bstate, bstate_new, inputs, params, dt):
    """The drawworks' drum by backward Euler against T_e + Zu = C (eq. 28) and its brake exactly
    (eq. 30) towards the control torque B_wg plus the autodriller's ΔB_wg, the block following the
    drum. Returns (u(0), du(0)/dC)."""
    u_new = drum_velocity_implicit(bstate[B_DRUM_U], dt, invariant, impedance, bstate[B_BRAKE], params[P_BA],
                                   params[P_JW], params[P_RW])
    bstate_new[B_DRUM_U] = u_new
    bstate_new[B_BRAKE] = brake_torque_update(bstate[B_BRAKE], inputs[IN_BWG] + bstate[B_AD_OUTPUT], params[P_TW],
                                              dt)
    bstate_new[B_BLOCK] = bstate[B_BLOCK] + dt * u_new
    m_eq = params[P_JW] / params[P_RW] ** 2
    return u_new, 1.0 / (m_eq / dt + impedance)


@jit
def rotary_table_law(inputs):
    """The rotary table's speed ω_g, prescribed. Returns (ω(0), dω(0)/dC) = (ω_g, 0)."""
    return inputs[IN_OMG], 0.0


@jit
def top_drive_law(invariant, impedance, bstate, bstate_new, inputs, params, dt):
    """The top drive (physics.top_drive) by backward Euler against B(0) = C_t − Z_t ω(0), its
    motor lag and torque filter likewise. Returns (ω(0), dω(0)/dC_t)."""
    omega, slope, integral, torque, filtered = top_drive_stage(
        bstate[B_TD_SPEED], bstate[B_TD_INTEGRAL], bstate[B_TD_TORQUE], bstate[B_TD_FILTERED],
        invariant, impedance, inputs[IN_OMG], params[P_TD_J], params[P_TD_KP], params[P_TD_KI],
        params[P_TD_TMAX], params[P_TD_TAU_M], params[P_TD_TAU_F], params[P_TD_ZREF],
        params[P_TD_IMPEDANCE] != 0.0, dt)
    bstate_new[B_TD_SPEED] = omega
    bstate_new[B_TD_INTEGRAL] = integral
    bstate_new[B_TD_TORQUE] = torque
    bstate_new[B_TD_FILTERED] = filtered
    return omega, slope


# ----------------------------------------------------------------------------- sampled laws

@jit
def autodriller_samples(t, dt, bstate, diag, params, sched_keys, sched_values, sched_len):
    """The autodriller's samples due by time t (those at k Δt_c ≤ t, to within 1e-6 of the step
    dt), each from the outputs in diag (their values at t) and the set point at its own instant;
    the new output ΔB_wg holds in bstate until the next sample. The block speed is read as the
    block's travel since the last sample over the time since (a point value of u(0) would alias
    the axial waves into the samples); at the first sample, u(0). Nothing when it is off."""
    mode = int(params[P_AD_MODE])
    if mode == OFF:
        return
    period = params[P_AD_PERIOD]
    if bstate[B_AD_SAMPLES] * period > t + 1e-6 * dt:
        return
    block_speed = diag[D_SRP]
    if t > bstate[B_AD_TIME]:
        block_speed = (bstate[B_BLOCK] - bstate[B_AD_BLOCK]) / (t - bstate[B_AD_TIME])
    y = measured_signal(mode, diag[D_HOOK], diag[D_SPP], block_speed, params[P_AD_REFERENCE])
    bstate[B_AD_BLOCK] = bstate[B_BLOCK]
    bstate[B_AD_TIME] = t
    while bstate[B_AD_SAMPLES] * period <= t + 1e-6 * dt:
        t_k = bstate[B_AD_SAMPLES] * period
        error = schedule_value(sched_keys, sched_values, sched_len, S_AD_SET, t_k) - y
        out, integral = pi_sample(error, bstate[B_AD_INTEGRAL], bstate[B_AD_OUTPUT], params[P_AD_KP],
                                  params[P_AD_KI], period, params[P_AD_LIMIT], params[P_AD_RATE])
        bstate[B_AD_OUTPUT] = out
        bstate[B_AD_INTEGRAL] = integral
        bstate[B_AD_SAMPLES] += 1.0


@jit
def sampled_laws(t, dt, bstate, diag, params, sched_keys, sched_values, sched_len):
    """Every sampled law's samples due by time t, from the outputs of the step before (diag):
    the one hook the single-run stepper, the ensemble and Simulation's first samples call. A
    sampled surface controller adds its call here (today: the autodriller)."""
    autodriller_samples(t, dt, bstate, diag, params, sched_keys, sched_values, sched_len)


# ----------------------------------------------------------------------------- dispatch

@jit
def close_top(ports_, ctx, params, inputs, bstate, dt, bstate_new, face, diag, bvel, law, element,
              element_params):
    """The face at s = 0: the pump and choke, then the torsional and the axial port's registered
    laws against their invariants. `law`: the stage's set of velocity laws in bvel. The torsional
    law sees the string through the port's `element` (solver.elements, with its parameter array):
    against (C', Z'), the face from the string's own (C, Z)."""
    top_fluid(ctx, inputs[IN_QG], inputs[IN_PG], params, face, diag)
    element(ctx[K_CT], ctx[K_ZT], dt, element_params.ctypes, ctx[K_CT_LAW:].ctypes)
    if ports_[PortSlot.TOP_TORSION] == TopTorsionLaw.DRIVE:
        omega, _slope = top_drive_law(ctx[K_CT_LAW], ctx[K_ZT_LAW], bstate, bstate_new, inputs, params, dt)
        top_torsion_from_velocity(ctx, omega, face, diag)
        diag[D_TD_TORQUE] = bstate_new[B_TD_TORQUE]
    elif ports_[PortSlot.TOP_TORSION] == TopTorsionLaw.VELOCITY_LAW:
        # the drive's state and motor torque are the partner's: here the surface torque
        omega, _slope = velocity_law(bvel, law + BV_TOP_OMEGA, ctx[K_CT])
        top_torsion_from_velocity(ctx, omega, face, diag)
        diag[D_TD_TORQUE] = diag[D_SURF_TORQUE]
    else:
        omega, _slope = rotary_table_law(inputs)
        top_torsion_from_velocity(ctx, omega, face, diag)
        diag[D_TD_TORQUE] = diag[D_SURF_TORQUE]
    element_torque = (ctx[K_CT] - ctx[K_CT_LAW]) + (ctx[K_ZT_LAW] - ctx[K_ZT]) * omega
    diag[D_TOP_ELEMENT_TORQUE] = element_torque
    if ports_[PortSlot.TOP_TORSION] == TopTorsionLaw.ROTARY_TABLE:
        diag[D_TD_TORQUE] += element_torque   # the table drives the string and the element
    diag[D_TOP_SPEED] = omega
    if ports_[PortSlot.TOP_AXIAL] == TopAxialLaw.DRUM:
        u, _slope = drum_law(ctx[K_CA], ctx[K_ZA], bstate, bstate_new, inputs, params, dt)
    else:
        u, _slope = velocity_law(bvel, law + BV_TOP_U, ctx[K_CA])
    top_axial_from_velocity(ctx, u, face, diag)


@jit
def close_bottom(ports_, ctx, params, inputs, bstate, dt, bstate_new, face, diag, bitlaw, nozzle, bvel, law):
    """The face at s = L: the motor, bit and nozzles solved together (every law exact), or the
    partners' velocity laws for the mass flux W, the bit velocity u(L) and the stator speed
    ω_s against their invariants C_i − C_o, C_a and C_t."""
    if ports_[PortSlot.BOTTOM] == BottomLaw.MOTOR_AND_BIT:
        bottom_closure(ctx, params, inputs, bstate, dt, bstate_new, face, diag, bitlaw, nozzle)
        return
    w, _s = velocity_law(bvel, law + BV_BOTTOM_W, ctx[K_CI] - ctx[K_CO])
    u_bit, _s = velocity_law(bvel, law + BV_BOTTOM_U, ctx[K_CA])
    omega_s, _s = velocity_law(bvel, law + BV_BOTTOM_OMEGA, ctx[K_CT])
    bottom_faces(ctx, w, u_bit, omega_s, face)
    diag[D_BHP] = bottomhole_pressure(ctx, face, params)


@jit
def top_closure(ctx, params, inputs, bstate, dt, bstate_new, face, diag):
    """The whole surface of the monolithic system (close_top with DRUM and ROTARY_TABLE
    registered): pump, choke, rotary table and drawworks."""
    top_fluid(ctx, inputs[IN_QG], inputs[IN_PG], params, face, diag)
    omega, _slope = rotary_table_law(inputs)
    top_torsion_from_velocity(ctx, omega, face, diag)
    diag[D_TD_TORQUE] = diag[D_SURF_TORQUE]
    diag[D_TOP_SPEED] = omega
    u, _slope = drum_law(ctx[K_CA], ctx[K_ZA], bstate, bstate_new, inputs, params, dt)
    top_axial_from_velocity(ctx, u, face, diag)
