"""Cell kernels of the finite-volume scheme: state → cell quantities, equilibrium slopes,
well-balanced reconstruction, interface Riemann solutions and the cell update.

The system (MODEL.md §10) is split into three acoustic pairs that share the cell layout:

    fluid k = i, o :  ∂v/∂t + ∂R/∂s = Φ,          ∂m/∂t + ∂W/∂s = 0
    axial          :  ∂u/∂t − (1/m0) ∂T_e/∂s = ψ,  ∂ε/∂t − ∂u/∂s = 0
    torsion        :  ∂ω/∂t − (1/ρI_p) ∂B/∂s = −b/ρI_p,   ∂θ/∂t − ∂ω/∂s = 0

Each pair is reconstructed in its interface-continuous quantities (R, W), (T_e, u), (B, ω) — the
ones eq. 29 keeps continuous across section changes — so a joint needs no special case: the
Riemann solution with the impedances of both sides is the contact-discontinuity treatment.

Well balancing: each flux-like quantity q has an equilibrium slope S (dR/ds = Φ, dT_e/ds = −m0ψ,
dB/ds = b). Face values are q ± ½Δs (S + σ), with σ a limited slope of the deviation from
equilibrium. At a steady state built by marching the same relation (steady.py) both faces of an
interface agree, every Riemann problem is trivial and the update vanishes to round-off.
"""

import math

import numpy as np

from drillsim.jit import jit, jit_inline
from drillsim.physics.friction import axial_friction, contact_force_from_sine, friction_torque
from drillsim.physics.rheology import hb_loss, hb_loss_row, hb_loss_tabulated, hb_loss_tabulated_row
from drillsim.solver.layout import (
    C_AHOLE, C_AI0, C_AIEPS, C_AIPI, C_AIPO, C_AO0, C_AOEPS, C_AOPI, C_AOPO, C_API, C_APO,
    C_CI, C_CO, C_COSA, C_DAZI, C_DINC, C_DS, C_EA, C_GIP, C_HBI_DHYD, C_HBI_SHEAR, C_HBI_YIELD,
    C_HBO_DHYD, C_HBO_SHEAR, C_HBO_YIELD, C_INV_DS, C_INV_HL, C_INV_HR, C_INV_M0, C_INV_RIP,
    C_HB_A, C_HB_B, C_HB_K, C_HB_N, C_HB_REC, C_KFR, C_M0, C_MUD_C2, C_MUD_INV_C2, C_MUD_P0, C_MUD_RHO0, C_OD, C_SINA, C_SPLIT, C_Y, C_ZA, C_ZT, EPS,
    F_INV_ZA, F_INV_ZT, F_Y,
    FRICTION_TABLE, LIMITER_MC, LIMITER_MINMOD, LIMITER_SUPERBEE, M_I, M_O, OMEGA, P_C, P_FRICTION,
    P_G, P_HB_A, P_HB_B, P_HB_REC, P_K, P_LIMITER, P_N, P_NU, P_ORDER, P_P0, P_RHO0, P_TABLE,
    P_VREG, Q_B, Q_RI, Q_RO, Q_T, Q_U, Q_W, Q_WI, Q_WO, THETA, U_AX, V_I, V_O,
)
from drillsim.vector_math import exp_row, log_row

from drillsim.solver.layout import (  # noqa: E402,F401  (the aux rows, re-exported for the closures)
    A_B, A_FC, A_INV_MI, A_INV_MO, A_LOSSI, A_LOSSO, A_PHII, A_PHIO, A_PI, A_PIL, A_PIL_STAR, A_PIR,
    A_PIR_STAR, A_PO, A_POL, A_POL_STAR, A_POR, A_POR_STAR, A_PSI, A_PSO, A_RHOI, A_RHOO, A_TE,
    A_WORK0, A_WORK1, A_WORK2, A_ZI, A_ZO, N_AUX, N_AUX_CELL,
)


@jit
def pressure_from_density(rho, params):
    """Equation of state P = c² (ρ − ρ0) + P0 (eq. 3)."""
    c = params[P_C]
    return c * c * (rho - params[P_RHO0]) + params[P_P0]


@jit
def density_from_momentum_flux(r_value, velocity, depth, params):
    """Invert R = ½v² + c² ln(ρ/ρ0) − g y for ρ (eq. 6)."""
    c = params[P_C]
    return params[P_RHO0] * math.exp((r_value + params[P_G] * depth - 0.5 * velocity * velocity) / (c * c))


@jit
def bore_area(j, p_in, p_out, strain, cells):
    return cells[C_AI0, j] + cells[C_AIPI, j] * p_in + cells[C_AIPO, j] * p_out + cells[C_AIEPS, j] * strain


@jit
def annulus_area(j, p_in, p_out, strain, cells):
    return cells[C_AO0, j] + cells[C_AOPI, j] * p_in + cells[C_AOPO, j] * p_out + cells[C_AOEPS, j] * strain


@jit
def _newton_correction(m_in, m_out, strain, rho_in, rho_out, ai0, aipi, aipo, aieps, ao0, aopi, aopo,
                       aoeps, c2, rho0, p0):
    """One Newton correction (d_in, d_out) of m_i = ρ_i A_i(P_i, P_o, ε), m_o = ρ_o A_o(P_i, P_o, ε)
    at (ρ_i, ρ_o), with the cell's area coefficients (bore_area, annulus_area) and the equation of
    state P = c² (ρ − ρ0) + P0; the iterate moves to (ρ_i − d_in, ρ_o − d_out)."""
    p_in = c2 * (rho_in - rho0) + p0
    p_out = c2 * (rho_out - rho0) + p0
    a_in = ai0 + aipi * p_in + aipo * p_out + aieps * strain
    a_out = ao0 + aopi * p_in + aopo * p_out + aoeps * strain
    f1 = rho_in * a_in - m_in
    f2 = rho_out * a_out - m_out
    j11 = a_in + rho_in * aipi * c2
    j12 = rho_in * aipo * c2
    j21 = rho_out * aopi * c2
    j22 = a_out + rho_out * aopo * c2
    det = j11 * j22 - j12 * j21
    return (f1 * j22 - f2 * j12) / det, (j11 * f2 - j21 * f1) / det


@jit
def densities_from_masses(j, m_in, m_out, strain, rho_in, rho_out, cells, params):
    """Solve m_i = ρ_i A_i(P_i, P_o, ε), m_o = ρ_o A_o(P_i, P_o, ε) for (ρ_i, ρ_o) by Newton.

    The areas are affine in the pressures, so from the previous step's densities the iteration
    converges to round-off in two or three passes. The one-cell law; the reconstruction takes
    _densities_of_cells, the same iterate for all cells at once.
    """
    c = params[P_C]
    c2 = c * c
    for _ in range(8):
        d_in, d_out = _newton_correction(m_in, m_out, strain, rho_in, rho_out, cells[C_AI0, j],
                                         cells[C_AIPI, j], cells[C_AIPO, j], cells[C_AIEPS, j],
                                         cells[C_AO0, j], cells[C_AOPI, j], cells[C_AOPO, j],
                                         cells[C_AOEPS, j], c2, params[P_RHO0], params[P_P0])
        rho_in -= d_in
        rho_out -= d_out
        if abs(d_in) <= 1e-15 * rho_in and abs(d_out) <= 1e-15 * rho_out:
            break
    return rho_in, rho_out


@jit
def _densities_of_cells(U, rho, cells, params, aux, flag):
    """densities_from_masses for every cell, as passes over all the cells (LLVM vectorises a pass,
    not the per-cell loop that ends when its cell has converged): a cell that passes the test stops
    moving, so each keeps exactly densities_from_masses' iterate. aux[flag] is scratch."""
    n = U.shape[1]
    for j in range(n):
        aux[flag, j] = 1.0
    for _ in range(8):
        for j in range(n):
            rho_in = rho[0, j]
            rho_out = rho[1, j]
            d_in, d_out = _newton_correction(U[M_I, j], U[M_O, j], U[EPS, j], rho_in, rho_out,
                                             cells[C_AI0, j], cells[C_AIPI, j], cells[C_AIPO, j],
                                             cells[C_AIEPS, j], cells[C_AO0, j], cells[C_AOPI, j],
                                             cells[C_AOPO, j], cells[C_AOEPS, j], cells[C_MUD_C2, j],
                                             cells[C_MUD_RHO0, j], cells[C_MUD_P0, j])
            new_in = rho_in - d_in
            new_out = rho_out - d_out
            active = aux[flag, j] != 0.0
            rho[0, j] = new_in if active else rho_in
            rho[1, j] = new_out if active else rho_out
            done = (abs(d_in) <= 1e-15 * new_in) & (abs(d_out) <= 1e-15 * new_out)
            aux[flag, j] = 0.0 if done else aux[flag, j]
        left = False
        for j in range(n):
            if aux[flag, j] != 0.0:
                left = True
                break
        if not left:
            break
    for j in range(n):
        aux[A_RHOI, j] = rho[0, j]
        aux[A_RHOO, j] = rho[1, j]


@jit
def pipe_loss(j, velocity, density, cells, params):
    """Frictional loss per length in the pipe of cell j (Pa/m, signed with the flow), by the law
    of numerics.friction (params[P_FRICTION]): the one reconstruct takes over the rows."""
    if params[P_FRICTION] == FRICTION_TABLE:
        return hb_loss_tabulated(velocity, density, cells[C_HBI_YIELD, j], cells[C_HBI_SHEAR, j],
                                 params[P_K], params[P_N], cells[C_HBI_DHYD, j], params, P_TABLE)
    return hb_loss(velocity, density, cells[C_HBI_YIELD, j], cells[C_HBI_SHEAR, j], params[P_K],
                   params[P_N], cells[C_HBI_DHYD, j], params[P_HB_A], params[P_HB_B], params[P_HB_REC])


@jit
def annulus_loss(j, velocity, density, cells, params):
    """Frictional loss per length in the annulus of cell j (Pa/m, signed with the flow), by the
    law of numerics.friction, as pipe_loss."""
    if params[P_FRICTION] == FRICTION_TABLE:
        return hb_loss_tabulated(velocity, density, cells[C_HBO_YIELD, j], cells[C_HBO_SHEAR, j],
                                 params[P_K], params[P_N], cells[C_HBO_DHYD, j], params, P_TABLE)
    return hb_loss(velocity, density, cells[C_HBO_YIELD, j], cells[C_HBO_SHEAR, j], params[P_K],
                   params[P_N], cells[C_HBO_DHYD, j], params[P_HB_A], params[P_HB_B], params[P_HB_REC])


@jit
def effective_tension(j, strain, p_in, p_out, cells, params):
    """T_e = E A* ε + (1 − 2ν)(P_o A_po − P_i A_pi) (MODEL.md §3)."""
    return cells[C_EA, j] * strain + pressure_part(j, p_in, p_out, cells, params)


@jit
def strain_from_tension(j, tension, p_in, p_out, cells, params):
    """Inverse of effective_tension."""
    return (tension - pressure_part(j, p_in, p_out, cells, params)) / cells[C_EA, j]


@jit
def buoyed_weight(j, rho_in, rho_out, cells, params):
    """w = g (m0 − A_po ρ_o + A_pi ρ_i) (N/m), eq. 15."""
    return params[P_G] * (cells[C_M0, j] - cells[C_APO, j] * rho_out + cells[C_API, j] * rho_in)


@jit
def axial_load_density(j, tension, ps_in, ps_out, loss_in, loss_out, u, omega, rho_in, rho_out,
                       cells, params):
    """Axial force per length on the string besides ∂T_e/∂s, and the Coulomb part f_c.

    m0 ψ = A_pi ∂P_i/∂s − A_po ∂P_o/∂s + m0 g cos α − f_c + τ_pipe, with the fluid wall shear
    τ_pipe = p_i A_pi + p_o A_o D_p/(D_p + D_h) (the bore flow acts wholly on the pipe, the
    annular flow shares its shear with the borehole wall by perimeter).
    """
    w = buoyed_weight(j, rho_in, rho_out, cells, params)
    fn = contact_force_from_sine(w, tension, cells[C_SINA, j], cells[C_DINC, j], cells[C_DAZI, j])
    fc = axial_friction(fn, cells[C_KFR, j], u, omega, cells[C_OD, j], params[P_VREG])
    shear = loss_in * cells[C_API, j] + loss_out * (cells[C_AHOLE, j] - cells[C_APO, j]) * cells[C_SPLIT, j]
    load = (cells[C_API, j] * ps_in - cells[C_APO, j] * ps_out
            + cells[C_M0, j] * params[P_G] * cells[C_COSA, j] - fc + shear)
    return load, fc


@jit
def torque_load_density(j, tension, u, omega, rho_in, rho_out, cells, params):
    """Coulomb friction torque per length b (eq. 19)."""
    w = buoyed_weight(j, rho_in, rho_out, cells, params)
    fn = contact_force_from_sine(w, tension, cells[C_SINA, j], cells[C_DINC, j], cells[C_DAZI, j])
    return friction_torque(fn, cells[C_KFR, j], u, omega, cells[C_OD, j], params[P_VREG])


@jit
def face_exponent(r_face, w_face, inv_mass, depth, gravity, inv_c2):
    """ln(ρ/ρ0) at a face from its R and W: (R + g y − ½v²)/c² with v = W/m (eq. 6)."""
    v = w_face * inv_mass
    return (r_face + gravity * depth - 0.5 * v * v) * inv_c2


@jit
def _pressures_from_exponents(a, r0, r1, r2, r3, cells):
    """a[r] ← P(ρ0 e^a[r]) in place for the four rows r0 … r3: face_exponent values to face
    pressures (four rows a call: a call taking arrays costs atomic reference counts); the mud's
    ρ0, c², P0 of each cell (C_MUD_*)."""
    for row in (r0, r1, r2, r3):
        exp_row(a, row)
        for j in range(a.shape[1]):
            rho0 = cells[C_MUD_RHO0, j]
            a[row, j] = cells[C_MUD_C2, j] * (rho0 * a[row, j] - rho0) + cells[C_MUD_P0, j]


@jit
def _momentum_fluxes(q, row, U, v_row, cells, gravity):
    """q[row] ← R = ½v² + c² ln(ρ/ρ0) − g y (eq. 6) in place, q[row] holding ρ/ρ0."""
    log_row(q, row)
    for j in range(q.shape[1]):
        v = U[v_row, j]
        q[row, j] = 0.5 * v * v + cells[C_MUD_C2, j] * q[row, j] - gravity * cells[C_Y, j]


@jit_inline
def _face_pressures_of_cells(left, lo, right, ro, aux, il, ir, ol, orr, cells, faces, params, lanes):
    """Each cell's pipe and annulus pressures at its left and right faces into the aux rows il,
    ir, ol, orr: from R and W at its left face (left[:, j + lo]) and at its right face
    (right[:, j + ro]) with the cell's own mass — the exponents (face_exponent), then their
    exponentials in SIMD lanes. The reconstruction passes its face values, interface_fluxes the
    interface solutions (ro: the lane count, the right face's offset in the face columns)."""
    gravity = params[P_G]
    # unsigned offsets and index: a signed index whose sign LLVM cannot prove gets numba's
    # negative-index wraparound, a select per access that keeps the loop scalar
    lanes = np.uint64(lanes)
    lo = np.uint64(lo)
    ro = np.uint64(ro)
    for j in range(np.uint64(aux.shape[1])):
        inv_c2 = cells[C_MUD_INV_C2, j]
        inv_mi = aux[A_INV_MI, j]
        inv_mo = aux[A_INV_MO, j]
        y_l = faces[F_Y, j]
        y_r = faces[F_Y, j + lanes]
        aux[il, j] = face_exponent(left[Q_RI, j + lo], left[Q_WI, j + lo], inv_mi, y_l, gravity, inv_c2)
        aux[ir, j] = face_exponent(right[Q_RI, j + ro], right[Q_WI, j + ro], inv_mi, y_r, gravity, inv_c2)
        aux[ol, j] = face_exponent(left[Q_RO, j + lo], left[Q_WO, j + lo], inv_mo, y_l, gravity, inv_c2)
        aux[orr, j] = face_exponent(right[Q_RO, j + ro], right[Q_WO, j + ro], inv_mo, y_r, gravity, inv_c2)
    _pressures_from_exponents(aux, il, ir, ol, orr, cells)


@jit
def limited_slope(a, b, limiter):
    """The limited slope of the one-sided slopes a and b: 0 where they differ in sign, else the
    limiter's magnitude with their sign (NaN stays NaN). Written as selects, not early returns,
    so that the loop over the cells vectorises."""
    aa = abs(a)
    bb = abs(b)
    if limiter == LIMITER_MINMOD:
        mag = min(aa, bb)
    elif limiter == LIMITER_MC:
        mag = min(2.0 * aa, 2.0 * bb, 0.5 * (aa + bb))
    elif limiter == LIMITER_SUPERBEE:
        mag = max(min(2.0 * aa, bb), min(aa, 2.0 * bb))
    else:  # van Leer
        mag = 2.0 * aa * bb / (aa + bb)
    p = a * b
    return math.copysign(mag, a) if p > 0.0 else (0.0 if p <= 0.0 else p)


@jit_inline
def _slopes_and_faces(q, slope, cells, params, sigma, q_left, q_right, first, stop, lanes):
    """For the rows first … stop − 1 of q: σ, the limited slope of the deviation from
    equilibrium (0 in the end cells and at first order), and the face values q ∓ ½Δs (S + σ).
    One call for a block of rows: each call taking arrays costs atomic reference counts. Inlined,
    so that a lane count its caller knows as a constant is one to the loops (LANE_COUNTS)."""
    # unsigned cell indices (as in _face_pressures_of_cells): j − lanes needs no wraparound
    n = np.uint64(q.shape[1])
    lanes = np.uint64(lanes)
    second_order = params[P_ORDER] >= 2.0
    lim = int(params[P_LIMITER])
    for row in range(first, stop):
        # the end cells (each run's first and last): no limited slope
        for j in range(lanes):
            sigma[row, j] = 0.0
            half = 0.5 * cells[C_DS, j] * slope[row, j]
            q_left[row, j] = q[row, j] - half
            q_right[row, j] = q[row, j] + half
        for j in range(max(lanes, n - lanes), n):
            sigma[row, j] = 0.0
            half = 0.5 * cells[C_DS, j] * slope[row, j]
            q_left[row, j] = q[row, j] - half
            q_right[row, j] = q[row, j] + half
        for j in range(lanes, n - lanes):
            s = 0.0
            if second_order:
                # jumps between the equilibrium-extrapolated faces over the distance between the
                # centres: exactly zero at a marched steady state on any grid
                w = j - lanes
                e = j + lanes
                dl = ((q[row, j] - 0.5 * cells[C_DS, j] * slope[row, j])
                      - (q[row, w] + 0.5 * cells[C_DS, w] * slope[row, w])) * cells[C_INV_HL, j]
                dr = ((q[row, e] - 0.5 * cells[C_DS, e] * slope[row, e])
                      - (q[row, j] + 0.5 * cells[C_DS, j] * slope[row, j])) * cells[C_INV_HR, j]
                s = limited_slope(dl, dr, lim)
            sigma[row, j] = s
            half = 0.5 * cells[C_DS, j] * (slope[row, j] + s)
            q_left[row, j] = q[row, j] - half
            q_right[row, j] = q[row, j] + half


@jit
def _fluid_cell_quantities(U, cells, params, aux, q):
    """After the density Newton (a loop that does not vectorise: it ends when the cell has
    converged): each cell's pressures, 1/m, impedances, W and ρ/ρ0 (for R's logarithms)."""
    n = U.shape[1]
    for j in range(n):
        rho_in = aux[A_RHOI, j]
        rho_out = aux[A_RHOO, j]
        # P = c² (ρ − ρ0) + P0 (pressure_from_density) with each cell's mud
        c2 = cells[C_MUD_C2, j]
        rho0 = cells[C_MUD_RHO0, j]
        p0 = cells[C_MUD_P0, j]
        aux[A_PI, j] = c2 * (rho_in - rho0) + p0
        aux[A_PO, j] = c2 * (rho_out - rho0) + p0
        inv_mi = 1.0 / U[M_I, j]
        inv_mo = 1.0 / U[M_O, j]
        aux[A_INV_MI, j] = inv_mi
        aux[A_INV_MO, j] = inv_mo
        aux[A_ZI, j] = cells[C_CI, j] * inv_mi
        aux[A_ZO, j] = cells[C_CO, j] * inv_mo
    for j in range(n):  # a loop of its own: one writing all these rows is not vectorised
        rho_in = aux[A_RHOI, j]
        rho_out = aux[A_RHOO, j]
        rho0 = cells[C_MUD_RHO0, j]
        q[Q_RI, j] = rho_in / rho0
        q[Q_WI, j] = U[M_I, j] * U[V_I, j]
        q[Q_RO, j] = rho_out / rho0
        q[Q_WO, j] = U[M_O, j] * U[V_O, j]


@jit
def _string_loads(U, cells, params, aux, q, slope):
    """The string's part of the reconstruction, from the fluid's face pressures: ∂P/∂s, T_e, the
    axial load density m0 ψ and the friction torque b (axial_load_density and
    torque_load_density written out, with one contact force for both), the string rows of q and
    their equilibrium slopes. Four loops: LLVM vectorises each, not one loop doing it all (it
    would need too many runtime checks that the rows do not overlap)."""
    n = U.shape[1]
    gravity = params[P_G]
    v_reg = params[P_VREG]
    for j in range(n):
        inv_ds = cells[C_INV_DS, j]
        aux[A_PSI, j] = (aux[A_PIR, j] - aux[A_PIL, j]) * inv_ds
        aux[A_PSO, j] = (aux[A_POR, j] - aux[A_POL, j]) * inv_ds
        aux[A_TE, j] = effective_tension(j, U[EPS, j], aux[A_PI, j], aux[A_PO, j], cells, params)
    for j in range(n):
        w = buoyed_weight(j, aux[A_RHOI, j], aux[A_RHOO, j], cells, params)
        fn = contact_force_from_sine(w, aux[A_TE, j], cells[C_SINA, j], cells[C_DINC, j], cells[C_DAZI, j])
        aux[A_FC, j] = axial_friction(fn, cells[C_KFR, j], U[U_AX, j], U[OMEGA, j], cells[C_OD, j], v_reg)
        aux[A_B, j] = friction_torque(fn, cells[C_KFR, j], U[U_AX, j], U[OMEGA, j], cells[C_OD, j], v_reg)
    for j in range(n):
        shear = (aux[A_LOSSI, j] * cells[C_API, j]
                 + aux[A_LOSSO, j] * (cells[C_AHOLE, j] - cells[C_APO, j]) * cells[C_SPLIT, j])
        load = (cells[C_API, j] * aux[A_PSI, j] - cells[C_APO, j] * aux[A_PSO, j]
                + cells[C_M0, j] * gravity * cells[C_COSA, j] - aux[A_FC, j] + shear)
        slope[Q_T, j] = -load
    for j in range(n):
        q[Q_T, j] = aux[A_TE, j]
        q[Q_U, j] = U[U_AX, j]
        q[Q_B, j] = cells[C_GIP, j] * U[THETA, j]
        q[Q_W, j] = U[OMEGA, j]
        slope[Q_U, j] = 0.0
        slope[Q_B, j] = aux[A_B, j]
        slope[Q_W, j] = 0.0


@jit
def reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right):
    """Everything a stage needs before the boundary closures: cell quantities (aux), the
    reconstructed values q (8, n), their equilibrium slopes and the face values q_left/q_right.

    rho (2, n) holds the densities; it is the Newton guess on entry and the solution on exit.
    The lanes (runs side by side, solver.ensemble; 1 for a single run) are the faces' columns
    beyond the cells'.
    """
    lanes = faces.shape[1] - U.shape[1]
    if lanes == 1:
        _reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right, 1)
    else:
        _reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right, lanes)


#: The lane counts the kernels are compiled for with the count a constant: the single run's, whose
#: reconstruction is 4 % faster so than with the count read at run time (72.5 against 75.6 ns per
#: cell, with the lane loops' unsigned indices); an ensemble runs with it a variable (a constant 8
#: measured no faster, and each costs the cold JIT another copy of the bodies)
LANE_COUNTS = (1,)


@jit_inline
def _reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right, lanes):
    n = U.shape[1]
    # fluid: densities (Newton), then pressures, W, impedances and ρ/ρ0 for R's logarithms
    _densities_of_cells(U, rho, cells, params, aux, A_WORK0)
    _fluid_cell_quantities(U, cells, params, aux, q)
    # the laws with exponentials and logarithms, a row of cells at a time (SIMD lanes)
    _momentum_fluxes(q, Q_RI, U, V_I, cells, params[P_G])
    _momentum_fluxes(q, Q_RO, U, V_O, cells, params[P_G])
    # the friction law of numerics.friction: the tabulated laminar ratio (its table in params
    # from P_TABLE) or the exact blend
    if params[P_FRICTION] == FRICTION_TABLE:
        hb_loss_tabulated_row(U, V_I, rho, 0, cells, C_HBI_YIELD, C_HBI_SHEAR, C_HBI_DHYD, C_HB_K, C_HB_N,
                              params, P_TABLE, aux, A_WORK0, A_WORK1, A_WORK2, A_LOSSI)
        hb_loss_tabulated_row(U, V_O, rho, 1, cells, C_HBO_YIELD, C_HBO_SHEAR, C_HBO_DHYD, C_HB_K, C_HB_N,
                              params, P_TABLE, aux, A_WORK0, A_WORK1, A_WORK2, A_LOSSO)
    else:
        hb_loss_row(U, V_I, rho, 0, cells, C_HBI_YIELD, C_HBI_SHEAR, C_HBI_DHYD, C_HB_K, C_HB_N, C_HB_A,
                    C_HB_B, C_HB_REC, aux, A_WORK0, A_WORK1, A_WORK2, A_LOSSI)
        hb_loss_row(U, V_O, rho, 1, cells, C_HBO_YIELD, C_HBO_SHEAR, C_HBO_DHYD, C_HB_K, C_HB_N, C_HB_A,
                    C_HB_B, C_HB_REC, aux, A_WORK0, A_WORK1, A_WORK2, A_LOSSO)
    for j in range(n):
        aux[A_PHII, j] = -aux[A_LOSSI, j] / aux[A_RHOI, j]
        aux[A_PHIO, j] = -aux[A_LOSSO, j] / aux[A_RHOO, j]
        slope[Q_RI, j] = aux[A_PHII, j]
        slope[Q_WI, j] = 0.0
        slope[Q_RO, j] = aux[A_PHIO, j]
        slope[Q_WO, j] = 0.0
    _slopes_and_faces(q, slope, cells, params, sigma, q_left, q_right, Q_RI, Q_WO + 1, lanes)
    # string: pressure gradients from the fluid faces, then loads
    _face_pressures_of_cells(q_left, 0, q_right, 0, aux, A_PIL, A_PIR, A_POL, A_POR, cells, faces, params, lanes)
    _string_loads(U, cells, params, aux, q, slope)
    _slopes_and_faces(q, slope, cells, params, sigma, q_left, q_right, Q_T, Q_W + 1, lanes)


@jit
def fluid_riemann(r_l, w_l, z_l, r_r, w_r, z_r):
    """Interface (R*, W*) from the linearised characteristics R + zW (from the left) and R − zW
    (from the right), z = c_eff/m the conduit's impedance on each side."""
    w = (r_l - r_r + z_l * w_l + z_r * w_r) / (z_l + z_r)
    return r_l + z_l * (w_l - w), w


@jit
def string_riemann(f_l, g_l, z_l, f_r, g_r, z_r, inv_z_sum):
    """Interface (F*, G*) for a string pair (T_e, u) or (B, ω): F − ZG from the left,
    F + ZG from the right, Z the axial (m0 c_a) or torsional (ρ I_p c_t) impedance, with
    1/(Z_l + Z_r) given (constant per face: faces F_INV_ZA, F_INV_ZT)."""
    g = (f_r - f_l + z_l * g_l + z_r * g_r) * inv_z_sum
    return f_l + z_l * (g - g_l), g


@jit
def pressure_part(j, p_in, p_out, cells, params):
    """The pressure part of the effective tension, (1 − 2ν)(P_o A_po − P_i A_pi), in cell j."""
    return (1.0 - 2.0 * params[P_NU]) * (p_out * cells[C_APO, j] - p_in * cells[C_API, j])


@jit
def interface_fluxes(U, q_left, q_right, aux, cells, faces, params, face_top, face_bottom, flux):
    """Interface values flux (8, n + 1) in the Q_* layout: Riemann solutions inside, the
    closures' values at the two ends; and each cell's fluid pressures at its two faces from
    those values (aux A_PIL_STAR … A_POR_STAR, for cell_rates).

    The pressure part of T_e is not an axial wave: before the axial Riemann problem each side's
    T_e face value trades its reconstructed pressures for the fluid's interface pressures, so
    the axial solver upwinds only the elastic force and the pressure enters the string exactly as
    the fluid's own interface solution has it (cell_rates takes ∂P/∂s from the same values).
    """
    n = q_left.shape[1]
    for k in range(8):
        flux[k, 0] = face_top[k]
        flux[k, n] = face_bottom[k]
    interior_fluxes(U, q_left, q_right, aux, cells, faces, params, flux)


@jit_inline
def interior_fluxes(U, q_left, q_right, aux, cells, faces, params, flux):
    """interface_fluxes inside the string, the end faces' values already in flux (the first and
    last `lanes` columns: one per run of an ensemble, solver.ensemble)."""
    lanes = flux.shape[1] - q_left.shape[1]
    if lanes == 1:
        _interior_fluxes(U, q_left, q_right, aux, cells, faces, params, flux, 1)
    else:
        _interior_fluxes(U, q_left, q_right, aux, cells, faces, params, flux, lanes)


@jit_inline
def _interior_fluxes(U, q_left, q_right, aux, cells, faces, params, flux, lanes):
    n = np.uint64(q_left.shape[1])   # unsigned face indices (as in _face_pressures_of_cells)
    lanes_u = np.uint64(lanes)
    for f in range(lanes_u, n):
        l = f - lanes_u
        r = f
        ri, wi = fluid_riemann(q_right[Q_RI, l], q_right[Q_WI, l], aux[A_ZI, l],
                               q_left[Q_RI, r], q_left[Q_WI, r], aux[A_ZI, r])
        ro, wo = fluid_riemann(q_right[Q_RO, l], q_right[Q_WO, l], aux[A_ZO, l],
                               q_left[Q_RO, r], q_left[Q_WO, r], aux[A_ZO, r])
        flux[Q_RI, f] = ri
        flux[Q_WI, f] = wi
        flux[Q_RO, f] = ro
        flux[Q_WO, f] = wo
    # each cell's pressures at its two faces from the interface values (the end faces carry the
    # closures' values), with its own mass
    _face_pressures_of_cells(flux, 0, flux, lanes, aux, A_PIL_STAR, A_PIR_STAR, A_POL_STAR, A_POR_STAR,
                             cells, faces, params, lanes)
    for f in range(lanes_u, n):
        l = f - lanes_u
        r = f
        t_l = q_right[Q_T, l] + pressure_part(l, aux[A_PIR_STAR, l], aux[A_POR_STAR, l], cells, params) - (
            pressure_part(l, aux[A_PIR, l], aux[A_POR, l], cells, params))
        t_r = q_left[Q_T, r] + pressure_part(r, aux[A_PIL_STAR, r], aux[A_POL_STAR, r], cells, params) - (
            pressure_part(r, aux[A_PIL, r], aux[A_POL, r], cells, params))
        t, u = string_riemann(t_l, q_right[Q_U, l], cells[C_ZA, l], t_r, q_left[Q_U, r],
                                  cells[C_ZA, r], faces[F_INV_ZA, f])
        b, w = string_riemann(q_right[Q_B, l], q_right[Q_W, l], cells[C_ZT, l],
                                  q_left[Q_B, r], q_left[Q_W, r], cells[C_ZT, r], faces[F_INV_ZT, f])
        flux[Q_T, f] = t
        flux[Q_U, f] = u
        flux[Q_B, f] = b
        flux[Q_W, f] = w


@jit
def cell_rates(U, flux, slope, aux, cells, faces, params, dudt):
    """dU/dt of every cell from the interface values and the cell loads. The string's pressure
    gradient is taken from the fluid's interface solution (each side's velocity head with its
    own cell's mass, as interface_fluxes left it in aux), replacing the reconstructed one inside
    the load; at a steady state the two coincide."""
    lanes = flux.shape[1] - dudt.shape[1]
    if lanes == 1:
        _cell_rates(U, flux, slope, aux, cells, params, dudt, 1)
    else:
        _cell_rates(U, flux, slope, aux, cells, params, dudt, lanes)


@jit_inline
def _cell_rates(U, flux, slope, aux, cells, params, dudt, lanes):
    n = np.uint64(dudt.shape[1])   # unsigned indices (as in _face_pressures_of_cells)
    lanes = np.uint64(lanes)
    # two loops: one writing all eight rows is not vectorised
    for j in range(n):
        inv_ds = cells[C_INV_DS, j]
        e = j + lanes
        dudt[V_I, j] = -(flux[Q_RI, e] - flux[Q_RI, j]) * inv_ds + aux[A_PHII, j]
        dudt[M_I, j] = -(flux[Q_WI, e] - flux[Q_WI, j]) * inv_ds
        dudt[V_O, j] = -(flux[Q_RO, e] - flux[Q_RO, j]) * inv_ds + aux[A_PHIO, j]
        dudt[M_O, j] = -(flux[Q_WO, e] - flux[Q_WO, j]) * inv_ds
    for j in range(n):
        e = j + lanes
        inv_ds = cells[C_INV_DS, j]
        dps_in = (aux[A_PIR_STAR, j] - aux[A_PIL_STAR, j]) - (aux[A_PIR, j] - aux[A_PIL, j])
        dps_out = (aux[A_POR_STAR, j] - aux[A_POL_STAR, j]) - (aux[A_POR, j] - aux[A_POL, j])
        # slope[Q_T] = −m0 ψ (with the reconstructed ∂P/∂s) and slope[Q_B] = b are the loads
        load = -slope[Q_T, j] + (cells[C_API, j] * dps_in - cells[C_APO, j] * dps_out) * inv_ds
        dudt[U_AX, j] = ((flux[Q_T, e] - flux[Q_T, j]) * inv_ds + load) * cells[C_INV_M0, j]
        dudt[EPS, j] = (flux[Q_U, e] - flux[Q_U, j]) * inv_ds
        dudt[OMEGA, j] = ((flux[Q_B, e] - flux[Q_B, j]) * inv_ds - slope[Q_B, j]) * cells[C_INV_RIP, j]
        dudt[THETA, j] = (flux[Q_W, e] - flux[Q_W, j]) * inv_ds
