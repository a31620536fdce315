"""Herschel–Bulkley friction loss (API RP 13D) and bit-nozzle pressure drop."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from drillsim.physics import nozzle, rheology
from drillsim.physics.nozzle import nozzle_pressure_drop, nozzle_pressure_drop_dq
from drillsim.physics.rheology import (
    annulus_pressure_gradient,
    fanning_friction_factor,
    generalized_reynolds,
    hb_pressure_gradient,
    hb_pressure_gradient_dv,
    pipe_pressure_gradient,
)

# Mud of the paper (Tikhonov et al. 2019): rho, tau_y, K, n
RHO, TAU_Y, K_HB, N_HB = 1377.0, 0.8, 0.3, 0.6
D_PIPE = 0.107
D_HOLE, D_OD = 0.2159, 0.127


def _pipe(v):
    return pipe_pressure_gradient(v, RHO, TAU_Y, K_HB, N_HB, D_PIPE)


def _ann(v):
    return annulus_pressure_gradient(v, RHO, TAU_Y, K_HB, N_HB, D_HOLE, D_OD)


# ---------------------------------------------------------------- Newtonian laminar


def test_newtonian_laminar_pipe_is_hagen_poiseuille():
    """n = 1, tau_y = 0, Re = 10: dP/ds = 32 mu V / D^2 (Hagen–Poiseuille)."""
    mu, rho, d = 0.05, 1000.0, 0.1
    v = 10.0 * mu / (rho * d)  # Re = rho V D / mu = 10
    assert generalized_reynolds(v, rho, 0.0, mu, 1.0, d, 0.0) == pytest.approx(10.0, rel=1e-12)
    p = pipe_pressure_gradient(v, rho, 0.0, mu, 1.0, d)
    assert p == pytest.approx(32.0 * mu * v / d**2, rel=1e-9)


def test_newtonian_laminar_annulus_is_slot_flow():
    """n = 1, tau_y = 0, deep laminar: dP/ds = 48 mu V / (D_h - D_p)^2 (plane slot)."""
    mu, rho, dh, dp = 0.05, 1000.0, 0.2159, 0.127
    gap = dh - dp
    v = 10.0 * mu / (rho * gap)
    assert generalized_reynolds(v, rho, 0.0, mu, 1.0, gap, 1.0) < 10.0
    p = annulus_pressure_gradient(v, rho, 0.0, mu, 1.0, dh, dp)
    assert p == pytest.approx(48.0 * mu * v / gap**2, rel=1e-9)
    # the pipe formula (32) would be 1.5x off: the test distinguishes the geometries
    assert abs(p - 32.0 * mu * v / gap**2) > 0.1 * p


# ---------------------------------------------------------------- Newtonian turbulent


@pytest.mark.parametrize("re", [1.0e4, 2.0e4, 5.0e4, 1.0e5])
def test_newtonian_turbulent_friction_factor_is_blasius(re):
    """n = 1, Re 1e4..1e5: f within 1 % of the Blasius Fanning factor 0.0791 / Re^0.25."""
    f = fanning_friction_factor(re, 1.0)
    blasius = 0.0791 / re**0.25
    assert abs(f / blasius - 1.0) < 0.01


@pytest.mark.parametrize("v", [1.0, 3.0, 8.0])
def test_newtonian_turbulent_pipe_loss_matches_blasius(v):
    """Water-like fluid in a pipe, Re 1e4..1e5: dP/ds = 2 f_Blasius rho V^2 / D within 1 %,
    with Re and the Blasius factor computed here independently of the module."""
    mu, rho, d = 4.0e-3, 1000.0, 0.05
    re = rho * v * d / mu
    assert 1.0e4 <= re <= 1.0e5
    f_blasius = 0.0791 / re**0.25
    expected = 2.0 * f_blasius * rho * v * v / d
    p = pipe_pressure_gradient(v, rho, 0.0, mu, 1.0, d)
    assert abs(p / expected - 1.0) < 0.01


# ---------------------------------------------------------------- Bingham laminar pipe


def _buckingham_reiner_tau_w(v, tau_y, mu, d):
    """Exact Buckingham–Reiner: 8V/D = tau_w/mu (1 - 4/3 xi + 1/3 xi^4), xi = tau_y/tau_w."""

    def g(tw):
        xi = tau_y / tw
        return tw / mu * (1.0 - 4.0 / 3.0 * xi + xi**4 / 3.0) - 8.0 * v / d

    return brentq(g, tau_y * (1.0 + 1e-12), tau_y + 8.0 * mu * v / d * 10.0 + 10.0,
                  xtol=1e-14, rtol=1e-14)


def test_bingham_laminar_pipe_linearised_buckingham_reiner():
    """n = 1, tau_y > 0: tau_w = (4/3) tau_y + mu 8V/D exactly (the API 13D form, which is
    Buckingham–Reiner without the xi^4 term); read back as tau_w = D p / 4."""
    tau_y, mu, rho, d, v = 5.0, 0.03, 1200.0, 0.1, 0.05
    assert generalized_reynolds(v, rho, tau_y, mu, 1.0, d, 0.0) < 100.0
    tau_w = d * pipe_pressure_gradient(v, rho, tau_y, mu, 1.0, d) / 4.0
    assert tau_w == pytest.approx(4.0 / 3.0 * tau_y + mu * 8.0 * v / d, rel=1e-9)


@pytest.mark.parametrize("v", [0.4, 0.7, 1.0])
def test_bingham_laminar_pipe_close_to_exact_buckingham_reiner(v):
    """Against the exact Buckingham–Reiner root (scipy brentq): the linearised form overshoots
    by tau_y xi^3 / 3, i.e. relative error ~ xi^4 / 3; require < xi^4/3 + 1e-9 for
    xi = tau_y/tau_w <= 0.25 (so the error is below 1.3e-3)."""
    tau_y, mu, rho, d = 2.0, 0.2, 1200.0, 0.1
    assert generalized_reynolds(v, rho, tau_y, mu, 1.0, d, 0.0) < 1000.0
    tw_exact = _buckingham_reiner_tau_w(v, tau_y, mu, d)
    xi = tau_y / tw_exact
    assert xi <= 0.25
    tw_model = d * pipe_pressure_gradient(v, rho, tau_y, mu, 1.0, d) / 4.0
    rel = tw_model / tw_exact - 1.0
    assert 0.0 <= rel < xi**4 / 3.0 + 1e-9
    # the error is really the xi^4 term, not something else
    assert rel == pytest.approx(xi**4 / 3.0, rel=0.05)


# ---------------------------------------------------------------- power law laminar pipe


@pytest.mark.parametrize("v", [0.01, 0.1, 0.3])
def test_power_law_laminar_pipe_exact(v):
    """tau_y = 0, n = 0.6: tau_w = K ((3n+1)/(4n) 8V/D)^n, the exact laminar power-law
    solution (Rabinowitsch–Mooney), read back as D p / 4."""
    k, n, rho, d = 0.3, 0.6, 1000.0, 0.107
    assert generalized_reynolds(v, rho, 0.0, k, n, d, 0.0) < 500.0
    tau_w = d * pipe_pressure_gradient(v, rho, 0.0, k, n, d) / 4.0
    exact = k * ((3.0 * n + 1.0) / (4.0 * n) * 8.0 * v / d) ** n
    assert tau_w == pytest.approx(exact, rel=1e-9)


# ---------------------------------------------------------------- sign, zero, monotone, continuity


@pytest.mark.parametrize("fn", [_pipe, _ann])
def test_sign_and_zero(fn):
    """p(-v) = -p(v) exactly, p(0) = 0.0 exactly, p has the sign of v."""
    assert fn(0.0) == 0.0
    assert fn(-0.0) == 0.0
    for v in [1e-12, 1e-6, 0.01, 0.3, 1.0, 2.5, 10.0, 50.0]:
        assert fn(v) > 0.0
        assert fn(-v) == -fn(v)


@pytest.mark.parametrize("fn", [_pipe, _ann])
def test_monotone_in_speed(fn):
    """Paper mud, 107 mm pipe and 215.9/127 mm annulus: p strictly increasing over 1e-6..10 m/s."""
    vs = np.logspace(-6.0, 1.0, 4001)
    p = np.array([fn(v) for v in vs])
    assert np.all(np.diff(p) > 0.0)


@pytest.mark.parametrize(
    "fn,dh,alpha", [(_pipe, D_PIPE, 0.0), (_ann, D_HOLE - D_OD, 1.0)]
)
def test_continuous_across_transition(fn, dh, alpha):
    """Fine grid through laminar -> transitional -> turbulent: neighbouring samples never jump
    by more than 1 %. A regime switch (16/Re -> a/Re^b at Re_c) would jump by ~50 %."""
    vs = np.logspace(-6.0, 1.0, 20001)  # step ratio 1.0008
    re = np.array([generalized_reynolds(v, RHO, TAU_Y, K_HB, N_HB, dh, alpha) for v in vs])
    re_c = 3470.0 - 1370.0 * N_HB
    # the grid really spans the transition
    assert re[0] < 1.0 and re[-1] > 5.0 * re_c
    p = np.array([fn(v) for v in vs])
    ratio = p[1:] / p[:-1]
    assert np.all(ratio > 1.0)
    assert np.max(ratio) < 1.01
    # and in the transition band the loss rises faster than laminar (the blend is active)
    i = np.searchsorted(re, re_c)
    j = np.searchsorted(re, 1.3 * re_c)
    slope = math.log(p[j] / p[i]) / math.log(vs[j] / vs[i])
    assert slope > 1.2


def test_friction_factor_blend_regimes():
    """f tends to 16/Re deep laminar and to a/Re^b deep turbulent, and is continuous."""
    n = 0.6
    a = (math.log10(n) + 3.93) / 50.0
    b = (1.75 - math.log10(n)) / 7.0
    assert fanning_friction_factor(10.0, n) == pytest.approx(1.6, rel=1e-12)
    assert fanning_friction_factor(1e6, n) == pytest.approx(a / 1e6**b, rel=1e-6)
    res = np.logspace(0.0, 6.0, 20001)
    f = np.array([fanning_friction_factor(r, n) for r in res])
    assert np.all(np.isfinite(f))
    assert np.max(np.abs(np.diff(np.log(f)))) < 0.01


# ---------------------------------------------------------------- extremes


@pytest.mark.parametrize("v", [1e-12, -1e-12, 50.0, -50.0])
def test_finite_at_extremes(v):
    """v = 1e-12 and 50 m/s: loss and derivative finite, loss tends to the yield plateau."""
    for fn_args in [(D_PIPE, 0.0), (D_HOLE - D_OD, 1.0)]:
        dh, al = fn_args
        p = hb_pressure_gradient(v, RHO, TAU_Y, K_HB, N_HB, dh, al)
        dp = hb_pressure_gradient_dv(v, RHO, TAU_Y, K_HB, N_HB, dh, al)
        assert math.isfinite(p) and math.isfinite(dp)
        assert dp >= 0.0
        if abs(v) < 1e-9:
            plateau = 4.0 * ((4.0 - al) / (3.0 - al)) ** N_HB * TAU_Y / dh
            assert abs(p) == pytest.approx(plateau, rel=1e-3)


def test_tiny_velocity_without_yield_stress_no_overflow():
    """tau_y = 0, V = 1e-12 .. 1e-150: Re -> 0 must not produce inf/nan (16/Re times V^2)."""
    for v in [1e-12, 1e-40, 1e-150]:
        p = pipe_pressure_gradient(v, RHO, 0.0, K_HB, N_HB, D_PIPE)
        exact = 4.0 / D_PIPE * K_HB * ((3 * N_HB + 1) / (4 * N_HB) * 8 * v / D_PIPE) ** N_HB
        assert math.isfinite(p) and p > 0.0
        assert p == pytest.approx(exact, rel=1e-9)


@pytest.mark.parametrize("tau_y", [0.0, TAU_Y])
def test_velocity_squared_underflow_stays_finite(tau_y):
    """V = 1e-200: V^2 underflows to 0, so Re_G = 0 and 16/Re_G = inf; the loss must still be
    the laminar 4 tau_w / D (the naive 2 f rho V^2 / D gives inf * 0 = nan)."""
    v = 1e-200
    p = pipe_pressure_gradient(v, RHO, tau_y, K_HB, N_HB, D_PIPE)
    gam = (3 * N_HB + 1) / (4 * N_HB) * 8 * v / D_PIPE
    exact = 4.0 / D_PIPE * ((4.0 / 3.0) ** N_HB * tau_y + K_HB * gam**N_HB)
    assert math.isfinite(p) and p > 0.0
    assert p == pytest.approx(exact, rel=1e-9)


@pytest.mark.parametrize("re", [1e-3, 1.0, 500.0, 2500.0, 4000.0, 1e5])
@pytest.mark.parametrize("n", [0.3, 0.6, 1.0])
def test_laminar_ratio_equals_f_re_over_16(re, n):
    """The overflow-free small-Re route phi = f Re_G / 16 is the same blended formula."""
    phi = rheology._laminar_ratio(re, n)
    assert phi == pytest.approx(fanning_friction_factor(re, n) * re / 16.0, rel=1e-13)


def test_small_and_large_re_routes_join_at_re_one():
    """Either side of Re_G = 1 (where the kernel switches form) p is continuous to round-off."""
    mu, rho, d = 1.0, 1000.0, 0.1
    v1 = mu / (rho * d)  # Re = 1
    lo = pipe_pressure_gradient(v1 * (1 - 1e-12), rho, 0.0, mu, 1.0, d)
    hi = pipe_pressure_gradient(v1 * (1 + 1e-12), rho, 0.0, mu, 1.0, d)
    assert hi == pytest.approx(lo, rel=1e-11)


# ---------------------------------------------------------------- derivative


@pytest.mark.parametrize("v", [1e-6, 1e-3, 0.1, 1.0, 1.6, 2.0, 5.0, 10.0, -0.7, -4.0])
def test_derivative_matches_independent_difference(v):
    """hb_pressure_gradient_dv vs a coarser independent central difference (step 1e-4 |v|)."""
    for dh, al in [(D_PIPE, 0.0), (D_HOLE - D_OD, 1.0)]:
        h = 1e-4 * abs(v)
        ref = (hb_pressure_gradient(v + h, RHO, TAU_Y, K_HB, N_HB, dh, al)
               - hb_pressure_gradient(v - h, RHO, TAU_Y, K_HB, N_HB, dh, al)) / (2 * h)
        d = hb_pressure_gradient_dv(v, RHO, TAU_Y, K_HB, N_HB, dh, al)
        assert d > 0.0
        assert d == pytest.approx(ref, rel=1e-5)


@pytest.mark.parametrize("mu", [0.05, 1e-5])   # 1e-5: a slope below 1 Pa s/m^2
def test_derivative_newtonian_laminar_closed_form(mu):
    """n = 1, tau_y = 0 laminar: dp/dv = 32 mu / D^2."""
    rho, d = 1000.0, 0.1
    v = 5.0 * mu / (rho * d)
    assert hb_pressure_gradient_dv(v, rho, 0.0, mu, 1.0, d, 0.0) == pytest.approx(
        32.0 * mu / d**2, rel=1e-8)


def test_derivative_nonnegative_over_range():
    """dp/dv finite and >= 0 over +-1e-8..50 m/s, and at 0 (finite regularisation)."""
    vs = np.concatenate([-np.logspace(-8, np.log10(50), 400), [0.0],
                         np.logspace(-8, np.log10(50), 400)])
    for dh, al in [(D_PIPE, 0.0), (D_HOLE - D_OD, 1.0)]:
        d = np.array([hb_pressure_gradient_dv(v, RHO, TAU_Y, K_HB, N_HB, dh, al) for v in vs])
        assert np.all(np.isfinite(d))
        assert np.all(d >= 0.0)


# ---------------------------------------------------------------- nozzle


def test_nozzle_closed_form_and_sign():
    """dP_h = rho Q|Q| / (2 C_d^2 A_n^2); also the field form 156 rho Q^2 / (sum d^2)^2."""
    rho, cd = 1377.0, 0.95
    # three 12/32 in nozzles
    d_noz = 12.0 / 32.0 * 0.0254
    a_n = 3.0 * math.pi / 4.0 * d_noz**2
    q = 0.03  # m^3/s
    dp = nozzle_pressure_drop(q, rho, a_n, cd)
    assert dp == pytest.approx(rho * q * q / (2.0 * cd**2 * a_n**2), rel=1e-14)
    assert nozzle_pressure_drop(-q, rho, a_n, cd) == -dp
    assert nozzle_pressure_drop(0.0, rho, a_n, cd) == 0.0
    # API 13D field units: psi, ppg, gpm, nozzle diameters in 1/32 in
    ppg = rho / 119.826427
    gpm = q / 6.30901964e-5
    psi = 156.0 * ppg * gpm**2 / (3 * 12.0**2) ** 2
    assert dp / 6894.757 == pytest.approx(psi, rel=5e-3)


@pytest.mark.parametrize("q", [-0.05, -1e-4, 1e-4, 0.02, 0.05])
def test_nozzle_derivative_vs_finite_difference(q):
    """nozzle_pressure_drop_dq = rho|Q|/(C_d^2 A_n^2) agrees with a central difference."""
    rho, a_n, cd = 1377.0, 3.0e-4, 0.95
    h = 1e-6 * abs(q)
    fd = (nozzle_pressure_drop(q + h, rho, a_n, cd)
          - nozzle_pressure_drop(q - h, rho, a_n, cd)) / (2 * h)
    d = nozzle_pressure_drop_dq(q, rho, a_n, cd)
    assert d == pytest.approx(fd, rel=1e-7)
    assert d == pytest.approx(rho * abs(q) / (cd * a_n) ** 2, rel=1e-14)
    assert nozzle_pressure_drop_dq(0.0, rho, a_n, cd) == 0.0


# ---------------------------------------------------------------- compiled vs interpreted

_CASES = [
    (rheology.fanning_friction_factor, (3000.0, 0.6)),
    (rheology.fanning_friction_factor, (50.0, 1.0)),
    (rheology.generalized_reynolds, (1.3, RHO, TAU_Y, K_HB, N_HB, D_PIPE, 0.0)),
    (rheology.hb_pressure_gradient, (-1.3, RHO, TAU_Y, K_HB, N_HB, D_PIPE, 0.0)),
    (rheology.hb_pressure_gradient, (1e-12, RHO, TAU_Y, K_HB, N_HB, D_PIPE, 0.0)),
    (rheology.hb_pressure_gradient, (0.0, RHO, TAU_Y, K_HB, N_HB, D_PIPE, 0.0)),
    (rheology.hb_pressure_gradient_dv, (2.0, RHO, TAU_Y, K_HB, N_HB, 0.0889, 1.0)),
    (rheology.pipe_pressure_gradient, (5.0, RHO, TAU_Y, K_HB, N_HB, D_PIPE)),
    (rheology.annulus_pressure_gradient, (0.7, RHO, TAU_Y, K_HB, N_HB, D_HOLE, D_OD)),
    (nozzle.nozzle_pressure_drop, (-0.03, RHO, 3e-4, 0.95)),
    (nozzle.nozzle_pressure_drop_dq, (0.03, RHO, 3e-4, 0.95)),
]


@pytest.mark.parametrize("fn,args", _CASES, ids=lambda x: getattr(x, "__name__", ""))
def test_compiled_matches_py_func(fn, args):
    """The numba-compiled kernel and its pure-Python .py_func give the same number."""
    compiled = fn(*args)
    python = fn.py_func(*args)
    assert isinstance(compiled, float)
    if python == 0.0:
        assert compiled == 0.0
    else:
        assert compiled == pytest.approx(python, rel=1e-12)


def test_blend_root_series_is_exact_to_the_last_bit_where_it_replaces_pow():
    """(1 + x)^(1/12) by its cubic Taylor polynomial for x ≤ 1e-4 (the blend's 12th root, where
    pow is slow): against 40-digit decimal arithmetic within one ulp, and continuous with pow at
    the switch."""
    from decimal import Decimal, getcontext

    R = rheology
    getcontext().prec = 40
    for x in np.concatenate([[0.0], np.geomspace(1e-20, R._SERIES_MAX, 400)]):
        exact = float(((Decimal(1) + Decimal(float(x))).ln() / 12).exp())
        got = R._root12_series(float(x))
        assert abs(got - exact) <= np.spacing(exact), x
    below = R._pnorm12(R._SERIES_MAX ** (1 / 12) * (1 - 1e-12), 1.0)
    above = R._pnorm12(R._SERIES_MAX ** (1 / 12) * (1 + 1e-12), 1.0)
    assert abs(above - below) <= 1e-15


def test_blend_norms_at_their_edges():
    """The blend's two norms, (a¹² + b¹²)^(1/12) and (a⁻⁸ + b⁻⁸)^(−1/8), where a term is 0 or
    infinite (the fluid at rest: f_lam = 16/Re_G = ∞, f_tr = 0), and where the terms are equal."""
    R, inf = rheology, math.inf
    assert R._pnorm12(0.0, 0.0) == 0.0
    assert R._pnorm12(0.0, 3.0) == 3.0 and R._pnorm12(3.0, 0.0) == 3.0
    assert R._pnorm12(inf, 2.0) == inf and R._pnorm12(2.0, inf) == inf
    assert R._inv_pnorm8(0.0, 5.0) == 0.0 and R._inv_pnorm8(5.0, 0.0) == 0.0
    assert R._inv_pnorm8(2.0, inf) == 2.0 and R._inv_pnorm8(inf, 2.0) == 2.0
    assert R._pnorm12(1.5, 1.5) == pytest.approx(1.5 * 2.0 ** (1.0 / 12.0), rel=1e-15)
    assert R._inv_pnorm8(1.5, 1.5) == pytest.approx(1.5 * 2.0 ** (-1.0 / 8.0), rel=1e-15)


def test_derivative_at_rest_is_the_documented_secant():
    """At v = 0, where the loss jumps by its yield plateau, dp/dv is the secant p(1e-9)/1e-9."""
    for dh, al in [(D_PIPE, 0.0), (D_HOLE - D_OD, 1.0)]:
        p = hb_pressure_gradient(1e-9, RHO, TAU_Y, K_HB, N_HB, dh, al)
        d = hb_pressure_gradient_dv(0.0, RHO, TAU_Y, K_HB, N_HB, dh, al)
        assert d == pytest.approx(p / 1e-9, rel=1e-12)
