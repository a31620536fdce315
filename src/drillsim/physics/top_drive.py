"""Top drive: the motor's speed loop at the top of the string (MODEL.md §12).

    J_td dω_td/dt = T_m − T_s                                   rigid quill: ω(0) = ω_td
    T_cmd = k_p (ω_ref − ω_td) + T_i,   dT_i/dt = k_i (ω_ref − ω_td),   |T_cmd| ≤ T_max
    τ_m dT_m/dt = T_cmd − T_m                                   (τ_m = 0: T_m = T_cmd)
    pi:         ω_ref = ω_g
    impedance:  ω_ref = ω_g − (T_s − T̄_s)/Z_t,   τ_f dT̄_s/dt = T_s − T̄_s,   τ_f = 1/(2π f_c)

T_i is the integral term k_i ∫(ω_ref − ω_td) dt kept as a torque (N·m). T_s = −B(0) is the surface
torque; against the string's up-going torsional characteristic B(0) = C_t − Z ω(0) it is
T_s = Z ω − C_t, so over a backward-Euler stage every relation is linear in the new ω and the
stage is solved in closed form. Past the limit T_cmd is held at ±T_max and T_i is not advanced
(anti-windup), and the stage is solved again with that torque.
"""

from drillsim.jit import jit


@jit
def lag_factor(time_constant, dt):
    """b = τ/(τ + Δt): backward Euler of τ dx/dt = y − x gives x = b x_old + (1 − b) y."""
    return time_constant / (time_constant + dt)


@jit
def top_drive_stage(speed_old, integral_old, torque_old, filtered_old, invariant, impedance,
                    speed_set, inertia, kp, ki, torque_limit, torque_lag, filter_lag,
                    reference_impedance, impedance_mode, dt):
    """One backward-Euler stage of the top drive against B(0) = C_t − Z ω(0).

    speed_old ω_td, integral_old T_i, torque_old T_m, filtered_old T̄_s: the state at the stage's
    start; invariant C_t and impedance Z: the string's up-going characteristic at the top;
    speed_set ω_g; inertia J_td; kp k_p; ki k_i; torque_limit T_max; torque_lag τ_m; filter_lag
    τ_f; reference_impedance Z_t of the impedance law; impedance_mode: ω_ref from it, else ω_g.
    Returns (ω, dω/dC_t, T_i, T_m, T̄_s) at the stage's end.
    """
    a = lag_factor(filter_lag, dt)
    b = lag_factor(torque_lag, dt)
    m = inertia / dt
    # ω_ref = r0 + r1 ω (impedance: T_s − T̄_s = a (T_s − T̄_old), T_s = Z ω − C)
    if impedance_mode:
        r0 = speed_set + a * (invariant + filtered_old) / reference_impedance
        r1 = -a * impedance / reference_impedance
        dr0 = a / reference_impedance
    else:
        r0 = speed_set
        r1 = 0.0
        dr0 = 0.0
    g = kp + ki * dt
    # T_cmd = T_i,old + g (ω_ref − ω);  T_m = b T_m,old + (1 − b) T_cmd;  m (ω − ω_old) = T_m − Z ω + C
    rhs = m * speed_old + b * torque_old + (1.0 - b) * (integral_old + g * r0) + invariant
    den = m + impedance + (1.0 - b) * g * (1.0 - r1)
    omega = rhs / den
    slope = (1.0 + (1.0 - b) * g * dr0) / den
    error = r0 + r1 * omega - omega
    command = integral_old + g * error
    integral = integral_old + ki * dt * error
    if command > torque_limit or command < -torque_limit:
        command = torque_limit if command > 0.0 else -torque_limit
        integral = integral_old
        torque = b * torque_old + (1.0 - b) * command
        den = m + impedance
        omega = (m * speed_old + torque + invariant) / den
        slope = 1.0 / den
    else:
        torque = b * torque_old + (1.0 - b) * command
    surface_torque = impedance * omega - invariant
    filtered = a * filtered_old + (1.0 - a) * surface_torque
    return omega, slope, integral, torque, filtered
