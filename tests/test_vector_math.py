"""drillsim.vector_math (exp and log of whole rows in SIMD lanes) and the laws that use it over
rows of cells: against the C library's scalar functions, element by element."""

import math

import numpy as np
import pytest

from drillsim import vector_math as VM
from drillsim.physics import rheology as R

# glibc's manual bounds libmvec's exp and log at 4 ulp; the C library's own are below 1 ulp
ULPS = 4


def _ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


@pytest.mark.parametrize("n", list(range(0, 19)) + [211, 1000])
def test_exp_and_log_of_a_row_of_any_length_are_the_c_library_s_to_a_few_ulps(n):
    """Every length, the rows shorter than a vector and the partial last vector included:
    each element within 4 ulp of math.exp / math.log, and the array's length unchanged."""
    rng = np.random.default_rng(n)
    x = rng.uniform(-700.0, 700.0, n)
    y = np.exp(rng.uniform(-700.0, 700.0, n))
    got_exp, got_log = VM.exp(x), VM.log(y)
    assert got_exp.shape == (n,) and got_log.shape == (n,)
    want_exp = np.array([math.exp(v) for v in x])
    want_log = np.array([math.log(v) for v in y])
    assert np.all(_ulps(got_exp, want_exp) <= ULPS)
    assert np.all(_ulps(got_log, want_log) <= ULPS)


def test_a_result_depends_on_the_argument_alone_not_on_its_lane():
    """The same number gives the same bits at every position of a row and alone, which is what
    lets the plain-numpy solver reproduce the compiled one bit for bit."""
    rng = np.random.default_rng(7)
    values = rng.uniform(-5.0, 5.0, 23)
    row = VM.exp(values)
    for k, v in enumerate(values):
        for length in (1, 3, 8, 13):
            shifted = np.full(length, 0.25)
            shifted[(k * 5) % length] = v
            assert VM.exp(shifted)[(k * 5) % length] == row[k]
        assert VM.exp(np.array(v)) == row[k]


def test_special_values_follow_ieee():
    assert np.array_equal(VM.exp(np.array([0.0, -np.inf, np.inf, -800.0, 800.0])),
                          [1.0, 0.0, np.inf, 0.0, np.inf])
    logs = VM.log(np.array([1.0, 0.0, np.inf, -1.0, np.nan]))
    assert logs[0] == 0.0 and logs[1] == -np.inf and logs[2] == np.inf
    assert np.isnan(logs[3]) and np.isnan(logs[4])


def test_exp_of_a_strided_array_is_still_right():
    """The lanes read consecutive doubles of a C array's row; exp() of any array view copies it
    into one first."""
    x = np.linspace(-2.0, 2.0, 40)
    assert np.array_equal(VM.exp(x[::3]), VM.exp(x)[::3])
    assert np.array_equal(VM.exp(x.reshape(5, 8).T), VM.exp(x).reshape(5, 8).T)


def _loss_rows(velocity, density, yield_stress, consistency, flow_index, d_hyd, alpha):
    yt, sf, a, b, rec = R.hb_constants(yield_stress, flow_index, d_hyd, alpha)
    n = velocity.size
    cells = np.array([np.full(n, x) for x in (yt, sf, d_hyd, consistency, flow_index, a, b, rec)])
    work = np.zeros((4, n))
    R.hb_loss_row(velocity.reshape(1, n), 0, density.reshape(1, n), 0, cells, 0, 1, 2, 3, 4, 5, 6, 7,
                  work, 1, 2, 3, 0)
    out, w2 = work[0], work[3]
    scalar = np.array([R.hb_loss(v, r, yt, sf, consistency, flow_index, d_hyd, a, b, rec)
                       for v, r in zip(velocity, density)])
    return out, scalar, w2


@pytest.mark.parametrize("alpha", [0.0, 1.0])
@pytest.mark.parametrize("yield_stress, consistency, flow_index", [
    (5.0, 0.3, 0.6), (0.0, 0.05, 1.0), (12.0, 1.2, 0.35),
])
def test_friction_over_a_row_is_the_scalar_law(alpha, yield_stress, consistency, flow_index):
    """hb_loss_row against hb_loss cell by cell, over speeds that take every branch: v = 0 and
    −0, Re_G < 1 (creeping flow and an underflowing V²), the laminar–turbulent blend where the
    two Fanning terms are of one size (_root12's pow), turbulent flow, both signs. Equal to a few
    ulps (the exponentials and logarithms are libmvec's), exactly without libmvec."""
    rng = np.random.default_rng(11)
    v = np.concatenate([[0.0, -0.0, 1e-300, -1e-200, 1e-9], 10.0 ** rng.uniform(-8, 1.5, 400)])
    v = v * np.where(rng.random(v.size) < 0.5, -1.0, 1.0)
    rho = rng.uniform(1000.0, 2000.0, v.size)
    row, scalar, blend_x = _loss_rows(v, rho, yield_stress, consistency, flow_index, 0.08, alpha)
    yt, sf, a, b, rec = R.hb_constants(yield_stress, flow_index, 0.08, alpha)
    moving = v != 0.0
    re = 8.0 * rho[moving] * v[moving] ** 2 / (yt + consistency * (sf * np.abs(v[moving])) ** flow_index)
    assert np.any(re < 1.0) and np.any(re > 1e4) and np.any(blend_x > R._SERIES_MAX)
    assert np.array_equal(row == 0.0, v == 0.0)
    assert np.array_equal(np.sign(row), np.sign(scalar))
    rel = np.abs(row - scalar) / np.where(scalar != 0.0, np.abs(scalar), 1.0)
    if VM.LANES:
        assert rel.max() <= 1e-14
    else:
        assert rel.max() == 0.0
    # and the law itself: the standard's form (hb_pressure_gradient) to round-off
    direct = np.array([R.hb_pressure_gradient(x, r, yield_stress, consistency, flow_index, 0.08,
                                              alpha) for x, r in zip(v, rho)])
    assert np.max(np.abs(row - direct) / np.where(direct != 0.0, np.abs(direct), 1.0)) <= 1e-13


def test_friction_row_check_can_fail():
    """The comparison above sees a wrong row: one velocity changed by 1e-9 relative moves its
    loss by more than the 1e-14 allowed."""
    v = np.linspace(0.1, 3.0, 37)
    rho = np.full(v.size, 1200.0)
    row, scalar, _ = _loss_rows(v, rho, 5.0, 0.3, 0.6, 0.08, 0.0)
    v2 = v.copy()
    v2[17] *= 1.0 + 1e-9
    row2, _, _ = _loss_rows(v2, rho, 5.0, 0.3, 0.6, 0.08, 0.0)
    assert abs(row2[17] - scalar[17]) / abs(scalar[17]) > 1e-11
