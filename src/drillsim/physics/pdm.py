"""Positive displacement motor (paper eqs. 20–25, MODEL.md §5).

Mechanical characteristic, written as the rotor's speed relative to the stator Δω = Ω − ω_s
for a motor torque B_m at relative flow Q̄ = Q_i(L)/Q_nom (rated values scale with Q̄):

    running   0 ≤ B_m ≤ Q̄ B_max :  Δω = Q̄ Ω_I [1 − (B_m / (Q̄ B_max))^β]          (23a)
    pumping   B_m > Q̄ B_max     :  Δω = −(B_m − Q̄ B_max) Ω_I / B_I                (23b/c, 24)
    overrun   B_m < 0           :  Δω = Q̄ Ω_I [1 + (|B_m| / (Q̄ B_max))^β]

Past stall the rotor is driven backwards relative to the housing and the motor works as a pump:
its torque rises by the pumping torque B_P = B_I ω_s/Ω_I when the bit stops (Ω = 0, Δω = −ω_s),
which is the paper's regime (b)/(c) made continuous. The overrun branch mirrors the running one
(odd in B_m) so that a step that overshoots idle never takes a root of a negative number.
The whole curve is continuous and strictly decreasing in B_m, so it inverts uniquely.

The rated values scale with Q̄, so as Q̄ → 0⁺ every branch tends to zero torque continuously
(the overrun branch as Q̄^(1 − 1/β)); at Q̄ ≤ 0 the motor delivers no torque — callers handle
that case before calling (relative_speed needs Q̄ > 0).
"""

import math

from drillsim.jit import jit

@jit
def displacement(rated_flow, idle_speed):
    """Motor displacement per revolution V = 2π Q_nom / Ω_I (m³)."""
    return 2.0 * math.pi * rated_flow / idle_speed


@jit
def ideal_pressure_slope(rated_flow, idle_speed):
    """Slope of the hydro-mechanical characteristic of an ideal motor k_p = 2π/V (Pa/(N·m))."""
    return idle_speed / rated_flow


@jit
def idle_pressure_drop(drag_coefficient, density, flow_rate):
    """Idle pressure loss ΔP_I = ξ_d ρ_i(L) Q_i(L) (Pa), eq. 24."""
    return drag_coefficient * density * flow_rate


@jit
def idle_torque(idle_dp, motor_displacement):
    """Idling torque B_I = ΔP_I V / 2π (N·m), eq. 24."""
    return idle_dp * motor_displacement / (2.0 * math.pi)


@jit
def motor_pressure_drop(idle_dp, pressure_slope, motor_torque):
    """Hydro-mechanical characteristic ΔP_d = ΔP_I + k_p B_m (Pa), eq. 25."""
    return idle_dp + pressure_slope * motor_torque


@jit
def relative_speed(motor_torque, flow_rel, idle_speed, stall_torque, nonlinearity, pumping_slope):
    """Rotor speed relative to the stator Δω = Ω − ω_s (rad/s) that the motor runs at while
    delivering torque B_m, eq. 23 extended (see module docstring).

    pumping_slope is B_I/Ω_I (N·m·s), the torque per unit backward relative speed past stall.
    """
    q = flow_rel
    b_stall = q * stall_torque
    if motor_torque > b_stall:
        return -(motor_torque - b_stall) / pumping_slope
    r = motor_torque / b_stall
    if r >= 0.0:
        return q * idle_speed * (1.0 - r ** nonlinearity)
    return q * idle_speed * (1.0 + (-r) ** nonlinearity)


@jit
def motor_torque(rel_speed, flow_rel, idle_speed, stall_torque, nonlinearity, pumping_slope):
    """Torque B_m delivered at relative speed Δω = Ω − ω_s: the inverse of relative_speed,
    B_m = Q̄ B_max [1 − Δω/(Q̄ Ω_I)]^(1/β) on the running branch."""
    q = flow_rel
    if q <= 0.0:
        return 0.0
    b_stall = q * stall_torque
    if rel_speed < 0.0:
        return b_stall - rel_speed * pumping_slope
    x = 1.0 - rel_speed / (q * idle_speed)
    if x >= 0.0:
        return b_stall * x ** (1.0 / nonlinearity)
    return -b_stall * (-x) ** (1.0 / nonlinearity)


@jit
def pumping_slope(drag_coefficient, density, flow_rate, motor_displacement, idle_speed):
    """B_I/Ω_I (N·m·s) with B_I = ξ_d ρ Q V/2π (eq. 24); zero at zero or reversed flow."""
    q = flow_rate if flow_rate > 0.0 else 0.0
    return idle_torque(idle_pressure_drop(drag_coefficient, density, q), motor_displacement) / idle_speed
