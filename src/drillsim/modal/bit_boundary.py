"""The linearised bit/motor boundary seen by the torsional string: the admittance Y(λ)
(bit_boundary_impedance), the bottom as a linear system, and the entire determinant of torsion +
bottom with its roots in the complex plane."""

from __future__ import annotations

import numpy as np

from drillsim.modal.axial import axial_input_impedance
from drillsim.modal.bottom_laws import bottom_coefficients
from drillsim.modal.common import TWO_PI
from drillsim.modal.fluid import fluid_bottom_states, fluid_impedance
from drillsim.modal.roots import _grid_roots
from drillsim.modal.string_transfer import propagate, string_sections


def _axial_pair(steady, lam, axial):
    """(u_L, T_L) with δT_e(L) = (T_L/u_L) δu(L) for the axial option."""
    lam = np.asarray(lam, dtype=complex)
    co = bottom_coefficients(steady)
    one = np.ones(lam.shape, dtype=complex)
    if axial == "string":
        return axial_input_impedance(steady, lam, "drum")
    if axial == "invariant":
        return one, co.bha_axial_impedance * one
    if axial == "rop":
        return 0.0 * one, one
    if axial == "wob":
        return one, 0.0 * one
    raise ValueError(f"axial {axial!r}: 'string', 'invariant', 'rop' or 'wob'")


def bit_boundary_impedance(steady, omega_complex, axial="string", fluid="lines", rotor=True,
                           friction=True):
    """Y(λ) with δB(L) = −δB_m = −Y(λ) δω_s: the torque–speed relation the string's bottom sees
    (λ = omega_complex, perturbations ∝ e^{λt}). Re Y(iω) > 0 is damping added by the boundary;
    Re Y < 0 is energy put into the string.

    Linearised laws (δ of each, at the steady point; coefficients from bottom_coefficients):
        motor   δB_m = m (δΩ − δω_s) + (q/Q_nom) δQ
        rotor   J_r λ δΩ = δB_m − δB_c                         (rotor=False: J_r = 0)
        bit     δB_c = b1 δh,  δG_b = a1 δh,  δh = (2π/Ω) δu − (h/Ω) δΩ
        axial   δT_e(L) = −δG_b = Z_in(λ) δu
        fluid   δQ = −k_p δB_m / Z_f(λ)
    Eliminating: δh = −(h/Ω) Z_in/(Z_in + K_b) δΩ, so δB_c = c δΩ with
        c = −(b1 h/Ω) Z_in/(Z_in + K_b),
    the motor droop becomes m_e = m Z_f/(Z_f + k_p q/Q_nom), and
        Y = m_e (c + J_r λ) / (m_e − c − J_r λ).
    Quasi-static (λ → 0, no fluid): Y = m c/(m − c).

    Defaults: the complete linear model (axial "string", fluid "lines").
    axial: "invariant" — the incoming axial invariant C_a = T_e − Z_a u held, Z_in = Z_a of the
           BHA (the solver's instantaneous bit closure; valid for times short against the axial
           round trip, ≈ 0.8 s, so NOT at the torsional period — kept as the reference case);
           "string" — Z_in(λ) of the whole axial string with the drum on top;
           "rop" — u held (Z_in = ∞, the 'fixed ROP' estimate of MODEL.md §11);
           "wob" — G_b held (Z_in = 0, the λ → 0 limit of the drum-topped string).
    fluid: "none" (δQ = 0, the pump fixes the flow: exact for λ → 0), "pressure" (against R_b
           alone), "lumped", "lines" — see fluid_impedance.
    """
    lam = np.asarray(omega_complex, dtype=complex)
    co = bottom_coefficients(steady)
    u_l, t_l = _axial_pair(steady, lam, axial)
    c = -(co.bit_b1 * co.depth_of_cut / co.bit_speed) * t_l / (t_l + co.bit_axial_damping * u_l)
    m = co.motor_speed_slope
    if fluid == "none":
        m_e = m + 0j * lam
    else:
        zf = fluid_impedance(steady, lam, fluid, friction)
        m_e = m * zf / (zf + co.pressure_slope * co.motor_flow_slope / co.rated_flow)
    jr = co.rotor_inertia if rotor else 0.0
    y = m_e * (c + jr * lam) / (m_e - c - jr * lam)
    return y if np.ndim(omega_complex) else complex(y)


def bottom_linear_system(steady, lam, axial="string", fluid="lines", rotor=True, friction=True):
    """The linearised bottom as a matrix: unknowns x = (a_ax, c_p, c_a, δΩ, δB_m, δB_c, δh, δQ)
    (a_ax, c_p, c_a the amplitudes of the axial, pipe and annulus states at the bit), equations

        δB_m − m δΩ − (q/Q_nom) δQ = −m δω_s          motor
        J_r λ δΩ − δB_m + δB_c = 0                     rotor
        δB_c − b1 δh = 0                               bit torque
        δh − (2π/Ω) u_L a_ax + (h/Ω) δΩ = 0            depth of cut
        T_L a_ax + a1 δh = 0                           WOB: δT_e(L) = −δG_b
        Q_iL c_p − δQ = 0                              pipe flow at the bit
        Q_oL c_a + δQ = 0                              annulus flow (downward) = −δQ
        p_iL c_p − p_oL c_a − R_b δQ − k_p δB_m = 0    the jump through motor + nozzle

    Returns (A, b_per_unit_ωs) of shapes (..., 8, 8), (8,): A x = b δω_s. Used for the coupled
    determinant and as an independent check of the closed form of bit_boundary_impedance.
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=complex))
    co = bottom_coefficients(steady)
    u_l, t_l = _axial_pair(steady, lam, axial)
    one = np.ones(lam.shape, dtype=complex)
    if fluid == "lines":
        pi, qi, po, qo = fluid_bottom_states(steady, lam, friction)
    elif fluid == "none":
        pi, qi, po, qo = one, 0 * one, 0 * one, one            # δQ = 0
    elif fluid == "pressure":
        pi, qi, po, qo = 0 * one, one, 0 * one, one            # δp_i = δp_o = 0
    elif fluid == "lumped":
        zp = fluid_impedance(steady, lam, "lumped", friction) - co.nozzle_motor_resistance
        pi, qi, po, qo = -zp, one, 0 * one, one
    else:
        raise ValueError(f"fluid {fluid!r}")
    n = lam.size
    A = np.zeros((n, 8, 8), dtype=complex)
    m, qq = co.motor_speed_slope, co.motor_flow_slope / co.rated_flow
    jr = co.rotor_inertia if rotor else 0.0
    IAX, ICP, ICA, IOM, IBM, IBC, IH, IQ = range(8)
    A[:, 0, IBM] = 1.0
    A[:, 0, IOM] = -m
    A[:, 0, IQ] = -qq
    A[:, 1, IOM] = jr * lam
    A[:, 1, IBM] = -1.0
    A[:, 1, IBC] = 1.0
    A[:, 2, IBC] = 1.0
    A[:, 2, IH] = -co.bit_b1
    A[:, 3, IH] = 1.0
    A[:, 3, IAX] = -(TWO_PI / co.bit_speed) * u_l
    A[:, 3, IOM] = co.depth_of_cut / co.bit_speed
    A[:, 4, IAX] = t_l
    A[:, 4, IH] = co.bit_a1
    A[:, 5, ICP] = qi
    A[:, 5, IQ] = -1.0
    A[:, 6, ICA] = qo
    A[:, 6, IQ] = 1.0
    A[:, 7, ICP] = pi
    A[:, 7, ICA] = -po
    A[:, 7, IQ] = -co.nozzle_motor_resistance
    A[:, 7, IBM] = -co.pressure_slope
    b = np.zeros(8, dtype=complex)
    b[0] = -m
    return A, b


def coupled_determinant(steady, lam, axial="string", fluid="lines", rotor=True, friction=True,
                        top="fixed"):
    """det of the 9×9 system torsion + bottom (entire in λ): the first row is the torsional
    bottom condition B_L a_t + δB_m = 0 with the stator speed ω_L a_t, the others
    bottom_linear_system with δω_s = ω_L a_t moved to the left. Rows are scaled by constants
    (which leaves the zeros unchanged)."""
    lam_arr = np.atleast_1d(np.asarray(lam, dtype=complex))
    secs = string_sections(steady, "torsion")
    start = (0.0, 1.0) if top == "fixed" else (1.0, 0.0)
    w_l, b_l = propagate(lam_arr, secs, *start)
    A, b = bottom_linear_system(steady, lam_arr, axial, fluid, rotor, friction)
    n = lam_arr.size
    M = np.zeros((n, 9, 9), dtype=complex)
    M[:, 1:, 1:] = A
    M[:, 1:, 0] = -b[None, :] * w_l[:, None]
    M[:, 0, 0] = b_l
    M[:, 0, 5] = 1.0     # δB_m is unknown index 4 of the bottom system → 5 here
    co = bottom_coefficients(steady)
    scale = np.array([1.0 / co.motor_torque, 1.0 / co.motor_torque, 1.0 / co.motor_torque,
                      1.0 / co.motor_torque, 1.0 / co.depth_of_cut, 1.0 / co.wob, 1.0 / co.rated_flow,
                      1.0 / co.rated_flow, 1.0 / (co.nozzle_motor_resistance * co.rated_flow)])
    M *= scale[None, :, None]
    d = np.linalg.det(M)
    return d if np.ndim(lam) else complex(d[0])


def coupled_roots(steady, sigma_range=(-3.0, 1.0), omega_range=(0.2, 8.0), axial="string",
                  fluid="lines", rotor=True, friction=True, n_sigma=81, n_omega=781):
    """All eigenvalues of the coupled torsion + bottom (+ axial string, + mud) system in a box of
    the complex plane: local minima of |det| on a grid, refined by the complex secant."""
    return _grid_roots(lambda z: coupled_determinant(steady, z, axial, fluid, rotor, friction),
                       sigma_range, omega_range, n_sigma, n_omega)
