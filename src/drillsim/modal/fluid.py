"""The mud in pipe and annulus as transmission lines: uniform fluid sections with the friction
slope of the steady flow, their transfer matrices, the impedance the motor sees, and the
natural modes of the mud loop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drillsim.modal.bottom_laws import bottom_coefficients
from drillsim.modal.common import _runs, _steady
from drillsim.modal.results import Modes
from drillsim.modal.roots import _grid_roots, _real_part_of_lossless, _scan_real_axis
from drillsim.physics.rheology import hb_pressure_gradient_dv
from drillsim.solver import layout as L


@dataclass
class FluidSection:
    length: float
    area: float
    density: float
    speed: float
    resistance: float   # r = (dp_loss/dv)/A, Pa·s/m⁴


def fluid_sections(steady, friction=True):
    """Uniform sections of (pipe, annulus) from the model's cells, averaged over each run of
    equal geometry; the friction slope from the steady flow (rheology.hb_pressure_gradient_dv)."""
    model = steady.model
    cells, params = model.cells, model.params
    prof = steady.profiles
    n = model.n_cells
    tau, kk, nn = params[L.P_TAUY], params[L.P_K], params[L.P_N]
    out = {}
    for kind in ("pipe", "annulus"):
        if kind == "pipe":
            keys = [(cells[L.C_ID, j], cells[L.C_CI, j]) for j in range(n)]
            area = cells[L.C_AI0]
            speed = cells[L.C_CI]
            rho = prof["pipe_density_kg_m3"]
            vel = prof["pipe_velocity_m_s"]
            dhyd = cells[L.C_ID]
            alpha = 0.0
        else:
            keys = [(cells[L.C_OD, j], cells[L.C_HOLE, j], cells[L.C_CO, j]) for j in range(n)]
            area = cells[L.C_AO0]
            speed = cells[L.C_CO]
            rho = prof["annulus_density_kg_m3"]
            vel = prof["annulus_velocity_m_s"]
            dhyd = cells[L.C_HOLE] - cells[L.C_OD]
            alpha = 1.0
        secs = []
        for i0, i1 in _runs(keys):
            ds = cells[L.C_DS, i0:i1]
            ln = float(ds.sum())
            r = 0.0
            if friction:
                dpdv = np.array([hb_pressure_gradient_dv(float(vel[j]), float(rho[j]), tau, kk, nn,
                                                         float(dhyd[j]), alpha) for j in range(i0, i1)])
                r = float(np.sum(dpdv / area[i0:i1] * ds) / ln)
            secs.append(FluidSection(ln, float(area[i0]), float(np.sum(rho[i0:i1] * ds) / ln),
                                   float(speed[i0]), r))
        out[kind] = secs
    return out["pipe"], out["annulus"]


def propagate_fluid(lam, sections, p0, q0):
    lam = np.asarray(lam, dtype=complex)
    p = np.broadcast_to(np.asarray(p0, dtype=complex), lam.shape).copy()
    q = np.broadcast_to(np.asarray(q0, dtype=complex), lam.shape).copy()
    for sec in sections:
        z = lam * sec.density / sec.area + sec.resistance
        y = lam * sec.area / (sec.density * sec.speed ** 2)
        g = np.sqrt(z * y) * sec.length
        ch = np.cosh(g)
        # Z_c sinh(g) and sinh(g)/Z_c, written branch-free: sinh(g)/g is even in g
        shc = np.where(np.abs(g) > 1e-8, np.sinh(g) / np.where(g == 0, 1, g), 1.0 + g * g / 6.0)
        zc_sh = z * sec.length * shc           # Z_c sinh g = z ℓ sinh(g)/g
        sh_zc = y * sec.length * shc           # sinh g / Z_c = y ℓ sinh(g)/g
        p, q = ch * p - zc_sh * q, -sh_zc * p + ch * q
    return p, q


def fluid_bottom_states(steady, lam, friction=True):
    """(p_iL, Q_iL) of the pipe from its top (p, Q) = (1, 0) (the pump fixes Q) and
    (p_oL, Q_oL) of the annulus from its top (0, 1) (the wellhead fixes p), Q_o downward."""
    pipe, ann = fluid_sections(steady, friction)
    pi, qi = propagate_fluid(lam, pipe, 1.0, 0.0)
    po, qo = propagate_fluid(lam, ann, 0.0, 1.0)
    return pi, qi, po, qo


def fluid_impedance(steady, lam, model="lines", friction=True):
    """Z_f(λ) = δ(p_i(L) − p_o(L))/δQ seen by the motor with the nozzle, the impedance the
    motor's pressure slope k_p works against: δQ = −k_p δB_m / Z_f.

    "lines":    Z_f = R_b + Z_pipe + Z_ann, Z_pipe = −p_iL/Q_iL (pump end closed),
                Z_ann = −p_oL/Q_oL (wellhead open), transmission lines above;
    "lumped":   the first two terms of the low-frequency expansion,
                Z_pipe ≈ 1/(λC_p) + ∫ (r + λρ/A) (C(s)/C_p)² ds,  Z_ann ≈ Σ (r + λρ/A) ℓ,
                C(s) = ∫_0^s A/(ρc²) the pipe's compliance above s, C_p = C(L) (at low
                frequency the flow through s is the compression flow of the mud above it:
                for a uniform pipe 1/(λC) + (rL + λρL/A)/3);
    "pressure": Z_f = R_b, the pipe and annulus as stiff reservoirs (fixed pressures);
    "none":     Z_f = ∞ (δQ = 0), the exact λ → 0 limit: the pump fixes the flow.
    """
    lam = np.asarray(lam, dtype=complex)
    rb = bottom_coefficients(steady).nozzle_motor_resistance
    if model == "none":
        return np.full(lam.shape, np.inf + 0j)
    if model == "pressure":
        return np.full(lam.shape, rb + 0j)
    if model == "lines":
        pi, qi, po, qo = fluid_bottom_states(steady, lam, friction)
        return rb - pi / qi - po / qo
    if model == "lumped":
        pipe, ann = fluid_sections(steady, friction)
        c_p = sum(s.area * s.length / (s.density * s.speed ** 2) for s in pipe)
        z_p = 1.0 / (lam * c_p)
        c_above = 0.0
        for s in pipe:
            dc = s.area * s.length / (s.density * s.speed ** 2)
            weight = ((c_above + dc) ** 3 - c_above ** 3) / (3.0 * dc * c_p ** 2) * s.length
            z_p = z_p + (s.resistance + lam * s.density / s.area) * weight
            c_above += dc
        z_a = sum((s.resistance + lam * s.density / s.area) * s.length for s in ann)
        return rb + z_p + z_a
    raise ValueError(f"fluid model {model!r}")


def fluid_modes(sc_or_steady, n_modes=3, bottom="nozzle", friction=True, motor=False) -> Modes:
    """Natural modes of the mud: pipe (pump end, δQ = 0) + annulus (wellhead, δp = 0) joined at
    the bit through the linearised motor + nozzle resistance.

    With pipe amplitude a and annulus amplitude b (states from fluid_bottom_states), the bottom
    conditions Q_iL a + Q_oL b = 0 and p_iL a − p_oL b = R Q_iL a give

        D(λ) = −Q_iL p_oL − Q_oL p_iL + R Q_iL Q_oL.

    bottom "nozzle": R = R_b (B_m held; with motor=True R = R_b + k_p ∂B_m/∂Q with the rotor
    and bit following quasi-statically at fixed stator speed, see bottom_coefficients);
    "open": R = 0 (one line, closed at the pump, open at the wellhead);
    "closed": R → ∞, D = Q_iL Q_oL (the pipe closed–closed and the annulus open–closed).
    friction=False makes the open and closed cases lossless (real-axis scan).
    """
    steady = _steady(sc_or_steady)
    pipe, ann = fluid_sections(steady, friction)
    travel = sum(s.length / s.speed for s in pipe) + sum(s.length / s.speed for s in ann)
    co = bottom_coefficients(steady)
    r = co.nozzle_motor_resistance
    if motor:
        r = r + co.pressure_slope * co.motor_flow_slope_quasistatic

    def det(lam):
        pi, qi, po, qo = fluid_bottom_states(steady, lam, friction)
        if bottom == "closed":
            return qi * qo
        rr = 0.0 if bottom == "open" else r
        return -qi * po - qo * pi + rr * qi * qo

    if bottom not in ("nozzle", "open", "closed"):
        raise ValueError(f"bottom {bottom!r}")
    if not friction and bottom in ("open", "closed"):
        om = _scan_real_axis(lambda w: _real_part_of_lossless(det(1j * w)),
                             (n_modes + 1) * math.pi / travel * 4, n_modes, math.pi / travel / 400.0)
        return Modes(1j * om, f"fluid, bottom {bottom}, lossless")
    w_max = (n_modes + 2) * 2 * math.pi / travel * 2
    roots = _grid_roots(det, (-3.0, 0.5), (0.1, w_max), 71, 401)
    what = f"fluid, bottom {bottom}" + (f" R = {r:.4g} Pa·s/m³" if bottom == "nozzle" else "")
    return Modes(roots[:n_modes], what + (", friction" if friction else ", lossless"))
