"""Boundary closures: the surface and the bit (paper eqs. 31–36, MODEL.md §8).

A closure takes the incoming characteristic invariants of the string and the fluid, the
boundary inputs and the boundary ODE state, and returns the eight face values (pipe R, W;
annulus R, W; T_e, u; B, ω) with the ODE state advanced by dt.

    at s = 0 (left end, invariants carried by the left-going waves):
        pipe R − zW, annulus R − zW, axial T_e + Zu, torsion B + Zω
    at s = L (right end, right-going waves):
        pipe R + zW, annulus R + zW, axial T_e − Zu, torsion B − Zω

Every algebraic law is solved together with the characteristic relation it meets, so a stiff
law (the bit: dG_b/du ≈ 2e6 N·s/m against the BHA's 7e5; motor + nozzle drop against the
fluid's impedance; the rotor with J_r = 0.615 kg·m²) is never lagged. The rotor and the drum
are advanced by backward Euler over dt, solved exactly with the characteristic relations.

Sign conventions: tension and torque positive like T_e; the torque the motor reaction puts on
the string's bottom is B(L) = −B_m (the stator is driven backwards), so the surface torque is
−B(0) and the transmitted torque is negative along the string.
"""

import math

from drillsim.jit import jit
from drillsim.physics.bit import depth_of_cut_against_string, torque_on_bit
from drillsim.physics.drawworks import brake_torque_update, drum_velocity_implicit
from drillsim.physics.nozzle import nozzle_pressure_drop
from drillsim.physics.pdm import idle_pressure_drop, motor_torque, pumping_slope
from drillsim.solver.kernels import (
    A_PI, A_PO, A_RHOI, A_RHOO, A_ZI, A_ZO, annulus_area, bore_area,
    density_from_momentum_flux, pressure_from_density,
)
from drillsim.solver.layout import (
    B_BIT_DEPTH, B_BLOCK, B_BRAKE, B_DRUM_U, B_HOLE_DEPTH, B_MOTOR_TORQUE, B_ROTOR, C_ZA, C_ZT,
    D_BHP, D_BIT_SPEED, D_DOC, D_FLOW_OUT, D_HOOK, D_MOTOR_TORQUE, D_NOZZLE_DP, D_ON_BOTTOM,
    D_PDM_DP, D_QREL, D_ROP, D_SPP, D_SRP, D_STATOR, D_SURF_TORQUE, D_TOB, D_WOB, EPS, F_Y,
    IN_BWG, IN_E, IN_OMG, IN_PG, IN_QG, P_AN, P_BA, P_BMAX, P_BETA, P_C, P_CD, P_G, P_JR, P_JW,
    P_KAPPA, P_KP, P_MUG, P_OMI, P_P0, P_QNOM, P_RB, P_RHO0, P_RW, P_TW, P_VDISP, P_WEAR, P_XI,
    P_ZETA, Q_B, Q_RI, Q_RO, Q_T, Q_U, Q_W, Q_WI, Q_WO,
)

TWO_PI = 2.0 * math.pi
CONTACT_TOLERANCE = 1e-9  # m: the bit counts as on bottom within this of the hole depth


# ----------------------------------------------------------------------------- surface

@jit
def top_closure(U, q_left, aux, cells, faces, params, inputs, bstate, dt, bstate_new, face, diag):
    """Surface: pump rate Q_g and back-pressure P_g (eqs. 31–32), rotary speed ω_g, the drum
    (eq. 28) and the brake (eq. 30)."""
    c = params[P_C]
    c2 = c * c
    rho0 = params[P_RHO0]
    y0 = faces[F_Y, 0]
    g = params[P_G]
    # pipe: W = ρ Q_g, R − zW = C  →  scalar Newton in ρ
    q_pump = inputs[IN_QG]
    z_in = aux[A_ZI, 0]
    c_in = q_left[Q_RI, 0] - z_in * q_left[Q_WI, 0]
    a_in = bore_area(0, aux[A_PI, 0], aux[A_PO, 0], U[EPS, 0], cells)
    v_in = q_pump / a_in
    rho = aux[A_RHOI, 0]
    for _ in range(50):
        f = 0.5 * v_in * v_in + c2 * math.log(rho / rho0) - g * y0 - z_in * rho * q_pump - c_in
        df = c2 / rho - z_in * q_pump
        d = f / df
        rho -= d
        if abs(d) <= 1e-15 * rho:
            break
    face[Q_WI] = rho * q_pump
    face[Q_RI] = c_in + z_in * face[Q_WI]
    diag[D_SPP] = pressure_from_density(rho, params)
    # annulus: P = P_g fixes ρ; R(W) − zW = C is a quadratic in W
    rho_out = rho0 + (inputs[IN_PG] - params[P_P0]) / c2
    z_out = aux[A_ZO, 0]
    c_out = q_left[Q_RO, 0] - z_out * q_left[Q_WO, 0]
    a_out = annulus_area(0, aux[A_PI, 0], aux[A_PO, 0], U[EPS, 0], cells)
    qa = 0.5 / (rho_out * a_out) ** 2
    k = c_out - c2 * math.log(rho_out / rho0) + g * y0
    disc = z_out * z_out + 4.0 * qa * k
    if disc < 0.0:
        disc = 0.0
    w_out = -2.0 * k / (z_out + math.sqrt(disc))
    face[Q_WO] = w_out
    face[Q_RO] = c_out + z_out * w_out
    diag[D_FLOW_OUT] = -w_out / rho_out
    # axial: drum against T_e + Zu = C
    z_ax = cells[C_ZA, 0]
    c_ax = q_left[Q_T, 0] + z_ax * q_left[Q_U, 0]
    u_new = drum_velocity_implicit(bstate[B_DRUM_U], dt, c_ax, z_ax, bstate[B_BRAKE],
                                   params[P_BA], params[P_JW], params[P_RW])
    face[Q_U] = u_new
    face[Q_T] = c_ax - z_ax * u_new
    bstate_new[B_DRUM_U] = u_new
    bstate_new[B_BRAKE] = brake_torque_update(bstate[B_BRAKE], inputs[IN_BWG], params[P_TW], dt)
    bstate_new[B_BLOCK] = bstate[B_BLOCK] + dt * u_new
    diag[D_HOOK] = face[Q_T]
    diag[D_SRP] = u_new
    # torsion: rotary table speed prescribed
    z_t = cells[C_ZT, 0]
    c_t = q_left[Q_B, 0] + z_t * q_left[Q_W, 0]
    face[Q_W] = inputs[IN_OMG]
    face[Q_B] = c_t - z_t * inputs[IN_OMG]
    diag[D_SURF_TORQUE] = -face[Q_B]


# ----------------------------------------------------------------------------- bit

@jit
def fluid_at_bit(motor_torque_value, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params):
    """Mass flux W through motor and nozzles for a given motor torque B_m.

    Pipe R_i = C_i − z_i W, annulus R_o = C_o + z_o W (W_o = −W, eq. 33) and
    R_i − R_o = (ΔP_d + ΔP_h)/ρ_i (eq. 34) with ΔP_d = ξ_d ρ Q + k_p B_m, ΔP_h = ρQ|Q|/(2C_d²A_n²).
    The residual is strictly decreasing in W: Newton with a bisection guard.
    Returns (W, ρ_i(L), Q_i(L), ΔP_I, ΔP_h).
    """
    xi = params[P_XI]
    kp = params[P_KP]
    noz = 1.0 / (params[P_CD] * params[P_CD] * params[P_AN] * params[P_AN])
    rho = rho_guess
    w_lo = -1e30
    w_hi = 1e30
    # start from the flux that the characteristics alone would give with the previous ρ
    w = (c_in - c_out - kp * motor_torque_value / rho) / (z_in + z_out)
    for _ in range(100):
        r_in = c_in - z_in * w
        for _k in range(3):
            rho = density_from_momentum_flux(r_in, w / (rho * area_in), depth, params)
        q = w / rho
        dp = xi * rho * q + kp * motor_torque_value + 0.5 * rho * q * abs(q) * noz
        res = (c_in - c_out - (z_in + z_out) * w) * rho - dp
        if res > 0.0:
            w_lo = w
        else:
            w_hi = w
        dres = -(z_in + z_out) * rho - xi - abs(q) * noz
        w_new = w - res / dres
        if w_new <= w_lo or w_new >= w_hi:
            w_new = 0.5 * (w_lo + w_hi)
        if abs(w_new - w) <= 1e-14 * (abs(w) + 1e-6):
            w = w_new
            break
        w = w_new
    r_in = c_in - z_in * w
    for _k in range(3):
        rho = density_from_momentum_flux(r_in, w / (rho * area_in), depth, params)
    q = w / rho
    return w, rho, q, idle_pressure_drop(xi, rho, q), nozzle_pressure_drop(q, rho, params[P_AN], params[P_CD])


@jit
def _motor_residual(b, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params):
    w, rho, q, dpi, dph = fluid_at_bit(b, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params)
    stator = (-b - c_t) / z_t
    slope = pumping_slope(params[P_XI], rho, q, params[P_VDISP], params[P_OMI], params[P_QNOM])
    qrel = q / params[P_QNOM]
    if qrel <= 0.0:
        delivered = 0.0
    else:
        delivered = motor_torque(rotor_speed - stator, qrel, params[P_OMI], params[P_BMAX],
                                 params[P_BETA], slope)
    return b - delivered


@jit
def motor_torque_at_rotor_speed(rotor_speed, b_guess, c_t, z_t, c_in, c_out, z_in, z_out,
                                area_in, depth, rho_guess, params):
    """Motor torque B_m for a rotor speed Ω: B_m = B_char(Ω − ω_s, Q̄) with the stator speed
    ω_s = (−B_m − C_t)/Z_t from the torsional characteristic and Q̄ from fluid_at_bit.
    The residual B − B_char(...) is strictly increasing in B: bracketed Illinois iteration."""
    step = max(abs(b_guess) * 1e-3, 1.0)
    lo = b_guess
    f_lo = _motor_residual(lo, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params)
    if f_lo == 0.0:
        return lo
    hi = lo
    f_hi = f_lo
    for _ in range(200):
        if f_lo > 0.0:
            hi, f_hi = lo, f_lo
            lo = lo - step
            f_lo = _motor_residual(lo, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params)
            if f_lo <= 0.0:
                break
        else:
            hi = lo + step
            f_hi = _motor_residual(hi, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params)
            if f_hi >= 0.0:
                break
            lo, f_lo = hi, f_hi
        step *= 2.0
    return _illinois_motor(lo, f_lo, hi, f_hi, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out,
                           area_in, depth, rho_guess, params)


@jit
def _illinois_motor(lo, f_lo, hi, f_hi, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out,
                    area_in, depth, rho_guess, params):
    side = 0
    x = lo
    for _ in range(200):
        if f_hi == f_lo:
            x = 0.5 * (lo + hi)
        else:
            x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if hi - lo <= 1e-13 * (abs(x) + 1.0):
            break
        fx = _motor_residual(x, rotor_speed, c_t, z_t, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params)
        if fx == 0.0:
            break
        if fx > 0.0:
            hi, f_hi = x, fx
            if side == 1:
                f_lo *= 0.5
            side = 1
        else:
            lo, f_lo = x, fx
            if side == -1:
                f_hi *= 0.5
            side = -1
    return x


@jit
def _bit_torque(rotor_speed, c_ax, z_ax, e, params):
    h = depth_of_cut_against_string(c_ax, z_ax, rotor_speed, params[P_RB], e, params[P_ZETA],
                                    params[P_KAPPA], params[P_WEAR])
    return torque_on_bit(h, params[P_RB], e, params[P_ZETA], params[P_KAPPA], params[P_WEAR], params[P_MUG]), h


@jit
def _rotor_residual(omega, omega_old, dt, on_bottom, b_guess, c_t, z_t, c_in, c_out, z_in, z_out,
                    area_in, depth, rho_guess, c_ax, z_ax, e, params):
    bm = motor_torque_at_rotor_speed(omega, b_guess, c_t, z_t, c_in, c_out, z_in, z_out,
                                     area_in, depth, rho_guess, params)
    bc = 0.0
    if on_bottom:
        bc, _h = _bit_torque(omega, c_ax, z_ax, e, params)
    return params[P_JR] * (omega - omega_old) / dt - bm + bc, bm


@jit
def bottom_closure(U, q_right, aux, cells, faces, params, inputs, bstate, dt, bstate_new, face, diag):
    """Bit: PDM (eqs. 20–25), bit–rock (26–27), nozzles, and the bottom conditions (33–35)."""
    last = U.shape[1] - 1
    n = U.shape[1]
    z_in = aux[A_ZI, last]
    z_out = aux[A_ZO, last]
    c_in = q_right[Q_RI, last] + z_in * q_right[Q_WI, last]
    c_out = q_right[Q_RO, last] + z_out * q_right[Q_WO, last]
    z_ax = cells[C_ZA, last]
    c_ax = q_right[Q_T, last] - z_ax * q_right[Q_U, last]
    z_t = cells[C_ZT, last]
    c_t = q_right[Q_B, last] - z_t * q_right[Q_W, last]
    area_in = bore_area(last, aux[A_PI, last], aux[A_PO, last], U[EPS, last], cells)
    depth = faces[F_Y, n]
    rho_guess = aux[A_RHOI, last]
    e = inputs[IN_E]
    omega_old = bstate[B_ROTOR]
    b_guess = bstate[B_MOTOR_TORQUE]

    push = -c_ax
    on_bottom = push > 0.0 and (bstate[B_BIT_DEPTH] + dt * push / z_ax
                                >= bstate[B_HOLE_DEPTH] - CONTACT_TOLERANCE)

    stuck = False
    omega = omega_old
    g0, bm0 = _rotor_residual(omega, omega_old, dt, on_bottom, b_guess, c_t, z_t, c_in, c_out,
                              z_in, z_out, area_in, depth, rho_guess, c_ax, z_ax, e, params)
    bm = bm0
    if on_bottom:
        gz, bmz = _rotor_residual(0.0, omega_old, dt, on_bottom, b_guess, c_t, z_t, c_in, c_out,
                                  z_in, z_out, area_in, depth, rho_guess, c_ax, z_ax, e, params)
        if gz >= 0.0:
            stuck = True
            omega = 0.0
            bm = bmz
    if not stuck and g0 != 0.0:
        # bracket the root of the rotor residual, then Illinois
        step = max(abs(omega_old) * 1e-3, 1e-3)
        lo = omega_old
        f_lo = g0
        hi = omega_old
        f_hi = g0
        for _ in range(200):
            if f_lo > 0.0:
                hi, f_hi = lo, f_lo
                lo = hi - step
                if on_bottom and lo < 0.0:
                    lo = 0.0
                f_lo, _b = _rotor_residual(lo, omega_old, dt, on_bottom, b_guess, c_t, z_t, c_in, c_out,
                                           z_in, z_out, area_in, depth, rho_guess, c_ax, z_ax, e, params)
                if f_lo <= 0.0:
                    break
            else:
                hi = lo + step
                f_hi, _b = _rotor_residual(hi, omega_old, dt, on_bottom, b_guess, c_t, z_t, c_in, c_out,
                                           z_in, z_out, area_in, depth, rho_guess, c_ax, z_ax, e, params)
                if f_hi >= 0.0:
                    break
                lo, f_lo = hi, f_hi
            step *= 2.0
        side = 0
        omega = lo
        for _ in range(200):
            if f_hi == f_lo:
                omega = 0.5 * (lo + hi)
            else:
                omega = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            if hi - lo <= 1e-13 * (abs(omega) + 1.0):
                break
            fx, bm = _rotor_residual(omega, omega_old, dt, on_bottom, b_guess, c_t, z_t, c_in, c_out,
                                     z_in, z_out, area_in, depth, rho_guess, c_ax, z_ax, e, params)
            if fx == 0.0:
                break
            if fx > 0.0:
                hi, f_hi = omega, fx
                if side == 1:
                    f_lo *= 0.5
                side = 1
            else:
                lo, f_lo = omega, fx
                if side == -1:
                    f_hi *= 0.5
                side = -1
        bm = motor_torque_at_rotor_speed(omega, b_guess, c_t, z_t, c_in, c_out, z_in, z_out,
                                         area_in, depth, rho_guess, params)

    w, rho_in, q, dpi, dph = fluid_at_bit(bm, c_in, c_out, z_in, z_out, area_in, depth, rho_guess, params)
    stator = (-bm - c_t) / z_t
    # axial: bit law against T_e − Zu = C_a
    if on_bottom and not stuck:
        bc, h = _bit_torque(omega, c_ax, z_ax, e, params)
        u = h * omega / TWO_PI
        wob = push - z_ax * u
    elif on_bottom:
        h = 0.0
        u = 0.0
        wob = push
        bc = bm + params[P_JR] * omega_old / dt
    else:
        h = 0.0
        bc = 0.0
        u = push / z_ax
        wob = 0.0
    face[Q_RI] = c_in - z_in * w
    face[Q_WI] = w
    face[Q_RO] = c_out + z_out * w
    face[Q_WO] = -w
    face[Q_T] = -wob
    face[Q_U] = u
    face[Q_B] = -bm
    face[Q_W] = stator

    bstate_new[B_ROTOR] = omega
    bstate_new[B_MOTOR_TORQUE] = bm
    bit_new = bstate[B_BIT_DEPTH] + dt * u
    bstate_new[B_BIT_DEPTH] = bit_new
    bstate_new[B_HOLE_DEPTH] = max(bstate[B_HOLE_DEPTH], bit_new)

    rho_out = density_from_momentum_flux(face[Q_RO], -w / (aux[A_RHOO, last] * annulus_area(
        last, aux[A_PI, last], aux[A_PO, last], U[EPS, last], cells)), depth, params)
    diag[D_WOB] = wob
    diag[D_TOB] = bc
    diag[D_DOC] = h
    diag[D_ROP] = u if on_bottom else 0.0
    diag[D_QREL] = q / params[P_QNOM]
    diag[D_PDM_DP] = dpi + params[P_KP] * bm
    diag[D_NOZZLE_DP] = dph
    diag[D_STATOR] = stator
    diag[D_BHP] = pressure_from_density(rho_out, params)
    diag[D_ON_BOTTOM] = 1.0 if on_bottom else 0.0
    diag[D_BIT_SPEED] = omega
    diag[D_MOTOR_TORQUE] = bm
