"""The coupled lines: the whole linear system along the string (mud, axial and torsional
string, bottom) discretised on a staggered energy-conserving grid as a descriptor system
E dx/dt = A x (LineSystem, coupled_line_system)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillsim.modal.bottom_laws import bottom_coefficients
from drillsim.modal.common import TWO_PI, _steady
from drillsim.physics.rheology import hb_pressure_gradient, hb_pressure_gradient_dv
from drillsim.solver import layout as L


LINE_FIELDS = ("u", "q_i", "q_o", "omega", "eps", "p_i", "p_o", "torque")
STRAIN_LAWS = ("lame", "effective")
FRICTION_SLOPES = ("tangent", "secant")
MUD_DENSITIES = ("local", "reference")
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
    energy_blocks: dict        # field group → (E sub-matrix indices) for the energy partitions
    options: dict


def _line_properties(steady, h, elastic, friction_slope="tangent", mud_density="local"):
    """Per-centre properties of the uniform grid (sampled from the model's cells) and the
    conduit-area coefficients for the requested wall (elastic or rigid).

    friction_slope "tangent": r_k = (∂p_loss/∂v)/A_k, the derivative of the loss at the steady
    flow; "secant": r_k = (p_loss/v)/A_k, the loss over the speed (a linear-drag reading).
    mud_density "local": the steady ρ_k(s) in the mud's inertia ρ_k/A_k and compressibility
    A_k/(ρ_k c²); "reference": ρ0 in both (linear acoustics about the reference density)."""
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
    if friction_slope not in FRICTION_SLOPES:
        raise ValueError(f"friction_slope {friction_slope!r}: one of {', '.join(FRICTION_SLOPES)}")
    if mud_density not in MUD_DENSITIES:
        raise ValueError(f"mud_density {mud_density!r}: one of {', '.join(MUD_DENSITIES)}")

    def slope(v, rho, dhyd, alpha):
        if friction_slope == "tangent":
            return hb_pressure_gradient_dv(v, rho, tau, kk, nn, dhyd, alpha)
        return hb_pressure_gradient(v, rho, tau, kk, nn, dhyd, alpha) / v

    r_i = np.zeros(model.n_cells)
    r_o = np.zeros(model.n_cells)
    for m in range(model.n_cells):
        r_i[m] = slope(float(prof["pipe_velocity_m_s"][m]), float(prof["pipe_density_kg_m3"][m]),
                       float(cells[L.C_ID, m]), 0.0) / coef[0, m]
        r_o[m] = slope(float(prof["annulus_velocity_m_s"][m]), float(prof["annulus_density_kg_m3"][m]),
                       float(cells[L.C_HOLE, m] - cells[L.C_OD, m]), 1.0) / coef[4, m]
    c = par[L.P_C]
    if mud_density == "local":
        rho_i = prof["pipe_density_kg_m3"][j]
        rho_o = prof["annulus_density_kg_m3"][j]
    else:
        rho_i = np.full(n, par[L.P_RHO0])
        rho_o = np.full(n, par[L.P_RHO0])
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
                        bottom="motor", strain_area_scale=1.0, strain_law="lame",
                        friction_slope="tangent", mud_density="local",
                        motor_torque_lag=0.0) -> LineSystem:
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
      top_torsion      "fixed" δω(0) = 0, "free", or a top drive (MODEL.md §12) as a TopDrive: its
                       inertia on the top node, PI speed loop, torque lag, and for the
                       impedance tuning the reference ω_g − (T_s − T̄_s)/Z with T̄_s low-passed
      bottom           "motor" (bit + PDM + nozzles, bottom_linear_system's laws), "passive"
                       (axial clamped, fluid open δp_i = δp_o, torsion free), or a dict
                       {"axial": bit|clamped|free, "fluid": motor|nozzle|open|closed,
                        "torsion": motor|free|fixed}
      strain_area_scale  scales ∂A/∂ε (1: the conduit law). A test hook: ≠ 1 breaks reciprocity.

    Simplifications of an independent implementation of the same model (docs/validation.md,
    "The first torsional pair against an independent implementation"), each off by default:
      strain_law       "lame": ε from the true stresses (Hooke + Lamé), the T_e above.
                       "effective": T_e = EA*ε, i.e. ∂T_e/∂t = EA* ∂u/∂s with no pressure-rate
                       terms: the string feels A_pi ∂p_i/∂s − A_po ∂p_o/∂s in full along its
                       length and no shoulder or end force (EA*ε is continuous at the joint,
                       EA*ε(L) = −G_b); `shoulders` then has no effect. ∂A/∂ε stays the
                       conduit law's.
      friction_slope   "tangent" (∂p_loss/∂v) or "secant" (p_loss/v), see _line_properties
      mud_density      "local" ρ_k(s) or "reference" ρ0 in the mud's inertia and compressibility
                       (the convective terms, Mach ≈ 0.002, are absent from this analysis either way)
      motor_torque_lag  τ (s) > 0: the jump through the motor takes the motor torque through a
                       first-order lag τ dB̃_m/dt = B_m − B̃_m (τ = Δt: an explicit scheme that
                       uses the previous step's torque in the bottom fluid solve, to O(λΔt))
    """
    from scipy import sparse
    steady = _steady(steady)
    model = steady.model
    if elastic_walls is None:
        elastic_walls = bool(model.scenario["numerics"]["elastic_areas"])
    bot = dict(BOTTOM_PRESETS[bottom]) if isinstance(bottom, str) else dict(bottom)
    if strain_law not in STRAIN_LAWS:
        raise ValueError(f"strain_law {strain_law!r}: one of {', '.join(STRAIN_LAWS)}")
    if motor_torque_lag < 0.0:
        raise ValueError(f"motor_torque_lag {motor_torque_lag!r}: a time constant ≥ 0 s")
    pr = _line_properties(steady, h, elastic_walls, friction_slope, mud_density)
    P = 1.0 if poisson else 0.0
    fr = 1.0 if friction else 0.0
    sh = 1.0 if (wall_shear and friction) else 0.0
    drive = top_torsion if isinstance(top_torsion, TopDrive) else None
    asm = _Assembly(pr, h, motor_torque_lag > 0.0, drive)
    co = bottom_coefficients(steady)
    dw = model.scenario["drawworks"]
    ri, ro = fr * pr["r_i"], fr * pr["r_o"]
    _axial_rows(asm, _shoulder_weights(pr, shoulders), P, sh, ri, ro, strain_law, top_axial, bot["axial"],
                dw["drum_inertia"] / dw["drum_radius"] ** 2)
    _fluid_rows(asm, ri, ro, top_pipe, bot["fluid"], co,
                (1.0 if elastic_walls else 0.0) * P * strain_area_scale, cross_compliance, displacement,
                strain_area_scale)
    _torsion_rows(asm, top_torsion, bot["torsion"])
    _bottom_rows(asm, bot, co, rotor, motor_torque_lag)
    nx = asm.nx
    E = sparse.csc_matrix((asm.Eval, (asm.Erow, asm.Ecol)), shape=(nx, nx))
    A = sparse.csc_matrix((asm.Aval, (asm.Arow, asm.Acol)), shape=(nx, nx))
    E, A, d = _scaled(E, A, asm.extra, co)
    n, nn, off = asm.n, asm.n + 1, asm.off
    U, QI, QO, W = off["u"], off["q_i"], off["q_o"], off["omega"]
    EPS, PI, PO, B = off["eps"], off["p_i"], off["p_o"], off["torque"]
    groups = {
        "axial": np.r_[U:U + nn, EPS:EPS + n],
        "fluid": np.r_[QI:QI + nn, QO:QO + nn, PI:PI + n, PO:PO + n],
        "torsion": np.r_[W:W + nn, B:B + n],
        # the finer partition of LineModes.SHARES: the fluid by conduit, the rotor's ½ J_r Ω²
        "pipe_mud": np.r_[QI:QI + nn, PI:PI + n],
        "annulus_mud": np.r_[QO:QO + nn, PO:PO + n],
        "rotor": np.r_[asm.extra["rotor"]:asm.extra["rotor"] + 1],
    }
    opts = dict(h=h, poisson=poisson, shoulders=shoulders, elastic_walls=elastic_walls,
                cross_compliance=cross_compliance, displacement=displacement, friction=friction,
                wall_shear=wall_shear, rotor=rotor, top_axial=top_axial, top_pipe=top_pipe,
                top_torsion=top_torsion, bottom=bot, strain_area_scale=strain_area_scale,
                strain_law=strain_law, friction_slope=friction_slope, mud_density=mud_density,
                motor_torque_lag=motor_torque_lag)
    return LineSystem(E=E, A=A, h=h, n_cells=n, offsets=off, extra=asm.extra, scale=d,
                      energy_blocks=groups, options=opts)


class _Assembly:
    """The unknowns' layout of the staggered grid and the entries of E and A as they are
    added (COO triplets, summed where repeated), with the grid's quadratures."""

    def __init__(self, pr, h, lagged_motor, drive=None):
        self.pr, self.h, self.n = pr, h, pr["n"]
        nn = self.n + 1
        self.off = {}
        k = 0
        for name in ("u", "q_i", "q_o", "omega"):
            self.off[name] = k
            k += nn
        for name in ("eps", "p_i", "p_o", "torque"):
            self.off[name] = k
            k += self.n
        self.extra = {}
        for name in ("rotor", "motor_torque", "bit_torque", "depth_of_cut", "wob"):
            self.extra[name] = k
            k += 1
        if lagged_motor:
            self.extra["lagged_motor_torque"] = k
            k += 1
        if drive is not None:
            names = ["drive_integral", "drive_torque", "quill_torque"]
            if drive.impedance is not None:
                names.append("filtered_quill_torque")
            for name in names:
                self.extra[name] = k
                k += 1
        self.nx = k
        self.Erow, self.Ecol, self.Eval = [], [], []
        self.Arow, self.Acol, self.Aval = [], [], []
        # pressure force on the string, node rows (u) × centre pressures: kept apart for the
        # displacement option (its transpose is the reciprocal volume source)
        self.Fp = {}

    def e_(self, r, c, v):
        self.Erow.append(r), self.Ecol.append(c), self.Eval.append(v)

    def a_(self, r, c, v):
        self.Arow.append(r), self.Acol.append(c), self.Aval.append(v)

    def fp_(self, nd, col, v):
        self.Fp[(nd, col)] = self.Fp.get((nd, col), 0.0) + v

    def half_sum(self, x, nd):
        """Node value ∫ x over the node's control length (h/2 on each side)."""
        left = x[nd - 1] if nd > 0 else 0.0
        right = x[nd] if nd < self.n else 0.0
        return 0.5 * self.h * (left + right)

    def node_avg(self, x, nd):
        if nd == 0:
            return x[0]
        if nd == self.n:
            return x[self.n - 1]
        return 0.5 * (x[nd - 1] + x[nd])


def _shoulder_weights(pr, shoulders):
    """Per node, 1 where it carries the pressure part of T_e (and so the shoulder force): the
    places `shoulders` selects among top, joints and bit; inside a uniform section both
    readings give the same Poisson force."""
    n = pr["n"]
    if shoulders is True or shoulders is False:
        where = {"top", "joints", "bit"} if shoulders else set()
    else:
        where = set(shoulders)
        if not where <= {"top", "joints", "bit"}:
            raise ValueError(f"shoulders {shoulders!r}: a bool or a subset of top, joints, bit")
    joint = np.zeros(n + 1, dtype=bool)
    joint[1:n] = (pr["api"][1:] != pr["api"][:-1]) | (pr["apo"][1:] != pr["apo"][:-1])
    S_node = np.ones(n + 1)
    S_node[joint] = 1.0 if "joints" in where else 0.0
    S_node[0] = 1.0 if "top" in where else 0.0
    S_node[n] = 1.0 if "bit" in where else 0.0
    if not where:
        S_node[:] = 0.0
    return S_node


def _axial_rows(asm, S_node, P, sh, ri, ro, strain_law, top_axial, bottom_axial, drum_mass):
    """The string's axial momentum at the nodes (with the mud's pressure and wall-shear forces,
    the drum at the top, the WOB at the bit) and its strain rate at the centres."""
    pr, n, off, extra = asm.pr, asm.n, asm.off, asm.extra
    U, QI, QO, EPS, PI, PO = off["u"], off["q_i"], off["q_o"], off["eps"], off["p_i"], off["p_o"]
    nu = pr["poisson_ratio"]
    m0, ea, api, apo = pr["m0"], pr["ea"], pr["api"], pr["apo"]
    a_, e_, fp_ = asm.a_, asm.e_, asm.fp_
    for nd in range(n + 1):
        row = U + nd
        mass = asm.half_sum(m0, nd)
        if nd == 0 and top_axial == "fixed":
            a_(row, U, 1.0)
            continue
        if nd == n and bottom_axial == "clamped":
            a_(row, U + n, 1.0)
            continue
        if nd == 0 and top_axial == "drum":
            mass += drum_mass
        elif nd == 0 and top_axial != "free":
            raise ValueError(f"top_axial {top_axial!r}: 'drum', 'fixed' or 'free'")
        e_(row, U + nd, mass)
        if strain_law == "lame":
            te_p = S_node[nd] * (1.0 - 2.0 * nu * P)      # pressure part of T_e
            f_p = S_node[nd] + (1.0 - S_node[nd]) * 2.0 * nu * P   # factor of A ∂p/∂s
        else:               # T_e = EA*ε: no pressure part, the full A ∂p/∂s
            te_p, f_p = 0.0, 1.0
        if nd < n:          # + T_e of the centre below
            a_(row, EPS + nd, ea[nd])
            fp_(nd, PO + nd, te_p * apo[nd])
            fp_(nd, PI + nd, -te_p * api[nd])
        if nd > 0:          # − T_e of the centre above
            a_(row, EPS + nd - 1, -ea[nd - 1])
            fp_(nd, PO + nd - 1, -te_p * apo[nd - 1])
            fp_(nd, PI + nd - 1, te_p * api[nd - 1])
        if 0 < nd < n:      # A_pi ∂p_i/∂s − A_po ∂p_o/∂s over the node's control length
            ai_n, ao_n = asm.node_avg(api, nd), asm.node_avg(apo, nd)
            fp_(nd, PI + nd, f_p * ai_n)
            fp_(nd, PI + nd - 1, -f_p * ai_n)
            fp_(nd, PO + nd, -f_p * ao_n)
            fp_(nd, PO + nd - 1, f_p * ao_n)
        if sh:
            a_(row, QI + nd, asm.half_sum(api * ri, nd))
            a_(row, QO + nd, asm.half_sum(pr["ann_shear_area"] * ro, nd))
        if nd == n:
            if bottom_axial == "bit":
                a_(row, extra["wob"], -1.0)
            elif bottom_axial != "free":
                raise ValueError(f"bottom axial {bottom_axial!r}: 'bit', 'clamped' or 'free'")
    for (nd, col), v in asm.Fp.items():
        a_(U + nd, col, v)
    for c in range(n):
        row = EPS + c
        e_(row, EPS + c, ea[c] * asm.h)
        a_(row, U + c + 1, ea[c])
        a_(row, U + c, -ea[c])


def _fluid_rows(asm, ri, ro, top_pipe, bottom_fluid, co, scale_eps, cross_compliance, displacement,
                strain_area_scale):
    """The mud's momentum at the nodes of pipe and annulus (the pump at the top, the jump
    through motor and nozzles at the bottom) and its mass balance at the centres (the walls'
    compliance and the strain's change of the areas, or the displaced volume)."""
    pr, n, off, extra, h = asm.pr, asm.n, asm.off, asm.extra, asm.h
    U, QI, QO, PI, PO = off["u"], off["q_i"], off["q_o"], off["p_i"], off["p_o"]
    li, lo = pr["rho_i"] / pr["area_i"], pr["rho_o"] / pr["area_o"]
    a_, e_ = asm.a_, asm.e_
    for nd in range(n + 1):
        for kind, Q, Pk, ll, rr in (("i", QI, PI, li, ri), ("o", QO, PO, lo, ro)):
            row = Q + nd
            if nd == 0 and kind == "i" and top_pipe == "pump":
                a_(row, Q, 1.0)
                continue
            if nd == 0 and kind == "i" and top_pipe != "open":
                raise ValueError(f"top_pipe {top_pipe!r}: 'pump' or 'open'")
            if nd == n:
                continue    # the bottom below
            e_(row, Q + nd, asm.half_sum(ll, nd))
            a_(row, Q + nd, -asm.half_sum(rr, nd))
            a_(row, Pk + nd, -1.0)                 # −(p_c+ − p_c−); p(0) = 0 at an open top
            if nd > 0:
                a_(row, Pk + nd - 1, 1.0)
    # bottom of the lines
    rq = rowq = QI + n          # δQ through motor and nozzles: the pipe's last node
    rowo = QO + n
    if bottom_fluid == "closed":
        a_(rowq, QI + n, 1.0)
        a_(rowo, QO + n, 1.0)
    elif bottom_fluid in ("motor", "nozzle", "open"):
        # pipe and annulus half cells: (h/2)(L_i + L_o) dQ/dt = (p_i − p_o)_last − Δp_bottom − …
        a_(rowo, QO + n, 1.0)
        a_(rowo, QI + n, 1.0)
        e_(rowq, rq, 0.5 * h * (li[-1] + lo[-1]))
        a_(rowq, rq, -0.5 * h * (ri[-1] + ro[-1]))
        a_(rowq, PI + n - 1, 1.0)
        a_(rowq, PO + n - 1, -1.0)
        if bottom_fluid in ("motor", "nozzle"):
            a_(rowq, rq, -co.nozzle_motor_resistance)
        if bottom_fluid == "motor":
            a_(rowq, extra.get("lagged_motor_torque", extra["motor_torque"]), -co.pressure_slope)
    else:
        raise ValueError(f"bottom fluid {bottom_fluid!r}: 'motor', 'nozzle', 'open' or 'closed'")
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
        for (nd, col), v in asm.Fp.items():
            a_(col, U + nd, -strain_area_scale * v)


def _torsion_rows(asm, top_torsion, bottom_torsion):
    """The string's angular momentum at the nodes (the motor's reaction at the bit) and its
    torque rate at the centres."""
    pr, n, off, extra, h = asm.pr, asm.n, asm.off, asm.extra, asm.h
    W, B = off["omega"], off["torque"]
    rip, gip = pr["rip"], pr["gip"]
    a_, e_ = asm.a_, asm.e_
    drive = top_torsion if isinstance(top_torsion, TopDrive) else None
    for nd in range(n + 1):
        row = W + nd
        if nd == 0 and drive is not None:
            _top_drive_rows(asm, drive)
            continue
        if nd == 0 and top_torsion == "fixed":
            a_(row, W, 1.0)
            continue
        if nd == 0 and top_torsion != "free":
            raise ValueError(f"top_torsion {top_torsion!r}: 'fixed', 'free' or a TopDrive")
        if nd == n and bottom_torsion == "fixed":
            a_(row, W + n, 1.0)
            continue
        e_(row, W + nd, asm.half_sum(rip, nd))
        if nd < n:
            a_(row, B + nd, 1.0)
        if nd > 0:
            a_(row, B + nd - 1, -1.0)
        if nd == n:
            if bottom_torsion == "motor":
                a_(row, extra["motor_torque"], -1.0)        # B(L) = −B_m
            elif bottom_torsion != "free":
                raise ValueError(f"bottom torsion {bottom_torsion!r}: 'motor', 'free' or 'fixed'")
    for c in range(n):
        row = B + c
        e_(row, B + c, h / gip[c])
        a_(row, W + c + 1, 1.0)
        a_(row, W + c, -1.0)


@dataclass(frozen=True)
class TopDrive:
    """A top drive at the string's top torsion port, linearised about its steady state (speed
    ω_g, motor torque = surface torque; the torque limit inactive): MODEL.md §12.

        (m_half + J) dω(0)/dt = B_c0 + T_m          rigid quill: drive and top half cell move as one
        T_s = (m_half T_m − J B_c0)/(m_half + J)     the quill torque (−B(0) of the string)
        dI/dt = ω_ref − ω(0),  T_cmd = k_p (ω_ref − ω(0)) + k_i I,  τ_m dT_m/dt = T_cmd − T_m
        impedance: ω_ref = −(T_s − T̄_s)/Z,  τ_f dT̄_s/dt = T_s − T̄_s   (pi: ω_ref = 0)
    """
    inertia: float              # J_td, kg·m²
    kp: float                   # N·m·s/rad
    ki: float                   # N·m/rad
    torque_lag: float = 0.0     # τ_m, s (0: T_m = T_cmd)
    impedance: float | None = None    # Z of the reference, N·m·s (None: a plain PI)
    filter_time: float = 1.0    # τ_f, s

    def __post_init__(self):
        if not self.inertia >= 0.0 or not self.kp >= 0.0 or not self.ki >= 0.0 or not self.torque_lag >= 0.0:
            raise ValueError(f"top drive {self}: inertia, gains and lag must be ≥ 0")
        if self.impedance is not None and not (self.impedance > 0.0 and self.filter_time > 0.0):
            raise ValueError(f"top drive {self}: the impedance and the filter time must be > 0")


def _top_drive_rows(asm, drive):
    """The top node with the drive on it, and the drive's controller (TopDrive)."""
    pr, off, extra = asm.pr, asm.off, asm.extra
    W, B = off["omega"], off["torque"]
    a_, e_ = asm.a_, asm.e_
    m_half = asm.half_sum(pr["rip"], 0)
    xi, xm, xs = extra["drive_integral"], extra["drive_torque"], extra["quill_torque"]
    e_(W, W, m_half + drive.inertia)
    a_(W, B, 1.0)
    a_(W, xm, 1.0)
    # the quill torque, algebraic
    a_(xs, xs, m_half + drive.inertia)
    a_(xs, xm, -m_half)
    a_(xs, B, drive.inertia)
    # ω_ref − ω(0) as coefficients of the unknowns
    err = {W: -1.0}
    if drive.impedance is not None:
        xf = extra["filtered_quill_torque"]
        err[xs] = -1.0 / drive.impedance
        err[xf] = 1.0 / drive.impedance
        e_(xf, xf, drive.filter_time)
        a_(xf, xf, -1.0)
        a_(xf, xs, 1.0)
    e_(xi, xi, 1.0)
    for col, v in err.items():
        a_(xi, col, v)
    # τ_m dT_m/dt = k_p (ω_ref − ω) + k_i I − T_m
    if drive.torque_lag > 0.0:
        e_(xm, xm, drive.torque_lag)
    a_(xm, xm, -1.0)
    a_(xm, xi, drive.ki)
    for col, v in err.items():
        a_(xm, col, drive.kp * v)


def _bottom_rows(asm, bot, co, rotor, motor_torque_lag):
    """The bit, the motor and the rotor (or identity rows for a passive bottom), and the motor
    torque's lag in the fluid jump."""
    n, off, extra = asm.n, asm.off, asm.extra
    U, QI, W = off["u"], off["q_i"], off["omega"]
    a_, e_ = asm.a_, asm.e_
    coupled = bot["torsion"] == "motor" or bot["axial"] == "bit" or bot["fluid"] == "motor"
    xr, xm, xc, xh, xg = (extra[k_] for k_ in ("rotor", "motor_torque", "bit_torque", "depth_of_cut", "wob"))
    if coupled:
        if not (bot["torsion"] == "motor" and bot["axial"] == "bit" and bot["fluid"] == "motor"):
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
    if motor_torque_lag > 0.0:
        # τ dB̃_m/dt = B_m − B̃_m
        xl = extra["lagged_motor_torque"]
        e_(xl, xl, motor_torque_lag)
        a_(xl, xl, -1.0)
        a_(xl, xm, 1.0)


def _scaled(E, A, extra, co):
    """E and A with the symmetric diagonal scaling x = d y, d = 1/sqrt(E_ii) (unit energy per
    variable) for the dynamic unknowns and typical magnitudes for the algebraic ones; dynamic
    rows scaled like their variable (keeps E symmetric), algebraic rows by their size.
    Returns (E, A, d)."""
    from scipy import sparse
    nx = E.shape[0]
    xr, xm, xc, xh, xg = (extra[k_] for k_ in ("rotor", "motor_torque", "bit_torque", "depth_of_cut", "wob"))
    diag = np.asarray(E.diagonal()).copy()
    d = np.ones(nx)
    dyn = diag > 0
    d[dyn] = 1.0 / np.sqrt(diag[dyn])
    typical = {xr: 1.0, xm: co.motor_torque, xc: co.motor_torque, xh: co.depth_of_cut, xg: co.wob}
    for name in ("drive_torque", "quill_torque"):
        if name in extra:
            typical[extra[name]] = co.motor_torque
    for x_, v in typical.items():
        if not dyn[x_]:
            d[x_] = v
    Dm = sparse.diags(d)
    E = (E @ Dm).tocsc()
    A = (A @ Dm).tocsc()
    rs = np.ones(nx)
    rs[dyn] = d[dyn]
    absA = abs(A).max(axis=1).toarray().ravel()
    alg = ~dyn
    rs[alg] = 1.0 / np.where(absA[alg] > 0, absA[alg], 1.0)
    Rm = sparse.diags(rs)
    return (Rm @ E).tocsc(), (Rm @ A).tocsc(), d
