"""Free response of the axial string (state (u, T_e) propagated from the drum): natural modes
for the clamped, free and bit-damper bottoms, and the string's state at the bit."""

from __future__ import annotations

import math

import numpy as np

from drillsim.modal.bottom_laws import bottom_coefficients
from drillsim.modal.common import _model, _steady
from drillsim.modal.results import Modes
from drillsim.modal.roots import _grid_roots
from drillsim.modal.string_transfer import natural_modes, propagate, string_sections


def axial_modes(sc_or_steady, n_modes=3, top="drum", bottom="clamped") -> Modes:
    """Natural modes of the axial string (state (u, T_e) from the top).

    Top "drum": δT_e(0) = M_w λ δu(0), M_w = J_w/r_w² (the brake holds a force, so the top is
    free with the drum's equivalent mass); "fixed" δu(0) = 0; "free" δT_e(0) = 0.
    Bottom "clamped" δu(L) = 0, "free" δT_e(L) = 0, "bit": the bit law at fixed bit speed as a
    dashpot, δT_e(L) = −K_b δu(L), K_b = ∂G_b/∂u|_Ω = 2π a1/Ω (needs the steady point; complex
    roots).
    D = u_L (clamped), T_e,L (free), T_e,L + K_b u_L (bit).
    """
    model = _model(sc_or_steady)
    secs = string_sections(sc_or_steady, "axial")
    dw = model.scenario["drawworks"]
    m_w = dw["drum_inertia"] / dw["drum_radius"] ** 2
    travel = sum(s.length / s.speed for s in secs)

    def start(lam):
        if top == "drum":
            return 1.0, m_w * lam
        if top == "fixed":
            return 0.0, 1.0
        if top == "free":
            return 1.0, 0.0
        raise ValueError(f"top {top!r}: 'drum', 'fixed' or 'free'")

    def state(lam):
        lam = np.asarray(lam, dtype=complex)
        v0, f0 = start(lam)
        return propagate(lam, secs, v0, f0)

    if bottom in ("clamped", "free"):
        return natural_modes(secs, n_modes, "mass" if top == "drum" else top,
                             "fixed" if bottom == "clamped" else "free", top_mass=m_w,
                             description=f"axial, top {top}, bottom {bottom}")
    if bottom != "bit":
        raise ValueError(f"bottom {bottom!r}: 'clamped', 'free' or 'bit'")
    kb = bottom_coefficients(_steady(sc_or_steady)).bit_axial_damping

    def det(lam):
        v, f = state(lam)
        return f + kb * v
    w_max = (n_modes + 1.5) * math.pi / travel
    roots = _grid_roots(det, (-8.0, 1.0), (0.2, w_max), 91, 401)
    return Modes(roots[:n_modes], f"axial, top {top}, bottom bit damper K_b = {kb:.4g} N·s/m")


def axial_input_impedance(steady, lam, top="drum"):
    """(u_L, T_L): the axial string's state at the bit for the top condition, so that
    δT_e(L) = Z_in δu(L) with Z_in = T_L/u_L (returned as the pair to avoid the poles)."""
    model = steady.model
    secs = string_sections(steady, "axial")
    dw = model.scenario["drawworks"]
    m_w = dw["drum_inertia"] / dw["drum_radius"] ** 2
    lam = np.asarray(lam, dtype=complex)
    if top == "drum":
        return propagate(lam, secs, 1.0, m_w * lam)
    if top == "fixed":
        return propagate(lam, secs, 0.0, 1.0)
    return propagate(lam, secs, 1.0, 0.0)
