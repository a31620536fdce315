"""Drawworks: drum and brake (paper eqs. 28, 30).

    J_w d(u(0)/r_w)/dt = r_w T_e(0) − (B_w − B_a)          drum, u(0) the surface velocity (SRP)
    T_w dB_w/dt + B_w = B_wg                                brake torque following the control

The hook sees the effective tension T_e(0) (MODEL.md §7).
"""

import math

from drillsim.jit import jit


@jit
def steady_brake_torque(hook_load, drum_radius, block_torque):
    """Brake torque that holds the drum at constant speed: B_w0 = r_w T_e(0) + B_a."""
    return drum_radius * hook_load + block_torque


@jit
def drum_acceleration(hook_load, brake_torque, block_torque, drum_inertia, drum_radius):
    """du(0)/dt from eq. 28 (m/s²)."""
    return drum_radius * (drum_radius * hook_load - brake_torque + block_torque) / drum_inertia


@jit
def drum_velocity_implicit(velocity_old, dt, char_top, axial_impedance, brake_torque,
                           block_torque, drum_inertia, drum_radius):
    """Backward-Euler drum speed against the string's incoming characteristic at the top.

    The left-going characteristic gives T_e(0) = C − Z u(0); substituted in eq. 28 the drum
    equation is linear in the new u(0), so the implicit step is solved exactly.
    """
    m_eq = drum_inertia / (drum_radius * drum_radius)
    rhs = m_eq * velocity_old / dt + char_top - (brake_torque - block_torque) / drum_radius
    return rhs / (m_eq / dt + axial_impedance)


@jit
def brake_torque_update(brake_torque, control_torque, time_constant, dt):
    """Exact solution of T_w dB_w/dt + B_w = B_wg over dt with B_wg held."""
    return control_torque + (brake_torque - control_torque) * math.exp(-dt / time_constant)
