"""Linearisation of the bottom laws (PDM, PDC bit, motor + nozzle) at the steady operating
point: BottomCoefficients and bottom_coefficients."""

from __future__ import annotations

from dataclasses import dataclass, field

from drillsim.modal.common import TWO_PI
from drillsim.physics.nozzle import nozzle_pressure_drop_dq
from drillsim.solver import layout as L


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
