"""The bit, drawworks, soft-string friction and conduit laws in closed form (MODEL.md §2, §3,
§6, §7, Appendix B), each value written out here from the formula, with the paper's magnitudes."""

import math

import numpy as np
import pytest

from drillsim.physics import bit, conduit, drawworks, friction

# the paper's bit (Table 2): radius, intrinsic energy, ζ, κ; a worn bit's flat and μγ
RB, E, ZETA, KAPPA = 0.108, 120e6, 0.8, 0.6
WEAR, MUG = 2e-3, 0.6
LAW = (RB, E, ZETA, KAPPA, WEAR, MUG)

ROUNDOFF = 1e-14   # a few operations of round-off


# ----------------------------------------------------------------------------- bit (§6)

@pytest.mark.parametrize("h", [1e-4, 1e-3, 3e-3, 1e-2])
def test_bit_forces_on_both_branches(h):
    """h < l/κ: G_b = r_b e h (ζ + κ), B_c = ½ r_b² e h (1 + μγκ); h ≥ l/κ: G_b = r_b e (ζh + l),
    B_c = ½ r_b² e (h + μγ l)."""
    if h < WEAR / KAPPA:
        wob = RB * E * h * (ZETA + KAPPA)
        tob = 0.5 * RB**2 * E * h * (1.0 + MUG * KAPPA)
    else:
        wob = RB * E * (ZETA * h + WEAR)
        tob = 0.5 * RB**2 * E * (h + MUG * WEAR)
    assert bit.weight_on_bit(h, *LAW) == pytest.approx(wob, rel=ROUNDOFF)
    assert bit.torque_on_bit(h, *LAW) == pytest.approx(tob, rel=ROUNDOFF)


def test_bit_law_is_continuous_at_the_contact_depth_and_sharp_cutters_cut_from_zero():
    hc = WEAR / KAPPA
    for fn in (bit.weight_on_bit, bit.torque_on_bit):
        below = fn(hc * (1.0 - 1e-12), *LAW)
        at = fn(hc, *LAW)
        assert at == pytest.approx(below, rel=1e-11)
    sharp = (RB, E, ZETA, KAPPA, 0.0, MUG)
    h = 2e-3
    assert bit.weight_on_bit(h, *sharp) == pytest.approx(RB * E * ZETA * h, rel=ROUNDOFF)
    assert bit.torque_on_bit(h, *sharp) == pytest.approx(0.5 * RB**2 * E * h, rel=ROUNDOFF)


@pytest.mark.parametrize("h", [1e-4, 2e-3, 4e-3, 1e-2])   # 4e-3: just past the contact depth 3.3e-3
def test_depth_of_cut_at_wob_and_rop_invert_the_law(h):
    """depth_of_cut_at_wob(G_b(h)) = h; rop_from_bit_speed at B_m = B_c(h) is hΩ/2π (eq. 40)."""
    omega = 20.0
    assert bit.depth_of_cut_at_wob(bit.weight_on_bit(h, *LAW), *LAW) == pytest.approx(h, rel=1e-13)
    rop = bit.rop_from_bit_speed(omega, bit.torque_on_bit(h, *LAW), *LAW)
    assert rop == pytest.approx(h * omega / (2.0 * math.pi), rel=1e-13)


@pytest.mark.parametrize("push", [5e3, 37e3, 150e3])
@pytest.mark.parametrize("omega", [0.0, 2e-5, 5.0, 25.0])   # 2e-5: ZΩ/2π = 0.5 N·s/m
def test_depth_of_cut_against_string(push, omega):
    """G_b = −C_a − Z u with u = hΩ/2π (MODEL.md §8): the h returned meets both."""
    z = 1.5e5
    h = bit.depth_of_cut_against_string(-push, z, omega, RB, E, ZETA, KAPPA, WEAR)
    u = h * omega / (2.0 * math.pi)
    assert h > 0.0
    assert bit.weight_on_bit(h, *LAW) == pytest.approx(push - z * u, rel=1e-12)
    # the string pulling the bit off bottom: no cut; a bit turning backwards cuts as if at rest
    assert bit.depth_of_cut_against_string(push, z, omega, RB, E, ZETA, KAPPA, WEAR) == 0.0
    assert bit.depth_of_cut_against_string(-push, z, -omega, RB, E, ZETA, KAPPA, WEAR) == pytest.approx(
        bit.depth_of_cut_against_string(-push, z, 0.0, RB, E, ZETA, KAPPA, WEAR), rel=ROUNDOFF)


# ----------------------------------------------------------------------------- drawworks (§7)

R_W, J_W, B_A = 0.6, 900.0, 3e3


def test_drum_steady_brake_holds_and_its_acceleration():
    """B_w0 = r_w T_e(0) + B_a holds the drum; otherwise du/dt = r_w (r_w T_e − B_w + B_a)/J_w."""
    hook = 380e3
    b0 = drawworks.steady_brake_torque(hook, R_W, B_A)
    assert b0 == pytest.approx(R_W * hook + B_A, rel=ROUNDOFF)
    assert drawworks.drum_acceleration(hook, b0, B_A, J_W, R_W) == pytest.approx(0.0, abs=1e-12)
    bw = 0.9 * b0
    expected = R_W * (R_W * hook - bw + B_A) / J_W
    assert drawworks.drum_acceleration(hook, bw, B_A, J_W, R_W) == pytest.approx(expected, rel=ROUNDOFF)


@pytest.mark.parametrize("dt", [1e-4, 1e-2])
def test_drum_backward_euler_step(dt):
    """(J_w/r_w²)(u − u⁰)/Δt = C − Z u − (B_w − B_a)/r_w, the hook load T_e(0) = C − Z u."""
    u0, c, z, bw = 0.02, 400e3, 1.5e5, 2.2e5
    u = drawworks.drum_velocity_implicit(u0, dt, c, z, bw, B_A, J_W, R_W)
    m_eq = J_W / R_W**2
    assert m_eq * (u - u0) / dt == pytest.approx(c - z * u - (bw - B_A) / R_W, rel=1e-10)


def test_brake_follows_its_control_exactly():
    """T_w dB_w/dt + B_w = B_wg: B(t) = B_g + (B0 − B_g) e^(−t/T_w); two half steps make one."""
    b0, bg, tw = 2.3e5, 1.8e5, 2.0
    assert drawworks.brake_torque_update(b0, bg, tw, tw) == pytest.approx(bg + (b0 - bg) / math.e, rel=ROUNDOFF)
    half = drawworks.brake_torque_update(b0, bg, tw, 0.35)
    assert drawworks.brake_torque_update(half, bg, tw, 0.35) == pytest.approx(
        drawworks.brake_torque_update(b0, bg, tw, 0.7), rel=ROUNDOFF)


# ----------------------------------------------------------------------------- friction (§3)

def test_contact_force_soft_string():
    """f_n = sqrt((w sin α − T_e α′)² + (T_e sin α ψ′)²): zero in a straight vertical hole, the
    weight's normal part in a straight inclined one, and the two parts of a 3-D bend."""
    w, t = 280.0, 150e3
    assert friction.contact_force(w, t, 0.0, 0.0, 0.0) == 0.0
    assert friction.contact_force(w, t, 0.5, 0.0, 0.0) == pytest.approx(w * math.sin(0.5), rel=ROUNDOFF)
    inc, dinc, dazi = 0.7, 5e-4, 3e-4
    expected = math.hypot(w * math.sin(inc) - t * dinc, t * math.sin(inc) * dazi)
    assert friction.contact_force(w, t, inc, dinc, dazi) == pytest.approx(expected, rel=ROUNDOFF)
    assert friction.contact_force_from_sine(w, t, math.sin(inc), dinc, dazi) == pytest.approx(expected, rel=ROUNDOFF)


def test_coulomb_friction_splits_along_the_contact_velocity():
    """f_c = k f_n u/|V|, b = k f_n (½ D0)(½ ω D0)/|V|, |V| = sqrt(u² + (½ωD0)² + ε²): sliding
    alone gives k f_n, rotation alone k f_n D0/2, and f_c² + (2b/D0)² = (k f_n)² (ε = 0)."""
    fn, k, d0 = 900.0, 0.25, 0.127
    assert friction.axial_friction(fn, k, 0.3, 0.0, d0, 0.0) == pytest.approx(k * fn, rel=ROUNDOFF)
    assert friction.axial_friction(fn, k, -0.3, 0.0, d0, 0.0) == pytest.approx(-k * fn, rel=ROUNDOFF)
    assert friction.friction_torque(fn, k, 0.0, 12.0, d0, 0.0) == pytest.approx(k * fn * d0 / 2, rel=ROUNDOFF)
    u, om, eps = 0.05, 10.0, 1e-3
    vt = 0.5 * om * d0
    speed = math.sqrt(u * u + vt * vt + eps * eps)
    fc = friction.axial_friction(fn, k, u, om, d0, eps)
    b = friction.friction_torque(fn, k, u, om, d0, eps)
    assert fc == pytest.approx(k * fn * u / speed, rel=ROUNDOFF)
    assert b == pytest.approx(k * fn * 0.5 * d0 * vt / speed, rel=ROUNDOFF)
    fc0, b0 = friction.axial_friction(fn, k, u, om, d0, 0.0), friction.friction_torque(fn, k, u, om, d0, 0.0)
    assert math.hypot(fc0, 2.0 * b0 / d0) == pytest.approx(k * fn, rel=ROUNDOFF)


# ----------------------------------------------------------------------------- conduit (§2)

ID, OD, HOLE = 0.107, 0.127, 0.2159
STEEL_E, NU, G_WALL = 2.1e11, 0.3, 1e10


def _lame_hoop_strain(r2, a2, b2, p_i, p_o, strain):
    """ε_θ = [σ_θ − ν(σ_r + σ_z)]/E at r² = a² or b², σ_z = E ε − 2ν(P_o b² − P_i a²)/(b² − a²)."""
    d = b2 - a2
    if r2 == a2:
        s_t, s_r = (p_i * (a2 + b2) - 2 * p_o * b2) / d, -p_i
    else:
        s_t, s_r = (2 * p_i * a2 - p_o * (a2 + b2)) / d, -p_o
    s_z = STEEL_E * strain - 2 * NU * (p_o * b2 - p_i * a2) / d
    return (s_t - NU * (s_r + s_z)) / STEEL_E


@pytest.mark.parametrize("p_i,p_o,strain", [(20e6, 0.0, 0.0), (0.0, 15e6, 0.0), (0.0, 0.0, 1e-4),
                                            (25e6, 18e6, -3e-4)])
def test_areas_follow_lame_and_the_elastic_borehole(p_i, p_o, strain):
    """A_i = A_pi (1 + 2 ε_θ(a)), A_o = A_h (1 + P_o/G_w) − A_po (1 + 2 ε_θ(b)), written out from
    the Lamé stresses; with elastic=False the areas are the unloaded ones."""
    a2, b2, h2 = (ID / 2) ** 2, (OD / 2) ** 2, (HOLE / 2) ** 2
    c = conduit.area_coefficients(np.array([ID]), np.array([OD]), np.array([HOLE]), np.array([G_WALL]),
                                  STEEL_E, NU)[:, 0]
    bore = conduit.conduit_area(c[0], c[1], c[2], c[3], p_i, p_o, strain)
    annulus = conduit.conduit_area(c[4], c[5], c[6], c[7], p_i, p_o, strain)
    bore_exact = math.pi * a2 * (1 + 2 * _lame_hoop_strain(a2, a2, b2, p_i, p_o, strain))
    annulus_exact = (math.pi * h2 * (1 + p_o / G_WALL)
                     - math.pi * b2 * (1 + 2 * _lame_hoop_strain(b2, a2, b2, p_i, p_o, strain)))
    assert bore == pytest.approx(bore_exact, rel=1e-13)
    assert annulus == pytest.approx(annulus_exact, rel=1e-13)
    rigid = conduit.area_coefficients(np.array([ID]), np.array([OD]), np.array([HOLE]), np.array([G_WALL]),
                                      STEEL_E, NU, elastic=False)[:, 0]
    assert list(rigid) == [math.pi * a2, 0, 0, 0, math.pi * (h2 - b2), 0, 0, 0]


def test_korteweg_wave_speed():
    """A thin wall, dA/dP = A D/(E e): c_eff = c / sqrt(1 + ρ c² D/(E e)) (MODEL.md App. B)."""
    c, rho, d, wall = 1400.0, 1377.0, 0.107, 0.01
    area = math.pi * d * d / 4
    got = conduit.effective_wave_speed(c, rho, area, area * d / (STEEL_E * wall))
    assert got == pytest.approx(c / math.sqrt(1 + rho * c * c * d / (STEEL_E * wall)), rel=ROUNDOFF)
    assert conduit.effective_wave_speed(c, rho, area, 0.0) == c
