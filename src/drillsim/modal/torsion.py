"""Free response of the torsional string: natural modes for the free and fixed bottoms and,
by continuation, with the linearised motor + bit at the bottom."""

from __future__ import annotations

import numpy as np

from drillsim.modal.bit_boundary import bit_boundary_impedance
from drillsim.modal.common import _steady
from drillsim.modal.results import Modes
from drillsim.modal.roots import _continue_root
from drillsim.modal.string_transfer import natural_modes, propagate, string_sections


def torsional_modes(sc_or_steady, n_modes=3, bottom="free", top="fixed", axial="string",
                    fluid="lines", rotor=True) -> Modes:
    """Natural modes of the torsional string.

    Top "fixed" (rotary table δω(0) = 0, the paper's eq. 32) or "free". Bottom:
      "free"   δB(L) = 0: the motor housing carries no torque perturbation; the BHA is part of
               the string (its inertia is the tip inertia of the quarter wave);
      "fixed"  δω(L) = 0;
      "motor"  δB(L) = −Y(λ) δω(L) with the linearised PDM + bit (bit_boundary_impedance with
               the axial, fluid and rotor options given): complex roots, by continuation from the
               free-bottom roots.
    Characteristic function (state (ω, B), propagated from the top): with (ω_L, B_L) from
    (0, 1) (fixed top) or (1, 0) (free top), D = B_L (free), ω_L (fixed), B_L + Y ω_L (motor).
    """
    secs = string_sections(sc_or_steady, "torsion")
    if top not in ("fixed", "free"):
        raise ValueError(f"top {top!r}")
    start = (0.0, 1.0) if top == "fixed" else (1.0, 0.0)
    if bottom in ("free", "fixed"):
        return natural_modes(secs, n_modes, top, bottom,
                             description=f"torsion, top {top}, bottom {bottom}")
    if bottom != "motor":
        raise ValueError(f"bottom {bottom!r}: 'free', 'fixed' or 'motor'")
    steady = _steady(sc_or_steady)
    free = torsional_modes(steady, n_modes, "free", top)
    out = []
    for lam0 in free.eigenvalues:
        out.append(_continue_root(lambda lam, t: _torsion_motor_d(lam, steady, secs, start, axial,
                                                                  fluid, rotor, t), lam0))
    return Modes(np.array(out), f"torsion, top {top}, bottom motor (axial {axial}, fluid {fluid})")


def _torsion_motor_d(lam, steady, secs, start, axial, fluid, rotor, t=1.0):
    v, f = propagate(lam, secs, *start)
    y = bit_boundary_impedance(steady, lam, axial=axial, fluid=fluid, rotor=rotor)
    return f + t * y * v
