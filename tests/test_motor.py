"""The motor's characteristic in closed form (MODEL.md §5, paper eqs. 20–25): the pumping branch
past stall and the torque with the bit stuck, with the paper's motor (Table 2)."""

import math

import pytest

from drillsim.physics import pdm

Q_NOM, OMEGA_I, B_MAX, BETA, XI = 0.025, 20.94, 5700.0, 2.0, 1e5
RHO = 1377.0


def test_displacement_and_ideal_pressure_slope():
    """V = 2π Q_nom/Ω_I = 7.5 L and k_p = 2π/V = Ω_I/Q_nom ≈ 838 Pa/(N·m) (MODEL.md §5)."""
    v = pdm.displacement(Q_NOM, OMEGA_I)
    assert v == pytest.approx(7.5014e-3, rel=1e-4)
    assert pdm.ideal_pressure_slope(Q_NOM, OMEGA_I) == pytest.approx(2.0 * math.pi / v, rel=1e-15)
    assert pdm.ideal_pressure_slope(Q_NOM, OMEGA_I) == pytest.approx(837.6, rel=1e-15)


@pytest.mark.parametrize("q", [0.01, 0.025, 0.04])
def test_pumping_slope_is_idle_torque_over_idle_speed(q):
    """B_I/Ω_I with ΔP_I = ξ_d ρ Q and B_I = ΔP_I V/2π (eq. 24): written out here, and for the
    ideal motor it reduces to ξ_d ρ Q Q_nom/Ω_I²."""
    v = 2.0 * math.pi * Q_NOM / OMEGA_I
    expected = XI * RHO * q * v / (2.0 * math.pi) / OMEGA_I
    got = pdm.pumping_slope(XI, RHO, q, v, OMEGA_I)
    assert got == pytest.approx(expected, rel=1e-15)
    assert got == pytest.approx(XI * RHO * q * Q_NOM / OMEGA_I**2, rel=1e-14)
    assert pdm.idle_pressure_drop(XI, RHO, q) == pytest.approx(XI * RHO * q, rel=1e-15)
    assert pdm.pumping_slope(XI, RHO, -q, v, OMEGA_I) == 0.0


@pytest.mark.parametrize("q", [0.01, 0.025, 0.04])
@pytest.mark.parametrize("stator", [0.5, 3.0, 12.0])
def test_torque_with_the_bit_stuck(q, stator):
    """Ω = 0 with the housing turning at ω_s: Δω = −ω_s and the motor pumps, delivering its stall
    torque plus the pumping torque, B_m = Q̄ B_max + B_P with B_P = B_I ω_s/Ω_I (eq. 24); and the
    characteristic read forward gives Δω = −ω_s back."""
    v = pdm.displacement(Q_NOM, OMEGA_I)
    q_rel = q / Q_NOM
    b_idle = XI * RHO * q * v / (2.0 * math.pi)
    expected = q_rel * B_MAX + b_idle * stator / OMEGA_I
    slope = pdm.pumping_slope(XI, RHO, q, v, OMEGA_I)
    b = pdm.motor_torque(-stator, q_rel, OMEGA_I, B_MAX, BETA, slope)
    assert b == pytest.approx(expected, rel=1e-14)
    assert pdm.relative_speed(b, q_rel, OMEGA_I, B_MAX, BETA, slope) == pytest.approx(-stator, rel=1e-12)


@pytest.mark.parametrize("q_rel", [0.4, 1.0, 1.6])
def test_running_branch_closed_form(q_rel):
    """(a) inverted: B_m = Q̄ B_max [1 − Δω/(Q̄ Ω_I)]^(1/β): stall torque at Δω = 0, none at
    idle, and with β = 2 the torque at half the idle speed is Q̄ B_max/√2."""
    slope = 100.0
    assert pdm.motor_torque(0.0, q_rel, OMEGA_I, B_MAX, BETA, slope) == pytest.approx(q_rel * B_MAX, rel=1e-15)
    assert pdm.motor_torque(q_rel * OMEGA_I, q_rel, OMEGA_I, B_MAX, BETA, slope) == 0.0
    half = pdm.motor_torque(0.5 * q_rel * OMEGA_I, q_rel, OMEGA_I, B_MAX, BETA, slope)
    assert half == pytest.approx(q_rel * B_MAX / math.sqrt(2.0), rel=1e-15)
    assert pdm.relative_speed(half, q_rel, OMEGA_I, B_MAX, BETA, slope) == pytest.approx(
        0.5 * q_rel * OMEGA_I, rel=1e-14)


def test_hydro_mechanical_characteristic():
    """ΔP_d = ΔP_I + k_p B_m (eq. 25)."""
    assert pdm.motor_pressure_drop(3.4e6, 837.6, 4000.0) == pytest.approx(3.4e6 + 837.6 * 4000.0, rel=1e-15)
    assert pdm.idle_torque(3.4e6, 7.5e-3) == pytest.approx(3.4e6 * 7.5e-3 / (2.0 * math.pi), rel=1e-15)
