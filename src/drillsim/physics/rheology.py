"""Herschel–Bulkley (yield-power-law) frictional pressure loss in pipe and concentric annulus.

Method of API RP 13D (2006 / 6th ed. 2010), "yield-power-law" hydraulics, written in SI units
(tau_y, tau_w in Pa; K in Pa s^n; V in m/s; D in m; rho in kg/m^3). Geometry exponent
alpha = 0 for pipe, alpha = 1 for the concentric annulus treated as a slot;
D_hyd = D for pipe, D_hole - D_pipe for the annulus.

    G     = [(3 - alpha) n + 1] / [(4 - alpha) n] * (1 + alpha/2)   geometry factor
    gam_w = 8 G V / D_hyd                                           wall shear rate
    tau_w = ((4 - alpha)/(3 - alpha))^n tau_y + K gam_w^n           wall shear stress
    Re_G  = 8 rho V^2 / tau_w                                       generalised Reynolds number
    f_lam = 16 / Re_G,  f_tr = 16 Re_G / Re_c^2,  Re_c = 3470 - 1370 n
    f_tu  = a / Re_G^b, a = (log10 n + 3.93)/50, b = (1.75 - log10 n)/7
    f_p   = (f_tr^-8 + f_tu^-8)^(-1/8);  f = (f_p^12 + f_lam^12)^(1/12)   Fanning, blended
    dP/ds = 2 f rho V^2 / D_hyd  (= 4 tau_w / D_hyd in the laminar limit)

Checked against public material (field-unit API 13D worksheets and code): there
Re_G = rho V^2 / (19.36 tau_w) [ppg, ft/min, lbf/100ft^2] and
dP/dL = 1.076 rho V^2 f / (1e5 D) [psi/ft, in]; converting units gives exactly 8 rho V^2/tau_w
and 2 f rho V^2 / D, so the SI form above is the standard's. The factor 1.066 that field codes
apply to tau_w turns Fann dial readings into lbf/100ft^2 and has no place here: tau_y and K
arrive in Pa and Pa s^n. Some public codes add an eccentricity / diameter-ratio correction to
G or use a separate power-law n in a, b; the standard's concentric form with the single
Herschel–Bulkley n is used here. No formula deviates from the list above.

Numerics only: the blend is evaluated as a scaled p-norm (largest term factored out) so no
power overflows, and for Re_G < 1 the loss is computed as 4 tau_w / D_hyd * (f Re_G / 16),
which is the same quantity but stays finite as V -> 0 (f -> inf, rho V^2 -> 0).

All kernels are numba-compiled, take plain floats and never raise; callers validate inputs
(n > 0, rho > 0, D_hyd > 0, tau_y >= 0, K >= 0 with tau_y + K > 0).
"""

import math

from drillsim.jit import jit, jit_inline
from drillsim.vector_math import exp_row, log_row


@jit
def _pnorm12(a, b):
    """(a^12 + b^12)^(1/12) for a, b >= 0; the larger term is factored out."""
    hi = max(a, b)
    lo = min(a, b)
    if hi <= 0.0:
        return 0.0
    if math.isinf(hi):
        return hi
    r = lo / hi
    r4 = r * r
    r4 *= r4
    x = r4 * r4 * r4
    if x <= _SERIES_MAX:
        return hi * _root12_series(x)
    return hi * (1.0 + x) ** (1.0 / 12.0)


# (1 + x)^(1/12) for small x by its Taylor series to x³: pow with a base this close to 1 takes
# libm's slow path (≈ 50 ns against 2 ns here, and this is in every friction evaluation); at
# x ≤ 1e-4 the first term left out, 0.018 x⁴, is below 2e-18, under half an ulp of 1.
_SERIES_MAX = 1e-4
_C1 = 1.0 / 12.0
_C2 = -11.0 / 288.0
_C3 = 253.0 / 10368.0


@jit
def _root12_series(x):
    return 1.0 + x * (_C1 + x * (_C2 + x * _C3))


@jit
def _inv_pnorm8(a, b):
    """(a^-8 + b^-8)^(-1/8) for a, b >= 0; the smaller term is factored out."""
    lo = min(a, b)
    hi = max(a, b)
    if lo <= 0.0:
        return 0.0
    if math.isinf(hi):
        return lo
    r = lo / hi
    r8 = r * r
    r8 *= r8
    r8 *= r8
    # (1 + r^8)^(-1/8) by three square roots: no pow in the innermost loop of the solver
    return lo / math.sqrt(math.sqrt(math.sqrt(1.0 + r8)))


@jit
def _critical_reynolds(flow_index):
    """Re_c = 3470 - 1370 n, the laminar/transitional boundary of API RP 13D."""
    return 3470.0 - 1370.0 * flow_index


@jit
def _laminar_ratio(reynolds, flow_index):
    """phi = f Re_G / 16 = ((f_p Re_G/16)^12 + 1)^(1/12): blended f over laminar f.

    Finite for Re_G -> 0 (phi -> 1), which the direct form 16/Re_G is not."""
    n = flow_index
    re_c = _critical_reynolds(n)
    lg = math.log10(n)
    a = (lg + 3.93) / 50.0
    b = (1.75 - lg) / 7.0
    x = (reynolds / re_c) ** 2  # f_tr Re/16
    y = a * reynolds ** (1.0 - b) / 16.0  # f_tu Re/16
    return _pnorm12(_inv_pnorm8(x, y), 1.0)


@jit
def fanning_friction_factor(reynolds, flow_index):
    """f = ((f_tr^-8 + f_tu^-8)^(-12/8) + f_lam^12)^(1/12): Fanning friction factor f (API RP 13D).

    f_lam = 16/Re_G, f_tr = 16 Re_G/Re_c^2 with Re_c = 3470 - 1370 n, f_tu = a/Re_G^b with
    a = (log10 n + 3.93)/50, b = (1.75 - log10 n)/7. Smooth in Re_G across all regimes.
    Returns +inf for Re_G = 0.
    """
    n = flow_index
    re = reynolds
    re_c = _critical_reynolds(n)
    lg = math.log10(n)
    a = (lg + 3.93) / 50.0
    b = (1.75 - lg) / 7.0
    f_lam = 16.0 / re
    f_tr = 16.0 * re / (re_c * re_c)
    f_tu = a / re**b
    return _pnorm12(_inv_pnorm8(f_tr, f_tu), f_lam)


@jit
def geometry_factor(flow_index, geometry_alpha):
    """G = [(3 - alpha) n + 1] / [(4 - alpha) n] (1 + alpha/2): geometry factor G (API RP 13D)."""
    n = flow_index
    al = geometry_alpha
    return ((3.0 - al) * n + 1.0) / ((4.0 - al) * n) * (1.0 + 0.5 * al)


@jit
def wall_shear_stress(velocity, yield_stress, consistency, flow_index, hydraulic_diameter,
                      geometry_alpha):
    """tau_w = ((4 - alpha)/(3 - alpha))^n tau_y + K (8 G V / D_hyd)^n: wall stress tau_w, Pa.

    Uses V = |velocity|; tau_w >= 0.
    """
    n = flow_index
    al = geometry_alpha
    gamma_w = 8.0 * geometry_factor(n, al) * abs(velocity) / hydraulic_diameter
    return ((4.0 - al) / (3.0 - al)) ** n * yield_stress + consistency * gamma_w**n


@jit
def generalized_reynolds(velocity, density, yield_stress, consistency, flow_index,
                         hydraulic_diameter, geometry_alpha):
    """Re_G = 8 rho V^2 / tau_w: generalised Reynolds number N_ReG (API RP 13D), V = |v|."""
    v = abs(velocity)
    if v == 0.0:
        return 0.0
    tau_w = wall_shear_stress(v, yield_stress, consistency, flow_index, hydraulic_diameter,
                              geometry_alpha)
    return 8.0 * density * v * v / tau_w


@jit
def hb_constants(yield_stress, flow_index, hydraulic_diameter, geometry_alpha):
    """The parts of the loss that depend only on the mud and the conduit:
    (((4 − α)/(3 − α))^n τ_y, 8G/D_hyd, a, b, Re_c)."""
    n = flow_index
    al = geometry_alpha
    lg = math.log10(n)
    return (((4.0 - al) / (3.0 - al)) ** n * yield_stress,
            8.0 * geometry_factor(n, al) / hydraulic_diameter,
            (lg + 3.93) / 50.0, (1.75 - lg) / 7.0, _critical_reynolds(n))


@jit
def _root12(x):
    """(1 + x)^(1/12), x >= 0: the series where it is exact to the last bit, else pow."""
    if x <= _SERIES_MAX:
        return _root12_series(x)
    return (1.0 + x) ** (1.0 / 12.0)


@jit
def _hb_blend_terms(re, re_neg_b, a, re_c):
    """The first half of hb_loss's Fanning blend, without a branch (so that a loop of it
    vectorises): (lo, z) with inv_pnorm8(first, second) = lo · z^(-1/8).

    Re_G >= 1:  first, second = f_tr, f_tu             (the blend is f_p)
    Re_G <  1:  first, second = f_tr Re/16, f_tu Re/16  (the blend is f_p Re/16, finite as V -> 0)
    with f_tu Re/16 = a Re · Re^-b / 16; lo, hi their min and max and z = 1 + (lo/hi)^8, that is
    _inv_pnorm8 with its early returns as selects (z = 1 where it returns lo, lo = 0 where it
    returns 0)."""
    low = re < 1.0
    # products with 1/Re_c and 16/Re_c² (a loop computes them once): divisions are what a loop
    # of this law waits on
    q = re * (1.0 / re_c)
    first = q * q if low else re * (16.0 / (re_c * re_c))
    second = a * re * re_neg_b / 16.0 if low else a * re_neg_b
    lo = min(first, second)
    hi = max(first, second)
    r = lo / hi
    r8 = r * r
    r8 *= r8
    r8 *= r8
    z = 1.0 if (hi == math.inf or lo <= 0.0) else 1.0 + r8
    return (0.0 if lo <= 0.0 else lo), z


@jit
def _hb_blend(speed, density, tau_w, re, blend, hydraulic_diameter):
    """The second half: (pref, scale, x) with |dP/ds| = pref · scale · (1 + x)^(1/12), from the
    first half's blend lo · z^(-1/8), without a branch.

    Re_G >= 1:  pref = 2 rho V^2 / D_hyd, scale · (1 + x)^(1/12) = f = pnorm12(f_p, f_lam)
    Re_G <  1:  pref = 4 tau_w / D_hyd,   scale · (1 + x)^(1/12) = f Re_G/16 = pnorm12(f_p Re/16, 1)
    (_pnorm12 with its early returns as selects)."""
    low = re < 1.0
    other = 1.0 if low else 16.0 / re
    hi = max(blend, other)
    lo = min(blend, other)
    r = lo / hi
    r4 = r * r
    r4 *= r4
    x = r4 * r4 * r4
    x = 0.0 if (hi <= 0.0 or hi == math.inf) else x
    scale = 0.0 if hi <= 0.0 else hi
    pref = (4.0 * tau_w if low else 2.0 * density * speed * speed) / hydraulic_diameter
    return pref, scale, x


@jit
def hb_loss(velocity, density, yield_term, shear_factor, consistency, flow_index,
            hydraulic_diameter, a, b, re_c):
    """hb_pressure_gradient with the constants of hb_constants given.

    tau_w = yield_term + K (shear_factor V)^n, Re_G = 8 rho V^2 / tau_w, f blended as in
    fanning_friction_factor; p = 2 f rho V^2 / D_hyd with the sign of v, 0 at v = 0.
    hb_loss_row is the same law over a row of cells, to the last bit when its exp and log are
    the C library's."""
    v = abs(velocity)
    if v == 0.0:
        return 0.0
    # x^n as exp(n ln x): the two powers of every call were a third of its cost (pow ≈ 15–20 ns,
    # exp and log ≈ 5 each); the results differ from pow's by a few ulps
    tau_w = yield_term + consistency * math.exp(flow_index * math.log(shear_factor * v))
    re = 8.0 * density * v * v / tau_w
    re_neg_b = math.exp(-b * math.log(re if re > 0.0 else 1.0))
    lo, z = _hb_blend_terms(re, re_neg_b, a, re_c)
    # (1 + r^8)^(-1/8) as exp(−ln z / 8): two SIMD-lane functions in hb_loss_row instead of
    # three square roots and a division
    blend = lo * math.exp(-0.125 * math.log(z))
    pref, scale, x = _hb_blend(v, density, tau_w, re, blend, hydraulic_diameter)
    mag = pref * (scale * _root12(x))
    if velocity < 0.0:
        return -mag
    return mag


@jit_inline
def _stress_and_reynolds_rows(vel, vr, dens, dr, cells, yield_row, shear_row, k_row, n_row, work, w0, w1,
                              tau_row):
    """The first part of both row laws (K, n from the rows k_row, n_row of cells): τ_w = yield term + K (shear factor·|v|)^n into
    work[tau_row], Re_G = 8 ρ v² / τ_w into work[w1] and ln Re_G into work[w0] (|v| = 1 where
    v = 0: the callers zero those cells). Inlined: its arrays are the caller's (no reference
    counts)."""
    n = work.shape[1]
    for j in range(n):
        v = abs(vel[vr, j])
        work[w0, j] = cells[shear_row, j] * (v if v != 0.0 else 1.0)
    log_row(work, w0)
    for j in range(n):
        work[w0, j] = cells[n_row, j] * work[w0, j]
    exp_row(work, w0)
    for j in range(n):
        v = abs(vel[vr, j])
        v = v if v != 0.0 else 1.0
        tau_w = cells[yield_row, j] + cells[k_row, j] * work[w0, j]
        re = 8.0 * dens[dr, j] * v * v / tau_w
        work[tau_row, j] = tau_w
        work[w1, j] = re
        work[w0, j] = re if re > 0.0 else 1.0
    log_row(work, w0)


@jit
def hb_loss_row(vel, vr, dens, dr, cells, yield_row, shear_row, dhyd_row, k_row, n_row, a_row, b_row, rec_row,
                work, w0, w1, w2, out_row):
    """hb_loss for every cell of a row: work[out_row, j] = the loss at velocity vel[vr, j] and
    density dens[dr, j] with the constants cells[yield_row, j] (the yield term),
    cells[shear_row, j] (the shear factor), cells[dhyd_row, j] (D_hyd) and the mud's K, n, a, b,
    Re_c in the rows k_row … rec_row (each cell its own: runs side by side may each have their own
    mud); work's rows w0, w1, w2 are scratch. All arrays are 2-D C arrays of one row length.

    The exponentials and logarithms go through vector_math's SIMD rows and the rest through loops
    that LLVM vectorises (hb_loss has branches and one call per cell: neither vectorises), all in
    this one function (a call that takes arrays costs atomic reference counts). To the last bit
    hb_loss when exp and log are the C library's."""
    n = work.shape[1]
    _stress_and_reynolds_rows(vel, vr, dens, dr, cells, yield_row, shear_row, k_row, n_row, work, w0, w1,
                              out_row)
    for j in range(n):
        work[w0, j] = -cells[b_row, j] * work[w0, j]
    exp_row(work, w0)
    for j in range(n):
        lo, z = _hb_blend_terms(work[w1, j], work[w0, j], cells[a_row, j], cells[rec_row, j])
        work[w2, j] = lo
        work[w0, j] = z
    log_row(work, w0)
    for j in range(n):
        work[w0, j] = -0.125 * work[w0, j]
    exp_row(work, w0)
    for j in range(n):
        velocity = vel[vr, j]
        v = abs(velocity)
        v = v if v != 0.0 else 1.0
        pref, scale, x = _hb_blend(v, dens[dr, j], work[out_row, j], work[w1, j], work[w2, j] * work[w0, j],
                                   cells[dhyd_row, j])
        mag = pref * (scale * _root12_series(x))
        mag = -mag if velocity < 0.0 else mag
        work[out_row, j] = 0.0 if velocity == 0.0 else mag
        work[w2, j] = 0.0 if velocity == 0.0 else x
        work[w1, j] = pref
        work[w0, j] = scale
    # the rare cells where the blend's two terms are of one size: _root12's pow
    for j in range(n):
        x = work[w2, j]
        if x > _SERIES_MAX:
            mag = work[w1, j] * (work[w0, j] * (1.0 + x) ** (1.0 / 12.0))
            work[out_row, j] = -mag if vel[vr, j] < 0.0 else mag


@jit
def hb_pressure_gradient(velocity, density, yield_stress, consistency, flow_index,
                         hydraulic_diameter, geometry_alpha):
    """p = 2 f rho V^2 / D_hyd * sign(v): frictional loss dP/ds (Pa/m), API RP 13D.

    Signed like the velocity (a loss in the flow direction; the momentum equation subtracts
    it), exactly 0.0 at v = 0. For tau_y > 0 it tends to 4 ((4-a)/(3-a))^n tau_y / D_hyd as
    v -> 0+, i.e. it jumps at v = 0 like a Coulomb friction.
    """
    yt, sf, a, b, re_c = hb_constants(yield_stress, flow_index, hydraulic_diameter, geometry_alpha)
    return hb_loss(velocity, density, yt, sf, consistency, flow_index, hydraulic_diameter, a, b, re_c)


@jit
def hb_pressure_gradient_dv(velocity, density, yield_stress, consistency, flow_index,
                            hydraulic_diameter, geometry_alpha):
    """dp/dv of hb_pressure_gradient (Pa s/m^2), central difference, relative step 6e-6.

    Finite and >= 0. At v = 0 (where p jumps if tau_y > 0) it returns the secant slope
    p(1e-9)/1e-9, a large but finite regularisation.
    """
    av = abs(velocity)
    # cube root of machine epsilon balances truncation and round-off
    h = 6.0e-6 * av if av > 0.0 else 1.0e-9
    vp = velocity + h
    vm = velocity - h
    dp = (hb_pressure_gradient(vp, density, yield_stress, consistency, flow_index,
                               hydraulic_diameter, geometry_alpha)
          - hb_pressure_gradient(vm, density, yield_stress, consistency, flow_index,
                                 hydraulic_diameter, geometry_alpha))
    d = dp / (vp - vm)
    return d if d > 0.0 else 0.0


@jit
def pipe_pressure_gradient(velocity, density, yield_stress, consistency, flow_index,
                           inner_diameter):
    """p = 2 f rho V^2 / D * sign(v), alpha = 0, D_hyd = D: pipe friction loss (Pa/m)."""
    return hb_pressure_gradient(velocity, density, yield_stress, consistency, flow_index,
                                inner_diameter, 0.0)


@jit
def annulus_pressure_gradient(velocity, density, yield_stress, consistency, flow_index,
                              hole_diameter, pipe_outer_diameter):
    """p = 2 f rho V^2 / (D_hole - D_pipe) * sign(v), alpha = 1: concentric annulus loss (Pa/m)."""
    return hb_pressure_gradient(velocity, density, yield_stress, consistency, flow_index,
                                hole_diameter - pipe_outer_diameter, 1.0)


# ----------------------------------------------------------------------------------------------
# The tabulated law (numerics.friction = "table")
#
# In every regime |dP/ds| = 4 τ_w φ(Re_G) / D_hyd with φ = f Re_G / 16, the laminar ratio
# (_laminar_ratio): blended Fanning f over laminar f. φ depends on Re_G and on the mud's n alone
# (a, b, Re_c derive from n), not on the conduit, so one table per mud serves pipe and annulus
# of every section. It is a piecewise cubic Hermite interpolant of φ on a uniform grid in
# s = ln Re_G, with φ and dφ/ds exact at the nodes; interval i holds the four coefficients of
# its cubic in the local coordinate u = t − i ∈ [0, 1), t = (s − s_0)/h the position on the grid:
#
#     table[at]              s_0 = ln Re_0, the grid's first node
#     table[at + 1]          1/h, h the spacing in s
#     table[at + 2]          N, the number of intervals (the grid ends at s_0 + N h ≥ ln Re_1)
#     table[at + 3 + 4 i + k]  c_k of interval i:  φ = c_0 + u (c_1 + u (c_2 + u c_3))
#
# Below Re_0 = 0.2 Re_c, φ = 1 to round-off: φ = (1 + g^12)^(1/12) with g = f_p Re/16 ≤ f_tr Re/16
# = (Re/Re_c)², so φ − 1 ≤ (Re/Re_c)^24 / 12 ≤ 0.2^24 / 12 = 1.4e-18, under a hundredth of an
# ulp of 1.
# Above Re_1 the exact φ is computed (a loop over those rare cells).

# h = 1/128: the cubic's error is largest where the blend turns over, at Re_c (measured
# 8.3e-9, 2.6e-8, 2.8e-8 relative for n = 0.35, 0.6, 1; 4.4e-7 at h = 1/64: the h⁴ of a cubic),
# ≈ 1560 intervals, 50 kB of which a run touches the few its flows fall in
TABLE_STEPS_PER_UNIT = 128
TABLE_LOW_FRACTION = 0.2     # Re_0 = 0.2 Re_c: the laminar ratio is exactly 1 below (see above)
TABLE_HIGH_REYNOLDS = 1e8    # Re_1: beyond any flow of a drilling mud; the exact law past it
TABLE_HEADER = 3


def _laminar_ratio_and_slope(s, flow_index):
    """(φ, dφ/ds) at s = ln Re_G (numpy arrays), in logarithms so no power overflows:
    ln g = −ln(x^-8 + y^-8)/8 with x = (Re/Re_c)², y = a Re^(1−b)/16, ln φ = ln(1 + g^12)/12."""
    import numpy as np

    n = flow_index
    lg = math.log10(n)
    a = (lg + 3.93) / 50.0
    b = (1.75 - lg) / 7.0
    ln_x = 2.0 * (s - math.log(_critical_reynolds(n)))
    ln_y = math.log(a / 16.0) + (1.0 - b) * s
    ln_g = -np.logaddexp(-8.0 * ln_x, -8.0 * ln_y) / 8.0
    # d ln g/ds: the slopes 2 and 1 − b weighted by x^-8 and y^-8 (the smaller term dominates)
    wx = 0.5 * (1.0 - np.tanh(4.0 * (ln_x - ln_y)))    # x^-8/(x^-8 + y^-8), no overflow
    dln_g = 2.0 * wx + (1.0 - b) * (1.0 - wx)
    ln_phi = np.logaddexp(12.0 * ln_g, 0.0) / 12.0
    dln_phi = 0.5 * (1.0 + np.tanh(6.0 * ln_g)) * dln_g  # g^12/(1 + g^12) d ln g/ds
    phi = np.exp(ln_phi)
    return phi, phi * dln_phi


def laminar_ratio_table(flow_index):
    """The table of φ(ln Re_G) for a mud of flow index n, laid out as above (a float64 array)."""
    import numpy as np

    h = 1.0 / TABLE_STEPS_PER_UNIT
    s0 = math.log(TABLE_LOW_FRACTION * _critical_reynolds(flow_index))
    intervals = int(math.ceil((math.log(TABLE_HIGH_REYNOLDS) - s0) / h))
    s = s0 + h * np.arange(intervals + 1)
    phi, dphi = _laminar_ratio_and_slope(s, flow_index)
    p0, p1 = phi[:-1], phi[1:]
    d0, d1 = h * dphi[:-1], h * dphi[1:]
    coeffs = np.empty((intervals, 4))
    coeffs[:, 0] = p0
    coeffs[:, 1] = d0
    coeffs[:, 2] = 3.0 * (p1 - p0) - 2.0 * d0 - d1
    coeffs[:, 3] = 2.0 * (p0 - p1) + d0 + d1
    return np.concatenate([[s0, 1.0 / h, float(intervals)], coeffs.ravel()])


@jit
def _table_position(s, table, at):
    """t = (s − s_0)/h on the table's grid (NaN counts as below the grid)."""
    t = (s - table[at]) * table[at + 1]
    return t if t > 0.0 else 0.0


@jit
def _tabulated_ratio(t, table, at):
    """φ at grid position t (0 ≤ t; t ≥ N is clamped into the last interval: the caller takes the
    exact law there): 1 at t = 0, i.e. for every Re_G ≤ Re_0."""
    last = table[at + 2] - 1.0
    i = t if t < last else last
    k = int(i)
    u = t - k
    c = at + TABLE_HEADER + 4 * k
    return table[c] + u * (table[c + 1] + u * (table[c + 2] + u * table[c + 3]))


@jit
def hb_loss_tabulated(velocity, density, yield_term, shear_factor, consistency, flow_index,
                      hydraulic_diameter, table, at):
    """hb_loss with φ = f Re_G/16 from laminar_ratio_table (the table at table[at:]):
    p = 4 τ_w φ(Re_G) / D_hyd with the sign of v, 0 at v = 0; τ_w = yield_term + K (shear_factor V)^n,
    Re_G = 8 ρ V² / τ_w. hb_loss_tabulated_row is the same law over a row of cells, to the last bit
    when its exp and log are the C library's."""
    v = abs(velocity)
    if v == 0.0:
        return 0.0
    tau_w = yield_term + consistency * math.exp(flow_index * math.log(shear_factor * v))
    re = 8.0 * density * v * v / tau_w
    t = _table_position(math.log(re if re > 0.0 else 1.0), table, at)
    if t >= table[at + 2]:
        phi = _laminar_ratio(re, flow_index)
    else:
        phi = _tabulated_ratio(t, table, at)
    mag = 4.0 * tau_w * phi / hydraulic_diameter
    if velocity < 0.0:
        return -mag
    return mag


@jit
def hb_loss_tabulated_row(vel, vr, dens, dr, cells, yield_row, shear_row, dhyd_row, k_row, n_row, table, at,
                          work, w0, w1, w2, out_row):
    """hb_loss_tabulated for every cell of a row, arranged like hb_loss_row (same arguments, the
    table at table[at:] for a, b, Re_c): three SIMD rows (τ_w's power as log and exp, ln Re_G)
    and the table instead of hb_loss_row's seven and the blend."""
    n = work.shape[1]
    _stress_and_reynolds_rows(vel, vr, dens, dr, cells, yield_row, shear_row, k_row, n_row, work, w0, w1, w2)
    # three loops, not one: LLVM vectorises the first and the last, not a loop with the table's
    # gathers in it (measured 3.7 ns a cell in one loop, 2.3 in these three)
    top = table[at + 2]
    past = 0
    for j in range(n):
        t = _table_position(work[w0, j], table, at)
        work[w0, j] = t
        past += 1 if t >= top else 0
    for j in range(n):
        work[out_row, j] = _tabulated_ratio(work[w0, j], table, at)
    for j in range(n):
        velocity = vel[vr, j]
        mag = 4.0 * work[w2, j] * work[out_row, j] / cells[dhyd_row, j]
        mag = -mag if velocity < 0.0 else mag
        work[out_row, j] = 0.0 if velocity == 0.0 else mag
    if past == 0:
        return
    # the rare cells past the table's end: the exact laminar ratio
    for j in range(n):
        velocity = vel[vr, j]
        if work[w0, j] >= top and velocity != 0.0:
            mag = 4.0 * work[w2, j] * _laminar_ratio(work[w1, j], cells[n_row, j]) / cells[dhyd_row, j]
            work[out_row, j] = -mag if velocity < 0.0 else mag
