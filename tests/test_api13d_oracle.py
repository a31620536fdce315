"""The Herschel–Bulkley friction law against an oracle written here from API RP 13D (MODEL.md
Appendix A), for n ≠ 1 in every regime (laminar, transitional, turbulent), pipe and annulus.

Two oracles, neither calling drillsim: the SI formulas of Appendix A evaluated literally (the raw
powers, no scaled norms), and the standard's field-unit worksheet (gpm, in, ppg, lbf/100 ft²,
psi/ft with its constants 24.51, 1.6, 19.36, 1.076). The oracles' turbulent factor reproduces a
published worksheet value. The points are chosen by Re_G so that each regime's own term
dominates the blend there."""

import math

import pytest
from scipy.optimize import brentq

from drillsim.physics import rheology
from drillsim.physics.rheology import (
    annulus_pressure_gradient,
    fanning_friction_factor,
    generalized_reynolds,
    pipe_pressure_gradient,
)

RHO = 1377.0
D_PIPE = 0.107
D_HOLE, D_OD = 0.2159, 0.127

# SI per field unit
PA_PER_LBF100FT2 = 4.4482216152605 / (100.0 * 0.3048**2)
KG_M3_PER_PPG = 0.45359237 / 3.785411784e-3
M3S_PER_GPM = 3.785411784e-3 / 60.0
M_PER_IN = 0.0254
PA_M_PER_PSI_FT = 6894.757293168 / 0.3048

# measured: the kernels (exp/log for the powers, a scaled blend, series roots) agree with the
# literal formulas to 7.8e-16 at every point here; 1e-14 is ~10x that
ROUNDOFF = 1e-14
# the worksheet's constants are rounded (19.36 for 19.355, 1.076 for 1.0764): measured 4.8e-4;
# 1e-3 is 2x that
WORKSHEET = 1e-3


def _blend(re, n):
    """Fanning f of API RP 13D, as printed: f_lam, f_tr, f_tu and the (−8, 12) blend."""
    re_c = 3470.0 - 1370.0 * n
    a = (math.log10(n) + 3.93) / 50.0
    b = (1.75 - math.log10(n)) / 7.0
    f_lam = 16.0 / re
    f_tr = 16.0 * re / re_c**2
    f_tu = a / re**b
    f_p = (f_tr**-8 + f_tu**-8) ** (-1.0 / 8.0)
    return (f_p**12 + f_lam**12) ** (1.0 / 12.0), (f_lam, f_tr, f_tu)


def _si(v, tau_y, k, n, d_hyd, alpha):
    """(dP/ds Pa/m, Re_G, terms) from Appendix A in SI."""
    g = ((3.0 - alpha) * n + 1.0) / ((4.0 - alpha) * n) * (1.0 + alpha / 2.0)
    gam = 8.0 * g * v / d_hyd
    tau_w = ((4.0 - alpha) / (3.0 - alpha)) ** n * tau_y + k * gam**n
    re = 8.0 * RHO * v * v / tau_w
    f, terms = _blend(re, n)
    return 2.0 * f * RHO * v * v / d_hyd, re, terms


def _field(q_gpm, d_in, d_pipe_in, ppg, tau_y_lbf, k_lbf, n, annulus):
    """psi/ft from the field-unit worksheet: V ft/min = 24.51 Q/(D² − d²), γ_w = 1.6 G V/D_hyd,
    Re_G = ρ V²/(19.36 τ_w), dP/dL = 1.076 ρ V² f/(1e5 D_hyd)."""
    alpha = 1.0 if annulus else 0.0
    d_hyd = d_in - d_pipe_in
    v = 24.51 * q_gpm / (d_in**2 - d_pipe_in**2)
    g = ((3.0 - alpha) * n + 1.0) / ((4.0 - alpha) * n) * (1.0 + alpha / 2.0)
    gam = 1.6 * g * v / d_hyd
    tau_w = ((4.0 - alpha) / (3.0 - alpha)) ** n * tau_y_lbf + k_lbf * gam**n
    re = ppg * v * v / (19.36 * tau_w)
    f, _terms = _blend(re, n)
    return 1.076 * ppg * v * v * f / (1e5 * d_hyd)


# (n, tau_y Pa, K Pa s^n): the paper's mud and a thinner and a thicker one
MUDS = [(0.6, 0.8, 0.3), (0.35, 3.0, 1.2), (0.8, 0.0, 0.05)]
GEOMETRIES = {"pipe": (D_PIPE, 0.0, 0.0), "annulus": (D_HOLE - D_OD, 1.0, D_OD)}


def _speed_for(re_target, tau_y, k, n, d_hyd, alpha):
    return brentq(lambda v: _si(v, tau_y, k, n, d_hyd, alpha)[1] - re_target, 1e-9, 1e3,
                  xtol=1e-15, rtol=1e-15)


def _regime_points(n):
    """Re_G where each term dominates: laminar (below Re_G = 1 too, where the kernels take their
    overflow-free form); transitional at Re_c (f_tr = f_lam) and halfway
    (geometrically) to Re_x, where f_tr = f_tu; turbulent at 3 Re_x and 1e5."""
    re_c = 3470.0 - 1370.0 * n
    a = (math.log10(n) + 3.93) / 50.0
    b = (1.75 - math.log10(n)) / 7.0
    re_x = (a * re_c**2 / 16.0) ** (1.0 / (1.0 + b))
    return {"creeping": 0.5, "laminar": 200.0, "transition_at_re_c": re_c, "transition": math.sqrt(re_c * re_x),
            "turbulent": 3.0 * re_x, "turbulent_far": 1e5}


def _library(v, tau_y, k, n, geometry):
    if geometry == "pipe":
        return pipe_pressure_gradient(v, RHO, tau_y, k, n, D_PIPE)
    return annulus_pressure_gradient(v, RHO, tau_y, k, n, D_HOLE, D_OD)


def test_oracle_turbulent_factor_reproduces_a_published_worksheet_value():
    """API RP 13D worksheet (annulus of an 8 5/8 in hole around 7 in collars, n_a = 0.275):
    f_a = a / N_Re^b = 0.00483 at N_Re = 2928.70; the oracle's a, b give the same to its 3 digits."""
    _f, (_lam, _tr, f_tu) = _blend(2928.70, 0.275)
    assert f_tu == pytest.approx(0.00483, abs=5e-6)


@pytest.mark.parametrize("regime", ["creeping", "laminar", "transition_at_re_c", "transition",
                                    "turbulent", "turbulent_far"])
@pytest.mark.parametrize("geometry", ["pipe", "annulus"])
@pytest.mark.parametrize("mud", MUDS, ids=lambda m: f"n{m[0]}")
def test_loss_matches_the_standard_in_every_regime(mud, geometry, regime):
    n, tau_y, k = mud
    d_hyd, alpha, _od = GEOMETRIES[geometry]
    re_target = _regime_points(n)[regime]
    v = _speed_for(re_target, tau_y, k, n, d_hyd, alpha)
    expected, re, (f_lam, f_tr, f_tu) = _si(v, tau_y, k, n, d_hyd, alpha)
    # the point is in the regime it is named for: that regime's term sets the blend
    f_p = min(f_tr, f_tu)
    if regime in ("creeping", "laminar"):
        assert f_lam > 10.0 * f_p
    elif regime.startswith("transition"):
        assert f_lam * (1.0 - 1e-12) <= f_tr <= f_tu
    else:
        assert f_tu < 0.5 * f_tr and f_tu > 2.0 * f_lam
    assert generalized_reynolds(v, RHO, tau_y, k, n, d_hyd, alpha) == pytest.approx(re, rel=ROUNDOFF)
    assert _library(v, tau_y, k, n, geometry) == pytest.approx(expected, rel=ROUNDOFF)
    assert _library(-v, tau_y, k, n, geometry) == pytest.approx(-expected, rel=ROUNDOFF)
    assert fanning_friction_factor(re, n) == pytest.approx(_blend(re, n)[0], rel=ROUNDOFF)
    # the overflow-free route the solver takes below Re_G = 1 is the same blend
    assert rheology._laminar_ratio(re, n) == pytest.approx(_blend(re, n)[0] * re / 16.0, rel=ROUNDOFF)


@pytest.mark.parametrize("geometry", ["pipe", "annulus"])
@pytest.mark.parametrize("mud", MUDS, ids=lambda m: f"n{m[0]}")
@pytest.mark.parametrize("q", [0.005, 0.012, 0.025, 0.05])
def test_loss_matches_the_field_unit_worksheet(q, mud, geometry):
    """The same loss through the standard's field units (a second oracle with its own constants),
    at pump rates from laminar to turbulent."""
    n, tau_y, k = mud
    d_hyd, alpha, od = GEOMETRIES[geometry]
    d_out = D_HOLE if geometry == "annulus" else D_PIPE
    area = math.pi / 4.0 * (d_out**2 - od**2)
    v = q / area
    psi_ft = _field(q / M3S_PER_GPM, d_out / M_PER_IN, od / M_PER_IN, RHO / KG_M3_PER_PPG,
                    tau_y / PA_PER_LBF100FT2, k / PA_PER_LBF100FT2, n, geometry == "annulus")
    assert _library(v, tau_y, k, n, geometry) == pytest.approx(psi_ft * PA_M_PER_PSI_FT, rel=WORKSHEET)


@pytest.mark.parametrize("n", [0.3, 0.6, 0.8])
def test_each_constant_moves_the_loss_beyond_the_tolerances(n):
    """The oracle is sensitive to what it guards: Re_c = 3470 − 1370 n read as 3470 − 1730 n,
    or a = (log n + 3.93)/50 with log n's sign flipped, changes f by ≥ 0.5 % at one of the regime
    points (≥ 1e10 ROUNDOFF, the tolerance of the regime test)."""
    def blend_with(re, re_c, a):
        b = (1.75 - math.log10(n)) / 7.0
        f_p = ((16.0 * re / re_c**2) ** -8 + (a / re**b) ** -8) ** (-1.0 / 8.0)
        return (f_p**12 + (16.0 / re) ** 12) ** (1.0 / 12.0)

    re_c = 3470.0 - 1370.0 * n
    a = (math.log10(n) + 3.93) / 50.0
    points = _regime_points(n).values()
    moved_re_c = max(abs(blend_with(re, 3470.0 - 1730.0 * n, a) / _blend(re, n)[0] - 1.0) for re in points)
    moved_a = max(abs(blend_with(re, re_c, (-math.log10(n) + 3.93) / 50.0) / _blend(re, n)[0] - 1.0)
                  for re in points)
    assert min(moved_re_c, moved_a) > 5e-3


@pytest.mark.parametrize("geometry", ["pipe", "annulus"])
def test_reynolds_number_at_rest_and_at_one_metre_per_second(geometry):
    """Re_G = 0 at rest, and at V = 1 m/s the standard's 8ρV²/τ_w like any other speed."""
    n, tau_y, k = MUDS[0]
    d_hyd, alpha, _od = GEOMETRIES[geometry]
    assert generalized_reynolds(0.0, RHO, tau_y, k, n, d_hyd, alpha) == 0.0
    assert generalized_reynolds(1.0, RHO, tau_y, k, n, d_hyd, alpha) == pytest.approx(
        _si(1.0, tau_y, k, n, d_hyd, alpha)[1], rel=ROUNDOFF)
