"""Verification of the steady state (MODEL.md §9, paper §4.1, eqs. 37–40).

Every expected value is computed here from the formulas of MODEL.md (§3 axial equation, §4
torsion, §5 PDM, §6 bit, §7 drawworks, §8 boundary conditions), from the scenario's own numbers,
and compared with what ``drillsim.steady.steady_state`` reports. Nothing under test is called
to produce an expected value, except the Herschel–Bulkley loss law of drillsim.physics.rheology
(cross-checked against API RP 13D in tests/test_rheology.py), which is used as a given
constitutive law to evaluate the frictional losses of the reported flow.

Conventions: SI units; ``Q̄`` is the motor's relative flow Q_i(L)/Q_nom. The pump rate is the
volumetric rate at the standpipe, so the compressed mud at the bit gives Q̄ ≈ 0.9905 < 1 for the
paper's case; the closed forms are checked with the Q̄ the steady state reports, and separately
at Q̄ = 1 on the laws alone.
"""

import math

import numpy as np
import pytest

from drillsim.physics.bit import rop_from_bit_speed
from drillsim.physics.pdm import motor_torque, relative_speed
from drillsim.physics.rheology import annulus_pressure_gradient, pipe_pressure_gradient
from drillsim.scenario import load_scenario
from drillsim.solver.model import FRICTION_REGULARISATION_SPEED
from drillsim.steady import steady_state

TWO_PI = 2.0 * math.pi
DEG = math.pi / 180.0

_CACHE = {}


def _steady(name, *overrides):
    """(scenario, steady state) of a shipped scenario with overrides, computed once per test run."""
    key = (name, tuple(overrides))
    if key not in _CACHE:
        sc = load_scenario(name, overrides=list(overrides))
        _CACHE[key] = (sc, steady_state(sc))
    return _CACHE[key]


def _rel(a, b):
    return abs(a - b) / abs(b)


# the steady point is the scheme's fixed point, converged to round-off: measured ≤ 3.9e-16 on
# every closed form below that uses this (most are exactly 0); 10x that
ROUNDOFF = 4e-15


# ------------------------------------------------------------------------ laws, from MODEL.md


def _bit_law(sc, e=None):
    """Parameters of the bit law of MODEL.md §6 (r_b, e, ζ, κ, l, μγ = μ·γ) from the scenario."""
    bit = sc["bit"]
    rb = 0.5 * bit["diameter"]
    e = sc["formation"]["intrinsic_energy"] if e is None else e
    zeta, kappa, wear = bit["cutting_ratio"], bit["contact_slope"], bit["wear_flat_width"]
    mug = bit["wear_friction"] * bit["orientation_constant"]
    return rb, e, zeta, kappa, wear, mug


def _bit_speed(sc, tob, qrel, omega_g):
    """Eq. 23a: Ω = ω_s + Q̄ Ω_I [1 − (B_m/(Q̄ B_max))^β], B_m = B_c at steady state."""
    pdm = sc["pdm"]
    return omega_g + qrel * pdm["idle_speed"] * (
        1.0 - (tob / (qrel * pdm["stall_torque"])) ** pdm["nonlinearity"])


def _surface(sc, key):
    v = sc["surface"][key]
    return float(v) if not isinstance(v, dict) else float(v["value"][0])


# ------------------------------------------------------------------------ 1. closed forms, sharp


@pytest.mark.parametrize("wob, energy", [(37e3, 120e6), (52e3, 120e6), (37e3, 180e6)])
def test_closed_form_sharp_bit(wob, energy):
    """Eqs. 37–40 for the sharp bit: h = G_b/(r_b e ζ), TOB = ½ r_b² e h,
    Ω = ω_g + Q̄ Ω_I [1 − (TOB/(Q̄ B_max))^β], ROP = h Ω/2π, with the Q̄ of the steady state;
    each to round-off (ROUNDOFF)."""
    sc, st = _steady("paper", f"bit.wob_initial={wob!r}", f"formation.intrinsic_energy={energy!r}")
    pt = st.point
    rb = 0.5 * sc["bit"]["diameter"]
    zeta = sc["bit"]["cutting_ratio"]
    omega_g = _surface(sc, "rotary_speed")
    pdm = sc["pdm"]
    qrel = pt["motor_flow_rel"]
    assert 0.98 < qrel < 1.0  # compressed mud at the bit: below the standpipe's rate

    h = wob / (rb * energy * zeta)
    tob = 0.5 * rb * rb * energy * h
    omega = omega_g + qrel * pdm["idle_speed"] * (
        1.0 - (tob / (qrel * pdm["stall_torque"])) ** pdm["nonlinearity"])
    rop = h * omega / TWO_PI

    assert pt["regime"] == "running"
    assert pt["wob_N"] == wob
    assert pt["stator_speed_rad_s"] == omega_g
    assert _rel(pt["depth_of_cut_m"], h) <= ROUNDOFF
    assert _rel(pt["tob_Nm"], tob) <= ROUNDOFF
    assert _rel(pt["bit_speed_rad_s"], omega) <= ROUNDOFF
    assert _rel(pt["rop_m_per_s"], rop) <= ROUNDOFF


def test_pure_law_at_rated_flow():
    """The laws alone at Q̄ = 1 (MODEL.md §11): 37 kN gives h 4.08 mm, TOB 2853 N·m,
    264.5 rpm, ROP 64.75 m/h; 52 kN gives 74.2 m/h. Forward (eq. 37, Ω from B_m) and inverse
    (eq. 40, u_R = Ω Q̄ B_max/(π r_b² e) · (1 − (Ω − ω_g)/(Q̄ Ω_I))^(1/β)) forms agree, and the
    library's relative_speed / motor_torque / rop_from_bit_speed reproduce them."""
    sc = load_scenario("paper")
    rb, e, zeta, kappa, wear, mug = _bit_law(sc)
    pdm = sc["pdm"]
    om_i, b_max, beta = pdm["idle_speed"], pdm["stall_torque"], pdm["nonlinearity"]
    omega_g, qrel = 12.0, 1.0
    slope = 1.0  # pumping-branch slope: irrelevant on the running branch

    def rop_of(wob):
        h = wob / (rb * e * zeta)
        tob = 0.5 * rb * rb * e * h
        omega = omega_g + qrel * om_i * (1.0 - (tob / (qrel * b_max)) ** beta)
        rop = h * omega / TWO_PI
        # eq. 40: the motor's inverse characteristic gives the torque, the bit law the ROP
        rop_inv = (omega * qrel * b_max / (math.pi * rb * rb * e)
                   * (1.0 - (omega - omega_g) / (qrel * om_i)) ** (1.0 / beta))
        assert _rel(rop_inv, rop) <= ROUNDOFF
        # the library's laws
        d_omega = relative_speed(tob, qrel, om_i, b_max, beta, slope)
        assert _rel(omega_g + d_omega, omega) <= ROUNDOFF
        assert _rel(motor_torque(omega - omega_g, qrel, om_i, b_max, beta, slope), tob) <= ROUNDOFF
        assert _rel(rop_from_bit_speed(omega, tob, rb, e, zeta, kappa, wear, mug), rop) <= ROUNDOFF
        return h, tob, omega, rop

    h, tob, omega, rop = rop_of(37e3)
    assert round(h * 1e3, 2) == 4.08
    assert round(tob) == 2853
    assert round(omega * 60.0 / TWO_PI, 1) == 264.5
    assert abs(rop * 3600.0 - 64.75) <= 0.01
    _, _, omega52, rop52 = rop_of(52e3)
    assert abs(rop52 * 3600.0 - 74.2) < 0.05  # MODEL.md quotes 74.2 (one decimal)
    assert round(omega52 * 60.0 / TWO_PI, 1) == 215.6  # "52 kN, 215.6 rpm" (MODEL.md §11)


def test_rop_scales_inversely_with_intrinsic_energy():
    """Sharp bit, same WOB: h ∝ 1/e while TOB = ½ r_b G_b/ζ does not depend on e, so the motor
    runs at the same speed with the same flow and ROP(180 MPa) = ROP(120 MPa) × 120/180."""
    _, st120 = _steady("paper")
    _, st180 = _steady("paper", "formation.intrinsic_energy=180e6")
    a, b = st120.point, st180.point
    assert _rel(b["rop_m_per_s"], a["rop_m_per_s"] * 120.0 / 180.0) <= ROUNDOFF
    assert _rel(b["depth_of_cut_m"], a["depth_of_cut_m"] * 120.0 / 180.0) <= ROUNDOFF
    for key in ("tob_Nm", "bit_speed_rad_s", "motor_flow_rel", "standpipe_pressure_Pa"):
        assert _rel(b[key], a[key]) <= ROUNDOFF, key


# ------------------------------------------------------------------------ 2. blunt bit


@pytest.mark.parametrize("wob, branch, overrides", [
    (37e3, "contact saturated", ()),
    (20e3, "wear-flat contact growing", ()),
    (37e3, "contact saturated", ("bit.wear_friction=0.45", "bit.orientation_constant=1.3")),
    (20e3, "wear-flat contact growing", ("bit.wear_friction=0.45", "bit.orientation_constant=1.3")),
])
def test_closed_form_blunt_bit(wob, branch, overrides):
    """Worn cutters, l = 2.1 mm (fig. 11): at 37 kN h ≥ l/κ, G_b = r_b e (ζ h + l),
    TOB = ½ r_b² e (h + μγ l); at 20 kN h < l/κ, G_b = r_b e h (ζ + κ),
    TOB = ½ r_b² e h (1 + μγ κ); μγ = bit.wear_friction × bit.orientation_constant (the
    overrides make the product 0.585, unlike either factor). Each to round-off (ROUNDOFF)."""
    sc, st = _steady("paper", "bit.wear_flat_width=2.1e-3", f"bit.wob_initial={wob!r}", *overrides)
    pt = st.point
    rb, e, zeta, kappa, wear, _ = _bit_law(sc)
    mug = sc["bit"]["wear_friction"] * sc["bit"]["orientation_constant"]
    if overrides:
        assert abs(mug - 0.585) < 3e-16  # measured 1.1e-16, 1 ulp of 0.585; under 3 ulps
    if branch == "contact saturated":
        h = (wob / (rb * e) - wear) / zeta
        assert h >= wear / kappa
        tob = 0.5 * rb * rb * e * (h + mug * wear)
    else:
        h = wob / (rb * e * (zeta + kappa))
        assert h < wear / kappa
        tob = 0.5 * rb * rb * e * h * (1.0 + mug * kappa)
    qrel = pt["motor_flow_rel"]
    omega = _bit_speed(sc, tob, qrel, _surface(sc, "rotary_speed"))
    assert pt["regime"] == "running"
    assert _rel(pt["depth_of_cut_m"], h) <= ROUNDOFF
    assert _rel(pt["tob_Nm"], tob) <= ROUNDOFF
    assert _rel(pt["bit_speed_rad_s"], omega) <= ROUNDOFF
    assert _rel(pt["rop_m_per_s"], h * omega / TWO_PI) <= ROUNDOFF


def test_fig11_is_the_blunt_paper_case():
    """fig11 at t = 0 is the paper's case with l = 2.1 mm: the same operating point."""
    _, a = _steady("fig11")
    _, b = _steady("paper", "bit.wear_flat_width=2.1e-3")
    for key in ("depth_of_cut_m", "tob_Nm", "bit_speed_rad_s", "rop_m_per_s", "hook_load_N",
                "standpipe_pressure_Pa"):
        assert _rel(a.point[key], b.point[key]) <= ROUNDOFF, key


# ------------------------------------------------------------------------ hydrostatics


def _hydrostatic_pressure(sc, y):
    """Linearly compressible mud at rest, P(0) = P_g: dP/dy = ρ g with P = c²(ρ − ρ0) + P0
    gives c² dρ/dy = ρ g, so ρ(y) = ρ_top exp(g y/c²), ρ_top = ρ0 + (P_g − P0)/c²."""
    mud = sc["mud"]
    c2 = mud["sound_speed"] ** 2
    rho0, p0 = mud["density"], mud["reference_pressure"]
    g = sc["numerics"]["gravity"]
    rho_top = rho0 + (_surface(sc, "back_pressure") - p0) / c2
    return c2 * (rho_top * np.exp(g * np.asarray(y) / c2) - rho0) + p0


def _planar_trajectory(sc):
    """Analytic planar trajectory of the survey: between stations the inclination changes at a
    constant rate (the minimum-curvature arc of a planar survey), so α(s) is piecewise linear,
    α′ piecewise constant and y(s) = y_k + (sin α − sin α_k)/α′ (or (s − s_k) cos α_k when
    α′ = 0). Returns f(s, piece_md) → (α, α′, y); piece_md picks the survey interval (so that a
    break point can be evaluated on either side)."""
    st = np.asarray(sc["trajectory"]["stations"], dtype=float)
    assert np.all(st[:, 2] == st[0, 2]), "planar surveys only"
    md, inc = st[:, 0], st[:, 1] * DEG
    if md[0] > 0.0:
        md, inc = np.concatenate([[0.0], md]), np.concatenate([[inc[0]], inc])
    rate = np.diff(inc) / np.diff(md) if md.size > 1 else np.zeros(0)
    y_st = [0.0]
    for k in range(md.size - 1):
        if rate[k] == 0.0:
            y_st.append(y_st[-1] + (md[k + 1] - md[k]) * math.cos(inc[k]))
        else:
            y_st.append(y_st[-1] + (math.sin(inc[k + 1]) - math.sin(inc[k])) / rate[k])

    def at(s, piece_md=None):
        piece_md = s if piece_md is None else piece_md
        k = int(np.searchsorted(md, piece_md, side="right")) - 1
        if k >= md.size - 1:  # beyond the last station: straight
            k = md.size - 1
            return inc[k], 0.0, y_st[k] + (s - md[k]) * math.cos(inc[k])
        k = max(k, 0)
        if rate[k] == 0.0:
            return inc[k], 0.0, y_st[k] + (s - md[k]) * math.cos(inc[k])
        a = inc[k] + rate[k] * (s - md[k])
        return a, rate[k], y_st[k] + (math.sin(a) - math.sin(inc[k])) / rate[k]

    return at, md


def _buoyed_weight_hydrostatic(sc, traj):
    """Σ over string sections of ρ_steel g A* ΔTVD − A_po ΔP_o + A_pi ΔP_i: the exact integral of
    the gravity and pressure terms of the axial equation (MODEL.md §3) for hydrostatic pressure,
    P_i = P_o = P(y), A_po = π/4 OD², A_pi = π/4 ID²."""
    g = sc["numerics"]["gravity"]
    rho_s = sc["steel"]["density"]
    total, s_top = 0.0, 0.0
    for sec in sc["string"]["sections"]:
        s_bot = s_top + sec["length"]
        y_top = traj(s_top)[2]
        y_bot = traj(s_bot)[2]
        a_po = 0.25 * math.pi * sec["outer_diameter"] ** 2
        a_pi = 0.25 * math.pi * sec["inner_diameter"] ** 2
        dp = float(_hydrostatic_pressure(sc, y_bot) - _hydrostatic_pressure(sc, y_top))
        total += rho_s * g * (a_po - a_pi) * (y_bot - y_top) - a_po * dp + a_pi * dp
        s_top = s_bot
    return total


PUMP_OFF = ("surface.pump_rate=0", "surface.rotary_speed=0")


@pytest.mark.parametrize("name", ["paper", "fig12"])
def test_pump_off_is_hydrostatic(name):
    """Pump and rotary table off: pipe and annulus pressures at the cell centres equal
    P(y) = c²(ρ_top e^{g y/c²} − ρ0) + P0 to 4e-12 relative, y the cell centre's TVD from the
    analytic trajectory; the motor is stalled (no flow): ROP 0, TOB 0, bit speed 0."""
    sc, st = _steady(name, *PUMP_OFF)
    traj, _ = _planar_trajectory(sc)
    y = np.array([traj(s)[2] for s in st.profiles["md_m"]])
    expected = _hydrostatic_pressure(sc, y)
    for key in ("pipe_pressure_Pa", "annulus_pressure_Pa"):
        err = np.max(np.abs(st.profiles[key] - expected) / expected)
        assert err <= 4e-12, (key, err)  # measured 3.4e-13 in both wells; 10x that
    pt = st.point
    assert pt["regime"] == "stalled"
    assert pt["rop_m_per_s"] == 0.0
    assert pt["tob_Nm"] == 0.0
    assert pt["bit_speed_rad_s"] == 0.0
    assert pt["mass_flow_kg_s"] == 0.0
    assert np.all(st.profiles["pipe_velocity_m_s"] == 0.0)
    assert np.all(st.profiles["annulus_velocity_m_s"] == 0.0)
    # measured 3.4e-14 (the hydrostatic integral over the cells); 10x that
    assert _rel(pt["bottomhole_pressure_Pa"], float(_hydrostatic_pressure(sc, traj(2110.0)[2]))) <= 4e-13
    # measured 0 Pa; P = c²(ρ − ρ0) + P0 has a floor of 1 ulp of c²ρ0 (4.8e-7 Pa): 2x that
    assert abs(pt["standpipe_pressure_Pa"] - _surface(sc, "back_pressure")) <= 1e-6


def test_pump_off_hook_load_is_buoyed_weight_vertical():
    """Vertical well, pump off: hook load T_e(0) = buoyed weight − WOB (no motion, so no
    friction, no fluid shear), the buoyed weight from the exact integral over the string
    sections; 1e-13 relative (measured 1.0e-14). The surface torque vanishes with the motor torque."""
    sc, st = _steady("paper", *PUMP_OFF)
    traj, _ = _planar_trajectory(sc)
    expected = _buoyed_weight_hydrostatic(sc, traj) - sc["bit"]["wob_initial"]
    assert _rel(st.point["hook_load_N"], expected) <= 1e-13
    assert st.point["surface_torque_Nm"] == 0.0


def test_pump_off_hook_load_is_buoyed_weight_j_well():
    """J well, pump off: hook load = buoyed weight − WOB, buoyed weight exact (analytic TVD).

    The scheme integrates the buoyancy through the face pressures (exact in TVD) but the
    steel weight m0 g cos α with cos α at the cell centre: the midpoint rule. Its error is
    bounded by m0 g Σ Δs³ max|(cos α)″|/24 over the build cells, (cos α)″ = −α′² cos α, about
    0.8 N here (_midpoint_weight_bound, with |cos α| ≤ 1); that bound is the tolerance."""
    sc, st = _steady("fig12", *PUMP_OFF)
    traj, _ = _planar_trajectory(sc)
    expected = _buoyed_weight_hydrostatic(sc, traj) - sc["bit"]["wob_initial"]
    bound = _midpoint_weight_bound(sc, st)
    err = st.point["hook_load_N"] - expected
    assert 0.5 < bound < 1.0
    assert abs(err) <= bound, (err, bound)


# ------------------------------------------------------------------------ 4. circulation loop


def _losses(sc, st):
    """Frictional losses per length at each cell's reported velocity and density
    (API RP 13D Herschel–Bulkley law; signed with the flow: p_i > 0 down the pipe, p_o < 0 in
    the annulus where v_o < 0)."""
    mud = sc["mud"]
    pr, w = st.profiles, st.model.well
    ty, k, n = mud["yield_stress"], mud["consistency"], mud["flow_index"]
    p_i = np.array([pipe_pressure_gradient(pr["pipe_velocity_m_s"][j], pr["pipe_density_kg_m3"][j],
                                           ty, k, n, w.pipe_id[j]) for j in range(w.n_cells)])
    p_o = np.array([annulus_pressure_gradient(pr["annulus_velocity_m_s"][j],
                                              pr["annulus_density_kg_m3"][j], ty, k, n,
                                              w.hole_diameter[j], w.pipe_od[j])
                    for j in range(w.n_cells)])
    return p_i, p_o


def _loop(sc, st):
    """Quantities of the circulation loop from the reported profiles and operating point."""
    mud, pdm, bit = sc["mud"], sc["pdm"], sc["bit"]
    c2 = mud["sound_speed"] ** 2
    pt, pr = st.point, st.profiles
    W = pt["mass_flow_kg_s"]
    q_g = _surface(sc, "pump_rate")
    rho_i, rho_o = pr["pipe_density_kg_m3"], pr["annulus_density_kg_m3"]
    v_i, v_o = pr["pipe_velocity_m_s"], pr["annulus_velocity_m_s"]
    # conduit areas of the end cells from the mass flux W = ρ A |v|
    a_i_top, a_i_bot = W / (rho_i[0] * v_i[0]), W / (rho_i[-1] * v_i[-1])
    a_o_top = W / (rho_o[0] * -v_o[0])
    rho_g = mud["density"] + (_surface(sc, "back_pressure") - mud["reference_pressure"]) / c2
    # ρ_i(L) from the motor's relative flow: Q_i(L) = W/ρ_i(L) = Q̄ Q_nom
    rho_b = W / (pt["motor_flow_rel"] * pdm["rated_flow"])
    q_b = W / rho_b
    k_p = pdm["pressure_slope"] if pdm["pressure_slope"] is not None else (
        pdm["idle_speed"] / pdm["rated_flow"])
    motor_dp = pdm["drag_coefficient"] * rho_b * q_b + k_p * pt["tob_Nm"]
    nozzle_dp = rho_b * q_b * q_b / (2.0 * (bit["discharge_coefficient"] * bit["nozzle_area"]) ** 2)
    return dict(c2=c2, W=W, q_g=q_g, rho_i=rho_i, rho_o=rho_o, v_i=v_i, v_o=v_o,
                a_i_top=a_i_top, a_i_bot=a_i_bot, a_o_top=a_o_top, rho_g=rho_g, rho_b=rho_b,
                q_b=q_b, motor_dp=motor_dp, nozzle_dp=nozzle_dp,
                v_top=-W / (rho_g * a_o_top), v_sp=q_g / a_i_top, v_b=W / (rho_b * a_i_bot),
                rho_sp=W / q_g)


@pytest.mark.parametrize("name", ["paper", "fig11", "fig12"])
def test_motor_and_nozzle_pressure_drops(name):
    """ΔP_d = ξ_d ρ_i(L) Q_i(L) + k_p B_m (eqs. 24–25, k_p = Ω_I/Q_nom) and
    ΔP_h = ρ Q²/(2 C_d² A_n²) at the motor's flow Q_i(L) = Q̄ Q_nom and ρ_i(L) = W/Q_i(L);
    the pump's mass flux W = ρ_sp Q_g with P_sp = c²(ρ_sp − ρ0) + P0. To round-off (ROUNDOFF)."""
    sc, st = _steady(name)
    lp = _loop(sc, st)
    pt, mud = st.point, sc["mud"]
    assert _rel(pt["motor_dp_Pa"], lp["motor_dp"]) <= ROUNDOFF
    assert _rel(pt["nozzle_dp_Pa"], lp["nozzle_dp"]) <= ROUNDOFF
    p_sp = lp["c2"] * (lp["rho_sp"] - mud["density"]) + mud["reference_pressure"]
    assert _rel(pt["standpipe_pressure_Pa"], p_sp) <= ROUNDOFF
    assert pt["pump_rate_m3_s"] == _surface(sc, "pump_rate")


@pytest.mark.parametrize("name", ["paper", "fig11", "fig12"])
def test_circulation_loop_in_bernoulli_form(name):
    """Loop balance in the conserved variables of MODEL.md §2, R = ½v² + c² ln(ρ/ρ0) − g y.

    Steady, the momentum equation is exactly dR/ds = Φ = −p/ρ. Around the loop:
        R_o(0) = ½v_o(0)² + c² ln(ρ_g/ρ0),   ρ_g = ρ0 + (P_g − P0)/c²     (wellhead)
        R_o(L) = R_o(0) + ∫ −p_o/ρ_o ds                                    (annulus, up-flow)
        R_i(L) = R_o(L) + (ΔP_d + ΔP_h)/ρ_i(L)                              (eq. 34)
        R_i(0) = R_i(L) − ∫ −p_i/ρ_i ds                                    (pipe)
        ½ (Q_g/A_i(0))² + c² ln(ρ_sp/ρ0) = R_i(0),  P_sp = c²(ρ_sp − ρ0) + P0.
    The integrals are evaluated with the cell-midpoint rule of the profiles (losses from the
    rheology law at each cell's velocity and density, lengths from the grid); the bottom jump is
    solved for ρ_i(L) with ΔP_d, ΔP_h from MODEL.md §5 and the orifice law.

    Tolerance: the scheme's steady state is built with exactly this quadrature (each cell
    R_j = R_face ± ½Δs Φ(R_j), faces shared), so the discretisation guarantees the balance to
    the convergence of the fixed point (1e-15 in R and W): round-off (ROUNDOFF; measured
    exactly 0 in the three wells) is asserted for P_sp, P_o(L) (the bottom-hole pressure) and
    Q̄. (A different quadrature would differ at O(Δs²): the loss varies smoothly within each
    string/hole section, the sections' ends are cell faces.)"""
    sc, st = _steady(name)
    pt, w = st.point, st.model.well
    mud, pdm, bit = sc["mud"], sc["pdm"], sc["bit"]
    rho0, p0, g = mud["density"], mud["reference_pressure"], sc["numerics"]["gravity"]
    lp = _loop(sc, st)
    c2, W = lp["c2"], lp["W"]
    p_i, p_o = _losses(sc, st)
    ds = w.cell_length
    y_bit = w.face_tvd[-1]

    r_o_top = 0.5 * lp["v_top"] ** 2 + c2 * math.log(lp["rho_g"] / rho0)
    r_o_bot = r_o_top + float(np.sum(ds * (-p_o / lp["rho_o"])))
    rho_o_bot = rho0 * math.exp((r_o_bot + g * y_bit - 0.5 * lp["v_o"][-1] ** 2) / c2)
    bhp = c2 * (rho_o_bot - rho0) + p0
    assert _rel(pt["bottomhole_pressure_Pa"], bhp) <= ROUNDOFF

    k_p = pdm["idle_speed"] / pdm["rated_flow"]
    cd_an = bit["discharge_coefficient"] * bit["nozzle_area"]
    rho_b = lp["rho_i"][-1]
    for _ in range(100):  # fixed point for ρ_i(L) (contraction ≈ 1e-3)
        q_b = W / rho_b
        dp = (pdm["drag_coefficient"] * rho_b * q_b + k_p * pt["tob_Nm"]
              + rho_b * q_b * q_b / (2.0 * cd_an * cd_an))
        r_i_bot = r_o_bot + dp / rho_b
        v_b = W / (rho_b * lp["a_i_bot"])
        rho_b = rho0 * math.exp((r_i_bot + g * y_bit - 0.5 * v_b * v_b) / c2)
    assert _rel(pt["motor_flow_rel"], W / rho_b / pdm["rated_flow"]) <= ROUNDOFF

    r_i_top = r_i_bot - float(np.sum(ds * (-p_i / lp["rho_i"])))
    rho_sp = rho0 * math.exp((r_i_top - 0.5 * lp["v_sp"] ** 2) / c2)
    p_sp = c2 * (rho_sp - rho0) + p0
    assert _rel(pt["standpipe_pressure_Pa"], p_sp) <= ROUNDOFF
    assert _rel(rho_sp * lp["q_g"], W) <= ROUNDOFF  # the pump's mass flux closes the loop


# the pressure form against the scheme's R-form quadrature: measured ≤ 5.5e-9 relative (fig11's
# loop; fig12's pipe 4.6e-9, annulus 4.4e-9); 10x that
LOOP_PRESSURE_FORM = 6e-8


def _kinetic(rho_cells, v_cells, rho_start, v_start, rho_end, v_end):
    """∫ ρ d(½v²) along a conduit, trapezoidal over the steps between the end faces and the
    cells (the velocity is cell-constant in the scheme; it steps at the faces)."""
    r = np.concatenate([[rho_start], rho_cells, [rho_end]])
    v = np.concatenate([[v_start], v_cells, [v_end]])
    return float(np.sum(0.5 * (r[1:] + r[:-1]) * 0.5 * np.diff(v * v)))


@pytest.mark.parametrize("name", ["paper", "fig11", "fig12"])
def test_circulation_loop_in_pressure_form(name):
    """The same loop in static pressures. With dP = c² dρ = ρ d(c² ln ρ), the steady momentum
    equation is exactly dP = (ρ g cos α − p) ds − ρ d(½v²):
        pipe:     P_i(L) = P_sp + ∫ (ρ_i g cos α − p_i) ds − ∫ ρ_i d(½v_i²)
        annulus:  P_o(L) = P_g  + ∫ (ρ_o g cos α + |p_o|) ds − ∫ ρ_o d(½v_o²)
        bit:      P_i(L) − P_o(L) = c² ρ_o(L) (e^X − 1),
                  X = [(ΔP_d + ΔP_h)/ρ_i(L) − ½(v_i(L)² − v_o(L)²)]/c²     (eq. 34 in P)
    with ∫ ρ g cos α ds = Σ ρ_j g Δy_j (Δy the cells' TVD increments), the losses at the cell
    values and the kinetic terms trapezoidal over the velocity steps. P_i(L) = c²(ρ_i(L) − ρ0)
    + P0 with ρ_i(L) = W/(Q̄ Q_nom).

    Note the bit line: the static jump is not ΔP_d + ΔP_h. To second order it is
    ΔP − ½ρ(v_i² − v_o²) − ΔP²/(2ρc²) (≈ −19 kPa − 11 kPa here); the naive static balance
    P_sp = P_g + Σ hydrostatic + Σ losses + ΔP_d + ΔP_h misses by ≈ 1.4e-3 of P_sp.

    Tolerance: the scheme's faces carry R exactly; converted to P each half cell differs from
    the linear form by O(ρ c² a²), a = (½ΔsΦ + g δy)/c² ≈ 2e-5, and these cancel between the
    two halves of a cell except where δy differs between the halves (the build: ≈ 0.2 Pa in all);
    the trapezoidal kinetic steps err by < 0.1 Pa. Measured ≤ 5.5e-9 relative over the three
    wells (0.16 Pa of P_i(L) in fig12's build, 0.05 Pa in the vertical wells), well inside that
    budget; LOOP_PRESSURE_FORM (10x the measured) is asserted."""
    sc, st = _steady(name)
    pt, w = st.point, st.model.well
    mud = sc["mud"]
    rho0, p0, g = mud["density"], mud["reference_pressure"], sc["numerics"]["gravity"]
    lp = _loop(sc, st)
    c2 = lp["c2"]
    p_i, p_o = _losses(sc, st)
    ds, dy = w.cell_length, np.diff(w.face_tvd)
    p_g = _surface(sc, "back_pressure")
    p_sp, p_bh = pt["standpipe_pressure_Pa"], pt["bottomhole_pressure_Pa"]
    rho_o_bot = rho0 + (p_bh - p0) / c2
    p_i_bot = c2 * (lp["rho_b"] - rho0) + p0

    k_i = _kinetic(lp["rho_i"], lp["v_i"], lp["rho_sp"], lp["v_sp"], lp["rho_b"], lp["v_b"])
    pipe = p_sp + float(np.sum(lp["rho_i"] * g * dy - p_i * ds)) - k_i
    assert _rel(pipe, p_i_bot) <= LOOP_PRESSURE_FORM

    k_o = _kinetic(lp["rho_o"], lp["v_o"], lp["rho_g"], lp["v_top"], rho_o_bot, lp["v_o"][-1])
    annulus = p_g + float(np.sum(lp["rho_o"] * g * dy + np.abs(p_o) * ds)) - k_o
    assert _rel(annulus, p_bh) <= LOOP_PRESSURE_FORM

    dp = lp["motor_dp"] + lp["nozzle_dp"]
    x = (dp / lp["rho_b"] - 0.5 * (lp["v_b"] ** 2 - lp["v_o"][-1] ** 2)) / c2
    # no quadrature here: measured ≤ 1.4e-14 (round-off of P_i(L) − P_o(L)); 10x that
    assert _rel(p_i_bot - p_bh, c2 * rho_o_bot * math.expm1(x)) <= 1.5e-13

    # the three together: the standpipe pressure from the wellhead round the loop
    loop = (p_g + float(np.sum(lp["rho_o"] * g * dy + np.abs(p_o) * ds)) - k_o
            + c2 * rho_o_bot * math.expm1(x)
            - float(np.sum(lp["rho_i"] * g * dy - p_i * ds)) + k_i)
    assert _rel(loop, p_sp) <= LOOP_PRESSURE_FORM


# ------------------------------------------------------------------------ string: axial, torsion


def _face_pressure_steps(sc, st, rho, loss):
    """Pressure change across each cell as the scheme's faces carry it: the face values of R are
    R_j ± ½Δs Φ_j (Φ = −p/ρ) at the face depths, with the cell's velocity; so
    ρ_face = ρ_j exp((±½Δs Φ_j + g (y_face − y_j))/c²)."""
    mud, w = sc["mud"], st.model.well
    c2 = mud["sound_speed"] ** 2
    g = sc["numerics"]["gravity"]
    ds, y, yf = w.cell_length, w.tvd, w.face_tvd
    phi = -loss / rho
    rho_r = rho * np.exp((0.5 * ds * phi + g * (yf[1:] - y)) / c2)
    rho_l = rho * np.exp((-0.5 * ds * phi + g * (yf[:-1] - y)) / c2)
    return c2 * (rho_r - rho_l)


def _cell_loads(sc, st):
    """Axial load per length of MODEL.md §3 at each cell, from the reported profiles:
    A_pi ∂P_i/∂s − A_po ∂P_o/∂s + m0 g cos α − f_c + τ_pipe, τ_pipe = p_i A_pi + p_o A_ann D_p/(D_p + D_h),
    f_c = k f_n u/|V|, f_n = |w sin α − T_e α′|, w = g(m0 − A_po ρ_o + A_pi ρ_i); and the torque
    per length b = k f_n (¼ ω D0²)/|V|. |V| = sqrt(u² + (½ω D0)² + v_reg²) with the library's
    regularisation speed v_reg (MODEL.md §3: "regularise the velocity ratio near zero speed"),
    so that the comparison with the scheme's own quadrature can be made to round-off."""
    w, pr, pt = st.model.well, st.profiles, st.point
    g = sc["numerics"]["gravity"]
    rho_i, rho_o = pr["pipe_density_kg_m3"], pr["annulus_density_kg_m3"]
    p_i, p_o = _losses(sc, st)
    dpi = _face_pressure_steps(sc, st, rho_i, p_i)
    dpo = _face_pressure_steps(sc, st, rho_o, p_o)
    od, idd, hole = w.pipe_od, w.pipe_id, w.hole_diameter
    a_pi, a_po = 0.25 * math.pi * idd ** 2, 0.25 * math.pi * od ** 2
    a_ann = 0.25 * math.pi * hole ** 2 - a_po
    m0 = sc["steel"]["density"] * (a_po - a_pi)
    wb = g * (m0 - a_po * rho_o + a_pi * rho_i)
    t_e = pr["effective_tension_N"]
    u, omega = pt["rop_m_per_s"], pt["stator_speed_rad_s"]
    f_n = np.abs(wb * np.sin(w.inclination) - t_e * w.dinc_ds)
    speed = np.sqrt(u * u + (0.5 * omega * od) ** 2 + FRICTION_REGULARISATION_SPEED ** 2)
    f_c = w.friction_factor * f_n * u / speed
    b = w.friction_factor * f_n * 0.25 * omega * od * od / speed
    tau = p_i * a_pi + p_o * a_ann * od / (od + hole)
    load = (a_pi * dpi - a_po * dpo) / w.cell_length + m0 * g * w.cos_inclination - f_c + tau
    return load, b


@pytest.mark.parametrize("name", ["paper", "fig11", "fig12"])
def test_axial_balance_of_the_profile(name):
    """T_e(s) is the march of the axial equation up from T_e(L) = −G_b (MODEL.md §3, §9): with
    the loads recomputed from MODEL.md's formulas at the profile's cells (pressure gradients
    from the face values of the fluid fields, buoyed weight, Coulomb friction, fluid wall shear),
    T_e at each cell centre = −G_b + Σ_{k>j} Δs_k load_k + ½ Δs_j load_j and the hook load
    T_e(0) = −G_b + Σ Δs load, to 3e-12 of the hook load (the same cell quadrature as the
    scheme: measured ≤ 2.2e-13, 10x that)."""
    sc, st = _steady(name)
    w, pt = st.model.well, st.point
    load, _ = _cell_loads(sc, st)
    ds = w.cell_length
    inc = ds * load
    below = np.concatenate([np.cumsum(inc[::-1])[::-1][1:], [0.0]])
    t_pred = -pt["wob_N"] + below + 0.5 * inc
    hook = pt["hook_load_N"]
    # measured ≤ 2.2e-13 of the hook load (paper); 10x that
    assert np.max(np.abs(st.profiles["effective_tension_N"] - t_pred)) <= 3e-12 * hook
    assert _rel(hook, -pt["wob_N"] + float(np.sum(inc))) <= 2e-12  # measured 1.4e-13; 10x


def _soft_string(sc, st, substeps=10):
    """Independent soft-string torque-and-drag quadrature (Johancsik; MODEL.md §3–4).

    March T_e up from T_e(L) = −G_b with dT_e/ds = −[w cos α − |p_o| (A_po + A_ann D_p/(D_p+D_h)) − f_c]
    by classical RK4 on `substeps` steps per cell, with the analytic trajectory of the survey
    (α, α′, cos α evaluated at the RK nodes) and the cell's fluid state (densities, annular loss;
    the pipe's own loss cancels between ∂P_i/∂s and its wall shear). f_c = k f_n u/|V|,
    b = k f_n (½D0)(½ωD0)/|V|, f_n = |w sin α − T_e α′|, |V| = sqrt(u² + (½ωD0)²). Geometry
    (diameters, friction factors) from the scenario's sections.

    Returns (T_e(0), ∫ f_c ds, ∫ b ds, ∫ w (cos α − 1) ds, ∫ w cos α ds)."""
    traj, _ = _planar_trajectory(sc)
    w, pr, pt = st.model.well, st.profiles, st.point
    g, rho_s = sc["numerics"]["gravity"], sc["steel"]["density"]
    u, omega = pt["rop_m_per_s"], pt["stator_speed_rad_s"]
    _, p_o = _losses(sc, st)
    s_ends = np.cumsum([s["length"] for s in sc["string"]["sections"]])
    h_ends = np.array([h["depth"] for h in sc["hole"]["sections"]])

    def section_props(s):
        i = min(int(np.searchsorted(s_ends, s, side="right")), len(s_ends) - 1)
        k = min(int(np.searchsorted(h_ends, s, side="right")), len(h_ends) - 1)
        ss, hs = sc["string"]["sections"][i], sc["hole"]["sections"][k]
        return ss["outer_diameter"], ss["inner_diameter"], hs["diameter"], hs["friction_factor"]

    t_e = -pt["wob_N"]
    fric = torq = wdev = wcos = 0.0
    for j in range(w.n_cells - 1, -1, -1):
        s_top, s_bot = w.face_md[j], w.face_md[j + 1]
        mid = 0.5 * (s_top + s_bot)
        od, idd, hole, kf = section_props(mid)
        a_pi, a_po = 0.25 * math.pi * idd ** 2, 0.25 * math.pi * od ** 2
        a_ann = 0.25 * math.pi * hole ** 2 - a_po
        wb = g * (rho_s * (a_po - a_pi) - a_po * pr["annulus_density_kg_m3"][j]
                  + a_pi * pr["pipe_density_kg_m3"][j])
        drag = abs(p_o[j]) * (a_po + a_ann * od / (od + hole))
        vt = 0.5 * omega * od
        speed = math.sqrt(u * u + vt * vt)

        def rates(s, t):
            a, da, _ = traj(s, mid)
            fn = abs(wb * math.sin(a) - t * da)
            fc = kf * fn * u / speed
            return (wb * math.cos(a) - drag - fc, fc, kf * fn * 0.5 * od * vt / speed,
                    wb * (math.cos(a) - 1.0), wb * math.cos(a))

        hh = (s_bot - s_top) / substeps
        for i in range(substeps):
            s1 = s_bot - i * hh
            k1 = rates(s1, t_e)
            k2 = rates(s1 - 0.5 * hh, t_e + 0.5 * hh * k1[0])
            k3 = rates(s1 - 0.5 * hh, t_e + 0.5 * hh * k2[0])
            k4 = rates(s1 - hh, t_e + hh * k3[0])
            comb = [hh / 6.0 * (a + 2.0 * b + 2.0 * c + d) for a, b, c, d in zip(k1, k2, k3, k4)]
            t_e += comb[0]
            fric += comb[1]
            torq += comb[2]
            wdev += comb[3]
            wcos += comb[4]
    return t_e, fric, torq, wdev, wcos


def _midpoint_weight_bound(sc, st):
    """Bound of the midpoint-rule error of the scheme's steel weight Σ m0 g cos α_j Δs_j against
    m0 g ΔTVD: Σ m0 g Δs³ max|(cos α)″|/24, (cos α)″ = −α′² cos α."""
    traj, _ = _planar_trajectory(sc)
    w = st.model.well
    g, rho_s = sc["numerics"]["gravity"], sc["steel"]["density"]
    bound = 0.0
    for j in range(w.n_cells):
        _, da, _ = traj(w.md[j])
        bound += rho_s * w.steel_area[j] * g * w.cell_length[j] ** 3 * da * da / 24.0
    return bound


def test_vertical_hook_load_pump_on():
    """Vertical well, drilling: T_e(0) = −G_b + ∫ w ds − ∫ |p_o| (A_po + A_ann D_p/(D_p+D_h)) ds
    (buoyed weight minus WOB minus the annular flow's drag on the string; no contact force in a
    straight vertical hole, so no Coulomb friction). The independent quadrature differs from the
    scheme's only by the O(a³) pressure conversion of the face values (≈ 1e-4 N): measured
    4.2e-11 relative (2e-5 N), 5e-10 (10x) asserted.
    (The annular drag comes out at 16.0 kN; MODEL.md §7 estimates ≈ 14 kN.)"""
    sc, st = _steady("paper")
    t0, fric, torq, wdev, _ = _soft_string(sc, st)
    assert fric == 0.0 and torq == 0.0 and wdev == 0.0
    assert _rel(st.point["hook_load_N"], t0) <= 5e-10  # measured 4.2e-11; 10x that


def test_j_well_hook_load_by_torque_and_drag():
    """J well (fig12) against the vertical well (paper): the hook loads differ by
    ∫ w (cos α − 1) ds (the TVD difference) and the Coulomb drag −∫ f_c ds, f_c = k_t f_n u/|V|,
    plus the change of the annular drag and of the densities with TVD, ≈ 31 N here (1.7 % of the
    friction integral, so each well's own profiles are used: one w for both wells would not do).
    Checked as the difference of the two hook loads and for the J well alone.

    Error budget of the independent quadrature (RK4 with the analytic trajectory, 1 m steps)
    against the scheme (cell midpoint rule): the scheme's steel weight Σ m0 g cos α_j Δs_j is the
    midpoint rule of m0 g ΔTVD, bounded by _midpoint_weight_bound (≈ 0.75 N); the midpoint error
    of the friction integral is O(Δs² f_c″) ≈ 1e-3 N (f_n is smooth inside the build, whose ends
    are cell faces); the friction regularisation 1e-4 m/s ≈ 2e-5 N. Asserted: the error is at
    most the weight bound plus 1e-4 of the friction integral (≈ 0.2 N) — about 5 % of the 1 %
    the brief suggested, and what the discretisation supports."""
    sc_v, st_v = _steady("paper")
    sc_j, st_j = _steady("fig12")
    t_v, _, _, _, _ = _soft_string(sc_v, st_v)
    t_j, fric, _, _, _ = _soft_string(sc_j, st_j)
    bound = _midpoint_weight_bound(sc_j, st_j) + 1e-4 * fric
    assert 1.5e3 < fric < 2.5e3  # the friction integral, N
    err_j = st_j.point["hook_load_N"] - t_j
    assert abs(err_j) <= bound, (err_j, bound)
    diff_src = st_j.point["hook_load_N"] - st_v.point["hook_load_N"]
    diff_pred = t_j - t_v
    assert abs(diff_src - diff_pred) <= bound, (diff_src - diff_pred, bound)


def test_surface_torque_vertical_equals_tob():
    """Vertical well: no contact force, so B(0) = B(L): surface torque = TOB and the torque
    profile is −TOB everywhere, to round-off (ROUNDOFF; both measured exactly 0)."""
    for name in ("paper", "fig11"):
        _, st = _steady(name)
        assert _rel(st.point["surface_torque_Nm"], st.point["tob_Nm"]) <= ROUNDOFF
        assert np.all(np.abs(st.profiles["torque_Nm"] + st.point["tob_Nm"]) <= ROUNDOFF * st.point["tob_Nm"])


def test_surface_torque_j_well():
    """J well: surface torque = TOB + ∫ k f_n (½D0)(½ωD0)/|V| ds (MODEL.md §4), the integral
    from the independent soft-string quadrature. Its only error of note is through T_e in
    f_n = |w sin α − T_e α′| in the build: a T_e difference δT (≤ the hook-load bound, < 1 N)
    moves the integral by ≈ k ½D0 α′ ℓ_build δT ≈ 0.01 N·m per N; 1e-5 of the friction torque
    (≈ 0.06 N·m) is asserted (measured 1.0e-6, so that is also 10x the measured). The torque
    profile is the march B_j = −B_m − Σ_{k>j}Δs b_k − ½Δs_j b_j with b from MODEL.md at the
    profile's cells (measured 5.2e-16 of the surface torque; 6e-15, 10x, asserted)."""
    sc, st = _steady("fig12")
    _, _, torq, _, _ = _soft_string(sc, st)
    pt = st.point
    assert 5e3 < torq < 7e3
    assert abs(pt["surface_torque_Nm"] - (pt["tob_Nm"] + torq)) <= 1e-5 * torq
    _, b = _cell_loads(sc, st)
    inc = st.model.well.cell_length * b
    below = np.concatenate([np.cumsum(inc[::-1])[::-1][1:], [0.0]])
    b_pred = -pt["tob_Nm"] - below - 0.5 * inc
    # measured 5.2e-16 of the surface torque (2 ulps); 10x that
    assert np.max(np.abs(st.profiles["torque_Nm"] - b_pred)) <= 6e-15 * pt["surface_torque_Nm"]
    assert _rel(pt["surface_torque_Nm"], pt["tob_Nm"] + float(np.sum(inc))) <= ROUNDOFF


# ------------------------------------------------------------------------ drawworks


@pytest.mark.parametrize("name, overrides", [("paper", ()), ("fig12", ()),
                                             ("paper", ("drawworks.block_torque=1500",)),
                                             ("paper", ("drawworks.drum_radius=0.4",))])
def test_brake_torque_holds_the_drum(name, overrides):
    """Eq. 28 at rest: 0 = r_w T_e(0) − (B_w − B_a), so B_w0 = r_w · hook load + B_a, to
    round-off (ROUNDOFF; measured exactly 0)."""
    sc, st = _steady(name, *overrides)
    dw = sc["drawworks"]
    expected = dw["drum_radius"] * st.point["hook_load_N"] + dw["block_torque"]
    assert _rel(st.point["brake_torque_Nm"], expected) <= ROUNDOFF
    assert _rel(st.control_base, expected) <= ROUNDOFF


# ------------------------------------------------------------------------ the scheme's fixed point


# the scaled residual of the scheme at its steady point: measured 4.2e-11 (paper), 5.3e-11 (fig11),
# 5.5e-11 (fig12), the same with either reconstruction; 10x that
RESIDUAL = 6e-10


@pytest.mark.parametrize("name", ["paper", "fig11", "fig12"])
def test_residual_of_the_scheme(name):
    """One evaluation of the dynamic scheme at the steady state: scaled max |dU/dt| < RESIDUAL."""
    _, st = _steady(name)
    assert st.residual < RESIDUAL, st.residual


@pytest.mark.parametrize("name", ["paper", "fig12"])
def test_independent_of_reconstruction(name):
    """The steady state is the marched equilibrium, which both reconstructions keep (the limited
    deviation slopes vanish): first_order and muscl give the same operating point to 3e-13
    relative (measured 2.6e-14, the brake torque in fig12) and the same profiles to 8e-13 of each
    profile's largest value (measured 7.3e-14, the effective tension in fig12): 10x each."""
    _, a = _steady(name, "numerics.reconstruction=first_order")
    _, b = _steady(name, "numerics.reconstruction=muscl")
    assert a.point["regime"] == b.point["regime"]
    for key, va in a.point.items():
        if isinstance(va, float):
            vb = b.point[key]
            assert abs(va - vb) <= 3e-13 * max(abs(vb), 1e-300), key  # measured 2.6e-14; 10x
    for key, arr in a.profiles.items():
        scale = np.max(np.abs(b.profiles[key]))
        assert np.max(np.abs(arr - b.profiles[key])) <= 8e-13 * scale, key  # measured 7.3e-14; 10x
    assert a.residual < RESIDUAL and b.residual < RESIDUAL
