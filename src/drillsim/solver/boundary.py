"""Boundary closures: the surface and the bit (paper eqs. 31–36, MODEL.md §8).

A string end exposes a characteristic context (layout K_*): the invariants its waves carry to
the boundary and the impedances,

    at s = 0 (left-going waves):  pipe R − zW, annulus R − zW, axial T_e + Zu, torsion B + Zω
    at s = L (right-going waves): pipe R + zW, annulus R + zW, axial T_e − Zu, torsion B − Zω

and a boundary law is solved together with that characteristic relation, so a stiff law (the bit:
dG_b/du ≈ 2e6 N·s/m against the BHA's 7e5; motor + nozzle drop against the fluid's impedance;
the rotor with J_r = 0.615 kg·m²) is never lagged. Rotor and drum are advanced by backward Euler
over the step. The same pieces serve the monolithic closure (every law exact) and the
co-simulation units (the motor sees the bit's torque and the nozzle's loss through their
linearisations, exchanged each communication step).

Sign conventions: tension and torque positive like T_e; the motor reaction puts B(L) = −B_m on
the string's bottom (the stator is driven backwards), so the surface torque is −B(0).
"""

import math

from drillsim.jit import jit
from drillsim.physics.bit import cutting_coefficients, depth_of_cut_against_string, torque_on_bit
from drillsim.physics.nozzle import nozzle_pressure_drop, nozzle_pressure_drop_dq
from drillsim.physics.pdm import idle_pressure_drop, motor_torque, pumping_slope
from drillsim.solver.kernels import (
    A_PI, A_PO, A_RHOI, A_RHOO, A_ZI, A_ZO, annulus_area, bore_area,
    density_from_momentum_flux, pressure_from_density,
)
from drillsim.solver.layout import (
    B_BIT_DEPTH, B_HOLE_DEPTH, B_MOTOR_TORQUE, B_ROTOR,
    BL_E, BL_LINEAR, BL_OMEGA0, BL_ON_BOTTOM, BL_SLOPE, BL_TOB0, C_ZA, C_ZT, D_BHP,
    D_BIT_SPEED, D_DOC, D_FLOW_OUT, D_HOOK, D_MOTOR_TORQUE, D_NOZZLE_DP, D_ON_BOTTOM, D_PDM_DP,
    D_QREL, D_ROP, D_SPP, D_SRP, D_STATOR, D_SURF_TORQUE, D_TOB, D_WOB, EPS, F_Y, IN_E,
    K_AREA_IN, K_AREA_OUT, K_CA, K_CI, K_CO, K_CT, K_DEPTH, K_RHO_IN,
    K_RHO_OUT, K_ZA, K_ZI, K_ZO, K_ZT, NZ_DP0, NZ_LINEAR, NZ_Q0, NZ_SLOPE, P_AN, P_BMAX,
    P_BETA, P_C, P_CD, P_G, P_JR, P_KAPPA, P_KP, P_MUG, P_OMI, P_P0, P_QNOM, P_RB,
    P_RHO0, P_VDISP, P_WEAR, P_XI, P_ZETA, Q_B, Q_RI, Q_RO, Q_T, Q_U, Q_W, Q_WI,
    Q_WO,
)

TWO_PI = 2.0 * math.pi
CONTACT_TOLERANCE = 1e-9  # m: the bit counts as on bottom within this of the hole depth


# ----------------------------------------------------------------------------- contexts

@jit
def top_context(U, q_left, aux, cells, faces, ctx, lane=0):
    """Left-going invariants and impedances at s = 0 from the first cell's left face (of run
    `lane` of an ensemble, solver.ensemble: its first cell is column `lane`)."""
    j = lane
    ctx[K_ZI] = aux[A_ZI, j]
    ctx[K_ZO] = aux[A_ZO, j]
    ctx[K_CI] = q_left[Q_RI, j] - ctx[K_ZI] * q_left[Q_WI, j]
    ctx[K_CO] = q_left[Q_RO, j] - ctx[K_ZO] * q_left[Q_WO, j]
    ctx[K_ZA] = cells[C_ZA, j]
    ctx[K_CA] = q_left[Q_T, j] + ctx[K_ZA] * q_left[Q_U, j]
    ctx[K_ZT] = cells[C_ZT, j]
    ctx[K_CT] = q_left[Q_B, j] + ctx[K_ZT] * q_left[Q_W, j]
    ctx[K_AREA_IN] = bore_area(j, aux[A_PI, j], aux[A_PO, j], U[EPS, j], cells)
    ctx[K_AREA_OUT] = annulus_area(j, aux[A_PI, j], aux[A_PO, j], U[EPS, j], cells)
    ctx[K_DEPTH] = faces[F_Y, j]
    ctx[K_RHO_IN] = aux[A_RHOI, j]
    ctx[K_RHO_OUT] = aux[A_RHOO, j]


@jit
def bottom_context(U, q_right, aux, cells, faces, ctx, lane=0):
    """Right-going invariants and impedances at s = L from the last cell's right face (of run
    `lane` of an ensemble: with K runs side by side its last cell is column N − K + lane and its
    bottom face column N + lane, N the columns of U)."""
    n = U.shape[1]
    lanes = faces.shape[1] - n
    last = n - lanes + lane
    ctx[K_ZI] = aux[A_ZI, last]
    ctx[K_ZO] = aux[A_ZO, last]
    ctx[K_CI] = q_right[Q_RI, last] + ctx[K_ZI] * q_right[Q_WI, last]
    ctx[K_CO] = q_right[Q_RO, last] + ctx[K_ZO] * q_right[Q_WO, last]
    ctx[K_ZA] = cells[C_ZA, last]
    ctx[K_CA] = q_right[Q_T, last] - ctx[K_ZA] * q_right[Q_U, last]
    ctx[K_ZT] = cells[C_ZT, last]
    ctx[K_CT] = q_right[Q_B, last] - ctx[K_ZT] * q_right[Q_W, last]
    ctx[K_AREA_IN] = bore_area(last, aux[A_PI, last], aux[A_PO, last], U[EPS, last], cells)
    ctx[K_AREA_OUT] = annulus_area(last, aux[A_PI, last], aux[A_PO, last], U[EPS, last], cells)
    ctx[K_DEPTH] = faces[F_Y, n + lane]
    ctx[K_RHO_IN] = aux[A_RHOI, last]
    ctx[K_RHO_OUT] = aux[A_RHOO, last]


# ----------------------------------------------------------------------------- surface

@jit
def top_fluid(ctx, q_pump, p_back, params, face, diag):
    """Pump rate Q_g and back-pressure P_g at s = 0 (eqs. 31–32)."""
    c2 = params[P_C] * params[P_C]
    rho0 = params[P_RHO0]
    g = params[P_G]
    y0 = ctx[K_DEPTH]
    # pipe: W = ρ Q_g with R − zW = C: scalar Newton in ρ
    z_in = ctx[K_ZI]
    c_in = ctx[K_CI]
    v_in = q_pump / ctx[K_AREA_IN]
    rho = ctx[K_RHO_IN]
    for _ in range(50):
        f = 0.5 * v_in * v_in + c2 * math.log(rho / rho0) - g * y0 - z_in * rho * q_pump - c_in
        d = f / (c2 / rho - z_in * q_pump)
        rho -= d
        if abs(d) <= 1e-15 * rho:
            break
    face[Q_WI] = rho * q_pump
    face[Q_RI] = c_in + z_in * face[Q_WI]
    diag[D_SPP] = pressure_from_density(rho, params)
    # annulus: P = P_g fixes ρ; R(W) − zW = C is a quadratic in W (the root near zero flow)
    rho_out = rho0 + (p_back - params[P_P0]) / c2
    z_out = ctx[K_ZO]
    qa = 0.5 / (rho_out * ctx[K_AREA_OUT]) ** 2
    k = ctx[K_CO] - c2 * math.log(rho_out / rho0) + g * y0
    disc = z_out * z_out + 4.0 * qa * k
    if disc < 0.0:
        disc = 0.0
    w_out = -2.0 * k / (z_out + math.sqrt(disc))
    face[Q_WO] = w_out
    face[Q_RO] = ctx[K_CO] + z_out * w_out
    diag[D_FLOW_OUT] = -w_out / rho_out


@jit
def top_torsion_from_velocity(ctx, omega, face, diag):
    """Torsional face at s = 0 for a given top speed: B = C − Z_t ω(0); the surface torque −B(0)."""
    face[Q_W] = omega
    face[Q_B] = ctx[K_CT] - ctx[K_ZT] * omega
    diag[D_SURF_TORQUE] = -face[Q_B]


@jit
def top_axial_from_velocity(ctx, surface_velocity, face, diag):
    """Axial face at s = 0 for a given surface velocity: T_e = C − Z u(0)."""
    face[Q_U] = surface_velocity
    face[Q_T] = ctx[K_CA] - ctx[K_ZA] * surface_velocity
    diag[D_HOOK] = face[Q_T]
    diag[D_SRP] = surface_velocity


# ----------------------------------------------------------------------------- bit laws

@jit
def bit_on_bottom(ctx, bit_depth, hole_depth, dt):
    """The bit is in contact if the string presses it (−C_a > 0) and, free, it would reach the
    hole bottom within the step."""
    push = -ctx[K_CA]
    return push > 0.0 and bit_depth + dt * push / ctx[K_ZA] >= hole_depth - CONTACT_TOLERANCE


@jit
def bit_torque_law(omega, ctx, bitlaw, params):
    """TOB B_c (N·m) and depth of cut h at bit speed Ω ≥ 0: exact (eq. 27 against the axial
    characteristic) or the linearisation the bit unit supplied."""
    if bitlaw[BL_ON_BOTTOM] == 0.0:
        return 0.0, 0.0
    if bitlaw[BL_LINEAR] != 0.0:
        tob = bitlaw[BL_TOB0] + bitlaw[BL_SLOPE] * (omega - bitlaw[BL_OMEGA0])
        return max(tob, 0.0), 0.0
    e = bitlaw[BL_E]
    h = depth_of_cut_against_string(ctx[K_CA], ctx[K_ZA], omega, params[P_RB], e, params[P_ZETA],
                                    params[P_KAPPA], params[P_WEAR])
    return torque_on_bit(h, params[P_RB], e, params[P_ZETA], params[P_KAPPA], params[P_WEAR], params[P_MUG]), h


@jit
def bit_response(omega, stuck, on_bottom, ctx, e, params):
    """Depth of cut, bit axial velocity, WOB, TOB and dTOB/dΩ for a bit speed Ω.

    On bottom: h = (−C_a − a2)/(a1 + ZΩ/2π), u = hΩ/2π, G_b = −C_a − Zu (eq. 27 against the
    axial characteristic). Stuck: u = 0, G_b = −C_a, TOB left to the motor balance (NaN here).
    Off bottom: G_b = B_c = 0 and u = −C_a/Z.
    """
    push = -ctx[K_CA]
    z_ax = ctx[K_ZA]
    if not on_bottom:
        return 0.0, push / z_ax, 0.0, 0.0, 0.0
    if stuck:
        return 0.0, 0.0, push, math.nan, 0.0
    h = depth_of_cut_against_string(ctx[K_CA], z_ax, omega, params[P_RB], e, params[P_ZETA],
                                    params[P_KAPPA], params[P_WEAR])
    a1, a2, b1, b2 = cutting_coefficients(h, params[P_RB], e, params[P_ZETA], params[P_KAPPA],
                                          params[P_WEAR], params[P_MUG])
    u = h * omega / TWO_PI
    tob = b1 * h + b2
    dh = -h * (z_ax / TWO_PI) / (a1 + z_ax * max(omega, 0.0) / TWO_PI)
    return h, u, push - z_ax * u, tob, b1 * dh


@jit
def nozzle_law(q, rho, nozzle, params):
    if nozzle[NZ_LINEAR] != 0.0:
        return nozzle[NZ_DP0] + nozzle[NZ_SLOPE] * (q - nozzle[NZ_Q0]), nozzle[NZ_SLOPE]
    return (nozzle_pressure_drop(q, rho, params[P_AN], params[P_CD]),
            nozzle_pressure_drop_dq(q, rho, params[P_AN], params[P_CD]))


# ----------------------------------------------------------------------------- motor + fluid
#
# The bottom closure solves three equations for the rotor speed Ω, the motor torque B_m and the
# mass flux W through motor and nozzles (with ρ_i(L) following W):
#
#     fluid jump      F = (C_i − C_o − (z_i + z_o) W) ρ_i − (ξ_d ρ_i Q + k_p B_m + ΔP_h(Q)) = 0
#     motor           M = B_m − B_char(Ω − ω_s(B_m), Q̄, B_I/Ω_I) = 0
#     rotor           G = J_r (Ω − Ωⁿ)/Δt − B_m + B_c(Ω) = 0
#
# F falls strictly with W, M rises strictly with B_m (dM/dB_m ≥ 1; see `_relative_speed_partials`
# for the one corner where that needs a check) and G rises strictly with Ω wherever
# J_r/Δt > |dB_c/dΩ| (B_m(Ω) falls with Ω). So each has one root, and the route to it is free.
# The nested bracketed solves (`_rotor_solve_bracketed` → `_motor_torque_bracketed` →
# `fluid_at_bit`) find it in a few hundred evaluations of the laws; one Newton iteration on the
# three unknowns together (`_system_newton`) finds it in a handful, to the same tolerances. The
# nested solves stay as the fallback for anything the Newton iteration does not settle: a
# non-finite value (their early NaN exits, docs/robustness.md P1), no flow (Q̄ ≤ 0), a residual
# the uniqueness argument does not cover, no convergence within NEWTON_ITERATIONS.

NEWTON_ITERATIONS = 16
ROUND = 2.220446049250313e-16  # double precision unit round-off


@jit
def _density_at(w, rho, ctx, params):
    """ρ_i(L) at mass flux W: three fixed-point passes ρ ← ρ(R_i = C_i − z_i W, v = W/(ρ A_i))
    from ρ. A pass that returns its input ends them (the later ones would return it too)."""
    r_in = ctx[K_CI] - ctx[K_ZI] * w
    area_in = ctx[K_AREA_IN]
    depth = ctx[K_DEPTH]
    for _k in range(3):
        new = density_from_momentum_flux(r_in, w / (rho * area_in), depth, params)
        if new == rho:
            break
        rho = new
    return rho


@jit
def _fluid_guess(motor_torque_value, ctx, nozzle, params):
    """W from the fluid jump with ρ_i frozen at the cell's density: a quadratic for the orifice
    law (ΔP_h = W|W|/(2 C_d² A_n² ρ)), linear for a linearised nozzle. Starts the iterations."""
    rho = ctx[K_RHO_IN]
    zf = ctx[K_ZI] + ctx[K_ZO]
    a = (ctx[K_CI] - ctx[K_CO]) * rho - params[P_KP] * motor_torque_value
    d = zf * rho + params[P_XI]
    if nozzle[NZ_LINEAR] != 0.0:
        a -= nozzle[NZ_DP0] - nozzle[NZ_SLOPE] * nozzle[NZ_Q0]
        d += nozzle[NZ_SLOPE] / rho
        if d > 0.0:
            return a / d
        return (ctx[K_CI] - ctx[K_CO] - params[P_KP] * motor_torque_value / rho) / zf
    ca = params[P_CD] * params[P_AN]
    k = 1.0 / (2.0 * ca * ca * rho)
    w = 2.0 * a / (d + math.sqrt(d * d + 4.0 * k * abs(a)))
    if math.isfinite(w) or not math.isfinite(a):
        return w
    return (ctx[K_CI] - ctx[K_CO] - params[P_KP] * motor_torque_value / rho) / zf  # an overflow


@jit
def _fluid_eval(motor_torque_value, w, rho, ctx, nozzle, params):
    """The fluid jump residual F at (B_m, W), ρ_i refreshed from ρ (`_density_at`), and its
    derivative along W with ρ_i's dependence on W. Returns (F, dF/dW, ρ_i, Q, dQ/dW)."""
    c = params[P_C]
    xi = params[P_XI]
    area_in = ctx[K_AREA_IN]
    rho = _density_at(w, rho, ctx, params)
    q = w / rho
    dph, dph_dq = nozzle_law(q, rho, nozzle, params)
    jump = ctx[K_CI] - ctx[K_CO] - (ctx[K_ZI] + ctx[K_ZO]) * w
    res = jump * rho - (xi * rho * q + params[P_KP] * motor_torque_value + dph)
    # d ln ρ/dW from ln ρ = (R_i + g y − v²/2)/c² + const, v = W/(ρ A_i); left out (the
    # derivative at frozen ρ_i) for a flow near the speed of sound, far outside the model
    v = q / area_in
    dlnrho = 0.0
    if v * v < 0.25 * c * c:
        dlnrho = -(ctx[K_ZI] + v / (rho * area_in)) / (c * c - v * v)
    dq = 1.0 / rho - q * dlnrho
    ddph = dph_dq * dq
    if nozzle[NZ_LINEAR] == 0.0:
        ddph += dph * dlnrho  # the orifice law is ∝ ρ at fixed Q
    dres = -(ctx[K_ZI] + ctx[K_ZO]) * rho + jump * rho * dlnrho - xi - ddph
    return res, dres, rho, q, dq


@jit
def fluid_at_bit(motor_torque_value, ctx, nozzle, params):
    """Mass flux W through motor and nozzles for a given motor torque B_m.

    Pipe R_i = C_i − z_i W, annulus R_o = C_o + z_o W (W_o = −W, eq. 33) and
    R_i − R_o = (ΔP_d + ΔP_h)/ρ_i (eq. 34), ΔP_d = ξ_d ρ Q + k_p B_m. The residual is strictly
    decreasing in W: Newton (with ρ_i's dependence on W in the derivative) with a bisection
    guard, from the root with ρ_i frozen. Returns (W, ρ_i(L), Q_i(L), ΔP_I, ΔP_h);
    W is NaN when the iteration met a NaN (non-finite inputs or an overflow in the laws).
    """
    xi = params[P_XI]
    rho = ctx[K_RHO_IN]
    w_lo = -1e30
    w_hi = 1e30
    w = _fluid_guess(motor_torque_value, ctx, nozzle, params)
    for _ in range(100):
        res, dres, rho, _q, _dq = _fluid_eval(motor_torque_value, w, rho, ctx, nozzle, params)
        if res == 0.0:
            break
        if res > 0.0:
            w_lo = w
        else:
            w_hi = w
        w_new = w - res / dres
        if math.isnan(w_new):
            # a NaN residual or iterate: NaN from here to the iteration limit (the bracket
            # tests are all false for NaN), so leave now with the same result
            w = w_new
            break
        # bisect only inside a finite bracket; until both ends are known, trust Newton
        if (w_new <= w_lo or w_new >= w_hi) and w_lo > -1e29 and w_hi < 1e29:
            w_new = 0.5 * (w_lo + w_hi)
        if abs(w_new - w) <= 1e-14 * (abs(w) + 1e-6):
            w = w_new
            break
        w = w_new
    rho = _density_at(w, rho, ctx, params)
    q = w / rho
    dph, _d = nozzle_law(q, rho, nozzle, params)
    return w, rho, q, idle_pressure_drop(xi, rho, q), dph


@jit
def _motor_residual(b, rotor_speed, ctx, nozzle, params):
    w, rho, q, dpi, dph = fluid_at_bit(b, ctx, nozzle, params)
    stator = (-b - ctx[K_CT]) / ctx[K_ZT]
    qrel = q / params[P_QNOM]
    if qrel <= 0.0:
        return b
    slope = pumping_slope(params[P_XI], rho, q, params[P_VDISP], params[P_OMI])
    return b - motor_torque(rotor_speed - stator, qrel, params[P_OMI], params[P_BMAX], params[P_BETA], slope)


@jit
def _motor_torque_bracketed(rotor_speed, b_guess, ctx, nozzle, params):
    """motor_torque_at_rotor_speed by bracketing from b_guess and Illinois (the fallback)."""
    step = max(abs(b_guess) * 1e-3, 1.0)
    lo = b_guess
    f_lo = _motor_residual(lo, rotor_speed, ctx, nozzle, params)
    if f_lo == 0.0:
        return lo
    if not math.isfinite(f_lo):
        return math.nan
    hi = lo
    f_hi = f_lo
    for _ in range(200):
        if f_lo > 0.0:
            hi, f_hi = lo, f_lo
            lo = lo - step
            f_lo = _motor_residual(lo, rotor_speed, ctx, nozzle, params)
            if not math.isfinite(f_lo):
                return math.nan
            if f_lo <= 0.0:
                break
        else:
            hi = lo + step
            f_hi = _motor_residual(hi, rotor_speed, ctx, nozzle, params)
            if not math.isfinite(f_hi):
                return math.nan
            if f_hi >= 0.0:
                break
            lo, f_lo = hi, f_hi
        step *= 2.0
    side = 0
    x = lo
    for _ in range(200):
        x = 0.5 * (lo + hi) if f_hi == f_lo else (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if hi - lo <= 1e-13 * (abs(x) + 1.0):
            break
        fx = _motor_residual(x, rotor_speed, ctx, nozzle, params)
        if fx == 0.0:
            break
        if not math.isfinite(fx):  # a NaN iterate stays NaN; an infinite fx makes the next one NaN
            return math.nan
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
def _relative_speed_partials(b, qrel, idle_speed, stall_torque, nonlinearity, slope):
    """The motor's characteristic as Newton uses it: Δω(B_m, Q̄, B_I/Ω_I) (pdm.relative_speed,
    the inverse of pdm.motor_torque) and its partial derivatives along B_m, Q̄ and B_I/Ω_I.

    In this form the curve is smooth at idle for β ≥ 1 (B_char has an infinite slope there).
    The last value tells whether Δω falls with Q̄ at fixed B_m, or rises but not by more than
    where M = B_m − B_char is sure to stay monotone: false only deep in the overrun branch,
    (β − 1)(−B_m/Q̄B_max)^β ≥ 1, and for β < 1 (there the Newton iteration is not used)."""
    b_stall = qrel * stall_torque
    if b > b_stall:
        return (-(b - b_stall) / slope, -1.0 / slope, stall_torque / slope,
                (b - b_stall) / (slope * slope), nonlinearity >= 1.0)
    r = b / b_stall
    if r >= 0.0:
        rb1 = r ** (nonlinearity - 1.0)
        rb = rb1 * r
        return (qrel * idle_speed * (1.0 - rb), -idle_speed * nonlinearity * rb1 / stall_torque,
                idle_speed * (1.0 + (nonlinearity - 1.0) * rb), 0.0, nonlinearity >= 1.0)
    rb1 = (-r) ** (nonlinearity - 1.0)
    rb = rb1 * (-r)
    return (qrel * idle_speed * (1.0 + rb), -idle_speed * nonlinearity * rb1 / stall_torque,
            idle_speed * (1.0 - (nonlinearity - 1.0) * rb), 0.0,
            nonlinearity >= 1.0 and (nonlinearity - 1.0) * rb < 1.0)


@jit
def _motor_fluid_step(omega, b, w, rho, ctx, nozzle, params):
    """Fluid jump and motor at (Ω, B_m, W), W eliminated from the Newton system.

    The motor is taken in its inverse form M' = Ω − ω_s(B_m) − Δω(B_m, Q̄) (rad/s), which has
    the same root as M. Returns (F, dF/dW, ρ_i, r, m, noise, ok): the Newton step obeys
    dΩ + m dB = r, dW = (k_p dB − F)/(dF/dW); noise bounds the round-off of M' (rad/s); ok is
    false at no flow, a non-finite value or where `_relative_speed_partials` says so."""
    kp = params[P_KP]
    qnom = params[P_QNOM]
    omi = params[P_OMI]
    res_f, f_w, rho, q, dq = _fluid_eval(b, w, rho, ctx, nozzle, params)
    qrel = q / qnom
    if not qrel > 0.0:
        return res_f, f_w, rho, 0.0, 0.0, 0.0, False
    slope = pumping_slope(params[P_XI], rho, q, params[P_VDISP], omi)
    rel_speed, d_b, d_q, d_s, ok = _relative_speed_partials(b, qrel, omi, params[P_BMAX],
                                                            params[P_BETA], slope)
    stator = (-b - ctx[K_CT]) / ctx[K_ZT]
    res_m = omega - stator - rel_speed
    m_b = 1.0 / ctx[K_ZT] - d_b
    m_w = -(d_q * dq / qnom + d_s * params[P_XI] * params[P_VDISP] / (TWO_PI * omi))
    m = m_b + m_w * kp / f_w
    r = -res_m + m_w * res_f / f_w
    noise = 8.0 * ROUND * (abs(omega) + abs(stator) + abs(rel_speed) + abs(ctx[K_CT] / ctx[K_ZT]))
    ok = ok and math.isfinite(r) and math.isfinite(m) and m > 0.0 and f_w < 0.0
    return res_f, f_w, rho, r, m, noise, ok


@jit
def _newton_tolerances(b, w, rho, m, noise, motor_torque_value_scale, ctx, params):
    """Step tolerances for B_m and W: those of the bracketed solves (1e-13 (|B_m| + 1) and
    1e-14 (|W| + 1e-6)) or, where they are finer than the laws resolve, the round-off of the
    residuals carried to the unknown."""
    tol_b = max(1e-13 * (abs(b) + 1.0), noise / m)
    jump_scale = (abs(ctx[K_CI]) + abs(ctx[K_CO]) + (ctx[K_ZI] + ctx[K_ZO]) * abs(w)) * rho
    f_scale = jump_scale + params[P_XI] * abs(w) + motor_torque_value_scale
    f_w = (ctx[K_ZI] + ctx[K_ZO]) * rho + params[P_XI]
    tol_w = max(1e-14 * (abs(w) + 1e-6), 8.0 * ROUND * f_scale / f_w)
    return tol_b, tol_w


@jit
def _motor_newton(rotor_speed, b, w, rho, ctx, nozzle, params):
    """B_m (and W, ρ_i) at rotor speed Ω by Newton on the fluid jump and the motor together,
    from (B_m, W, ρ_i). Returns (B_m, W, ρ_i, converged)."""
    kp = params[P_KP]
    for _ in range(NEWTON_ITERATIONS):
        res_f, f_w, rho, r, m, noise, ok = _motor_fluid_step(rotor_speed, b, w, rho, ctx, nozzle, params)
        if not ok:
            return b, w, rho, False
        d_b = r / m
        d_w = (kp * d_b - res_f) / f_w
        if not (math.isfinite(d_b) and math.isfinite(d_w)):
            return b, w, rho, False
        if abs(d_w) > 0.5 * abs(w):  # a long step (far from the root): keep the flow's sign
            cut = 0.5 * abs(w) / abs(d_w)
            d_b *= cut
            d_w *= cut
        b += d_b
        w += d_w
        tol_b, tol_w = _newton_tolerances(b, w, rho, m, noise, abs(kp * b), ctx, params)
        if abs(d_b) <= tol_b and abs(d_w) <= tol_w:
            return b, w, _density_at(w, rho, ctx, params), True
    return b, w, rho, False


@jit
def motor_torque_at_rotor_speed(rotor_speed, b_guess, ctx, nozzle, params):
    """Motor torque B_m at rotor speed Ω: B_m = B_char(Ω − ω_s, Q̄) with the stator speed
    ω_s = (−B_m − C_t)/Z_t from the torsional characteristic and Q̄ from fluid_at_bit.
    The residual B − B_char(...) is strictly increasing in B, so it has one root: Newton on
    B_m and W together from b_guess (`_motor_newton`), else bracket from b_guess, then Illinois.
    NaN when a residual is not finite (non-finite inputs, or the laws overflow): the loops
    leave at once instead of running to their limits (docs/robustness.md P1)."""
    b, _w, _rho, ok = _motor_newton(rotor_speed, b_guess, _fluid_guess(b_guess, ctx, nozzle, params),
                                    ctx[K_RHO_IN], ctx, nozzle, params)
    if ok:
        return b
    return _motor_torque_bracketed(rotor_speed, b_guess, ctx, nozzle, params)


@jit
def _rotor_residual(omega, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params):
    bm = motor_torque_at_rotor_speed(omega, b_guess, ctx, nozzle, params)
    bc, _h = bit_torque_law(omega, ctx, bitlaw, params)
    return params[P_JR] * (omega - omega_old) / dt - bm + bc


@jit
def _rotor_solve_bracketed(omega_old, dt, b_guess, ctx, bitlaw, nozzle, params):
    """rotor_solve by the stuck test, bracketing from Ωⁿ and Illinois (the fallback)."""
    on_bottom = bitlaw[BL_ON_BOTTOM] != 0.0
    g0 = _rotor_residual(omega_old, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
    if g0 == 0.0:
        return omega_old, motor_torque_at_rotor_speed(omega_old, b_guess, ctx, nozzle, params), False
    # the residual rises with Ω: a root below Ω = 0 (a bit the motor cannot turn) is possible
    # only when the residual is positive at the current speed
    if on_bottom and (g0 > 0.0 or omega_old <= 0.0) and _rotor_residual(
            0.0, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params) >= 0.0:
        return 0.0, motor_torque_at_rotor_speed(0.0, b_guess, ctx, nozzle, params), True
    if not math.isfinite(g0):
        return math.nan, math.nan, False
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
            f_lo = _rotor_residual(lo, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
            if not math.isfinite(f_lo):
                return math.nan, math.nan, False
            if f_lo <= 0.0:
                break
        else:
            hi = lo + step
            f_hi = _rotor_residual(hi, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
            if not math.isfinite(f_hi):
                return math.nan, math.nan, False
            if f_hi >= 0.0:
                break
            lo, f_lo = hi, f_hi
        step *= 2.0
    side = 0
    omega = lo
    for _ in range(200):
        omega = 0.5 * (lo + hi) if f_hi == f_lo else (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if hi - lo <= 1e-13 * (abs(omega) + 1.0):
            break
        fx = _rotor_residual(omega, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
        if fx == 0.0:
            break
        if not math.isfinite(fx):
            return math.nan, math.nan, False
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
    return omega, motor_torque_at_rotor_speed(omega, b_guess, ctx, nozzle, params), False


@jit
def _bit_torque_and_slope(omega, ctx, bitlaw, params):
    """B_c(Ω) as bit_torque_law gives it, and dB_c/dΩ."""
    bc, h = bit_torque_law(omega, ctx, bitlaw, params)
    if bitlaw[BL_ON_BOTTOM] == 0.0:
        return bc, 0.0
    if bitlaw[BL_LINEAR] != 0.0:
        return bc, bitlaw[BL_SLOPE] if bc > 0.0 else 0.0
    if omega <= 0.0:  # depth_of_cut_against_string holds h at its Ω = 0 value below 0
        return bc, 0.0
    z_ax = ctx[K_ZA]
    a1, _a2, b1, _b2 = cutting_coefficients(h, params[P_RB], bitlaw[BL_E], params[P_ZETA],
                                            params[P_KAPPA], params[P_WEAR], params[P_MUG])
    return bc, -b1 * h * (z_ax / TWO_PI) / (a1 + z_ax * omega / TWO_PI)


@jit
def _bit_torque_slope_bound(ctx, bitlaw, params):
    """An upper bound of |dB_c/dΩ| over Ω ≥ 0 (on bottom): for the exact law
    b1 h (Z/2π)/(a1 + ZΩ/2π) ≤ max over both branches of (b1/a1) · h(0) Z/2π, as h falls with Ω."""
    if bitlaw[BL_ON_BOTTOM] == 0.0:
        return 0.0
    if bitlaw[BL_LINEAR] != 0.0:
        return max(-bitlaw[BL_SLOPE], 0.0)
    e = bitlaw[BL_E]
    rb = params[P_RB]
    zeta = params[P_ZETA]
    kappa = params[P_KAPPA]
    mug = params[P_MUG]
    h0 = depth_of_cut_against_string(ctx[K_CA], ctx[K_ZA], 0.0, rb, e, zeta, kappa, params[P_WEAR])
    ratio = max(0.5 * rb * (1.0 + mug * kappa) / (zeta + kappa), 0.5 * rb / zeta)
    return ratio * h0 * ctx[K_ZA] / TWO_PI


@jit
def _system_newton(omega, omega_old, jr_dt, b, w, rho, ctx, bitlaw, nozzle, params):
    """Ω, B_m, W (and ρ_i) of the rotor's backward-Euler step by Newton on the fluid jump, the
    motor and the rotor together, from (Ω, B_m, W, ρ_i). The rotor's tolerance is the bracketed
    solve's, 1e-13 (|Ω| + 1). Returns (Ω, B_m, W, ρ_i, converged)."""
    kp = params[P_KP]
    for _ in range(NEWTON_ITERATIONS):
        res_f, f_w, rho, r, m, noise, ok = _motor_fluid_step(omega, b, w, rho, ctx, nozzle, params)
        if not ok:
            return omega, b, w, rho, False
        bc, dbc = _bit_torque_and_slope(omega, ctx, bitlaw, params)
        res_g = jr_dt * (omega - omega_old) - b + bc
        g_o = jr_dt + dbc
        d_omega = (r - m * res_g) / (1.0 + m * g_o)
        d_b = res_g + g_o * d_omega
        d_w = (kp * d_b - res_f) / f_w
        if not (math.isfinite(d_omega) and math.isfinite(d_b) and math.isfinite(d_w)):
            return omega, b, w, rho, False
        if abs(d_w) > 0.5 * abs(w):  # a long step (far from the root): keep the flow's sign
            cut = 0.5 * abs(w) / abs(d_w)
            d_omega *= cut
            d_b *= cut
            d_w *= cut
        omega += d_omega
        b += d_b
        w += d_w
        tol_b, tol_w = _newton_tolerances(b, w, rho, m, noise, abs(kp * b), ctx, params)
        if abs(d_omega) <= 1e-13 * (abs(omega) + 1.0) and abs(d_b) <= tol_b and abs(d_w) <= tol_w:
            return omega, b, w, _density_at(w, rho, ctx, params), True
    return omega, b, w, rho, False


@jit
def _rotor_newton(omega_old, dt, b_guess, ctx, bitlaw, nozzle, params):
    """rotor_solve by Newton (`_system_newton`, `_motor_newton`), with the same stuck test.

    G rises strictly with Ω when J_r/Δt exceeds the bound of |dB_c/dΩ|; then its one root is
    the bracketed solve's, and on bottom the stuck test G(0) ≥ 0 (with G(Ωⁿ) > 0 or Ωⁿ ≤ 0)
    holds exactly when that root is not above 0: G(0) is evaluated whenever the root is not
    clearly positive. Returns (Ω, B_m, stuck, W, ρ_i, ok); not ok: use the bracketed solve."""
    on_bottom = bitlaw[BL_ON_BOTTOM] != 0.0
    jr_dt = params[P_JR] / dt
    bound = _bit_torque_slope_bound(ctx, bitlaw, params)
    if not jr_dt > bound:
        return math.nan, math.nan, False, math.nan, math.nan, False
    b = b_guess
    w = _fluid_guess(b_guess, ctx, nozzle, params)
    rho = ctx[K_RHO_IN]
    omega = omega_old
    tested = False
    if on_bottom and omega_old <= 0.0:
        # a held bit (or one turning backwards): the stuck test first
        b, w, rho, ok = _motor_newton(0.0, b, w, rho, ctx, nozzle, params)
        if not ok:
            return math.nan, math.nan, False, math.nan, math.nan, False
        bc0, _h = bit_torque_law(0.0, ctx, bitlaw, params)
        g = jr_dt * (0.0 - omega_old) - b + bc0
        if g == 0.0 and omega_old == 0.0:
            return 0.0, b, False, w, rho, True  # Ωⁿ is the root: the bracketed solve's first exit
        if g >= 0.0:
            return 0.0, b, True, w, rho, True
        tested = True
        omega = 0.0
    omega, b, w, rho, ok = _system_newton(omega, omega_old, jr_dt, b, w, rho, ctx, bitlaw, nozzle, params)
    if not ok:
        return math.nan, math.nan, False, math.nan, math.nan, False
    if on_bottom and not tested:
        # G(0) ≤ −(J_r/Δt − bound) Ω at the root: clearly negative, or evaluated
        bc, _h = bit_torque_law(omega, ctx, bitlaw, params)
        scale = abs(b) + abs(bc) + jr_dt * abs(omega_old) + 1.0
        if omega * (jr_dt - bound) <= 1e-9 * scale:
            b0, w0, rho0, ok = _motor_newton(0.0, b, w, rho, ctx, nozzle, params)
            if not ok:
                return math.nan, math.nan, False, math.nan, math.nan, False
            bc0, _h = bit_torque_law(0.0, ctx, bitlaw, params)
            if jr_dt * (0.0 - omega_old) - b0 + bc0 >= 0.0:
                return 0.0, b0, True, w0, rho0, True
            tested = True
    if on_bottom and omega < 0.0:
        # G(0) < 0 but a root below 0: only round-off can do that; let the bracket decide
        return math.nan, math.nan, False, math.nan, math.nan, False
    return omega, b, False, w, rho, True


@jit
def rotor_solve(omega_old, dt, b_guess, ctx, bitlaw, nozzle, params):
    """Rotor by backward Euler, J_r (Ω − Ωⁿ)/Δt = B_m(Ω) − B_c(Ω) (eq. 20), with the motor
    torque from the characteristic against string and fluid and the bit torque from bitlaw.
    On bottom, a bit the motor cannot turn at Ω → 0⁺ sticks (Ω = 0).
    Returns (Ω, B_m, stuck); Ω and B_m are NaN when a residual is not finite (the loops leave
    at once, docs/robustness.md P1)."""
    omega, bm, stuck, _w, _rho, ok = _rotor_newton(omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
    if ok:
        return omega, bm, stuck
    return _rotor_solve_bracketed(omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)


@jit
def motor_admittances(omega, bm, ctx, nozzle, params):
    """How the motor's answers move with the string's waves, at fixed rotor speed:
    dW/d(C_i − C_o) from the fluid jump, and dω_s/dC_t = −1/(Z_t − ∂B_m/∂Δω) from the stator
    characteristic with the motor's droop."""
    w, rho, q, dpi, dph = fluid_at_bit(bm, ctx, nozzle, params)
    _d, dph_dq = nozzle_law(q, rho, nozzle, params)
    dw = rho / ((ctx[K_ZI] + ctx[K_ZO]) * rho + params[P_XI] + dph_dq / rho)
    qrel = q / params[P_QNOM]
    droop = 0.0
    if qrel > 0.0:
        slope = pumping_slope(params[P_XI], rho, q, params[P_VDISP], params[P_OMI])
        stator = (-bm - ctx[K_CT]) / ctx[K_ZT]
        rel = omega - stator
        eps = 1e-6 * max(abs(rel), 1.0)
        droop = (motor_torque(rel + eps, qrel, params[P_OMI], params[P_BMAX], params[P_BETA], slope)
                 - motor_torque(rel - eps, qrel, params[P_OMI], params[P_BMAX], params[P_BETA], slope)) / (2.0 * eps)
    return dw, -1.0 / (ctx[K_ZT] - droop)


@jit
def rotor_speed_torque_slope(omega, bm, dt, ctx, nozzle, params):
    """How the rotor's backward-Euler step (eq. 20) moves with the bit torque at its solution
    (Ω, B_m), waves fixed: the motor and the fluid jump linearised as the Newton step takes them,
    dΩ + m dB_m = 0 (`_motor_fluid_step`), and J_r dΩ/Δt = dB_m − dB_c give
    dΩ/dB_c = −m/(1 + m J_r/Δt) — the motor's law in the bit torque the bit closes on. 0 where
    that linearisation does not hold (no flow through the motor)."""
    w, rho, _q, _dpi, _dph = fluid_at_bit(bm, ctx, nozzle, params)
    _f, _f_w, _rho, _r, m, _noise, ok = _motor_fluid_step(omega, bm, w, rho, ctx, nozzle, params)
    if not ok:
        return 0.0
    return -m / (1.0 + m * params[P_JR] / dt)


@jit
def bottom_faces(ctx, mass_flux, bit_velocity, stator_speed, face):
    """Faces at s = L for given flux through the motor W, bit velocity u and stator speed ω_s:
    R_i = C_i − z_i W, R_o = C_o + z_o W, T_e = C_a + Z u, B = C_t + Z_t ω_s."""
    face[Q_RI] = ctx[K_CI] - ctx[K_ZI] * mass_flux
    face[Q_WI] = mass_flux
    face[Q_RO] = ctx[K_CO] + ctx[K_ZO] * mass_flux
    face[Q_WO] = -mass_flux
    face[Q_U] = bit_velocity
    face[Q_T] = ctx[K_CA] + ctx[K_ZA] * bit_velocity
    face[Q_W] = stator_speed
    face[Q_B] = ctx[K_CT] + ctx[K_ZT] * stator_speed


@jit
def bottomhole_pressure(ctx, face, params):
    """Annulus pressure at the bit from the face's R (eq. 6 inverted)."""
    v = face[Q_WO] / (ctx[K_RHO_OUT] * ctx[K_AREA_OUT])
    return pressure_from_density(density_from_momentum_flux(face[Q_RO], v, ctx[K_DEPTH], params), params)


@jit
def bottom_closure(ctx, params, inputs, bstate, dt, bstate_new, face, diag, bitlaw, nozzle):
    """The whole bit: PDM (eqs. 20–25), bit–rock (26–27), nozzles, bottom conditions (33–35),
    every law exact. bitlaw and nozzle are scratch arrays (N_BITLAW, N_NOZZLE)."""
    e = inputs[IN_E]
    on_bottom = bit_on_bottom(ctx, bstate[B_BIT_DEPTH], bstate[B_HOLE_DEPTH], dt)
    bitlaw[BL_LINEAR] = 0.0
    bitlaw[BL_ON_BOTTOM] = 1.0 if on_bottom else 0.0
    bitlaw[BL_E] = e
    nozzle[NZ_LINEAR] = 0.0
    omega_old = bstate[B_ROTOR]
    omega, bm, stuck, w, rho_in, ok = _rotor_newton(omega_old, dt, bstate[B_MOTOR_TORQUE], ctx,
                                                    bitlaw, nozzle, params)
    if ok:
        q = w / rho_in
        dph, _d = nozzle_law(q, rho_in, nozzle, params)
        dpi = idle_pressure_drop(params[P_XI], rho_in, q)
    else:
        omega, bm, stuck = _rotor_solve_bracketed(omega_old, dt, bstate[B_MOTOR_TORQUE], ctx,
                                                  bitlaw, nozzle, params)
        w, rho_in, q, dpi, dph = fluid_at_bit(bm, ctx, nozzle, params)
    stator = (-bm - ctx[K_CT]) / ctx[K_ZT]
    h, u, wob, tob, _dtob = bit_response(omega, stuck, on_bottom, ctx, e, params)
    if stuck:
        tob = bm + params[P_JR] * omega_old / dt  # static: the bit holds what the rotor transmits
    bottom_faces(ctx, w, u, stator, face)

    bstate_new[B_ROTOR] = omega
    bstate_new[B_MOTOR_TORQUE] = bm
    bit_new = bstate[B_BIT_DEPTH] + dt * u
    bstate_new[B_BIT_DEPTH] = bit_new
    bstate_new[B_HOLE_DEPTH] = max(bstate[B_HOLE_DEPTH], bit_new)

    diag[D_WOB] = wob
    diag[D_TOB] = tob
    diag[D_DOC] = h
    diag[D_ROP] = u if on_bottom else 0.0
    diag[D_QREL] = q / params[P_QNOM]
    diag[D_PDM_DP] = dpi + params[P_KP] * bm
    diag[D_NOZZLE_DP] = dph
    diag[D_STATOR] = stator
    diag[D_BHP] = bottomhole_pressure(ctx, face, params)
    diag[D_ON_BOTTOM] = 1.0 if on_bottom else 0.0
    diag[D_BIT_SPEED] = omega
    diag[D_MOTOR_TORQUE] = bm
