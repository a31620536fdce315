"""The solver's boundary laws (solver/boundary.py) in closed form, called directly on a
characteristic context: each face value meets its characteristic (R − zW = C, T_e + Zu = C, …,
MODEL.md §8, §10) and its law (pump, choke, rotary table, drum, bit, nozzle)."""

import math

import numpy as np
import pytest

from drillsim.physics import bit as bitlaw_mod
from drillsim.solver import boundary as B
from drillsim.solver import layout as L
from drillsim.solver import ports as P

C, RHO0, P0, G = 1400.0, 1377.0, 1e5, 9.81
RB, ZETA, KAPPA, WEAR, MUG = 0.108, 0.8, 0.6, 2e-3, 0.6
AN, CD = 4.4e-4, 0.95
ROUNDOFF = 1e-12


def _params():
    p = np.zeros(L.N_PARAM)
    p[L.P_C], p[L.P_RHO0], p[L.P_P0], p[L.P_G] = C, RHO0, P0, G
    p[L.P_RB], p[L.P_ZETA], p[L.P_KAPPA], p[L.P_WEAR], p[L.P_MUG] = RB, ZETA, KAPPA, WEAR, MUG
    p[L.P_AN], p[L.P_CD] = AN, CD
    p[L.P_BA], p[L.P_JW], p[L.P_RW], p[L.P_TW] = 3e3, 900.0, 0.6, 2.0
    return p


def _r(rho, v, depth):
    """R = ½v² + c² ln(ρ/ρ0) − g y (MODEL.md §2)."""
    return 0.5 * v * v + C * C * math.log(rho / RHO0) - G * depth


def _ctx(depth=0.0, c_a=-37e3):
    ctx = np.zeros(L.N_CONTEXT)
    ctx[L.K_ZI], ctx[L.K_ZO] = 2.1e8, 6.0e7
    ctx[L.K_AREA_IN], ctx[L.K_AREA_OUT] = 9e-3, 2.3e-2
    ctx[L.K_DEPTH] = depth
    ctx[L.K_RHO_IN], ctx[L.K_RHO_OUT] = 1380.0, 1379.0
    ctx[L.K_CI] = _r(1383.0, 2.8, depth) - ctx[L.K_ZI] * 1383.0 * 0.025
    ctx[L.K_CO] = _r(1380.0, -1.1, depth) + ctx[L.K_ZO] * 1380.0 * 0.025
    ctx[L.K_CA], ctx[L.K_ZA] = c_a, 1.5e5
    ctx[L.K_CT], ctx[L.K_ZT] = -4e3, 1.7e3
    return ctx


def test_surface_pump_choke_and_rotary_table():
    """Pipe: W = ρ Q_g and R(ρ, Q_g/A) = C_i + z_i W, the standpipe pressure P(ρ); annulus:
    ρ from P_g and R = C_o + z_o W_o at the root near zero flow; torsion B = C_t − Z_t ω_g."""
    y0 = 30.0   # a string top below the datum: the hydrostatic term counts
    ctx, p = _ctx(depth=y0), _params()
    face, diag = np.zeros(L.N_FACEVAL), np.zeros(L.N_DIAG)
    q, p_back, om = 0.025, 2e5, 6.28
    B.top_fluid(ctx, q, p_back, p, face, diag)
    B.top_torsion_from_velocity(ctx, om, face, diag)
    rho = face[L.Q_WI] / q
    zw = ctx[L.K_ZI] * face[L.Q_WI]
    assert face[L.Q_RI] == pytest.approx(ctx[L.K_CI] + zw, rel=ROUNDOFF)
    # C + zW cancels two terms of ≈ 7e9: R is exact to ~1e-14 of them
    assert _r(rho, q / ctx[L.K_AREA_IN], y0) == pytest.approx(face[L.Q_RI], abs=1e-14 * zw)
    assert diag[L.D_SPP] == pytest.approx(C * C * (rho - RHO0) + P0, rel=ROUNDOFF)
    rho_o = RHO0 + (p_back - P0) / C**2
    w_o = face[L.Q_WO]
    assert face[L.Q_RO] == pytest.approx(ctx[L.K_CO] + ctx[L.K_ZO] * w_o, rel=ROUNDOFF)
    assert _r(rho_o, w_o / (rho_o * ctx[L.K_AREA_OUT]), y0) == pytest.approx(
        face[L.Q_RO], abs=1e-14 * abs(ctx[L.K_ZO] * w_o))
    assert w_o < 0.0 and abs(w_o / rho_o) < 0.1   # returns up the annulus, the small root
    assert diag[L.D_FLOW_OUT] == pytest.approx(-w_o / rho_o, rel=ROUNDOFF)
    assert face[L.Q_W] == om
    assert face[L.Q_B] == pytest.approx(ctx[L.K_CT] - ctx[L.K_ZT] * om, rel=ROUNDOFF)
    assert diag[L.D_SURF_TORQUE] == -face[L.Q_B]


def test_surface_axial_face_and_drum():
    """T_e(0) = C_a − Z u(0) is the hook load; the drum step is eq. 28 by backward Euler."""
    ctx, p = _ctx(c_a=420e3), _params()
    face, diag = np.zeros(L.N_FACEVAL), np.zeros(L.N_DIAG)
    B.top_axial_from_velocity(ctx, 0.02, face, diag)
    assert face[L.Q_U] == 0.02 and diag[L.D_SRP] == 0.02
    assert face[L.Q_T] == pytest.approx(420e3 - 1.5e5 * 0.02, rel=ROUNDOFF) and diag[L.D_HOOK] == face[L.Q_T]
    dt, u0, brake, control, block = 1e-3, 0.02, 2.4e5, 2.2e5, 0.3
    bstate, new = np.zeros(L.N_BSTATE), np.zeros(L.N_BSTATE)
    bstate[L.B_DRUM_U], bstate[L.B_BRAKE], bstate[L.B_BLOCK] = u0, brake, block
    inputs = np.zeros(L.N_INPUT)
    inputs[L.IN_BWG] = control
    u, slope = P.drum_law(ctx[L.K_CA], ctx[L.K_ZA], bstate, new, inputs, p, dt)
    m_eq = p[L.P_JW] / p[L.P_RW] ** 2
    hook = ctx[L.K_CA] - ctx[L.K_ZA] * u
    assert m_eq * (u - u0) / dt == pytest.approx(hook - (brake - p[L.P_BA]) / p[L.P_RW], rel=1e-10)
    assert new[L.B_DRUM_U] == u and new[L.B_BLOCK] == pytest.approx(block + dt * u, rel=ROUNDOFF)
    assert new[L.B_BRAKE] == pytest.approx(control + (brake - control) * math.exp(-dt / p[L.P_TW]), rel=ROUNDOFF)
    # du(0)/dC of the implicit step: the drum's mass over the step against the string's impedance
    assert slope == pytest.approx(1.0 / (m_eq / dt + ctx[L.K_ZA]), rel=ROUNDOFF)
    u2, _s = P.drum_law(ctx[L.K_CA] + 1e3, ctx[L.K_ZA], bstate, new, inputs, p, dt)
    assert (u2 - u) / 1e3 == pytest.approx(slope, rel=1e-8)


def test_partner_velocity_law_and_rotary_table():
    """A partner's law v + s (C − C_ref) at the stage's invariant; the table's ω_g, slope 0."""
    bvel = np.zeros(L.N_BVEL)
    bvel[L.BV_BOTTOM_U:L.BV_BOTTOM_U + 3] = 0.01, -2e-6, -37e3
    v, s = P.velocity_law(bvel, L.BV_BOTTOM_U, -36e3)
    assert s == -2e-6 and v == pytest.approx(0.01 - 2e-6 * 1e3, rel=ROUNDOFF)
    inputs = np.zeros(L.N_INPUT)
    inputs[L.IN_OMG] = 12.0
    assert P.rotary_table_law(inputs) == (12.0, 0.0)


@pytest.mark.parametrize("bit_depth,c_a,expected", [
    (2105.0, -37e3, True),                 # on the bottom, pressed
    (2105.0, 37e3, False),                 # pulled off
    (2105.0 - 0.1, -37e3, False),          # 10 cm above: not reached within the step
    (2105.0 - 0.9 * 1e-3 * 37e3 / 1.5e5, -37e3, True),   # reached within the step
    (2105.0 - 1.1 * 1e-3 * 37e3 / 1.5e5, -37e3, False),
    (2105.0, 0.0, False),                  # resting on the bottom, not pressed
    (2105.0, -0.5, True),                  # pressed by half a newton
    (2105.0, -1e-3, True),                 # moves 7e-12 m in the step: within the tolerance
])
def test_bit_on_bottom(bit_depth, c_a, expected):
    """On bottom when −C_a > 0 and the free bit, u = −C_a/Z, reaches the hole within Δt."""
    assert B.bit_on_bottom(_ctx(c_a=c_a), bit_depth, 2105.0, 1e-3) == expected


@pytest.mark.parametrize("omega", [0.0, 4.0, 20.0])
@pytest.mark.parametrize("push", [37e3, 150e3])   # the cutting and the contact branch
def test_bit_response_on_and_off_bottom_and_stuck(omega, push):
    """On bottom: G_b = −C_a − Zu = law(h), u = hΩ/2π, B_c = law(h), dB_c/dΩ = the derivative;
    stuck: u = 0, G_b = −C_a; off bottom: no forces and u = −C_a/Z."""
    ctx, p, e = _ctx(c_a=-push), _params(), 120e6
    law = (RB, e, ZETA, KAPPA, WEAR, MUG)
    h, u, wob, tob, dtob = B.bit_response(omega, False, True, ctx, e, p)
    push = -ctx[L.K_CA]
    assert u == pytest.approx(h * omega / (2 * math.pi), rel=ROUNDOFF, abs=0.0)
    assert wob == pytest.approx(push - ctx[L.K_ZA] * u, rel=ROUNDOFF)
    assert wob == pytest.approx(bitlaw_mod.weight_on_bit(h, *law), rel=1e-11)
    assert tob == pytest.approx(bitlaw_mod.torque_on_bit(h, *law), rel=ROUNDOFF)
    eps = 1e-5
    fd = (B.bit_response(omega + eps, False, True, ctx, e, p)[3]
          - B.bit_response(max(omega - eps, 0.0), False, True, ctx, e, p)[3]) / (omega + eps - max(omega - eps, 0.0))
    assert dtob == pytest.approx(fd, rel=1e-5)
    stuck = B.bit_response(omega, True, True, ctx, e, p)
    assert stuck[:3] == (0.0, 0.0, push) and math.isnan(stuck[3]) and stuck[4] == 0.0
    assert B.bit_response(omega, False, False, ctx, e, p) == (0.0, push / ctx[L.K_ZA], 0.0, 0.0, 0.0)


def test_bit_torque_law_exact_linear_and_off_bottom():
    ctx, p = _ctx(), _params()
    law = np.zeros(L.N_BITLAW)
    assert B.bit_torque_law(10.0, ctx, law, p) == (0.0, 0.0)   # off bottom
    law[L.BL_ON_BOTTOM], law[L.BL_E] = 1.0, 120e6
    tob, h = B.bit_torque_law(10.0, ctx, law, p)
    h_exact = bitlaw_mod.depth_of_cut_against_string(ctx[L.K_CA], ctx[L.K_ZA], 10.0, RB, 120e6, ZETA, KAPPA, WEAR)
    assert h == h_exact
    assert tob == pytest.approx(0.5 * RB**2 * 120e6 * (h + MUG * WEAR) if h >= WEAR / KAPPA
                                else 0.5 * RB**2 * 120e6 * h * (1 + MUG * KAPPA), rel=ROUNDOFF)
    law[L.BL_LINEAR], law[L.BL_TOB0], law[L.BL_SLOPE], law[L.BL_OMEGA0] = 1.0, 3e3, -100.0, 10.0
    assert B.bit_torque_law(12.0, ctx, law, p) == (pytest.approx(3e3 - 200.0, rel=ROUNDOFF), 0.0)
    assert B.bit_torque_law(50.0, ctx, law, p) == (0.0, 0.0)   # the linear law never pulls


def test_nozzle_law_exact_and_linear():
    """ΔP_h = ρ Q|Q|/(2 C_d² A_n²) and its slope ρ|Q|/(C_d² A_n²); or dp0 + k (Q − Q0)."""
    p, nz = _params(), np.zeros(L.N_NOZZLE)
    q, rho = 0.025, 1380.0
    dp, slope = B.nozzle_law(q, rho, nz, p)
    assert dp == pytest.approx(rho * q * q / (2 * CD**2 * AN**2), rel=ROUNDOFF)
    assert slope == pytest.approx(rho * q / (CD**2 * AN**2), rel=ROUNDOFF)
    nz[L.NZ_LINEAR], nz[L.NZ_DP0], nz[L.NZ_SLOPE], nz[L.NZ_Q0] = 1.0, 2e6, 1.6e8, 0.024
    assert B.nozzle_law(q, rho, nz, p) == (pytest.approx(2e6 + 1.6e8 * 0.001, rel=ROUNDOFF), 1.6e8)


def test_bottom_faces_and_bottomhole_pressure():
    """R_i = C_i − z_i W, W_o = −W, R_o = C_o + z_o W, T_e = C_a + Z u, B = C_t + Z_t ω_s; the
    bottomhole pressure inverts R_o at v = W_o/(ρ_o A_o) (eq. 6) and P = c²(ρ − ρ0) + P0."""
    ctx, p = _ctx(depth=2105.0), _params()
    face = np.zeros(L.N_FACEVAL)
    w, u, ws = 34.5, 3e-3, 6.0
    # waves that a flux W through the bit meets: R_i = C_i − z_i W, R_o = C_o + z_o W
    ctx[L.K_CI] = _r(1390.0, 3.0, 2105.0) + ctx[L.K_ZI] * w
    ctx[L.K_CO] = _r(1385.0, -1.1, 2105.0) - ctx[L.K_ZO] * w
    B.bottom_faces(ctx, w, u, ws, face)
    expected = {L.Q_RI: ctx[L.K_CI] - ctx[L.K_ZI] * w, L.Q_WI: w, L.Q_RO: ctx[L.K_CO] + ctx[L.K_ZO] * w,
                L.Q_WO: -w, L.Q_U: u, L.Q_T: ctx[L.K_CA] + ctx[L.K_ZA] * u, L.Q_W: ws,
                L.Q_B: ctx[L.K_CT] + ctx[L.K_ZT] * ws}
    for k, v in expected.items():
        assert face[k] == pytest.approx(v, rel=ROUNDOFF), k
    v_o = -w / (ctx[L.K_RHO_OUT] * ctx[L.K_AREA_OUT])
    rho = RHO0 * math.exp((face[L.Q_RO] + G * 2105.0 - 0.5 * v_o * v_o) / C**2)
    assert B.bottomhole_pressure(ctx, face, p) == pytest.approx(C * C * (rho - RHO0) + P0, rel=ROUNDOFF)
    assert rho == pytest.approx(1385.0, rel=1e-3)
    assert _r(rho, v_o, 2105.0) == pytest.approx(face[L.Q_RO], abs=1e-14 * ctx[L.K_ZO] * w)
