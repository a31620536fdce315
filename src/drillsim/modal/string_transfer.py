"""Uniform string sections (torsion and axial) from the geometry and the steel, their
transfer matrices, and the undamped modes of a chain of sections between lossless ends."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drillsim.modal.common import _model, _runs
from drillsim.modal.results import Modes
from drillsim.modal.roots import _real_part_of_lossless, _scan_real_axis


@dataclass
class Section:
    """A uniform string section: length ℓ, mass per length m, stiffness k (m ∂v/∂t = ∂F/∂s,
    ∂F/∂t = k ∂v/∂s)."""
    length: float
    m: float
    k: float

    @property
    def speed(self):
        return math.sqrt(self.k / self.m)

    @property
    def impedance(self):
        return math.sqrt(self.k * self.m)


def string_sections(sc_or_steady, field: str) -> list:
    """Uniform sections of the string from the surface to the bit, from the geometry and the
    steel: torsion (m, k) = (ρ I_p, G I_p), G = E/(2(1 + ν)); axial (ρ A*, E A*)."""
    model = _model(sc_or_steady)
    well = model.well
    steel = model.scenario["steel"]
    rho, e, nu = steel["density"], steel["youngs_modulus"], steel["poisson_ratio"]
    g = e / (2.0 * (1.0 + nu))
    keys = list(zip(well.pipe_od.tolist(), well.pipe_id.tolist()))
    out = []
    for i0, i1 in _runs(keys):
        od, idi = keys[i0]
        length = float(np.sum(well.cell_length[i0:i1]))
        if field == "torsion":
            ip = math.pi / 32.0 * (od ** 4 - idi ** 4)
            out.append(Section(length, rho * ip, g * ip))
        elif field == "axial":
            a = math.pi / 4.0 * (od ** 2 - idi ** 2)
            out.append(Section(length, rho * a, e * a))
        else:
            raise ValueError(f"field {field!r}: 'torsion' or 'axial'")
    return out


def propagate(lam, sections, v0, f0):
    """(v, F) at the bottom of the chain of sections, from (v0, F0) at the top; λ array-like."""
    lam = np.asarray(lam, dtype=complex)
    v = np.broadcast_to(np.asarray(v0, dtype=complex), lam.shape).copy()
    f = np.broadcast_to(np.asarray(f0, dtype=complex), lam.shape).copy()
    for sec in sections:
        gam = lam * sec.length / sec.speed
        ch, sh = np.cosh(gam), np.sinh(gam)
        z = sec.impedance
        v, f = ch * v + sh / z * f, z * sh * v + ch * f
    return v, f


def natural_modes(sections, n_modes=3, top="fixed", bottom="free", top_mass=0.0, bottom_mass=0.0,
                  description="") -> Modes:
    """Undamped modes of a chain of uniform sections (v, F) between lossless end conditions.

    top:    "fixed" v(0) = 0 → start (0, 1);  "free" F(0) = 0 → (1, 0);
            "mass" a rigid mass M_t on top, M_t λ v(0) = F(0) → (1, M_t λ) (the drum);
    bottom: "fixed" D = v_L;  "free" D = F_L;  "mass" a rigid mass M_b below the last section,
            M_b λ v_L = −F_L → D = F_L + M_b λ v_L.
    Roots of D(iω) (real or purely imaginary on the axis) by a fine scan and brentq.
    """
    travel = sum(s.length / s.speed for s in sections)

    def fun(w):
        lam = 1j * np.asarray(w, dtype=float)
        if top == "fixed":
            v0, f0 = 0.0, 1.0
        elif top == "free":
            v0, f0 = 1.0, 0.0
        elif top == "mass":
            v0, f0 = 1.0, top_mass * lam
        else:
            raise ValueError(f"top {top!r}: 'fixed', 'free' or 'mass'")
        v, f = propagate(lam, sections, v0, f0)
        if bottom == "fixed":
            d = v
        elif bottom == "free":
            d = f
        elif bottom == "mass":
            d = f + bottom_mass * lam * v
        else:
            raise ValueError(f"bottom {bottom!r}: 'fixed', 'free' or 'mass'")
        return _real_part_of_lossless(d)

    om = _scan_real_axis(fun, (n_modes + 1) * math.pi / travel, n_modes, math.pi / travel / 200.0)
    return Modes(1j * om, description or f"chain, top {top}, bottom {bottom}")
