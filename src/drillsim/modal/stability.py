"""Linear stability of the first torsional mode against the linearised bottom
(torsional_stability) and the modal inertia of the free mode behind its energy estimate."""

from __future__ import annotations

import numpy as np

from drillsim.modal.bit_boundary import bit_boundary_impedance, coupled_determinant
from drillsim.modal.common import _steady
from drillsim.modal.results import StabilityResult
from drillsim.modal.roots import _continue_root, _scalar, _secant
from drillsim.modal.string_transfer import string_sections
from drillsim.modal.torsion import _torsion_motor_d, torsional_modes


def modal_inertia(sc_or_steady, omega0, top="fixed", n_per_section=4000):
    """J* = ∫ρI_p φ(s)² ds / φ(L)², φ the angular-velocity shape of the free-bottom mode at ω0
    (real for the lossless string). With it, a small bottom admittance Y shifts the eigenvalue by
    δλ ≈ −Y(iω0)/(2J*) (energy balance: the string's energy ½J*|δω_L|² decays at the boundary
    power Re Y |δω_L|²/2)."""
    secs = string_sections(sc_or_steady, "torsion")
    v, f = (0.0, 1.0) if top == "fixed" else (1.0, 0.0)
    v = complex(v)
    f = complex(f)
    lam = 1j * omega0
    total = 0.0
    for sec in secs:
        x = np.linspace(0.0, sec.length, n_per_section + 1)
        gam = lam * x / sec.speed
        vx = np.cosh(gam) * v + np.sinh(gam) / sec.impedance * f
        phi2 = np.abs(vx) ** 2
        total += sec.m * float(np.sum(0.5 * (phi2[1:] + phi2[:-1]) * np.diff(x)))
        g = lam * sec.length / sec.speed
        v, f = np.cosh(g) * v + np.sinh(g) / sec.impedance * f, sec.impedance * np.sinh(g) * v + np.cosh(g) * f
    return total / abs(v) ** 2


def torsional_stability(steady, axial="string", fluid="lines", rotor=True, friction=True,
                        top="fixed") -> StabilityResult:
    """Complex eigenfrequency of the first torsional mode: string with δω(0) = 0 at the rotary
    table and δB(L) = −Y(λ) δω(L) at the motor (bit_boundary_impedance), i.e. the root of

        D(λ) = B_L(λ) + Y(λ) ω_L(λ),   (ω_L, B_L) propagated from (0, 1) at the top,

    followed by continuation D = B_L + tY ω_L, t: 0 → 1, from the free-bottom root iω_0, then
    polished on the entire coupled determinant. Returns λ = σ + iω_d (σ > 0: growth), the period
    2π/ω_d, and the first-order energy estimate σ ≈ −Re Y(iω_0)/(2J*).
    """
    steady = _steady(steady)
    secs = string_sections(steady, "torsion")
    start = (0.0, 1.0) if top == "fixed" else (1.0, 0.0)
    lam0 = complex(torsional_modes(steady, 1, "free", top).eigenvalues[0])

    def d_t(lam, t):
        return _torsion_motor_d(lam, steady, secs, start, axial, fluid, rotor, t)
    lam = _continue_root(d_t, lam0)
    # polish on the pole-free determinant (the same zero)
    lam = _secant(_scalar(lambda z: coupled_determinant(steady, z, axial, fluid, rotor, friction, top)),
                  lam, lam * (1 + 1e-6) + 1e-6j)
    y_root = complex(bit_boundary_impedance(steady, lam, axial, fluid, rotor, friction))
    y0 = complex(bit_boundary_impedance(steady, lam0, axial, fluid, rotor, friction))
    jstar = modal_inertia(steady, lam0.imag, top)
    return StabilityResult(eigenvalue=lam, free_eigenvalue=lam0, admittance=y_root,
                           admittance_at_free=y0, modal_inertia=jstar,
                           sigma_estimate=-y0.real / (2.0 * jstar),
                           options={"axial": axial, "fluid": fluid, "rotor": rotor})
