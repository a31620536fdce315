"""The solver's scheme in plain numpy: what a Python user would write without numba.

The same discrete scheme as `drillsim.solver.stepper.step` with the system's port laws (ports.system_ports) — the two-stage Heun
step over the well-balanced MUSCL reconstruction, the two end closures, the interior Riemann
solutions and the cell rates — with every per-cell loop of `kernels.reconstruct`,
`kernels.interface_fluxes` and `kernels.cell_rates` (and the laws they call per cell: the
density Newton of `densities_from_masses`, `hb_loss` (or `hb_loss_tabulated`, numerics.friction
= "table") for pipe and annulus, the momentum fluxes,
the face pressures of `face_exponent`, `effective_tension`, the axial and torque load densities
with the soft-string contact force, the limited slopes, the faces, the Riemann solutions and
the rates) written as numpy array expressions over all cells at once: branches by `np.where` /
masks, the per-cell Newton as at most the same 8 passes with a mask of the cells still iterating
(a cell leaves on the kernel's own test, so it keeps exactly the kernel's iterate).

No numba in the per-cell work. The two end closures and the input schedules are O(1) per
stage: they are the pure-Python originals (`.py_func`) of the jitted `top_context`,
`bottom_context`, `top_closure`, `bottom_closure` and `evaluate_inputs`. Their bodies run in
the interpreter, but the jitted functions they call (`bore_area`, `top_fluid`,
`drum_law`, `_rotor_newton`, `bit_response`, `schedule_value`, ...) are the compiled ones —
numba's dispatchers called from Python — so the bit's motor/rotor root-finding, the costliest
scalar part, runs compiled here too. That is a constant per step, independent of the cells.

The operations are the kernels' in the kernels' order, so the results are the compiled
solver's up to the last bit of exp, log and pow, where numpy's SIMD versions may differ
from the kernels' (libmvec's through `drillsim.vector_math` for the per-cell exp and log, the C
library's elsewhere; fig9 and the J well fig12, 200 steps from the steady state: ≤ 1.5e-11
relative); inside `with kernel_functions():` the laws take exactly the kernels' functions and
the two solvers are bit-identical (tests/test_vectorised.py).

`VectorisedStepper(sim)` copies a `drillsim.monolithic.Simulation`'s state and advances it
like `Simulation.advance` (inputs following the scenario's schedules); `reconstruct`,
`interface_fluxes` and `cell_rates` are the kernels of one stage, returning new arrays.
"""

import contextlib
import math

import numpy as np

from drillsim import vector_math
from drillsim.physics import rheology as _R
from drillsim.solver.boundary import bottom_closure, bottom_context, top_context
from drillsim.solver.ports import top_closure
from drillsim.solver.kernels import (
    A_B, A_FC, A_LOSSI, A_LOSSO, A_PHII, A_PHIO, A_PI, A_PIL, A_PIL_STAR, A_PIR, A_PIR_STAR, A_PO,
    A_INV_MI, A_INV_MO, A_POL, A_POL_STAR, A_POR, A_POR_STAR, A_PSI, A_PSO, A_RHOI, A_RHOO, A_TE,
    A_ZI, A_ZO, N_AUX_CELL, _newton_correction as _newton_correction_jit,
)
from drillsim.solver.layout import (
    B_BIT_DEPTH, B_HOLE_DEPTH, B_MOTOR_TORQUE, C_AHOLE, C_AI0, C_AIEPS, C_AIPI, C_AIPO, C_AO0,
    C_AOEPS, C_AOPI, C_AOPO, C_API, C_APO, C_CI, C_CO, C_COSA, C_DAZI, C_DINC, C_DS, C_EA, C_GIP,
    C_HBI_DHYD, C_HBI_SHEAR, C_HBI_YIELD, C_HBO_DHYD, C_HBO_SHEAR, C_HBO_YIELD, C_INV_DS, C_INV_HL,
    C_INV_HR, C_INV_M0, C_INV_RIP, C_KFR, C_M0, C_OD, C_SINA, C_SPLIT, C_Y, C_ZA, C_ZT, EPS,
    F_INV_ZA, F_INV_ZT, F_Y, FRICTION_TABLE, LIMITER_MC, LIMITER_MINMOD, LIMITER_SUPERBEE, M_I, M_O,
    N_BITLAW, N_BSTATE, N_CONTEXT, N_DIAG, N_NOZZLE, N_RECON, OMEGA, P_C, P_FRICTION, P_G, P_HB_A,
    P_HB_B, P_HB_REC, P_K, P_LIMITER, P_N, P_NU, P_ORDER, P_P0, P_RHO0, P_TABLE, P_VREG, Q_B, Q_RI,
    Q_RO, Q_T, Q_U, Q_W, Q_WI, Q_WO, THETA, U_AX, V_I, V_O,
)
from drillsim.solver.stepper import evaluate_inputs

_top_context = top_context.py_func
_bottom_context = bottom_context.py_func
_top_closure = top_closure.py_func
_bottom_closure = bottom_closure.py_func
_evaluate_inputs = evaluate_inputs.py_func
_newton_correction = _newton_correction_jit.py_func  # plain arithmetic: it takes arrays as they are

N_OUT = 1 + N_DIAG + N_BSTATE

# The elementary functions of the per-cell laws. numpy's own (SIMD) exp, log and pow may differ
# in the last bit from the kernels' (drillsim.vector_math's exp and log, the C library's pow);
# `kernel_functions()` swaps in the kernels' own (for verification). sin α is a cell constant.
_exp, _log, _pow = np.exp, np.log, np.power


def _elementwise(fun, nin):
    ufunc = np.frompyfunc(fun, nin, 1)
    return lambda *args: np.asarray(ufunc(*args), dtype=float)


@contextlib.contextmanager
def kernel_functions():
    """Within the block the vectorised laws take exp and log from drillsim.vector_math (the
    kernels' SIMD rows, whose results depend on the argument alone) and pow from the C library
    (Python's math module, as the compiled kernels do) instead of numpy's ufuncs: the
    vectorised solver is then bit-identical to the compiled one, not only equal to round-off."""
    global _exp, _log, _pow
    saved = _exp, _log, _pow
    _exp, _log = vector_math.exp, vector_math.log
    _pow = _elementwise(math.pow, 2)
    try:
        yield
    finally:
        _exp, _log, _pow = saved


# ----------------------------------------------------------------------------- cell laws

def _pressure(rho, p):
    c = p[P_C]
    return c * c * (rho - p[P_RHO0]) + p[P_P0]


def _face_pressure(r_face, w_face, inv_mass, depth, p):
    """P(ρ0 e^face_exponent) over arrays (kernels._face_pressures_of_cells): P(ρ(R, v = W/m, y)),
    with the cells' 1/m."""
    c = p[P_C]
    v = w_face * inv_mass
    rho = p[P_RHO0] * _exp((r_face + p[P_G] * depth - 0.5 * v * v) * (1.0 / (c * c)))
    return _pressure(rho, p)


def _momentum_flux(v, rho, depth, p):
    c = p[P_C]
    return 0.5 * v * v + c * c * _log(rho / p[P_RHO0]) - p[P_G] * depth


def _densities(m_in, m_out, strain, rho_in, rho_out, cells, p):
    """kernels.densities_from_masses for every cell: up to 8 Newton passes, a cell leaving the
    iteration (keeping its iterate) on the kernel's test."""
    c2 = p[P_C] * p[P_C]
    ai0, aipi, aipo, aieps = cells[C_AI0], cells[C_AIPI], cells[C_AIPO], cells[C_AIEPS]
    ao0, aopi, aopo, aoeps = cells[C_AO0], cells[C_AOPI], cells[C_AOPO], cells[C_AOEPS]
    rho_in = rho_in.copy()
    rho_out = rho_out.copy()
    active = np.ones(rho_in.shape, dtype=bool)
    for _ in range(8):
        d_in, d_out = _newton_correction(m_in, m_out, strain, rho_in, rho_out, ai0, aipi, aipo, aieps,
                                         ao0, aopi, aopo, aoeps, c2, p[P_RHO0], p[P_P0])
        rho_in = np.where(active, rho_in - d_in, rho_in)
        rho_out = np.where(active, rho_out - d_out, rho_out)
        active &= ~((np.abs(d_in) <= 1e-15 * rho_in) & (np.abs(d_out) <= 1e-15 * rho_out))
        if not active.any():
            break
    return rho_in, rho_out


def _hb_loss(velocity, density, yield_term, shear_factor, consistency, flow_index, d_hyd, a, b, re_c):
    """rheology.hb_loss (as hb_loss_row computes it) over arrays: _hb_blend's selects as
    np.where, both branches of Re_G < 1 evaluated."""
    # at v = 0 the kernel returns 0 before any logarithm; here those cells compute with v = 1
    # (their result is replaced by 0 below) so that no logarithm of 0 is taken
    v = np.where(velocity == 0.0, 1.0, np.abs(velocity))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        tau_w = yield_term + consistency * _exp(flow_index * _log(shear_factor * v))
        re = 8.0 * density * v * v / tau_w
        re_neg_b = _exp(-b * _log(np.where(re > 0.0, re, 1.0)))
        low = re < 1.0
        q = re * (1.0 / re_c)
        first = np.where(low, q * q, re * (16.0 / (re_c * re_c)))
        second = np.where(low, a * re * re_neg_b / 16.0, a * re_neg_b)
        lo = np.minimum(first, second)
        hi = np.maximum(first, second)
        r = lo / hi
        r8 = r * r
        r8 = r8 * r8
        r8 = r8 * r8
        z = np.where((hi == np.inf) | (lo <= 0.0), 1.0, 1.0 + r8)
        lo = np.where(lo <= 0.0, 0.0, lo)
        blend = lo * _exp(-0.125 * _log(z))
        other = np.where(low, 1.0, 16.0 / re)
        hi = np.maximum(blend, other)
        lo = np.minimum(blend, other)
        r = lo / hi
        r4 = r * r
        r4 = r4 * r4
        x = r4 * r4 * r4
        x = np.where((hi <= 0.0) | (hi == np.inf), 0.0, x)
        scale = np.where(hi <= 0.0, 0.0, hi)
        pref = np.where(low, 4.0 * tau_w, 2.0 * density * v * v) / d_hyd
        series = 1.0 + x * (_R._C1 + x * (_R._C2 + x * _R._C3))
        root = np.where(x <= _R._SERIES_MAX, series, _pow(1.0 + x, 1.0 / 12.0))
        mag = pref * (scale * root)
    mag = np.where(velocity < 0.0, -mag, mag)
    return np.where(velocity == 0.0, 0.0, mag)


_laminar_ratio = np.frompyfunc(_R._laminar_ratio, 2, 1)


def _hb_loss_tabulated(velocity, density, yield_term, shear_factor, consistency, flow_index, d_hyd,
                       table, at):
    """rheology.hb_loss_tabulated (as hb_loss_tabulated_row computes it) over arrays: the
    laminar ratio from the table at table[at:], the exact one past its end."""
    v = np.where(velocity == 0.0, 1.0, np.abs(velocity))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        tau_w = yield_term + consistency * _exp(flow_index * _log(shear_factor * v))
        re = 8.0 * density * v * v / tau_w
        t = (_log(np.where(re > 0.0, re, 1.0)) - table[at]) * table[at + 1]
        t = np.where(t > 0.0, t, 0.0)
        last = table[at + 2] - 1.0
        k = np.where(t < last, t, last).astype(np.int64)
        u = t - k
        c = at + _R.TABLE_HEADER + 4 * k
        phi = table[c] + u * (table[c + 1] + u * (table[c + 2] + u * table[c + 3]))
        past = (t >= table[at + 2]) & (velocity != 0.0)
        if past.any():
            phi = np.where(past, np.asarray(_laminar_ratio(re, flow_index), dtype=float), phi)
        mag = 4.0 * tau_w * phi / d_hyd
    mag = np.where(velocity < 0.0, -mag, mag)
    return np.where(velocity == 0.0, 0.0, mag)


def _friction_losses(v_in, rho_in, v_out, rho_out, cells, p):
    """The pipe's and the annulus's losses by the law of numerics.friction (kernels.reconstruct)."""
    if p[P_FRICTION] == FRICTION_TABLE:
        return (_hb_loss_tabulated(v_in, rho_in, cells[C_HBI_YIELD], cells[C_HBI_SHEAR], p[P_K], p[P_N],
                                   cells[C_HBI_DHYD], p, P_TABLE),
                _hb_loss_tabulated(v_out, rho_out, cells[C_HBO_YIELD], cells[C_HBO_SHEAR], p[P_K], p[P_N],
                                   cells[C_HBO_DHYD], p, P_TABLE))
    return (_hb_loss(v_in, rho_in, cells[C_HBI_YIELD], cells[C_HBI_SHEAR], p[P_K], p[P_N],
                     cells[C_HBI_DHYD], p[P_HB_A], p[P_HB_B], p[P_HB_REC]),
            _hb_loss(v_out, rho_out, cells[C_HBO_YIELD], cells[C_HBO_SHEAR], p[P_K], p[P_N],
                     cells[C_HBO_DHYD], p[P_HB_A], p[P_HB_B], p[P_HB_REC]))


def _limited_slope(a, b, limiter):
    """kernels.limited_slope over arrays."""
    s = np.where(a > 0.0, 1.0, -1.0)
    a = np.abs(a)
    b = np.abs(b)
    if limiter == LIMITER_MINMOD:
        out = s * np.minimum(a, b)
    elif limiter == LIMITER_MC:
        out = s * np.minimum(np.minimum(2.0 * a, 2.0 * b), 0.5 * (a + b))
    elif limiter == LIMITER_SUPERBEE:
        out = s * np.maximum(np.minimum(2.0 * a, b), np.minimum(a, 2.0 * b))
    else:  # van Leer
        with np.errstate(divide="ignore", invalid="ignore"):
            out = s * 2.0 * a * b / (a + b)
    return out


def _deviation_slopes(q, slope, cells, p):
    """The σ of kernels._slopes_and_faces for a block of rows (k, n): the limited slope of the
    deviation from equilibrium, 0 in the end cells (and everywhere at first order)."""
    sigma = np.zeros_like(q)
    if p[P_ORDER] < 2.0 or q.shape[-1] < 3:
        return sigma
    ds = cells[C_DS]
    lower = q - 0.5 * ds * slope    # the equilibrium-extrapolated left face of each cell
    upper = q + 0.5 * ds * slope    # ... and its right face
    dl = (lower[:, 1:-1] - upper[:, :-2]) * cells[C_INV_HL, 1:-1]
    dr = (lower[:, 2:] - upper[:, 1:-1]) * cells[C_INV_HR, 1:-1]
    sigma[:, 1:-1] = np.where(dl * dr <= 0.0, 0.0, _limited_slope(dl, dr, int(p[P_LIMITER])))
    return sigma


def _contact_force(w, tension, sin_inc, dinc, dazi):
    a = w * sin_inc - tension * dinc
    b = tension * sin_inc * dazi
    return np.sqrt(a * a + b * b)


def _friction_speed(u, omega, od, vreg):
    vt = 0.5 * omega * od
    return vt, np.sqrt(u * u + vt * vt + vreg * vreg)


def _pressure_part(p_in, p_out, cells, p):
    return (1.0 - 2.0 * p[P_NU]) * (p_out * cells[C_APO] - p_in * cells[C_API])


# ----------------------------------------------------------------------------- the scheme

def reconstruct(U, rho, cells, faces, p):
    """kernels.reconstruct: returns (aux, q, slope, sigma, q_left, q_right) and updates rho
    (the Newton guess on entry, the densities on exit) in place."""
    n = U.shape[1]
    ds = cells[C_DS]
    aux = np.zeros((N_AUX_CELL, n))
    q = np.zeros((N_RECON, n))
    slope = np.zeros((N_RECON, n))
    sigma = np.zeros((N_RECON, n))
    m_in, m_out = U[M_I], U[M_O]
    v_in, v_out = U[V_I], U[V_O]
    rho_in, rho_out = _densities(m_in, m_out, U[EPS], rho[0], rho[1], cells, p)
    rho[0] = rho_in
    rho[1] = rho_out
    aux[A_RHOI] = rho_in
    aux[A_RHOO] = rho_out
    aux[A_PI] = _pressure(rho_in, p)
    aux[A_PO] = _pressure(rho_out, p)
    loss_in, loss_out = _friction_losses(v_in, rho_in, v_out, rho_out, cells, p)
    aux[A_LOSSI] = loss_in
    aux[A_LOSSO] = loss_out
    aux[A_PHII] = -loss_in / rho_in
    aux[A_PHIO] = -loss_out / rho_out
    inv_mi, inv_mo = 1.0 / m_in, 1.0 / m_out
    aux[A_INV_MI] = inv_mi
    aux[A_INV_MO] = inv_mo
    aux[A_ZI] = cells[C_CI] * inv_mi
    aux[A_ZO] = cells[C_CO] * inv_mo
    q[Q_RI] = _momentum_flux(v_in, rho_in, cells[C_Y], p)
    q[Q_WI] = m_in * v_in
    q[Q_RO] = _momentum_flux(v_out, rho_out, cells[C_Y], p)
    q[Q_WO] = m_out * v_out
    slope[Q_RI] = aux[A_PHII]
    slope[Q_RO] = aux[A_PHIO]
    fluid = slice(Q_RI, Q_WO + 1)
    sigma[fluid] = _deviation_slopes(q[fluid], slope[fluid], cells, p)
    half = 0.5 * ds * (slope + sigma)   # the string rows are overwritten below
    q_left = q - half
    q_right = q + half
    # string: pressure gradients from the fluid faces, then the loads
    y_left, y_right = faces[F_Y, :-1], faces[F_Y, 1:]
    aux[A_PIL] = _face_pressure(q_left[Q_RI], q_left[Q_WI], inv_mi, y_left, p)
    aux[A_PIR] = _face_pressure(q_right[Q_RI], q_right[Q_WI], inv_mi, y_right, p)
    aux[A_POL] = _face_pressure(q_left[Q_RO], q_left[Q_WO], inv_mo, y_left, p)
    aux[A_POR] = _face_pressure(q_right[Q_RO], q_right[Q_WO], inv_mo, y_right, p)
    inv_ds = cells[C_INV_DS]
    ps_in = (aux[A_PIR] - aux[A_PIL]) * inv_ds
    ps_out = (aux[A_POR] - aux[A_POL]) * inv_ds
    aux[A_PSI] = ps_in
    aux[A_PSO] = ps_out
    tension = cells[C_EA] * U[EPS] + _pressure_part(aux[A_PI], aux[A_PO], cells, p)
    aux[A_TE] = tension
    u, omega = U[U_AX], U[OMEGA]
    weight = p[P_G] * (cells[C_M0] - cells[C_APO] * rho_out + cells[C_API] * rho_in)
    fn = _contact_force(weight, tension, cells[C_SINA], cells[C_DINC], cells[C_DAZI])
    vt, speed = _friction_speed(u, omega, cells[C_OD], p[P_VREG])
    fc = cells[C_KFR] * fn * u / speed
    shear = loss_in * cells[C_API] + loss_out * (cells[C_AHOLE] - cells[C_APO]) * cells[C_SPLIT]
    load = (cells[C_API] * ps_in - cells[C_APO] * ps_out
            + cells[C_M0] * p[P_G] * cells[C_COSA] - fc + shear)
    aux[A_FC] = fc
    b = cells[C_KFR] * fn * 0.5 * cells[C_OD] * vt / speed
    aux[A_B] = b
    q[Q_T] = tension
    q[Q_U] = u
    q[Q_B] = cells[C_GIP] * U[THETA]
    q[Q_W] = omega
    slope[Q_T] = -load
    slope[Q_B] = b
    string = slice(Q_T, Q_W + 1)
    sigma[string] = _deviation_slopes(q[string], slope[string], cells, p)
    half = 0.5 * ds * (slope[string] + sigma[string])
    q_left[string] = q[string] - half
    q_right[string] = q[string] + half
    return aux, q, slope, sigma, q_left, q_right


def _fluid_riemann(r_l, w_l, z_l, r_r, w_r, z_r):
    w = (r_l - r_r + z_l * w_l + z_r * w_r) / (z_l + z_r)
    return r_l + z_l * (w_l - w), w


def _string_riemann(f_l, g_l, z_l, f_r, g_r, z_r, inv_z_sum):
    g = (f_r - f_l + z_l * g_l + z_r * g_r) * inv_z_sum
    return f_l + z_l * (g - g_l), g


def interface_fluxes(U, q_left, q_right, aux, cells, faces, p, face_top, face_bottom):
    """kernels.interface_fluxes: the (8, n + 1) interface values, Riemann solutions inside;
    the cells' face pressures from them into aux (A_PIL_STAR … A_POR_STAR), in place."""
    n = q_left.shape[1]
    flux = np.empty((N_RECON, n + 1))
    flux[:, 0] = face_top
    flux[:, n] = face_bottom
    ql = q_right[:, :-1]   # the left cell's right face at faces 1 … n − 1
    qr = q_left[:, 1:]     # the right cell's left face
    al, ar = aux[:, :-1], aux[:, 1:]
    cl, cr = cells[:, :-1], cells[:, 1:]
    ri, wi = _fluid_riemann(ql[Q_RI], ql[Q_WI], al[A_ZI], qr[Q_RI], qr[Q_WI], ar[A_ZI])
    ro, wo = _fluid_riemann(ql[Q_RO], ql[Q_WO], al[A_ZO], qr[Q_RO], qr[Q_WO], ar[A_ZO])
    y = faces[F_Y, 1:n]
    pil = _face_pressure(ri, wi, al[A_INV_MI], y, p)
    pol = _face_pressure(ro, wo, al[A_INV_MO], y, p)
    pir = _face_pressure(ri, wi, ar[A_INV_MI], y, p)
    por = _face_pressure(ro, wo, ar[A_INV_MO], y, p)
    t_l = ql[Q_T] + _pressure_part(pil, pol, cl, p) - _pressure_part(al[A_PIR], al[A_POR], cl, p)
    t_r = qr[Q_T] + _pressure_part(pir, por, cr, p) - _pressure_part(ar[A_PIL], ar[A_POL], cr, p)
    t, u = _string_riemann(t_l, ql[Q_U], cl[C_ZA], t_r, qr[Q_U], cr[C_ZA], faces[F_INV_ZA, 1:n])
    b, w = _string_riemann(ql[Q_B], ql[Q_W], cl[C_ZT], qr[Q_B], qr[Q_W], cr[C_ZT], faces[F_INV_ZT, 1:n])
    flux[Q_RI, 1:n] = ri
    flux[Q_WI, 1:n] = wi
    flux[Q_RO, 1:n] = ro
    flux[Q_WO, 1:n] = wo
    flux[Q_T, 1:n] = t
    flux[Q_U, 1:n] = u
    flux[Q_B, 1:n] = b
    flux[Q_W, 1:n] = w
    # each cell's fluid pressures at its faces from the interface values, for cell_rates
    aux[A_PIR_STAR, :-1] = pil
    aux[A_POR_STAR, :-1] = pol
    aux[A_PIL_STAR, 1:] = pir
    aux[A_POL_STAR, 1:] = por
    aux[A_PIL_STAR, 0] = _face_pressure(flux[Q_RI, 0], flux[Q_WI, 0], aux[A_INV_MI, 0], faces[F_Y, 0], p)
    aux[A_POL_STAR, 0] = _face_pressure(flux[Q_RO, 0], flux[Q_WO, 0], aux[A_INV_MO, 0], faces[F_Y, 0], p)
    aux[A_PIR_STAR, n - 1] = _face_pressure(flux[Q_RI, n], flux[Q_WI, n], aux[A_INV_MI, n - 1],
                                            faces[F_Y, n], p)
    aux[A_POR_STAR, n - 1] = _face_pressure(flux[Q_RO, n], flux[Q_WO, n], aux[A_INV_MO, n - 1],
                                            faces[F_Y, n], p)
    return flux


def cell_rates(U, flux, slope, aux, cells, faces, p):
    """kernels.cell_rates: dU/dt (8, n)."""
    inv_ds = cells[C_INV_DS]
    dflux = (flux[:, 1:] - flux[:, :-1]) * inv_ds   # (F(j + 1) − F(j))/Δs for every row
    dudt = np.empty_like(U)
    dudt[V_I] = -dflux[Q_RI] + aux[A_PHII]
    dudt[M_I] = -dflux[Q_WI]
    dudt[V_O] = -dflux[Q_RO] + aux[A_PHIO]
    dudt[M_O] = -dflux[Q_WO]
    dps_in = (aux[A_PIR_STAR] - aux[A_PIL_STAR]) - (aux[A_PIR] - aux[A_PIL])
    dps_out = (aux[A_POR_STAR] - aux[A_POL_STAR]) - (aux[A_POR] - aux[A_POL])
    load = -slope[Q_T] + (cells[C_API] * dps_in - cells[C_APO] * dps_out) * inv_ds
    dudt[U_AX] = (dflux[Q_T] + load) * cells[C_INV_M0]
    dudt[EPS] = dflux[Q_U]
    dudt[OMEGA] = (dflux[Q_B] - slope[Q_B]) * cells[C_INV_RIP]
    dudt[THETA] = dflux[Q_W]
    return dudt


class VectorisedStepper:
    """The monolithic solver (stepper.advance with the system's port laws, inputs following the scenario's
    schedules) in plain numpy, started from a Simulation's current state.

    The state (U, rho, bstate, inputs, diag, totals, step_index) is copied from the
    Simulation; the Simulation itself is not advanced.
    """

    def __init__(self, sim):
        m = sim.model
        self.model = m
        self.cells = m.cells
        self.faces = m.faces
        self.params = m.params
        self.dt = m.dt
        self.control_base = sim.steady.control_base
        self.U = sim.U.copy()
        self.rho = sim.rho.copy()
        self.bstate = sim.bstate.copy()
        self.inputs = sim.ws.inputs.copy()
        self.diag = sim.ws.diag.copy()
        self.totals = sim.ws.totals.copy()
        self.step_index = sim.step_index
        # the closures' scratch
        self.ctx_top = np.zeros(N_CONTEXT)
        self.ctx_bottom = np.zeros(N_CONTEXT)
        self.face_top = np.zeros(N_RECON)
        self.face_bottom = np.zeros(N_RECON)
        self.bitlaw = np.zeros(N_BITLAW)
        self.nozzle = np.zeros(N_NOZZLE)

    @property
    def time(self):
        return self.step_index * self.dt

    def evaluate_stage(self, U, bstate):
        """L(U): (dU/dt, the boundary state advanced by the closures, the net mass flux into
        the well); rho updated to U's densities, diag written by the closures."""
        cells, faces, p, dt = self.cells, self.faces, self.params, self.dt
        aux, _q, slope, _sigma, q_left, q_right = reconstruct(U, self.rho, cells, faces, p)
        _top_context(U, q_left, aux, cells, faces, self.ctx_top)
        _bottom_context(U, q_right, aux, cells, faces, self.ctx_bottom)
        bstate_new = bstate.copy()
        _top_closure(self.ctx_top, p, self.inputs, bstate, dt, bstate_new, self.face_top, self.diag)
        _bottom_closure(self.ctx_bottom, p, self.inputs, bstate, dt, bstate_new, self.face_bottom,
                        self.diag, self.bitlaw, self.nozzle)
        flux = interface_fluxes(U, q_left, q_right, aux, cells, faces, p, self.face_top,
                                self.face_bottom)
        dudt = cell_rates(U, flux, slope, aux, cells, faces, p)
        net = (flux[Q_WI, 0] + flux[Q_WO, 0]) - (flux[Q_WI, -1] + flux[Q_WO, -1])
        return dudt, bstate_new, net

    def step(self):
        """One Heun step in place (stepper.step, the system's port laws)."""
        dt = self.dt
        U = self.U
        dudt, b1, f1 = self.evaluate_stage(U, self.bstate)
        u1 = U + dt * dudt
        dudt, b2, f2 = self.evaluate_stage(u1, b1)
        self.U = 0.5 * (U + u1 + dt * dudt)
        bstate = self.bstate
        hole_old = bstate[B_HOLE_DEPTH]
        bstate[:] = 0.5 * (bstate + b2)
        bstate[B_MOTOR_TORQUE] = b2[B_MOTOR_TORQUE]
        bstate[B_HOLE_DEPTH] = max(hole_old, bstate[B_BIT_DEPTH])
        self.totals[0] += 0.5 * dt * (f1 + f2)
        self.totals[1] += 1.0

    def advance(self, n_steps, out_every=None):
        """Advance n_steps with the inputs following the schedules (stepper.advance); returns
        the rows (t, diag..., bstate...) after every out_every-th step (default: the
        scenario's output interval), as Simulation.advance does."""
        m = self.model
        every = m.out_every if out_every is None else out_every
        rows = []
        for _ in range(n_steps):
            t = self.step_index * self.dt
            _evaluate_inputs(t, self.bstate, m.sched_keys, m.sched_values, m.sched_len,
                             m.sched_kind, self.control_base, self.inputs)
            self.step()
            d = self.diag
            if not np.isfinite(d[0] + d[4] + d[8] + d[14] + self.U[0, 0] + self.U[4, 0]):
                raise FloatingPointError(f"non-finite state near t = {self.time:.6g} s")
            self.step_index += 1
            if self.step_index % every == 0:
                rows.append(np.concatenate(([self.step_index * self.dt], d, self.bstate)))
        return np.array(rows).reshape(len(rows), N_OUT)
