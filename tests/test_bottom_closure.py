"""The bottom closure's Newton route (solver/boundary.py: `_rotor_newton`, `_system_newton`,
`_motor_newton`, the new start and derivative of `fluid_at_bit`) against the nested bracketed
solves it replaced, kept here verbatim as the reference (`_ref_*`).

Both solve the same three equations (fluid jump, motor characteristic, rotor backward Euler) with
the same stuck test, so every output must agree to round-off. The contexts are real ones (fig9
through the hardening transient and into stick-slip, with the bit held and lifted off) and
perturbations of them (invariants by a few %, the old rotor speed and the torque guess far off),
for the exact laws of the monolithic closure and for the linearised ones the co-simulation's Pdm
unit hands rotor_solve.

Agreement is relative, |new − ref| ≤ 1e-11 · scale, the scale being the magnitude of the value or,
for a value that can pass through zero, that of what it is made of: torques and the bit speed
against B_max and 1 rad/s, the stator speed against B_max/Z_t, the annulus R = C_o + z_o W
against |C_o| + z_o |W| (a near-cancellation), the bit velocity against (|Ω| + 1) h/2π."""

import math

import numpy as np
import pytest

from drillsim.jit import jit
from drillsim.monolithic import Simulation
from drillsim.physics.pdm import idle_pressure_drop, motor_torque, pumping_slope
from drillsim.scenario import load_scenario
from drillsim.solver import boundary
from drillsim.solver import layout as L
from drillsim.solver.boundary import (
    bit_on_bottom, bit_response, bit_torque_law, bottom_faces, bottomhole_pressure, nozzle_law,
)
from drillsim.solver.kernels import density_from_momentum_flux
from drillsim.solver.layout import (
    B_BIT_DEPTH, B_HOLE_DEPTH, B_MOTOR_TORQUE, B_ROTOR, BL_E, BL_LINEAR, BL_ON_BOTTOM, D_BHP,
    D_BIT_SPEED, D_DOC, D_MOTOR_TORQUE, D_NOZZLE_DP, D_ON_BOTTOM, D_PDM_DP, D_QREL, D_ROP,
    D_STATOR, D_TOB, D_WOB, IN_E, K_AREA_IN, K_CI, K_CO, K_CT, K_DEPTH, K_RHO_IN, K_ZI, K_ZO, K_ZT,
    NZ_LINEAR, P_BETA, P_BMAX, P_JR, P_KP, P_OMI, P_QNOM, P_VDISP, P_XI,
)

TOL = 1e-11

# ============================================================================ the reference
# solver/boundary.py's nested solves before the Newton route, copied unchanged


@jit
def _ref_fluid_at_bit(motor_torque_value, ctx, nozzle, params):
    xi = params[P_XI]
    kp = params[P_KP]
    c_in, c_out, z_in, z_out = ctx[K_CI], ctx[K_CO], ctx[K_ZI], ctx[K_ZO]
    area_in, depth = ctx[K_AREA_IN], ctx[K_DEPTH]
    rho = ctx[K_RHO_IN]
    w_lo = -1e30
    w_hi = 1e30
    w = (c_in - c_out - kp * motor_torque_value / rho) / (z_in + z_out)
    for _ in range(100):
        r_in = c_in - z_in * w
        for _k in range(3):
            rho = density_from_momentum_flux(r_in, w / (rho * area_in), depth, params)
        q = w / rho
        dph, dph_dq = nozzle_law(q, rho, nozzle, params)
        res = (c_in - c_out - (z_in + z_out) * w) * rho - (xi * rho * q + kp * motor_torque_value + dph)
        if res == 0.0:
            break
        if res > 0.0:
            w_lo = w
        else:
            w_hi = w
        w_new = w - res / (-(z_in + z_out) * rho - xi - dph_dq / rho)
        if math.isnan(w_new):
            w = w_new
            break
        if (w_new <= w_lo or w_new >= w_hi) and w_lo > -1e29 and w_hi < 1e29:
            w_new = 0.5 * (w_lo + w_hi)
        if abs(w_new - w) <= 1e-14 * (abs(w) + 1e-6):
            w = w_new
            break
        w = w_new
    r_in = c_in - z_in * w
    for _k in range(3):
        rho = density_from_momentum_flux(r_in, w / (rho * area_in), depth, params)
    q = w / rho
    dph, _d = nozzle_law(q, rho, nozzle, params)
    return w, rho, q, idle_pressure_drop(xi, rho, q), dph


@jit
def _ref_motor_residual(b, rotor_speed, ctx, nozzle, params):
    w, rho, q, dpi, dph = _ref_fluid_at_bit(b, ctx, nozzle, params)
    stator = (-b - ctx[K_CT]) / ctx[K_ZT]
    qrel = q / params[P_QNOM]
    if qrel <= 0.0:
        return b
    slope = pumping_slope(params[P_XI], rho, q, params[P_VDISP], params[P_OMI])
    return b - motor_torque(rotor_speed - stator, qrel, params[P_OMI], params[P_BMAX], params[P_BETA], slope)


@jit
def _ref_motor_torque_at_rotor_speed(rotor_speed, b_guess, ctx, nozzle, params):
    step = max(abs(b_guess) * 1e-3, 1.0)
    lo = b_guess
    f_lo = _ref_motor_residual(lo, rotor_speed, ctx, nozzle, params)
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
            f_lo = _ref_motor_residual(lo, rotor_speed, ctx, nozzle, params)
            if not math.isfinite(f_lo):
                return math.nan
            if f_lo <= 0.0:
                break
        else:
            hi = lo + step
            f_hi = _ref_motor_residual(hi, rotor_speed, ctx, nozzle, params)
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
        fx = _ref_motor_residual(x, rotor_speed, ctx, nozzle, params)
        if fx == 0.0:
            break
        if not math.isfinite(fx):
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
def _ref_rotor_residual(omega, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params):
    bm = _ref_motor_torque_at_rotor_speed(omega, b_guess, ctx, nozzle, params)
    bc, _h = bit_torque_law(omega, ctx, bitlaw, params)
    return params[P_JR] * (omega - omega_old) / dt - bm + bc


@jit
def _ref_rotor_solve(omega_old, dt, b_guess, ctx, bitlaw, nozzle, params):
    on_bottom = bitlaw[BL_ON_BOTTOM] != 0.0
    g0 = _ref_rotor_residual(omega_old, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
    if g0 == 0.0:
        return omega_old, _ref_motor_torque_at_rotor_speed(omega_old, b_guess, ctx, nozzle, params), False
    if on_bottom and (g0 > 0.0 or omega_old <= 0.0) and _ref_rotor_residual(
            0.0, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params) >= 0.0:
        return 0.0, _ref_motor_torque_at_rotor_speed(0.0, b_guess, ctx, nozzle, params), True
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
            f_lo = _ref_rotor_residual(lo, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
            if not math.isfinite(f_lo):
                return math.nan, math.nan, False
            if f_lo <= 0.0:
                break
        else:
            hi = lo + step
            f_hi = _ref_rotor_residual(hi, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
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
        fx = _ref_rotor_residual(omega, omega_old, dt, b_guess, ctx, bitlaw, nozzle, params)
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
    return omega, _ref_motor_torque_at_rotor_speed(omega, b_guess, ctx, nozzle, params), False


@jit
def _ref_bottom_closure(ctx, params, inputs, bstate, dt, bstate_new, face, diag, bitlaw, nozzle):
    e = inputs[IN_E]
    on_bottom = bit_on_bottom(ctx, bstate[B_BIT_DEPTH], bstate[B_HOLE_DEPTH], dt)
    bitlaw[BL_LINEAR] = 0.0
    bitlaw[BL_ON_BOTTOM] = 1.0 if on_bottom else 0.0
    bitlaw[BL_E] = e
    nozzle[NZ_LINEAR] = 0.0
    omega_old = bstate[B_ROTOR]
    omega, bm, stuck = _ref_rotor_solve(omega_old, dt, bstate[B_MOTOR_TORQUE], ctx, bitlaw, nozzle, params)
    w, rho_in, q, dpi, dph = _ref_fluid_at_bit(bm, ctx, nozzle, params)
    stator = (-bm - ctx[K_CT]) / ctx[K_ZT]
    h, u, wob, tob, _dtob = bit_response(omega, stuck, on_bottom, ctx, e, params)
    if stuck:
        tob = bm + params[P_JR] * omega_old / dt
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


# ============================================================================ contexts

N_OUT = L.N_BSTATE + L.N_FACEVAL + L.N_DIAG
F0 = L.N_BSTATE              # face values in a closure's outputs
D0 = L.N_BSTATE + L.N_FACEVAL  # diagnostics


@pytest.fixture(scope="module")
def fig9_contexts():
    """(ctx, bstate, inputs) of the second stage every 5th step of fig9 in 0.9–1.5 s (the
    hardening transient) and 16.3–17.8 s (the first stick-slip cycles: held and lifted bit)."""
    sim = Simulation(load_scenario("fig9"))
    ws = sim.ws
    out = []
    for t0, t1 in ((0.9, 1.5), (16.3, 17.8)):
        sim.advance(int(round(t0 / sim.dt)) - sim.step_index, last_only=True)
        while sim.time < t1:
            sim.advance(5, last_only=True)
            out.append((ws.ctx_bottom.copy(), ws.b1.copy(), ws.inputs.copy()))
    return sim.model, out


def _perturbed(cases, rng, n):
    """n perturbations of each context: invariants by a few %, the old rotor speed by 5 % or
    replaced (0, tiny, far above, backwards), the torque guess by 5 % or far off."""
    out = []
    for ctx, b, inp in cases:
        for _ in range(n):
            c, s = ctx.copy(), b.copy()
            for key in (L.K_CI, L.K_CO, L.K_CA, L.K_CT):
                c[key] *= 1.0 + 0.03 * rng.standard_normal()
            s[B_ROTOR] *= 1.0 + 0.05 * rng.standard_normal()
            s[B_MOTOR_TORQUE] *= 1.0 + 0.05 * rng.standard_normal()
            if rng.random() < 0.3:
                s[B_ROTOR] = rng.choice([0.0, 1e-4, 40.0, -2.0])
            if rng.random() < 0.3:
                s[B_MOTOR_TORQUE] = rng.choice([0.0, 0.2, 3.0, -1.0]) * s[B_MOTOR_TORQUE]
            out.append((c, s, inp))
    return out


def _closure(fn, model, ctx, bstate, inputs):
    bnew = np.zeros(L.N_BSTATE)
    face = np.zeros(L.N_FACEVAL)
    diag = np.zeros(L.N_DIAG)
    fn(ctx, model.params, inputs, bstate, model.dt, bnew, face, diag, np.zeros(L.N_BITLAW),
       np.zeros(L.N_NOZZLE))
    return np.concatenate([bnew, face, diag])


def _scales(x, ctx, params):
    """Per output: its magnitude, or that of what it is made of where it can pass through zero."""
    s = np.abs(x)
    bmax = params[P_BMAX]
    w = abs(x[F0 + L.Q_WI])
    omega = abs(x[B_ROTOR])
    floor = np.zeros(N_OUT)
    for k in (B_MOTOR_TORQUE, F0 + L.Q_B, D0 + D_TOB, D0 + D_MOTOR_TORQUE):
        floor[k] = bmax
    for k in (F0 + L.Q_W, D0 + D_STATOR):
        floor[k] = bmax / ctx[K_ZT]
    for k in (B_ROTOR, D0 + D_BIT_SPEED):
        floor[k] = 1.0
    for k in (F0 + L.Q_U, D0 + D_ROP):
        floor[k] = (omega + 1.0) * abs(x[D0 + D_DOC]) / (2.0 * math.pi)
    floor[F0 + L.Q_RI] = abs(ctx[K_CI]) + ctx[K_ZI] * w
    floor[F0 + L.Q_RO] = abs(ctx[K_CO]) + ctx[K_ZO] * w
    return np.maximum(s, floor)


def _compare(model, cases):
    """Largest relative difference new vs reference over the cases, and the reference's counts
    of held bits, lifted bits and turning bits on bottom."""
    worst = 0.0
    stuck = off = turning = 0
    for ctx, b, inp in cases:
        ref = _closure(_ref_bottom_closure, model, ctx, b, inp)
        new = _closure(boundary.bottom_closure, model, ctx, b, inp)
        assert np.all(np.isfinite(ref)) and np.all(np.isfinite(new))
        assert new[D0 + D_ON_BOTTOM] == ref[D0 + D_ON_BOTTOM]
        # the stuck test decides the same way (Ω = 0 exactly, or a turning bit)
        assert (new[B_ROTOR] == 0.0) == (ref[B_ROTOR] == 0.0)
        err = np.abs(new - ref) / np.maximum(_scales(ref, ctx, model.params), 1e-300)
        worst = max(worst, float(err.max()))
        if ref[D0 + D_ON_BOTTOM] == 0.0:
            off += 1
        elif ref[B_ROTOR] == 0.0:
            stuck += 1
        else:
            turning += 1
    return worst, stuck, off, turning


# ============================================================================ tests

def test_closure_equals_the_nested_solves_on_fig9_states(fig9_contexts):
    model, cases = fig9_contexts
    worst, stuck, off, turning = _compare(model, cases)
    print(f"{len(cases)} states: {stuck} held, {off} lifted off, {turning} turning; "
          f"max relative difference {worst:.2e}")
    assert stuck > 0 and off > 0 and turning > 0
    assert worst <= TOL


def test_closure_takes_the_newton_route_on_fig9_states(fig9_contexts):
    """Every real state is settled by the Newton iteration (the fallback is for the rest)."""
    model, cases = fig9_contexts
    for ctx, b, inp in cases:
        bitlaw = np.zeros(L.N_BITLAW)
        bitlaw[BL_E] = inp[IN_E]
        bitlaw[BL_ON_BOTTOM] = 1.0 if bit_on_bottom(ctx, b[B_BIT_DEPTH], b[B_HOLE_DEPTH], model.dt) else 0.0
        *_values, ok = boundary._rotor_newton(b[B_ROTOR], model.dt, b[B_MOTOR_TORQUE], ctx, bitlaw,
                                              np.zeros(L.N_NOZZLE), model.params)
        assert ok


def test_closure_equals_the_nested_solves_on_perturbed_states(fig9_contexts):
    model, cases = fig9_contexts
    rng = np.random.default_rng(20240611)
    perturbed = _perturbed(cases[::2], rng, 4)
    worst, stuck, off, turning = _compare(model, perturbed)
    print(f"{len(perturbed)} states: {stuck} held, {off} lifted off, {turning} turning; "
          f"max relative difference {worst:.2e}")
    assert stuck > 0 and off > 0 and turning > 0
    assert worst <= TOL


def test_no_flow_takes_the_bracketed_route_and_agrees(fig9_contexts):
    """Pipe and annulus invariants that drive the mud back up the string (Q̄ ≤ 0): the motor
    delivers no torque; the Newton iteration declines and the bracketed solves answer."""
    model, cases = fig9_contexts
    for ctx, b, inp in cases[::25]:
        c = ctx.copy()
        c[K_CI] = c[K_CO] - 0.5 * abs(c[K_CI] - c[K_CO])
        ref = _closure(_ref_bottom_closure, model, c, b, inp)
        new = _closure(boundary.bottom_closure, model, c, b, inp)
        assert ref[D0 + D_QREL] < 0.0 and abs(ref[B_MOTOR_TORQUE]) <= 1e-9
        assert np.all(np.abs(new - ref) <= TOL * _scales(ref, c, model.params))


def _linearised(model, ctx, b, inp):
    """The bit and nozzle laws as the Bit unit linearises them for the Pdm unit (at the
    reference solution of this state), as cosim/units.py hands them to rotor_solve."""
    params = model.params
    on = bit_on_bottom(ctx, b[B_BIT_DEPTH], b[B_HOLE_DEPTH], model.dt)
    bitlaw = np.zeros(L.N_BITLAW)
    bitlaw[BL_E] = inp[IN_E]
    bitlaw[BL_ON_BOTTOM] = 1.0 if on else 0.0
    omega, bm, stuck = _ref_rotor_solve(b[B_ROTOR], model.dt, b[B_MOTOR_TORQUE], ctx, bitlaw,
                                        np.zeros(L.N_NOZZLE), params)
    _h, _u, _wob, tob, dtob = bit_response(omega, stuck, on, ctx, inp[IN_E], params)
    lin = np.zeros(L.N_BITLAW)
    lin[BL_LINEAR] = 1.0
    lin[BL_ON_BOTTOM] = bitlaw[BL_ON_BOTTOM]
    lin[L.BL_TOB0] = bm if stuck else tob
    lin[L.BL_SLOPE] = dtob
    lin[L.BL_OMEGA0] = omega
    w, rho, q, _dpi, _dph = _ref_fluid_at_bit(bm, ctx, np.zeros(L.N_NOZZLE), params)
    dph, dph_dq = nozzle_law(q, rho, np.zeros(L.N_NOZZLE), params)
    nozzle = np.array([1.0, dph, dph_dq, q])
    return lin, nozzle


def test_linearised_laws_rotor_motor_and_fluid_equal_the_nested_solves(fig9_contexts):
    """rotor_solve, motor_torque_at_rotor_speed and fluid_at_bit with the co-simulation's
    linearised bit and nozzle laws (and the exact nozzle), state by state: at the state the laws
    were linearised at and at the next exchange's (invariants moved by 0.1 %).

    Linearised at a held bit (B_c = B_m, slope 0 at Ω = 0) and solved at the same state, the
    residual at Ωⁿ = 0 is zero to round-off: then the stuck flag is decided by the last bit of
    B_m in the reference too (a residual of exactly 0 takes the `Ωⁿ is the root` exit, not
    stuck). There only Ω = 0 (to 1e-12 rad/s) and B_m are compared."""
    model, cases = fig9_contexts
    params = model.params
    bmax = params[P_BMAX]
    rng = np.random.default_rng(7)
    ties = held = 0
    for ctx, b, inp in _perturbed(cases[::3], rng, 1) + cases[::3]:
        lin, nozzle = _linearised(model, ctx, b, inp)
        moved = ctx.copy()
        for key in (L.K_CI, L.K_CO, L.K_CA, L.K_CT):
            moved[key] *= 1.0 + 1e-3 * rng.standard_normal()
        for c in (ctx, moved):
            new = boundary.rotor_solve(b[B_ROTOR], model.dt, b[B_MOTOR_TORQUE], c, lin, nozzle, params)
            ref = _ref_rotor_solve(b[B_ROTOR], model.dt, b[B_MOTOR_TORQUE], c, lin, nozzle, params)
            assert abs(new[0] - ref[0]) <= TOL * max(abs(ref[0]), 1.0)
            assert abs(new[1] - ref[1]) <= TOL * max(abs(ref[1]), bmax)
            held += ref[2]
            if new[2] != ref[2]:
                g0 = _ref_rotor_residual(0.0, 0.0, model.dt, b[B_MOTOR_TORQUE], c, lin, nozzle, params)
                # a tie: both at Ω = 0 to round-off (the reference's bracket may end at 1e-15)
                assert c is ctx and b[B_ROTOR] == 0.0 and abs(new[0]) <= 1e-12 and abs(ref[0]) <= 1e-12
                assert abs(g0) <= 1e-12 * bmax
                ties += 1
        for nz in (nozzle, np.zeros(L.N_NOZZLE)):
            for omega in (ref[0], 0.0, 1.3 * ref[0] + 5.0):
                bn = boundary.motor_torque_at_rotor_speed(omega, b[B_MOTOR_TORQUE], ctx, nz, params)
                br = _ref_motor_torque_at_rotor_speed(omega, b[B_MOTOR_TORQUE], ctx, nz, params)
                assert abs(bn - br) <= TOL * max(abs(br), bmax)
            fn = boundary.fluid_at_bit(ref[1], ctx, nz, params)
            fr = _ref_fluid_at_bit(ref[1], ctx, nz, params)
            for x, y in zip(fn, fr):
                assert abs(x - y) <= TOL * abs(y)
    print(f"held {held}, ties {ties}")
    assert held > 0
