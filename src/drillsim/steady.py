"""The steady operating point and profiles (paper §4.1, eqs. 37–40; MODEL.md §9).

Given the WOB G_b0, the rotary speed ω_g and the pump rate Q_g, the bit law gives the depth of
cut and TOB, the motor characteristic the bit speed and hence the ROP (eqs. 37–38). The
profiles along the well are the discrete steady state of the dynamic scheme itself: each field is
marched cell by cell with the same relation the well-balanced reconstruction uses
(face value = cell value ± ½Δs × equilibrium slope, both faces of an interface equal), with the
same kernels for losses, loads and closures. The dynamic run therefore starts on a fixed point of
its own scheme and stays there to round-off when nothing is disturbed.

Order: annulus marched down from the wellhead pressure, the bottom jump (eq. 34) through motor
and nozzles, the pipe marched up to the standpipe, where the pump's mass flux closes the loop;
then T_e marched up from −G_b0 and B up from −B_m0 with the pressure gradients and friction of
that flow. Conduit areas depend on pressures and strain, so the whole is iterated to a fixed
point (a few passes: the couplings are weak).
"""

import copy
import math
from dataclasses import dataclass

import numpy as np

from drillsim import steady_cache
from drillsim.physics.autodriller import MODES, measured_signal
from drillsim.physics.bit import depth_of_cut_at_wob, torque_on_bit
from drillsim.physics.drawworks import steady_brake_torque
from drillsim.physics.nozzle import nozzle_pressure_drop
from drillsim.physics.pdm import idle_pressure_drop, motor_torque, pumping_slope, relative_speed
from drillsim.solver import kernels as K
from drillsim.solver import layout as L
from drillsim.solver.elements import NO_ELEMENT_PARAMS, no_element
from drillsim.solver.model import Model, build_model
from drillsim.solver.ports import scenario_ports
from drillsim.solver.layout import N_INPUT
from drillsim.solver.stepper import Workspace, evaluate_inputs, evaluate_stage


class SteadyStateError(RuntimeError):
    """No steady operating point exists for the scenario (or the iteration did not converge)."""


@dataclass
class SteadyState:
    """The operating point (SI) and the initial solver state built from it."""
    model: Model
    point: dict             # operating point, SI, keys as in `drillsim steady --json`
    profiles: dict          # per-cell arrays
    U: np.ndarray           # (8, n) solver state
    rho: np.ndarray         # (2, n) densities (Newton guesses of the state inversion)
    bstate: np.ndarray      # boundary ODE state
    inputs: np.ndarray      # surface controls at t = 0
    control_base: float     # B_w0: the drawworks control torque input is B_w0 + offset
    residual: float         # max |dU/dt| scaled, of one evaluation of the scheme at this state
    iterations: int


def _fluid_cell(j, R_target_face, sign, W, rho_j, inner, p_in, p_out, strain, model):
    """Cell value R_j with R_j ∓ ½Δs Φ(R_j) = face value (sign +1: face is the left face)."""
    cells, params = model.cells, model.params
    ds = cells[L.C_DS, j]
    y = cells[L.C_Y, j]
    rho = rho_j
    R = R_target_face
    for _ in range(200):
        if not (rho > 0.0 and math.isfinite(rho)):
            conduit = "pipe" if inner else "annulus"
            raise SteadyStateError(
                f"no steady circulation: in the {conduit} at {model.well.md[j]:.1f} m the mud density "
                f"falls to {rho:.4g} kg/m³ under the friction of this flow: the pump cannot drive it")
        if inner:
            area = K.bore_area(j, K.pressure_from_density(rho, params), p_out, strain, cells)
        else:
            area = K.annulus_area(j, p_in, K.pressure_from_density(rho, params), strain, cells)
        v = W / (rho * area)
        if inner:
            loss = K.pipe_loss(j, v, rho, cells, params)
        else:
            loss = K.annulus_loss(j, v, rho, cells, params)
        phi = -loss / rho
        R_new = R_target_face + sign * 0.5 * ds * phi
        rho_new = K.density_from_momentum_flux(R_new, v, y, params)
        done = abs(R_new - R) <= 1e-15 * params[L.P_C] ** 2 and abs(rho_new - rho) <= 1e-15 * rho
        R, rho = R_new, rho_new
        if done:
            break
    return R, rho, phi


def steady_state(sc, *, dt=None, max_iterations=200) -> SteadyState:
    """The steady state of scenario sc (a validated scenario dict). Values for which no finite
    operating point exists raise SteadyStateError naming the failure.

    A steady state once computed is kept on disk beside the compiled kernels (drillsim.steady_cache)
    and read back, bit for bit, by the next process that asks for the same
    scenario: an FMU instance then starts without the march and without loading the kernels
    only the march uses."""
    cached = steady_cache.cache_file(sc, dt, max_iterations)
    if cached is not None:
        st = steady_cache.load(cached, sc, SteadyState)
        if st is not None:
            return st
    st = _computed_steady_state(sc, dt=dt, max_iterations=max_iterations)
    if cached is not None:
        steady_cache.store(cached, st)
    return st


def _computed_steady_state(sc, *, dt=None, max_iterations=200) -> SteadyState:
    try:
        st = _steady_state(sc, dt=dt, max_iterations=max_iterations)
        if sc["autodriller"]["mode"] != "off":
            _autodriller_steady(sc, st, dt, max_iterations)
    except (ArithmeticError, ValueError) as err:
        if isinstance(err, SteadyStateError):
            raise
        raise SteadyStateError(f"no steady state for these values: {type(err).__name__}: {err}") from None
    bad = [k for k, v in st.point.items() if isinstance(v, float) and not math.isfinite(v)]
    bad += [k for k, v in st.profiles.items() if not np.all(np.isfinite(v))]
    if bad:
        raise SteadyStateError(f"no finite steady state for these values: {', '.join(bad)} not finite")
    return st


def _steady_state(sc, *, dt=None, max_iterations=200) -> SteadyState:
    """The fixed point by sweeps: annulus down from the wellhead, the jump through motor and
    nozzles at the bit, the motor's regime, the pipe up to the standpipe (whose pump rate fixes
    the mass flux), then the string's tension and torque up from the bit, until the mass flux,
    the tension and the motor torque stop changing."""
    model = build_model(sc, dt=dt)
    cells, faces, params = model.cells, model.faces, model.params
    n = model.n_cells
    c2 = params[L.P_C] ** 2
    rho0 = params[L.P_RHO0]
    g = params[L.P_G]
    bstate, inputs = _initial_boundary(model)
    q_pump, p_back, omega_g, e = inputs[L.IN_QG], inputs[L.IN_PG], inputs[L.IN_OMG], inputs[L.IN_E]
    wob = sc["bit"]["wob_initial"]
    h0 = depth_of_cut_at_wob(wob, params[L.P_RB], e, params[L.P_ZETA], params[L.P_KAPPA], params[L.P_WEAR],
                             params[L.P_MUG])
    tob_cutting = torque_on_bit(h0, params[L.P_RB], e, params[L.P_ZETA], params[L.P_KAPPA], params[L.P_WEAR],
                                params[L.P_MUG])

    # initial guesses: hydrostatic mud at ρ0, unstrained string
    rho_i = rho0 * np.exp(g * cells[L.C_Y] / c2)
    rho_o = rho_i.copy()
    strain = np.zeros(n)
    theta = np.zeros(n)
    W = rho0 * q_pump
    motor = tob_cutting
    rop = 0.0
    omega_bit = omega_g
    Rf_i = np.zeros(n + 1)
    Rf_o = np.zeros(n + 1)
    R_i = np.zeros(n)
    R_o = np.zeros(n)
    T = np.zeros(n)
    Tf = np.zeros(n + 1)
    B = np.zeros(n)
    Bf = np.zeros(n + 1)
    U = np.zeros((L.N_FIELDS, n))
    rho = np.zeros((2, n))
    ws = Workspace(n)
    regime = "running"
    converged = False
    for it in range(1, max_iterations + 1):
        W_prev, T_prev, motor_prev = W, T.copy(), motor
        p_i = c2 * (rho_i - rho0) + params[L.P_P0]
        p_o = c2 * (rho_o - rho0) + params[L.P_P0]
        _annulus_down(model, W, p_back, p_i, p_o, strain, rho_o, R_o, Rf_o)
        p_o = c2 * (rho_o - rho0) + params[L.P_P0]
        rho_b, Rb = _bottom_jump(model, W, motor, rho_i[n - 1], p_i, p_o, strain, Rf_o[n])
        qb = W / rho_b
        Rf_i[n] = Rb
        regime, motor, omega_bit, rop = _motor_regime(params, qb, rho_b, omega_g, tob_cutting, h0)
        _pipe_up(model, W, p_i, p_o, strain, rho_i, R_i, Rf_i)
        p_i = c2 * (rho_i - rho0) + params[L.P_P0]
        W = _pumped_mass_flux(model, q_pump, p_i, p_o, strain, Rf_i[0])
        # fluid state → the solver's own cell quantities (pressure gradients, losses)
        _assemble(U, rho, rho_i, rho_o, p_i, p_o, strain, theta, W, rop, omega_g, cells, params)
        K.reconstruct(U, rho, cells, faces, params, ws.aux, ws.q, ws.slope, ws.sigma, ws.q_left, ws.q_right)
        _tension_up(model, ws.aux, wob, rop, omega_g, rho_i, rho_o, p_i, p_o, T, Tf, strain, first=it == 1)
        _torque_up(model, motor, rop, omega_g, rho_i, rho_o, T, B, Bf, theta)
        if (abs(W - W_prev) <= 1e-15 * abs(W) + 1e-300 and np.max(np.abs(T - T_prev)) <= 1e-9
                and abs(motor - motor_prev) <= 1e-9 and it > 2):
            converged = True
            break
    if not converged:
        raise SteadyStateError(f"steady state did not converge in {max_iterations} iterations")

    p_i = c2 * (rho_i - rho0) + params[L.P_P0]
    p_o = c2 * (rho_o - rho0) + params[L.P_P0]
    _assemble(U, rho, rho_i, rho_o, p_i, p_o, strain, theta, W, rop, omega_g, cells, params)
    hook = Tf[0]
    if not hook > 0.0:
        _refuse_pushing_hook(hook, wob)
    brake = steady_brake_torque(hook, params[L.P_RW], params[L.P_BA])
    bstate[L.B_ROTOR] = omega_bit
    bstate[L.B_DRUM_U] = rop
    bstate[L.B_BRAKE] = brake
    bstate[L.B_MOTOR_TORQUE] = motor
    surface_torque = -Bf[0]
    _top_drive_steady(sc["top_drive"], bstate, omega_g, surface_torque)
    inputs[L.IN_BWG] += brake
    residual, diag = _scheme_residual(model, U, rho, bstate, inputs, ws, scenario_ports(sc))

    qb = W / rho_b
    nozzle_dp = nozzle_pressure_drop(qb, rho_b, params[L.P_AN], params[L.P_CD])
    motor_dp = idle_pressure_drop(params[L.P_XI], rho_b, qb) + params[L.P_KP] * motor
    point = {
        "regime": regime,
        "rop_m_per_s": rop,
        "bit_speed_rad_s": omega_bit,
        "stator_speed_rad_s": omega_g,
        "tob_Nm": motor,
        "wob_N": wob,
        "depth_of_cut_m": h0 if regime == "running" else 0.0,
        "motor_dp_Pa": motor_dp,
        "nozzle_dp_Pa": nozzle_dp,
        "standpipe_pressure_Pa": float(diag[L.D_SPP]),
        "bottomhole_pressure_Pa": float(diag[L.D_BHP]),
        "hook_load_N": hook,
        "surface_torque_Nm": surface_torque,
        "brake_torque_Nm": brake,
        "motor_flow_rel": qb / params[L.P_QNOM],
        "pump_rate_m3_s": q_pump,
        "mass_flow_kg_s": W,
        "intrinsic_energy_Pa": e,
        "rotary_speed_rad_s": omega_g,
    }
    profiles = {
        "md_m": model.well.md.copy(),
        "tvd_m": model.well.tvd.copy(),
        "pipe_pressure_Pa": p_i,
        "annulus_pressure_Pa": p_o,
        "pipe_velocity_m_s": U[L.V_I].copy(),
        "annulus_velocity_m_s": U[L.V_O].copy(),
        "pipe_density_kg_m3": rho_i.copy(),
        "annulus_density_kg_m3": rho_o.copy(),
        "effective_tension_N": T.copy(),
        "torque_Nm": B.copy(),
        "twist_rad_per_m": theta.copy(),
    }
    return SteadyState(model=model, point=point, profiles=profiles, U=U, rho=rho, bstate=bstate,
                       inputs=inputs, control_base=brake, residual=residual, iterations=it)


def off_bottom_scenario(sc):
    """The scenario with the bit just off bottom (G_b = 0) at the same pump rate, no autodriller."""
    off = copy.deepcopy(sc)
    off["bit"]["wob_initial"] = 0.0
    off["autodriller"]["mode"] = "off"
    return off


def _autodriller_steady(sc, st, dt, max_iterations):
    """The autodriller's off-bottom reference (unless the scenario gives it) from the steady state
    with the bit off bottom, its signal y at this steady state, and an absent set point filled
    with that y; a WOB set point above what the string can put on the bit is refused."""
    ad = sc["autodriller"]
    mode = ad["mode"]
    params = st.model.params
    p = st.point
    if mode in ("wob", "differential_pressure") and math.isnan(params[L.P_AD_REFERENCE]):
        off = steady_state(off_bottom_scenario(sc), dt=dt, max_iterations=max_iterations).point
        key = "hook_load_N" if mode == "wob" else "standpipe_pressure_Pa"
        params[L.P_AD_REFERENCE] = off[key]
    reference = float(params[L.P_AD_REFERENCE])
    y = measured_signal(MODES[mode], p["hook_load_N"], p["standpipe_pressure_Pa"], p["rop_m_per_s"], reference)
    if mode == "wob":
        p["off_bottom_hook_load_N"] = reference
    elif mode == "differential_pressure":
        p["off_bottom_standpipe_pressure_Pa"] = reference
    p["autodriller_signal"] = float(y)
    m = st.model
    if ad["set_point"] is None:
        m.sched_values[L.S_AD_SET, 0] = y
    highest = float(np.max(m.sched_values[L.S_AD_SET, :m.sched_len[L.S_AD_SET]]))
    if mode == "wob" and highest >= reference:
        raise SteadyStateError(
            f"autodriller.set_point = {highest:.6g} N: more than the string can put on the bit: off bottom the "
            f"hook carries {reference / 1e3:.6g} kN (its buoyed weight less the mud's pressure forces)")
    stall_dp = params[L.P_KP] * params[L.P_BMAX]
    if mode == "differential_pressure" and highest >= stall_dp:
        raise SteadyStateError(
            f"autodriller.set_point = {highest:.6g} Pa: at or above the motor's pressure drop at its stall "
            f"torque, k_p B_max = {stall_dp:.6g} Pa: the motor would stall before reaching it")


def _refuse_pushing_hook(hook, wob):
    """A steady state whose hook load T_e(0) is not positive would need the hook to push the
    string down: refused. Off bottom at the same flow the hook would carry hook + WOB, the
    buoyed weight less the mud's pressure forces; where even that is not positive the mud lifts
    the string by itself, else the WOB is more than the string can give."""
    off_bottom = hook + wob
    if not off_bottom > 0.0:
        raise SteadyStateError(
            f"no steady state for these values: the mud's pressure forces lift the string (off bottom the "
            f"hook would carry {off_bottom / 1e3:.4g} kN), so the hook would have to push it down "
            f"(hook load {hook / 1e3:.4g} kN)")
    raise SteadyStateError(
        f"bit.wob_initial = {wob:.6g} N: more than the string can put on the bit at this flow: off bottom "
        f"the hook would carry ≈ {off_bottom / 1e3:.4g} kN (its buoyed weight less the mud's pressure "
        f"forces), so the hook load would be {hook / 1e3:.4g} kN")


def _initial_boundary(model):
    """The boundary state with the bit on bottom, and the inputs at t = 0 (the drawworks'
    control not yet offset by the steady brake torque)."""
    bstate = np.zeros(L.N_BSTATE)
    bstate[L.B_BIT_DEPTH] = model.well.bit_depth
    bstate[L.B_HOLE_DEPTH] = model.well.bit_depth
    inputs = np.zeros(N_INPUT)
    evaluate_inputs(0.0, bstate, model.sched_keys, model.sched_values, model.sched_len,
                    model.sched_kind, 0.0, inputs)
    return bstate, inputs


def _annulus_down(model, W, p_back, p_i, p_o, strain, rho_o, R_o, Rf_o):
    """The annulus from the wellhead (P = P_g) down, cell by cell at the flux −W: R_o, ρ_o in
    place, Rf_o at every face."""
    cells, faces, params = model.cells, model.faces, model.params
    c2 = params[L.P_C] ** 2
    rho0 = params[L.P_RHO0]
    rho_top_o = rho0 + (p_back - params[L.P_P0]) / c2
    a_o = K.annulus_area(0, p_i[0], p_o[0], strain[0], cells)
    v_top = -W / (rho_top_o * a_o)
    Rf_o[0] = 0.5 * v_top ** 2 + c2 * math.log(rho_top_o / rho0) - params[L.P_G] * faces[L.F_Y, 0]
    for j in range(model.n_cells):
        R_o[j], rho_o[j], phi = _fluid_cell(j, Rf_o[j], +1.0, -W, rho_o[j], False, p_i[j], p_o[j], strain[j], model)
        Rf_o[j + 1] = R_o[j] + 0.5 * cells[L.C_DS, j] * phi


def _bottom_jump(model, W, motor, rho_b, p_i, p_o, strain, annulus_face):
    """The jump at the bit, R_i(L) = R_o(L) + (ΔP_d + ΔP_h)/ρ_i(L), with ρ_i(L) following it.
    Returns (ρ_i(L), R_i(L))."""
    cells, faces, params = model.cells, model.faces, model.params
    n = model.n_cells
    last = n - 1
    a_i = K.bore_area(last, p_i[last], p_o[last], strain[last], cells)
    yb = faces[L.F_Y, n]
    for _ in range(200):
        qb = W / rho_b
        dp = (idle_pressure_drop(params[L.P_XI], rho_b, qb) + params[L.P_KP] * motor
              + nozzle_pressure_drop(qb, rho_b, params[L.P_AN], params[L.P_CD]))
        Rb = annulus_face + dp / rho_b
        rho_new = K.density_from_momentum_flux(Rb, W / (rho_b * a_i), yb, params)
        if abs(rho_new - rho_b) <= 1e-15 * rho_b:
            rho_b = rho_new
            break
        rho_b = rho_new
    return rho_b, Rb


def _motor_regime(params, qb, rho_b, omega_g, tob_cutting, h0):
    """The motor running on its characteristic at the bit's torque, or stalled with the bit
    held. Returns (regime, B_m, Ω, ROP)."""
    qrel = qb / params[L.P_QNOM]
    slope = pumping_slope(params[L.P_XI], rho_b, qb, params[L.P_VDISP], params[L.P_OMI])
    if qrel > 0.0:
        omega_bit = omega_g + relative_speed(tob_cutting, qrel, params[L.P_OMI], params[L.P_BMAX],
                                             params[L.P_BETA], slope)
    else:
        omega_bit = 0.0
    if omega_bit > 0.0:
        return "running", tob_cutting, omega_bit, h0 * omega_bit / (2.0 * math.pi)
    motor = 0.0 if qrel <= 0.0 else motor_torque(-omega_g, qrel, params[L.P_OMI], params[L.P_BMAX],
                                                 params[L.P_BETA], slope)
    return "stalled", motor, 0.0, 0.0


def _pipe_up(model, W, p_i, p_o, strain, rho_i, R_i, Rf_i):
    """The pipe from the bit up, cell by cell at the flux W: R_i, ρ_i in place, Rf_i at every
    face (Rf_i[n] given)."""
    cells = model.cells
    for j in range(model.n_cells - 1, -1, -1):
        R_i[j], rho_i[j], phi = _fluid_cell(j, Rf_i[j + 1], -1.0, W, rho_i[j], True, p_i[j], p_o[j], strain[j], model)
        Rf_i[j] = R_i[j] - 0.5 * cells[L.C_DS, j] * phi


def _pumped_mass_flux(model, q_pump, p_i, p_o, strain, standpipe_face):
    """The standpipe closes the loop: W = ρ(0) Q_g, ρ(0) from the pipe's top face."""
    cells, faces, params = model.cells, model.faces, model.params
    a_top = K.bore_area(0, p_i[0], p_o[0], strain[0], cells)
    rho_sp = K.density_from_momentum_flux(standpipe_face, q_pump / a_top, faces[L.F_Y, 0], params)
    for _ in range(5):
        rho_sp = K.density_from_momentum_flux(standpipe_face, q_pump / a_top, faces[L.F_Y, 0], params)
    return rho_sp * q_pump


def _tension_up(model, aux, wob, rop, omega_g, rho_i, rho_o, p_i, p_o, T, Tf, strain, first):
    """Effective tension up from T_e(L) = −G_b0, each cell's load density at its own tension
    (a fixed point per cell, from the last sweep's tension unless `first`); the strain follows."""
    cells, params = model.cells, model.params
    n = model.n_cells
    Tf[n] = -wob
    for j in range(n - 1, -1, -1):
        t_j = Tf[j + 1] if first else T[j]
        for _ in range(200):
            load, _fc = K.axial_load_density(j, t_j, aux[K.A_PSI, j], aux[K.A_PSO, j],
                                             aux[K.A_LOSSI, j], aux[K.A_LOSSO, j], rop, omega_g,
                                             rho_i[j], rho_o[j], cells, params)
            t_new = Tf[j + 1] + 0.5 * cells[L.C_DS, j] * load
            if abs(t_new - t_j) <= 1e-14 * (abs(t_new) + 1.0):
                t_j = t_new
                break
            t_j = t_new
        T[j] = t_j
        Tf[j] = t_j + 0.5 * cells[L.C_DS, j] * load
        strain[j] = K.strain_from_tension(j, t_j, p_i[j], p_o[j], cells, params)


def _torque_up(model, motor, rop, omega_g, rho_i, rho_o, T, B, Bf, theta):
    """Torque up from the motor's reaction B(L) = −B_m0; the twist θ = B/(G I_p) follows."""
    cells, params = model.cells, model.params
    n = model.n_cells
    Bf[n] = -motor
    for j in range(n - 1, -1, -1):
        b = K.torque_load_density(j, T[j], rop, omega_g, rho_i[j], rho_o[j], cells, params)
        B[j] = Bf[j + 1] - 0.5 * cells[L.C_DS, j] * b
        Bf[j] = B[j] - 0.5 * cells[L.C_DS, j] * b
        theta[j] = B[j] / cells[L.C_GIP, j]


def _top_drive_steady(td, bstate, omega_g, surface_torque):
    """The top drive at the operating point: ω_td = ω_g, T_m = T_s, its integral term carrying
    the whole command (T_i = T_s at zero speed error), T̄_s = T_s. A torque limit at or below T_s
    leaves no steady state."""
    if td["mode"] != "prescribed" and not abs(surface_torque) < td["torque_limit"]:
        raise SteadyStateError(
            f"top_drive.torque_limit = {td['torque_limit']:.6g} N·m: must exceed the steady surface "
            f"torque {abs(surface_torque):.6g} N·m")
    bstate[L.B_TD_SPEED] = omega_g
    bstate[L.B_TD_INTEGRAL] = surface_torque
    bstate[L.B_TD_TORQUE] = surface_torque
    bstate[L.B_TD_FILTERED] = surface_torque


def _scheme_residual(model, U, rho, bstate, inputs, ws, ports):
    """One evaluation of the scheme at the state: its scaled largest rate (the steady
    residual) and the diagnostics of the closures."""
    b_new = np.zeros(L.N_BSTATE)
    evaluate_stage(U, rho, bstate, inputs, model.dt, ports, ws.bvel, 0, no_element, NO_ELEMENT_PARAMS,
                   model.cells, model.faces, model.params, ws.aux, ws.q, ws.slope, ws.sigma, ws.q_left, ws.q_right, ws.flux, ws.dudt,
                   ws.face_top, ws.face_bottom, b_new, ws.diag, ws.ctx_top, ws.ctx_bottom,
                   ws.bitlaw, ws.nozzle)
    scale = np.array([1.0, 1.0 / np.abs(U[L.M_I]).max(), 1.0, 1.0 / np.abs(U[L.M_O]).max(), 1.0,
                      1.0, 1.0, 1.0])
    return float(np.max(np.abs(ws.dudt) * scale[:, None])), ws.diag.copy()


def _assemble(U, rho, rho_i, rho_o, p_i, p_o, strain, theta, W, rop, omega_g, cells, params):
    """Solver state from profiles: m = ρA(P_i, P_o, ε), v = W/m."""
    n = U.shape[1]
    for j in range(n):
        m_i = rho_i[j] * K.bore_area(j, p_i[j], p_o[j], strain[j], cells)
        m_o = rho_o[j] * K.annulus_area(j, p_i[j], p_o[j], strain[j], cells)
        U[L.M_I, j] = m_i
        U[L.M_O, j] = m_o
        U[L.V_I, j] = W / m_i
        U[L.V_O, j] = -W / m_o
    U[L.U_AX] = rop
    U[L.EPS] = strain
    U[L.OMEGA] = omega_g
    U[L.THETA] = theta
    rho[0] = rho_i
    rho[1] = rho_o
