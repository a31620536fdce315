"""Modal analysis independent of the finite-volume solver: natural periods of the axial,
torsional and fluid systems from the geometry and boundary conditions, and the linear stability
of the torsional string against the linearised bit/motor boundary (MODEL.md §3–§8, §11).

Plain numpy/scipy, Python-side (not a hot loop). Nothing here calls the scheme; the steady
operating point (drillsim.steady) only supplies the point to linearise about.

Conventions
-----------
Perturbations go as e^{λt}, λ = σ + iω_d (complex frequency, 1/s). σ = Re λ is the growth
rate: σ > 0 grows, σ < 0 decays. The period is T = 2π/Im λ. For the undamped (lossless, energy
conserving) boundary conditions the roots lie on the imaginary axis and are found by a fine scan
of D(iω) on the real ω axis with brentq on each sign change; otherwise by a grid search of
|D(λ)| in the complex plane refined with a complex secant iteration (or by continuation from the
undamped root).

Uniform sections (transfer matrices)
------------------------------------
String, torsion (ω, B) and axial (u, T_e): a flow-like v and a force-like F with

    m ∂v/∂t = ∂F/∂s,   ∂F/∂t = k ∂v/∂s        torsion m = ρI_p, k = GI_p;  axial m = ρA*, k = EA*

(the vertical well has no Coulomb friction, f_n = 0; the pressure terms of the axial equation
and the Poisson coupling to the mud are left out). Speed c = sqrt(k/m), impedance Z = sqrt(mk)
= mc. Over a section of length ℓ, with γ = λℓ/c,

    [v(ℓ)]   [ cosh γ      sinh γ / Z ] [v(0)]        at λ = iω:  [ cos kℓ     i sin kℓ / Z ]
    [F(ℓ)] = [ Z sinh γ    cosh γ     ] [F(0)]                    [ i Z sin kℓ  cos kℓ      ]

Mud, pipe (k = i) and annulus (k = o), pressure and volume flow (p, Q), Q positive downward,
linearised about the steady flow with the friction slope r = (dp_loss/dv)/A (Pa·s/m⁴):

    ∂p/∂s = −(ρ/A) ∂Q/∂t − r Q,    ∂Q/∂s = −(A/(ρ c_eff²)) ∂p/∂t

series impedance z = λρ/A + r, shunt admittance y = λA/(ρc_eff²), Γ = sqrt(zy), Z_c = sqrt(z/y):

    [p(ℓ)]   [ cosh Γℓ          −Z_c sinh Γℓ ] [p(0)]
    [Q(ℓ)] = [ −sinh Γℓ / Z_c   cosh Γℓ      ] [Q(0)]

(c_eff the Korteweg speed of the compliant conduit, as the model's cells carry it; the
convective terms, Mach ≈ 0.002, and the pipe–annulus coupling through the wall are left out.)
Sections are joined by continuity of (v, F) or (p, Q) (eq. 29): the matrices multiply.
The entries are entire functions of λ (cosh and sinh/Z_c, Z_c sinh are even in the root), so the
determinants below have no branch cuts.

Left out of the transfer matrices (the solver has them): the mud's forces on the string
(pressure-gradient terms of the axial equation and the pressure part of T_e, i.e. the Poisson
force and the shoulder and end forces, the wall shear τ_pipe), the strain dependence of the
conduit areas, the wall's pipe–annulus compliance and Coulomb friction (zero in a vertical
well). The mud enters only through the motor (δQ̄ against Z_f). These couplings are NOT small
for the first torsional mode: the coupled lines below (coupled_line_system) include them all
and find the nearly neutral root of torsional_stability (σ = +0.002 1/s at 37 kN) replaced by a
growing/decaying pair (3.04 s, σ = +0.100; 3.27 s, σ = −0.102), which the solver reproduces.

The coupled lines (coupled_line_system, line_modes, coupled_line_stability, energy_bounds)
-----------------------------------------------------------------------------------------
The whole linear system along the string — mud in pipe and annulus (acoustic, friction
linearised about the steady flow, wall compliance), the axial string with the mud's pressure
forces (Poisson force and shoulder/end forces, fluid wall shear) and the strain in the conduit
areas, the torsional string, and the bit/PDM/nozzle/drum boundaries above — on a staggered,
energy-conserving finite-difference grid (h = 10 … 2.5 m; second order, eigenvalues by sparse
shift-invert Arnoldi, extrapolated to h → 0). It is independent of the finite-volume scheme. With
all couplings off it reproduces torsional_stability to 4e-6 1/s.

Boundary conditions as impedances
---------------------------------
top    torsion: rotary table speed prescribed, δω(0) = 0 ("fixed"), or "free" δB(0) = 0.
       axial: the drum J_w d(u(0)/r_w)/dt = r_w T_e(0) − B_w with the brake torque B_w following
       its control (it holds a force, not a position): δT_e(0) = M_w λ δu(0), M_w = J_w/r_w²
       ("drum"); or "fixed" δu(0) = 0, "free" δT_e(0) = 0.
       mud: the pump fixes the volume flow δQ_i(0) = 0; the wellhead fixes δp_o(0) = 0.
bottom torsion: δB(L) = −Y(λ) δω(L) (Y = 0 free, Y = ∞ fixed, Y from bit_boundary_impedance).
       axial: "clamped" δu(L) = 0, "free" δT_e(L) = 0, "bit" the bit law as a damper at fixed bit
       speed δT_e(L) = −δG_b = −K_b δu(L), K_b = ∂G_b/∂u = 2π a1/Ω.
       mud: continuity δQ_o(L) = −δQ_i(L) and the jump δp_i − δp_o = R_b δQ (+ k_p δB_m), with
       R_b = ∂(ΔP_I + ΔP_h)/∂Q = ξ_d ρ + ρ|Q|/(C_d² A_n²); limits "closed" (R_b → ∞) and
       "open" (R_b = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from drillsim.physics.nozzle import nozzle_pressure_drop_dq
from drillsim.physics.rheology import hb_pressure_gradient_dv
from drillsim.solver import layout as L

TWO_PI = 2.0 * math.pi

__all__ = [
    "Modes", "BottomCoefficients", "StabilityResult",
    "torsional_modes", "axial_modes", "fluid_modes",
    "bottom_coefficients", "bit_boundary_impedance", "bottom_linear_system",
    "coupled_determinant", "coupled_roots", "torsional_stability",
    "LineSystem", "LineModes", "LineStability", "coupled_line_system", "line_modes",
    "line_modes_in_band", "line_torsional_mode", "coupled_line_stability", "energy_bounds",
    "richardson",
]


# ============================================================================ results


@dataclass
class Modes:
    """Eigenvalues λ = σ + iω_d (1/s) of one modal problem, sorted by Im λ (perturbations
    ∝ e^{λt}; σ > 0 grows)."""
    eigenvalues: np.ndarray
    description: str = ""

    @property
    def periods(self) -> np.ndarray:
        """T = 2π / Im λ (s)."""
        return TWO_PI / np.imag(self.eigenvalues)

    @property
    def growth_rates(self) -> np.ndarray:
        """σ = Re λ (1/s), > 0 grows."""
        return np.real(self.eigenvalues)

    @property
    def angular_frequencies(self) -> np.ndarray:
        return np.imag(self.eigenvalues)

    def __str__(self):
        rows = [f"{self.description}:"]
        for lam in self.eigenvalues:
            rows.append(f"  T = {TWO_PI / lam.imag:8.4f} s   sigma = {lam.real:+.5f} 1/s")
        return "\n".join(rows)


# ============================================================================ inputs


def _is_steady(x) -> bool:
    return hasattr(x, "point") and hasattr(x, "model")


def _steady(sc_or_steady):
    if _is_steady(sc_or_steady):
        return sc_or_steady
    from drillsim.steady import steady_state
    return steady_state(sc_or_steady)


def _model(sc_or_steady):
    if _is_steady(sc_or_steady):
        return sc_or_steady.model
    from drillsim.solver.model import build_model
    return build_model(sc_or_steady)


def _runs(keys):
    """Index ranges [(i0, i1)) of consecutive equal keys."""
    out = []
    i0 = 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[i0]:
            out.append((i0, i))
            i0 = i
    return out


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


# ============================================================================ root finding


def _scan_real_axis(fun, omega_max, n_modes, d_omega, omega_min=None):
    """Positive roots ω of a real function fun(ω) (vectorised): fine scan + brentq."""
    omega_min = d_omega * 1e-3 if omega_min is None else omega_min
    roots = []
    lo = omega_min
    while len(roots) < n_modes and lo < 50.0 * omega_max:
        grid = np.arange(lo, lo + omega_max, d_omega)
        vals = fun(grid)
        s = np.sign(vals)
        idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
        for i in idx:
            r = optimize.brentq(lambda w: float(fun(np.array([w]))[0]), grid[i], grid[i + 1],
                                xtol=1e-14, rtol=1e-14)
            if not roots or abs(r - roots[-1]) > 1e-9:
                roots.append(r)
            if len(roots) >= n_modes:
                break
        lo = grid[-1]
    return np.array(roots[:n_modes])


def _real_part_of_lossless(d):
    """D(iω) of a lossless problem is real or purely imaginary: return the non-trivial part."""
    return np.real(d) + np.imag(d)


def _secant(fun, z0, z1=None, tol=1e-13, maxiter=200):
    """Complex secant iteration on a scalar function fun(λ) (λ complex)."""
    z1 = z0 * (1.0 + 1e-6) + 1e-6 if z1 is None else z1
    f0, f1 = fun(z0), fun(z1)
    for _ in range(maxiter):
        if f1 == f0:
            break
        z2 = z1 - f1 * (z1 - z0) / (f1 - f0)
        z0, f0 = z1, f1
        z1, f1 = z2, fun(z2)
        if abs(z1 - z0) <= tol * max(abs(z1), 1.0):
            return z1
    # fall back on a 2-d real solve
    sol = optimize.root(lambda x: [fun(complex(*x)).real, fun(complex(*x)).imag], [z1.real, z1.imag],
                        method="hybr", options={"xtol": 1e-13})
    return complex(*sol.x)


def _scalar(fun):
    return lambda z: complex(fun(np.array([z]))[0])


def _grid_roots(det, sigma_range, omega_range, n_sigma=121, n_omega=601, normalise=None):
    """Roots of an entire function det(λ) (vectorised) in the box σ ∈ sigma_range,
    ω ∈ omega_range: local minima of |det| on a grid, refined by the complex secant."""
    sig = np.linspace(*sigma_range, n_sigma)
    om = np.linspace(*omega_range, n_omega)
    lam = sig[:, None] + 1j * om[None, :]
    vals = np.abs(det(lam.ravel())).reshape(lam.shape)
    if normalise is not None:
        vals = vals / np.abs(normalise(lam.ravel())).reshape(lam.shape)
    lv = np.log(vals + 1e-300)
    cand = []
    for i in range(1, n_sigma - 1):
        for j in range(1, n_omega - 1):
            c = lv[i, j]
            nb = lv[i - 1:i + 2, j - 1:j + 2]
            if c <= nb.min() and np.sum(nb == c) == 1:
                cand.append(lam[i, j])
    f = _scalar(det)
    hs = (sig[1] - sig[0]) + 1j * (om[1] - om[0])
    roots = []
    for z in cand:
        r = _secant(f, z, z + 0.3 * hs)
        if not (sigma_range[0] - 0.1 <= r.real <= sigma_range[1] + 0.1
                and omega_range[0] <= r.imag <= omega_range[1]):
            continue
        fr, fn = abs(f(r)), abs(f(r + hs))
        if not fr <= 1e-6 * fn:      # the secant did not land on a zero
            continue
        if all(abs(r - q) > 1e-6 * max(1.0, abs(r)) for q in roots):
            roots.append(r)
    return np.array(sorted(roots, key=lambda z: z.imag))


# ============================================================================ torsion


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


def _continue_root(d_of_t, lam0, steps=20):
    """Follow the root of d(λ, t) from t = 0 (λ0) to t = 1."""
    lam = complex(lam0)
    prev = None
    for t in np.linspace(0.0, 1.0, steps + 1)[1:]:
        guess = lam if prev is None else 2 * lam - prev
        new = _secant(_scalar(lambda z, t=t: d_of_t(z, t)), guess, guess * (1 + 1e-4) + 1e-4j)
        prev, lam = lam, new
    return lam


# ============================================================================ axial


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


# ============================================================================ fluid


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


# ============================================================================ the bit boundary


@dataclass
class BottomCoefficients:
    """Slopes of the bottom laws at the steady operating point (SI)."""
    bit_speed: float                # Ω
    stator_speed: float             # ω_s
    motor_torque: float             # B_m = B_c
    relative_flow: float            # Q̄
    depth_of_cut: float             # h
    rop: float                      # u = hΩ/2π
    wob: float                      # G_b
    motor_speed_slope: float        # m = ∂B_m/∂Δω at fixed Q̄ (N·m·s), eq. 23a inverted
    motor_flow_slope: float         # q = ∂B_m/∂Q̄ at fixed Δω (N·m)
    rotor_inertia: float            # J_r
    bit_a1: float                   # ∂G_b/∂h
    bit_b1: float                   # ∂B_c/∂h
    bit_axial_damping: float        # K_b = ∂G_b/∂u at fixed Ω = 2π a1/Ω (N·s/m)
    bha_axial_impedance: float      # Z_a = ρA*c_a of the BHA (N·s/m)
    bha_torsional_impedance: float  # Z_t = ρI_p c_t of the BHA (N·m·s)
    pressure_slope: float           # k_p (Pa/(N·m))
    rated_flow: float               # Q_nom
    nozzle_motor_resistance: float  # R_b = ∂(ΔP_I + ΔP_h)/∂Q (Pa·s/m³)
    extra: dict = field(default_factory=dict)

    @property
    def bit_torque_slope_rop_fixed(self):
        """∂B_c/∂Ω at fixed ROP: −b1 h/Ω."""
        return -self.bit_b1 * self.depth_of_cut / self.bit_speed

    @property
    def motor_flow_slope_quasistatic(self):
        """δB_m/δQ with ω_s fixed, J_r λ → 0 and the axial invariant fixed:
        δB_m = m δΩ + (q/Q_nom) δQ, δB_m = c δΩ ⇒ δB_m/δQ = (q/Q_nom) c/(c − m)."""
        c = self.bit_torque_slope(self.bha_axial_impedance)
        m = self.motor_speed_slope
        return self.motor_flow_slope / self.rated_flow * c / (c - m)

    def bit_torque_slope(self, z_in):
        """c = ∂B_c/∂Ω with the string's axial impedance z_in at the bit:
        c = −(b1 h/Ω) Z_in/(Z_in + K_b) (Z_in = ∞: ROP fixed; 0: WOB fixed)."""
        return -(self.bit_b1 * self.depth_of_cut / self.bit_speed) * z_in / (z_in + self.bit_axial_damping)


def bottom_coefficients(steady) -> BottomCoefficients:
    """Analytic slopes of the PDM, bit and nozzle laws at the steady point (running motor,
    bit on bottom).

    Motor, eq. 23a inverted, Δω = Ω − ω_s, x = 1 − Δω/(Q̄Ω_I):
        B_m = Q̄ B_max x^{1/β}
        m = ∂B_m/∂Δω = −(B_max/(βΩ_I)) x^{1/β − 1}
        q = ∂B_m/∂Q̄   = B_max x^{1/β} + (B_max/β) x^{1/β − 1} Δω/(Q̄Ω_I)
    Bit, eq. 27 on the branch that holds: G_b = a1 h + a2, B_c = b1 h + b2, h = 2πu/Ω:
        K_b = ∂G_b/∂u|_Ω = 2π a1/Ω
    Motor + nozzle: R_b = ξ_d ρ + ρ|Q|/(C_d² A_n²).
    """
    p = steady.point
    model = steady.model
    par = model.params
    om = p["bit_speed_rad_s"]
    ws = p["stator_speed_rad_s"]
    bm = p["tob_Nm"]
    qr = p["motor_flow_rel"]
    h = p["depth_of_cut_m"]
    e = p["intrinsic_energy_Pa"]
    if p.get("regime", "running") != "running" or h <= 0.0:
        raise ValueError("the linearisation needs a running motor with the bit on bottom")
    omi, bmax, beta = par[L.P_OMI], par[L.P_BMAX], par[L.P_BETA]
    dw = om - ws
    x = 1.0 - dw / (qr * omi)
    m = -(bmax / (beta * omi)) * x ** (1.0 / beta - 1.0)
    q = bmax * x ** (1.0 / beta) + (bmax / beta) * x ** (1.0 / beta - 1.0) * dw / (qr * omi)
    rb, zeta, kappa, wear, mug = par[L.P_RB], par[L.P_ZETA], par[L.P_KAPPA], par[L.P_WEAR], par[L.P_MUG]
    re = rb * e
    half = 0.5 * rb * rb * e
    if h < wear / kappa:
        a1, b1 = re * (zeta + kappa), half * (1.0 + mug * kappa)
    else:
        a1, b1 = re * zeta, half
    kb = TWO_PI * a1 / om
    cells = model.cells
    last = model.n_cells - 1
    flow = qr * par[L.P_QNOM]
    rho_b = p["mass_flow_kg_s"] / flow
    r_b = par[L.P_XI] * rho_b + nozzle_pressure_drop_dq(flow, rho_b, par[L.P_AN], par[L.P_CD])
    return BottomCoefficients(
        bit_speed=om, stator_speed=ws, motor_torque=bm, relative_flow=qr, depth_of_cut=h,
        rop=p["rop_m_per_s"], wob=p["wob_N"], motor_speed_slope=m, motor_flow_slope=q,
        rotor_inertia=par[L.P_JR], bit_a1=a1, bit_b1=b1, bit_axial_damping=kb,
        bha_axial_impedance=float(cells[L.C_ZA, last]),
        bha_torsional_impedance=float(cells[L.C_ZT, last]),
        pressure_slope=par[L.P_KP], rated_flow=par[L.P_QNOM], nozzle_motor_resistance=r_b,
        extra={"x": x, "relative_speed": dw, "density_at_bit": rho_b})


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


# ============================================================================ stability


@dataclass
class StabilityResult:
    """The first torsional mode with the linearised bottom."""
    eigenvalue: complex
    free_eigenvalue: complex        # the same mode with a free bottom (Y = 0)
    admittance: complex             # Y at the eigenvalue
    admittance_at_free: complex     # Y(iω_0) at the undamped frequency
    modal_inertia: float            # J* = ∫ρI_p φ² ds / φ(L)² of the free mode (kg·m²)
    sigma_estimate: float           # first-order estimate −Re Y(iω_0)/(2 J*)
    options: dict

    @property
    def period(self):
        """2π/Im λ (s); inf for a non-oscillatory (real) root."""
        if abs(self.eigenvalue.imag) < 1e-9:
            return math.inf
        return TWO_PI / self.eigenvalue.imag

    @property
    def growth_rate(self):
        return self.eigenvalue.real

    def __str__(self):
        return (f"T = {self.period:.4f} s, sigma = {self.growth_rate:+.5f} 1/s "
                f"(estimate {self.sigma_estimate:+.5f}; Y(iω0) = {self.admittance_at_free.real:+.2f}"
                f"{self.admittance_at_free.imag:+.2f}i N·m·s; {self.options})")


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


# ============================================================================ the coupled lines


LINE_FIELDS = ("u", "q_i", "q_o", "omega", "eps", "p_i", "p_o", "torque")
BOTTOM_PRESETS = {
    "motor": {"axial": "bit", "fluid": "motor", "torsion": "motor"},
    "passive": {"axial": "clamped", "fluid": "open", "torsion": "free"},
}


@dataclass
class LineSystem:
    """The linearised system along the string as a descriptor system E dx/dt = A x.

    x holds, on a uniform staggered grid of step h (nodes s_n = n h, n = 0..N; centres
    s_c = (c + ½) h, c = 0..N−1): u, Q_i, Q_o, ω at the nodes, ε, p_i, p_o, B at the centres,
    then the bottom unknowns (Ω, B_m, B_c, h, G_b). Algebraic rows (constraints, the bit and the
    motor) have zero rows in E: their eigenvalues are infinite and are discarded.
    """
    E: object                  # scipy.sparse csc (n_x, n_x), scaled
    A: object
    h: float
    n_cells: int
    offsets: dict              # field name → first index (nodes: N + 1 entries, centres: N)
    extra: dict                # bottom unknown name → index
    scale: np.ndarray          # x_physical = scale * x
    energy_blocks: dict        # field group → (E sub-matrix indices) for the energy partition
    options: dict


def _line_properties(steady, h, elastic):
    """Per-centre properties of the uniform grid (sampled from the model's cells) and the
    conduit-area coefficients for the requested wall (elastic or rigid)."""
    from drillsim.physics.conduit import area_coefficients
    model = steady.model
    well, cells, par = model.well, model.cells, model.params
    total = float(well.face_md[-1])
    n = int(round(total / h))
    if abs(n * h - total) > 1e-6 * total:
        raise ValueError(f"h = {h} m does not divide the string length {total} m")
    sc = np.arange(n) * h + 0.5 * h
    j = np.clip(np.searchsorted(well.face_md, sc, side="right") - 1, 0, model.n_cells - 1)
    # every section break must fall on a node of the grid
    for f in well.face_md:
        k = f / h
        if abs(k - round(k)) > 1e-6:
            pj = np.searchsorted(well.face_md, f)
            geo = cells[[L.C_OD, L.C_ID, L.C_HOLE]]
            if 0 < pj < model.n_cells and np.any(geo[:, pj - 1] != geo[:, pj]):
                raise ValueError(f"h = {h} m puts no node on the section break at {f} m")
    steel = model.scenario["steel"]
    coef = area_coefficients(cells[L.C_ID], cells[L.C_OD], cells[L.C_HOLE], well.wall_shear_modulus,
                             steel["youngs_modulus"], steel["poisson_ratio"], elastic=elastic)
    prof = steady.profiles
    tau, kk, nn = par[L.P_TAUY], par[L.P_K], par[L.P_N]
    r_i = np.zeros(model.n_cells)
    r_o = np.zeros(model.n_cells)
    for m in range(model.n_cells):
        r_i[m] = hb_pressure_gradient_dv(float(prof["pipe_velocity_m_s"][m]), float(prof["pipe_density_kg_m3"][m]),
                                         tau, kk, nn, float(cells[L.C_ID, m]), 0.0) / coef[0, m]
        r_o[m] = hb_pressure_gradient_dv(float(prof["annulus_velocity_m_s"][m]), float(prof["annulus_density_kg_m3"][m]),
                                         tau, kk, nn, float(cells[L.C_HOLE, m] - cells[L.C_OD, m]), 1.0) / coef[4, m]
    c = par[L.P_C]
    rho_i = prof["pipe_density_kg_m3"][j]
    rho_o = prof["annulus_density_kg_m3"][j]
    a_i, a_o = coef[0, j], coef[4, j]
    return {
        "n": n, "h": h, "poisson_ratio": par[L.P_NU],
        "m0": cells[L.C_M0, j], "ea": cells[L.C_EA, j], "rip": cells[L.C_RIP, j], "gip": cells[L.C_GIP, j],
        "api": cells[L.C_API, j], "apo": cells[L.C_APO, j],
        "ann_shear_area": (cells[L.C_AHOLE, j] - cells[L.C_APO, j]) * cells[L.C_SPLIT, j],
        "rho_i": rho_i, "rho_o": rho_o, "area_i": a_i, "area_o": a_o,
        # compliance per length (m²/Pa): mud compressibility + wall
        "c_ii": a_i / (rho_i * c * c) + coef[1, j], "c_io": coef[2, j],
        "c_oi": coef[5, j], "c_oo": a_o / (rho_o * c * c) + coef[6, j],
        "a_ieps": coef[3, j], "a_oeps": coef[7, j],
        "r_i": r_i[j], "r_o": r_o[j],
    }


def coupled_line_system(steady, h=5.0, *, poisson=True, shoulders=True, elastic_walls=None,
                        cross_compliance=True, displacement=False, friction=True, wall_shear=True,
                        rotor=True, top_axial="drum", top_pipe="pump", top_torsion="fixed",
                        bottom="motor", strain_area_scale=1.0) -> LineSystem:
    """Assemble the linear model of the whole system along the string (MODEL.md §2–§8,
    vertical well, perturbations about the steady state).

    Continuum equations, per unit length (s down, Q volume flow positive down):

        m0 ∂u/∂t   = ∂T_e/∂s + A_pi ∂p_i/∂s − A_po ∂p_o/∂s + τ′
        ∂ε/∂t      = ∂u/∂s,         T_e = EA* ε + (1 − 2ν)(A_po p_o − A_pi p_i)
        ρI_p ∂ω/∂t = ∂B/∂s,         ∂B/∂t = GI_p ∂ω/∂s
        (ρ_k/A_k) ∂Q_k/∂t = −∂p_k/∂s − r_k Q_k                                k = i, o
        Σ_j C_kj ∂p_j/∂t + (∂A_k/∂ε) ∂ε/∂t = −∂Q_k/∂s

    with C_kk = A_k/(ρ_k c²) + ∂A_k/∂P_k, C_io = ∂A_i/∂P_o = C_oi = ∂A_o/∂P_i (the wall couples
    pipe and annulus), ∂A_i/∂ε = −2ν A_pi, ∂A_o/∂ε = +2ν A_po (physics.conduit), r_k the
    friction slope about the steady flow and τ′ = A_pi r_i Q_i + split·A_ann r_o Q_o the
    perturbation of the fluid's wall shear on the pipe (the solver's τ_pipe; its reciprocal —
    friction depending on the pipe's velocity — is absent from the model). Inside a uniform
    section the pressure terms of the axial equation minus the pressure part of T_e leave
    m0 ∂u/∂t = EA* ∂ε/∂s + 2ν (A_pi ∂p_i/∂s − A_po ∂p_o/∂s): the Poisson force, reciprocal to the
    strain term of the mass balance (their product of couplings conserves the energy
    ½m0u² + ½EA*ε² + ½Σ(ρ/A)Q² + ½pᵀCp). Across a change of section and at the ends the pressure
    part of T_e stays: the shoulder and end forces (the true force T = T_e − (A_po p_o − A_pi p_i)
    jumps by the pressure on the shoulder).

    Discretisation: staggered, energy-conserving (flow-like u, Q, ω at nodes, force-like
    ε, p, B at centres, lumped node masses, half cells at the ends). In the lossless limit A is
    skew in the energy inner product defined by E, so the eigenvalues are exactly imaginary
    when every coupling has its reciprocal; the scheme is second order in h.

    Options (defaults: MODEL.md as the solver implements it):
      poisson          the 2ν terms both ways (force on the string, strain in the conduit areas)
      shoulders        the pressure part of T_e at joints and ends: True, False or a subset of
                       {"top", "joints", "bit"} (the shoulder and end forces there; off with
                       poisson off: the existing decoupled model, no mud force on the string)
      elastic_walls    conduit areas vary with pressure and strain (None: the scenario's
                       numerics.elastic_areas). False: the mud does not feel the strain, the
                       Poisson coupling is one way (string ← mud), as in the solver's rigid runs
      cross_compliance the wall's pipe–annulus coupling C_io (the existing analysis omits it)
      displacement     add to the mass balance the exact reciprocal of every pressure force on
                       the string (the volume the moving shoulders and ends displace): absent from
                       MODEL.md and the solver (W is continuous at joints, the pump fixes the
                       absolute flow); used to show what the joint's one-way force does
      friction         wall friction of the mud (r_k); wall_shear its force on the pipe
      rotor            J_r of the PDM rotor (False: algebraic rotor)
      top_axial        "drum" δT_e(0) = M_w du(0)/dt, "fixed", "free"
      top_pipe         "pump" δQ_i(0) = 0, "open" δp_i(0) = 0 (the annulus: δp_o(0) = 0)
      top_torsion      "fixed" δω(0) = 0, "free"
      bottom           "motor" (bit + PDM + nozzles, bottom_linear_system's laws), "passive"
                       (axial clamped, fluid open δp_i = δp_o, torsion free), or a dict
                       {"axial": bit|clamped|free, "fluid": motor|nozzle|open|closed,
                        "torsion": motor|free|fixed}
      strain_area_scale  scales ∂A/∂ε (1: the conduit law). A test hook: ≠ 1 breaks reciprocity.
    """
    from scipy import sparse
    steady = _steady(steady)
    model = steady.model
    if elastic_walls is None:
        elastic_walls = bool(model.scenario["numerics"]["elastic_areas"])
    bot = dict(BOTTOM_PRESETS[bottom]) if isinstance(bottom, str) else dict(bottom)
    pr = _line_properties(steady, h, elastic_walls)
    n = pr["n"]
    nu = pr["poisson_ratio"]
    P = 1.0 if poisson else 0.0
    if shoulders is True or shoulders is False:
        where = {"top", "joints", "bit"} if shoulders else set()
    else:
        where = set(shoulders)
        if not where <= {"top", "joints", "bit"}:
            raise ValueError(f"shoulders {shoulders!r}: a bool or a subset of top, joints, bit")
    # a node carries the pressure part of T_e (and so the shoulder force) if its place is
    # selected; inside a uniform section both readings give the same Poisson force
    joint = np.zeros(n + 1, dtype=bool)
    joint[1:n] = (pr["api"][1:] != pr["api"][:-1]) | (pr["apo"][1:] != pr["apo"][:-1])
    S_node = np.ones(n + 1)
    S_node[joint] = 1.0 if "joints" in where else 0.0
    S_node[0] = 1.0 if "top" in where else 0.0
    S_node[n] = 1.0 if "bit" in where else 0.0
    if not where:
        S_node[:] = 0.0
    fr = 1.0 if friction else 0.0
    sh = 1.0 if (wall_shear and friction) else 0.0
    nn = n + 1
    off = {}
    k = 0
    for name in ("u", "q_i", "q_o", "omega"):
        off[name] = k
        k += nn
    for name in ("eps", "p_i", "p_o", "torque"):
        off[name] = k
        k += n
    extra = {}
    for name in ("rotor", "motor_torque", "bit_torque", "depth_of_cut", "wob"):
        extra[name] = k
        k += 1
    nx = k
    Erow, Ecol, Eval = [], [], []
    Arow, Acol, Aval = [], [], []

    def e_(r, c, v):
        Erow.append(r), Ecol.append(c), Eval.append(v)

    def a_(r, c, v):
        Arow.append(r), Acol.append(c), Aval.append(v)

    U, QI, QO, W = off["u"], off["q_i"], off["q_o"], off["omega"]
    EPS, PI, PO, B = off["eps"], off["p_i"], off["p_o"], off["torque"]
    m0, ea, rip, gip = pr["m0"], pr["ea"], pr["rip"], pr["gip"]
    api, apo = pr["api"], pr["apo"]
    li, lo = pr["rho_i"] / pr["area_i"], pr["rho_o"] / pr["area_o"]
    ri, ro = fr * pr["r_i"], fr * pr["r_o"]

    def half_sum(x, nd):
        """Node value ∫ x over the node's control length (h/2 on each side)."""
        left = x[nd - 1] if nd > 0 else 0.0
        right = x[nd] if nd < n else 0.0
        return 0.5 * h * (left + right)

    def node_avg(x, nd):
        if nd == 0:
            return x[0]
        if nd == n:
            return x[n - 1]
        return 0.5 * (x[nd - 1] + x[nd])

    # pressure force on the string, node rows (U) × centre pressures: kept apart for the
    # displacement option (its transpose is the reciprocal volume source)
    Fp = {}

    def fp_(nd, col, v):
        Fp[(nd, col)] = Fp.get((nd, col), 0.0) + v

    # ---------------------------------------------------------------- axial, nodes
    co = bottom_coefficients(steady)
    dw = model.scenario["drawworks"]
    m_w = dw["drum_inertia"] / dw["drum_radius"] ** 2
    for nd in range(nn):
        row = U + nd
        mass = half_sum(m0, nd)
        if nd == 0 and top_axial == "fixed":
            a_(row, U, 1.0)
            continue
        if nd == n and bot["axial"] == "clamped":
            a_(row, U + n, 1.0)
            continue
        if nd == 0 and top_axial == "drum":
            mass += m_w
        elif nd == 0 and top_axial != "free":
            raise ValueError(f"top_axial {top_axial!r}: 'drum', 'fixed' or 'free'")
        e_(row, U + nd, mass)
        te_p = S_node[nd] * (1.0 - 2.0 * nu * P)      # pressure part of T_e
        f_p = S_node[nd] + (1.0 - S_node[nd]) * 2.0 * nu * P   # factor of A ∂p/∂s
        if nd < n:          # + T_e of the centre below
            a_(row, EPS + nd, ea[nd])
            fp_(nd, PO + nd, te_p * apo[nd])
            fp_(nd, PI + nd, -te_p * api[nd])
        if nd > 0:          # − T_e of the centre above
            a_(row, EPS + nd - 1, -ea[nd - 1])
            fp_(nd, PO + nd - 1, -te_p * apo[nd - 1])
            fp_(nd, PI + nd - 1, te_p * api[nd - 1])
        if 0 < nd < n:      # A_pi ∂p_i/∂s − A_po ∂p_o/∂s over the node's control length
            ai_n, ao_n = node_avg(api, nd), node_avg(apo, nd)
            fp_(nd, PI + nd, f_p * ai_n)
            fp_(nd, PI + nd - 1, -f_p * ai_n)
            fp_(nd, PO + nd, -f_p * ao_n)
            fp_(nd, PO + nd - 1, f_p * ao_n)
        if sh:
            a_(row, QI + nd, half_sum(api * ri, nd))
            a_(row, QO + nd, half_sum(pr["ann_shear_area"] * ro, nd))
        if nd == n:
            if bot["axial"] == "bit":
                a_(row, extra["wob"], -1.0)
            elif bot["axial"] != "free":
                raise ValueError(f"bottom axial {bot['axial']!r}: 'bit', 'clamped' or 'free'")
    for (nd, col), v in Fp.items():
        a_(U + nd, col, v)
    # ---------------------------------------------------------------- axial, centres
    for c in range(n):
        row = EPS + c
        e_(row, EPS + c, ea[c] * h)
        a_(row, U + c + 1, ea[c])
        a_(row, U + c, -ea[c])
    # ---------------------------------------------------------------- fluid, nodes
    for nd in range(nn):
        for kind, Q, Pk, ll, rr in (("i", QI, PI, li, ri), ("o", QO, PO, lo, ro)):
            row = Q + nd
            if nd == 0 and kind == "i" and top_pipe == "pump":
                a_(row, Q, 1.0)
                continue
            if nd == 0 and kind == "i" and top_pipe != "open":
                raise ValueError(f"top_pipe {top_pipe!r}: 'pump' or 'open'")
            if nd == n:
                continue    # the bottom below
            e_(row, Q + nd, half_sum(ll, nd))
            a_(row, Q + nd, -half_sum(rr, nd))
            a_(row, Pk + nd, -1.0)                 # −(p_c+ − p_c−); p(0) = 0 at an open top
            if nd > 0:
                a_(row, Pk + nd - 1, 1.0)
    # bottom of the lines
    fb = bot["fluid"]
    rq = rowq = QI + n          # δQ through motor and nozzles: the pipe's last node
    rowo = QO + n
    if fb == "closed":
        a_(rowq, QI + n, 1.0)
        a_(rowo, QO + n, 1.0)
    elif fb in ("motor", "nozzle", "open"):
        # pipe and annulus half cells: (h/2)(L_i + L_o) dQ/dt = (p_i − p_o)_last − Δp_bottom − …
        a_(rowo, QO + n, 1.0)
        a_(rowo, QI + n, 1.0)
        e_(rowq, rq, 0.5 * h * (li[-1] + lo[-1]))
        a_(rowq, rq, -0.5 * h * (ri[-1] + ro[-1]))
        a_(rowq, PI + n - 1, 1.0)
        a_(rowq, PO + n - 1, -1.0)
        if fb in ("motor", "nozzle"):
            a_(rowq, rq, -co.nozzle_motor_resistance)
        if fb == "motor":
            a_(rowq, extra["motor_torque"], -co.pressure_slope)
    else:
        raise ValueError(f"bottom fluid {fb!r}: 'motor', 'nozzle', 'open' or 'closed'")
    # ---------------------------------------------------------------- fluid, centres
    scale_eps = (1.0 if elastic_walls else 0.0) * P * strain_area_scale
    for c in range(n):
        ri_, ro_ = PI + c, PO + c
        cross = pr["c_io"][c] if cross_compliance else 0.0
        e_(ri_, PI + c, h * pr["c_ii"][c])
        e_(ri_, PO + c, h * cross)
        e_(ro_, PI + c, h * (pr["c_oi"][c] if cross_compliance else 0.0))
        e_(ro_, PO + c, h * pr["c_oo"][c])
        a_(ri_, QI + c + 1, -1.0)
        a_(ri_, QI + c, 1.0)
        a_(ro_, QO + c + 1, -1.0)
        a_(ro_, QO + c, 1.0)
        if not displacement:
            for rw, coefv in ((ri_, pr["a_ieps"][c]), (ro_, pr["a_oeps"][c])):
                a_(rw, U + c + 1, -scale_eps * coefv)
                a_(rw, U + c, scale_eps * coefv)
    if displacement:
        for (nd, col), v in Fp.items():
            a_(col, U + nd, -strain_area_scale * v)
    # ---------------------------------------------------------------- torsion
    for nd in range(nn):
        row = W + nd
        if nd == 0 and top_torsion == "fixed":
            a_(row, W, 1.0)
            continue
        if nd == 0 and top_torsion != "free":
            raise ValueError(f"top_torsion {top_torsion!r}: 'fixed' or 'free'")
        if nd == n and bot["torsion"] == "fixed":
            a_(row, W + n, 1.0)
            continue
        e_(row, W + nd, half_sum(rip, nd))
        if nd < n:
            a_(row, B + nd, 1.0)
        if nd > 0:
            a_(row, B + nd - 1, -1.0)
        if nd == n:
            if bot["torsion"] == "motor":
                a_(row, extra["motor_torque"], -1.0)        # B(L) = −B_m
            elif bot["torsion"] != "free":
                raise ValueError(f"bottom torsion {bot['torsion']!r}: 'motor', 'free' or 'fixed'")
    for c in range(n):
        row = B + c
        e_(row, B + c, h / gip[c])
        a_(row, W + c + 1, 1.0)
        a_(row, W + c, -1.0)
    # ---------------------------------------------------------------- bit, motor, rotor
    coupled = bot["torsion"] == "motor" or bot["axial"] == "bit" or fb == "motor"
    xr, xm, xc, xh, xg = (extra[k_] for k_ in ("rotor", "motor_torque", "bit_torque", "depth_of_cut", "wob"))
    if coupled:
        if not (bot["torsion"] == "motor" and bot["axial"] == "bit" and fb == "motor"):
            raise ValueError("the bit/motor bottom needs axial 'bit', fluid 'motor' and torsion 'motor'")
        mm, qq = co.motor_speed_slope, co.motor_flow_slope / co.rated_flow
        # motor: δB_m = m (δΩ − δω_s) + (q/Q_nom) δQ
        a_(xm, xm, 1.0)
        a_(xm, xr, -mm)
        a_(xm, W + n, mm)
        a_(xm, QI + n, -qq)
        # rotor: J_r dΩ/dt = δB_m − δB_c
        if rotor and co.rotor_inertia > 0.0:
            e_(xr, xr, co.rotor_inertia)
        a_(xr, xm, 1.0)
        a_(xr, xc, -1.0)
        # bit: δB_c = b1 δh, δG_b = a1 δh, δh = (2π/Ω) δu − (h/Ω) δΩ
        a_(xc, xc, 1.0)
        a_(xc, xh, -co.bit_b1)
        a_(xh, xh, 1.0)
        a_(xh, U + n, -TWO_PI / co.bit_speed)
        a_(xh, xr, co.depth_of_cut / co.bit_speed)
        a_(xg, xg, 1.0)
        a_(xg, xh, -co.bit_a1)
    else:
        for x_ in (xr, xm, xc, xh, xg):
            a_(x_, x_, 1.0)
    E = sparse.csc_matrix((Eval, (Erow, Ecol)), shape=(nx, nx))
    A = sparse.csc_matrix((Aval, (Arow, Acol)), shape=(nx, nx))
    # symmetric diagonal scaling: x = d y with d = 1/sqrt(E_ii) (unit energy per variable) for the
    # dynamic unknowns, typical magnitudes for the algebraic ones
    diag = np.asarray(E.diagonal()).copy()
    d = np.ones(nx)
    dyn = diag > 0
    d[dyn] = 1.0 / np.sqrt(diag[dyn])
    typical = {xr: 1.0, xm: co.motor_torque, xc: co.motor_torque, xh: co.depth_of_cut, xg: co.wob}
    for x_, v in typical.items():
        if not dyn[x_]:
            d[x_] = v
    Dm = sparse.diags(d)
    E = (E @ Dm).tocsc()
    A = (A @ Dm).tocsc()
    # rows: dynamic rows scaled like their variable (keeps E symmetric), algebraic rows by their size
    rs = np.ones(nx)
    rs[dyn] = d[dyn]
    absA = abs(A).max(axis=1).toarray().ravel()
    alg = ~dyn
    rs[alg] = 1.0 / np.where(absA[alg] > 0, absA[alg], 1.0)
    Rm = sparse.diags(rs)
    E = (Rm @ E).tocsc()
    A = (Rm @ A).tocsc()
    groups = {
        "axial": np.r_[U:U + nn, EPS:EPS + n],
        "fluid": np.r_[QI:QI + nn, QO:QO + nn, PI:PI + n, PO:PO + n],
        "torsion": np.r_[W:W + nn, B:B + n],
    }
    opts = dict(h=h, poisson=poisson, shoulders=shoulders, elastic_walls=elastic_walls,
                cross_compliance=cross_compliance, displacement=displacement, friction=friction,
                wall_shear=wall_shear, rotor=rotor, top_axial=top_axial, top_pipe=top_pipe,
                top_torsion=top_torsion, bottom=bot, strain_area_scale=strain_area_scale)
    return LineSystem(E=E, A=A, h=h, n_cells=n, offsets=off, extra=extra, scale=d,
                      energy_blocks=groups, options=opts)


@dataclass
class LineModes:
    """Eigenvalues of a LineSystem with the share of each field group in the mode's energy
    (E-weighted: axial, fluid, torsion; the bottom unknowns carry none but the rotor's)."""
    eigenvalues: np.ndarray
    fractions: np.ndarray      # (n_modes, 3): axial, fluid, torsion
    h: float
    description: str = ""

    GROUPS = ("axial", "fluid", "torsion")

    @property
    def periods(self):
        return TWO_PI / np.imag(self.eigenvalues)

    @property
    def growth_rates(self):
        return np.real(self.eigenvalues)

    def kind(self, i):
        return self.GROUPS[int(np.argmax(self.fractions[i]))]

    def __str__(self):
        rows = [f"{self.description} (h = {self.h} m):"]
        for i, lam in enumerate(self.eigenvalues):
            f = self.fractions[i]
            rows.append(f"  T = {TWO_PI / lam.imag:8.4f} s   sigma = {lam.real:+.5f} 1/s   "
                        f"axial {f[0]:.2f} fluid {f[1]:.2f} torsion {f[2]:.2f}")
        return "\n".join(rows)


def _energy_fractions(sys_, vecs):
    """Share of each field group in Re vᴴEv (E has no entries between the groups)."""
    ev = sys_.E @ vecs
    dens = np.real(np.conj(vecs) * ev)
    out = np.zeros((vecs.shape[1], 3))
    for g, name in enumerate(LineModes.GROUPS):
        out[:, g] = np.abs(dens[sys_.energy_blocks[name]].sum(axis=0))
    tot = out.sum(axis=1, keepdims=True)
    return out / np.where(tot > 0, tot, 1.0)


def line_modes(sys_, sigma=None, k=8, omega_max=None, vectors=True) -> LineModes:
    """Finite eigenvalues λ of E dx/dt = A x.

    sigma None: all of them (dense scipy.linalg.eig of the pencil (A, E); the infinite ones of
    the algebraic rows dropped), with Im λ ≥ 0 and Im λ ≤ omega_max if given.
    sigma complex: the k nearest to sigma by shift-invert Arnoldi, (A − σE)⁻¹E (sparse LU),
    λ = σ + 1/μ.
    """
    from scipy import linalg as sla
    from scipy.sparse import linalg as spla
    if sigma is None:
        # eliminate the algebraic unknowns (zero rows of E), then a standard eigenproblem
        # of E_dd⁻¹ (A_dd − A_da A_aa⁻¹ A_ad): its eigenvalues are the finite ones of the pencil
        Ad, Ed = sys_.A.toarray(), sys_.E.toarray()
        dyn = np.abs(Ed).sum(axis=1) > 0
        alg = ~dyn
        a_dd, a_da = Ad[np.ix_(dyn, dyn)], Ad[np.ix_(dyn, alg)]
        a_ad, a_aa = Ad[np.ix_(alg, dyn)], Ad[np.ix_(alg, alg)]
        red = a_dd - a_da @ np.linalg.solve(a_aa, a_ad)
        red = np.linalg.solve(Ed[np.ix_(dyn, dyn)], red)
        if vectors:
            w, vd = sla.eig(red)
            v = np.zeros((Ad.shape[0], vd.shape[1]), dtype=complex)
            v[dyn] = vd
            v[alg] = -np.linalg.solve(a_aa, a_ad @ vd)
        else:
            w, v = sla.eigvals(red), None
        keep = np.isfinite(w) & (np.abs(w) < 1e12)
        keep &= np.imag(w) >= -1e-9
        if omega_max is not None:
            keep &= np.imag(w) <= omega_max
        w = w[keep]
        v = v[:, keep] if v is not None else None
    else:
        sigma = complex(sigma)
        M = (sys_.A - sigma * sys_.E).tocsc().astype(complex)
        lu = spla.splu(M)
        Ec = sys_.E.astype(complex)
        op = spla.LinearOperator(M.shape, matvec=lambda x: lu.solve(Ec @ x), dtype=complex)
        mu, v = spla.eigs(op, k=k, which="LM", tol=1e-12)
        w = sigma + 1.0 / mu
    order = np.argsort(np.imag(w))
    w = w[order]
    frac = _energy_fractions(sys_, v[:, order]) if v is not None else np.full((len(w), 3), np.nan)
    return LineModes(w, frac, sys_.h, "coupled lines")


def line_torsional_mode(sys_, guess):
    """The first torsional mode of a LineSystem: among the eigenvalues nearest the guess, the
    one whose energy is mostly torsional (returns (λ, fractions))."""
    modes = line_modes(sys_, sigma=guess, k=6)
    tors = modes.fractions[:, 2]
    dist = np.abs(modes.eigenvalues - guess)
    # torsional share first, then nearness
    i = int(np.argmax(tors - 1e-3 * dist / max(abs(guess), 1.0)))
    return modes.eigenvalues[i], modes.fractions[i]


def richardson(values, hs, order=2):
    """Extrapolate λ(h) → h = 0 from the two finest of the given grids (error ∝ h^order)."""
    values = list(values)
    hs = list(hs)
    i = int(np.argsort(hs)[0])
    j = int(np.argsort(hs)[1])
    r = (hs[j] / hs[i]) ** order
    return (r * values[i] - values[j]) / (r - 1.0)


def line_modes_in_band(sys_, omega_range=(1.0, 6.0), sigma_min=-1.0, k=16) -> LineModes:
    """Every eigenvalue with ω_min ≤ Im λ ≤ ω_max and Re λ ≥ sigma_min, by shift-invert sweeps
    along the band (shifts spaced so that the k nearest of each overlap the next)."""
    lo, hi = omega_range
    found, fracs = [], []
    w = lo
    while True:
        md = line_modes(sys_, sigma=0.0 + 1j * w, k=k)
        for lam, f in zip(md.eigenvalues, md.fractions):
            if lo <= lam.imag <= hi and lam.real >= sigma_min and \
                    all(abs(lam - q) > 1e-7 * max(1.0, abs(lam)) for q in found):
                found.append(lam)
                fracs.append(f)
        reach = np.max(np.abs(md.eigenvalues - 1j * w))
        if w >= hi:
            break
        w = min(hi, w + max(0.6 * reach, 0.05))
    order = np.argsort(np.imag(found))
    return LineModes(np.array(found)[order], np.array(fracs).reshape(-1, 3)[order], sys_.h,
                     "coupled lines, band")


@dataclass
class LineStability:
    """Modes of the coupled lines in a band, on several grids and extrapolated to h → 0."""
    modes: LineModes                 # extrapolated eigenvalues, energy shares of the finest grid
    by_grid: dict                    # h → eigenvalues matched to modes.eigenvalues
    options: dict

    @property
    def torsional(self):
        """Indices of the modes with most of their energy in torsion, by period (longest first)."""
        idx = [i for i in range(len(self.modes.eigenvalues)) if self.modes.kind(i) == "torsion"]
        return sorted(idx, key=lambda i: self.modes.eigenvalues[i].imag)

    def growing(self):
        return [i for i in range(len(self.modes.eigenvalues)) if self.modes.eigenvalues[i].real > 0]

    def refinement_error(self, i):
        """|λ(finest) − λ(extrapolated)|: the size of the discretisation error left."""
        hs = sorted(self.by_grid)
        return abs(self.by_grid[hs[0]][i] - self.modes.eigenvalues[i])

    def __str__(self):
        hs = sorted(self.by_grid)
        rows = [f"coupled lines, h = {hs} m → 0 ({self.options}):"]
        for i, lam in enumerate(self.modes.eigenvalues):
            f = self.modes.fractions[i]
            rows.append(f"  T = {TWO_PI / lam.imag:8.4f} s   sigma = {lam.real:+.5f} 1/s   "
                        f"(h = {hs[0]}: {self.by_grid[hs[0]][i].real:+.5f})   "
                        f"axial {f[0]:.2f} fluid {f[1]:.2f} torsion {f[2]:.2f}")
        return "\n".join(rows)


def coupled_line_stability(steady, omega_range=(1.0, 6.0), hs=(10.0, 5.0), sigma_min=-1.0,
                           **options) -> LineStability:
    """The modes of coupled_line_system in a band of the complex plane on the grids hs,
    matched across grids by nearness and extrapolated (second order) to h → 0."""
    steady = _steady(steady)
    hs = sorted(hs)
    grids = {h: line_modes_in_band(coupled_line_system(steady, h, **options), omega_range,
                                   sigma_min) for h in hs}
    fine = grids[hs[0]]
    by_grid = {hs[0]: fine.eigenvalues.copy()}
    for h in hs[1:]:
        # the coarse grids searched a little wider, so that a mode near the box edge still matches
        wide = line_modes_in_band(coupled_line_system(steady, h, **options),
                                  (omega_range[0] * 0.9, omega_range[1] * 1.1), sigma_min - 0.2)
        ev = wide.eigenvalues
        by_grid[h] = np.array([ev[np.argmin(np.abs(ev - lam))] for lam in fine.eigenvalues])
    if len(hs) >= 2:
        ext = np.array([richardson([by_grid[h][i] for h in hs[:2]], hs[:2])
                        for i in range(len(fine.eigenvalues))])
    else:
        ext = fine.eigenvalues.copy()
    return LineStability(LineModes(ext, fine.fractions, 0.0, "coupled lines, extrapolated"),
                         by_grid, dict(options))


def energy_bounds(sys_):
    """A bound on |Re λ| of every finite eigenvalue from the energy inner product.

    With the algebraic unknowns eliminated, E_dd ẋ = A_red x. E_dd is block diagonal (1×1, and
    2×2 for the wall-coupled pair p_i, p_o of a centre), so W = E_dd^(−1/2) is cheap and
    S = W A_red W is similar to E_dd⁻¹A_red. Its field of values contains every eigenvalue:
    |Re λ| ≤ ‖H‖₂ ≤ ‖H‖_F with H = (S + Sᵀ)/2, the rate of change of the energy ½xᵀEx.
    A conservative system (every coupling reciprocal, lossless ends) has S skew, H = 0 to
    round-off on every grid. Returns (‖H‖_F, ‖H‖_F/‖S‖_F).
    """
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    E, A = sys_.E.tocsr(), sys_.A.tocsr()
    diag_abs = np.asarray(abs(E).sum(axis=1)).ravel()
    dyn = np.nonzero(diag_abs > 0)[0]
    alg = np.nonzero(diag_abs == 0)[0]
    a_dd = A[dyn][:, dyn]
    a_da = A[dyn][:, alg].toarray()
    a_ad = A[alg][:, dyn].toarray()
    a_aa = A[alg][:, alg].toarray()
    red = a_dd - sparse.csr_matrix(a_da @ np.linalg.solve(a_aa, a_ad))
    e_dd = E[dyn][:, dyn]
    ncomp, lab = connected_components(e_dd, directed=False)
    rows, cols, vals = [], [], []
    order = np.argsort(lab, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(lab, minlength=ncomp))]
    for c in range(ncomp):
        idx = order[bounds[c]:bounds[c + 1]]
        blk = e_dd[idx][:, idx].toarray()
        w, v = np.linalg.eigh(0.5 * (blk + blk.T))
        inv_sqrt = (v / np.sqrt(w)) @ v.T
        for a, ia in enumerate(idx):
            for b, ib in enumerate(idx):
                rows.append(ia), cols.append(ib), vals.append(inv_sqrt[a, b])
    W = sparse.csr_matrix((vals, (rows, cols)), shape=e_dd.shape)
    S = W @ red @ W
    H = 0.5 * (S + S.T)
    hn = float(sparse.linalg.norm(H))
    return hn, hn / float(sparse.linalg.norm(S))
