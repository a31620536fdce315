"""Modal analysis (drillsim.modal), independent of the finite-volume solver: closed forms for
uniform bars, the paper's string, the linearised bit/motor boundary against finite differences
of the nonlinear laws, and the linear stability of the first torsional mode."""

import math

import numpy as np
import pytest
from scipy import linalg, optimize

from drillsim import modal
from drillsim.modal.pencil import matrix_pencil
from drillsim.physics import bit as bitlaw
from drillsim.physics import nozzle, pdm
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.steady import steady_state

# Regression locks: a value marked "lock" is this code's own result, printed (with more digits) by
#     .venv/bin/python -m pytest -q -s tests/test_modal.py -k <the test's name>
# at the commit that wrote it; it guards against an unintended change, not the physics. The
# physics that explains it is checked beside it (closed forms, MODEL.md §11, the lumped model,
# the solver's own spectrum SOLVER_PENCIL).

# the solver's measured growth of the first torsional mode at the paper's point (MUSCL, Δs 10 and
# 5 m; matrix pencil, see SOLVER_PENCIL below; docs/validation.md's 0.1–0.2 came from envelopes)
SOLVER_SIGMA = 0.099


@pytest.fixture(scope="module")
def paper():
    return steady_state(load_scenario("paper"))


@pytest.fixture(scope="module")
def points(paper):
    return {
        "37 kN, e 120 MPa": paper,
        "37 kN, e 180 MPa": steady_state(load_scenario("paper", overrides=("formation.intrinsic_energy=180e6",))),
        "52 kN, e 120 MPa": steady_state(load_scenario("paper", overrides=("bit.wob_initial=52e3",))),
    }


# ----------------------------------------------------------------------------- uniform bars

STEEL_RHO, STEEL_E = 7850.0, 2.1e11
BAR_L = 2000.0
BAR_A = 3.676e-3


def uniform_bar():
    return [modal.Section(BAR_L, STEEL_RHO * BAR_A, STEEL_E * BAR_A)]


def test_uniform_bar_fixed_free_quarter_wave():
    bar = uniform_bar()
    c = bar[0].speed
    modes = modal.natural_modes(bar, 3, "fixed", "free")
    expected = 4.0 * BAR_L / c / np.array([1.0, 3.0, 5.0])
    print(f"fixed-free: {modes.periods} s, 4L/c(2n-1)^-1 = {expected}")
    np.testing.assert_allclose(modes.periods, expected, rtol=1e-10)


def test_uniform_bar_fixed_fixed_half_wave():
    bar = uniform_bar()
    c = bar[0].speed
    modes = modal.natural_modes(bar, 3, "fixed", "fixed")
    expected = 2.0 * BAR_L / c / np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(modes.periods, expected, rtol=1e-10)
    # the same with the chain split into unequal pieces (joints by continuity)
    pieces = [modal.Section(l, STEEL_RHO * BAR_A, STEEL_E * BAR_A) for l in (123.0, 1500.0, 377.0)]
    np.testing.assert_allclose(modal.natural_modes(pieces, 3, "fixed", "fixed").periods, expected,
                               rtol=1e-10)


def test_uniform_bar_free_free_with_tip_mass():
    """Free end at the bottom, a mass M on the free top (the drum on a string with the bit
    free): tan(kL) = −μ kL with μ = M/(m0 L), solved here independently by brentq."""
    bar = uniform_bar()
    c, m0 = bar[0].speed, bar[0].m
    mass = 5680.0
    mu = mass / (m0 * BAR_L)
    roots = [optimize.brentq(lambda x: math.tan(x) + mu * x, (n - 0.5) * math.pi + 1e-9, n * math.pi - 1e-12)
             for n in (1, 2, 3)]
    expected = 2.0 * math.pi * BAR_L / (c * np.array(roots))
    modes = modal.natural_modes(bar, 3, "mass", "free", top_mass=mass)
    print(f"free-free + tip mass (mu = {mu:.4f}): {modes.periods} s, closed form {expected} s")
    np.testing.assert_allclose(modes.periods, expected, rtol=1e-9)
    # mirrored: the mass at the bottom, the top free
    np.testing.assert_allclose(modal.natural_modes(bar, 3, "free", "mass", bottom_mass=mass).periods,
                               expected, rtol=1e-9)


def test_uniform_bar_mass_on_top_clamped_bottom():
    """Drum-like mass M on the top, bottom clamped: kL tan(kL) = m0 L/M. A mass on the free end
    lengthens the fixed–free period beyond 4L/c."""
    bar = uniform_bar()
    c, m0 = bar[0].speed, bar[0].m
    mass = 5680.0
    x = optimize.brentq(lambda x: x * math.tan(x) - m0 * BAR_L / mass, 1e-6, math.pi / 2 - 1e-12)
    expected = 2.0 * math.pi * BAR_L / (c * x)
    modes = modal.natural_modes(bar, 1, "mass", "fixed", top_mass=mass)
    print(f"mass on top, clamped: {modes.periods[0]:.5f} s (closed form {expected:.5f} s, 4L/c = {4 * BAR_L / c:.5f} s)")
    assert modes.periods[0] == pytest.approx(expected, rel=1e-9)
    assert modes.periods[0] > 4.0 * BAR_L / c


# ----------------------------------------------------------------------------- the paper's string

def _lumped_first_period(sections, top_mass=0.0, top="mass", bottom="fixed", n_per_m=0.5):
    """Independent check: lumped masses and springs (FE, lumped mass), generalized eigenproblem."""
    ks, ms = [], []
    for s in sections:
        n = max(4, int(round(s.length * n_per_m)))
        h = s.length / n
        ks += [s.k / h] * n
        ms += [s.m * h] * n
    n_el = len(ks)
    mass = np.zeros(n_el + 1)
    stiff = np.zeros((n_el + 1, n_el + 1))
    for e, (k, m) in enumerate(zip(ks, ms)):
        mass[e] += 0.5 * m
        mass[e + 1] += 0.5 * m
        stiff[e:e + 2, e:e + 2] += k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    keep = np.ones(n_el + 1, dtype=bool)
    if top == "mass":
        mass[0] += top_mass
    elif top == "fixed":
        keep[0] = False
    if bottom == "fixed":
        keep[-1] = False
    w2 = linalg.eigh(stiff[np.ix_(keep, keep)], np.diag(mass[keep]), eigvals_only=True)
    w2 = w2[w2 > 1e-9 * w2.max()]
    return 2.0 * math.pi / math.sqrt(w2[0])


def test_paper_torsional_periods(paper):
    free = modal.torsional_modes(paper, 3, bottom="free")
    fixed = modal.torsional_modes(paper, 3, bottom="fixed")
    print(f"torsion, fixed top, free bottom: {free.periods} s (MODEL.md §11: 3.22 s)")
    print(f"torsion, fixed-fixed: {fixed.periods} s (MODEL.md §11: 1.26 s; the paper's 2L/c 1.4 s)")
    # locks (printed 3.21597, 1.25964); MODEL.md §11 and the lumped model below explain them
    assert free.periods[0] == pytest.approx(3.2160, abs=5e-4)
    assert free.periods[0] == pytest.approx(3.22, abs=0.01)
    assert fixed.periods[0] == pytest.approx(1.2596, abs=5e-4)
    assert fixed.periods[0] == pytest.approx(1.26, abs=0.01)
    secs = modal.string_sections(paper, "torsion")
    assert _lumped_first_period(secs, top="fixed", bottom="free") == pytest.approx(free.periods[0], rel=2e-4)


def test_paper_axial_periods(paper):
    """Drum mass on top, bit clamped. MODEL.md §11 (and docs/validation.md) quote 1.41 s; the
    geometry and boundary conditions give 1.717 s — a mass on the free end of a fixed–free
    string must lengthen the quarter wave (pipe alone 4·2000/c_a = 1.547 s), and 1.40 s is what
    the tip-mass equation gives with the mass's sign reversed (x tan x = −m0L/M)."""
    drum = modal.axial_modes(paper, 3, top="drum", bottom="clamped")
    fixed = modal.axial_modes(paper, 3, top="fixed", bottom="clamped")
    free_bit = modal.axial_modes(paper, 3, top="drum", bottom="free")
    c_a = modal.string_sections(paper, "axial")[0].speed
    print(f"axial, drum + clamped bit: {drum.periods} s (MODEL.md §11: 1.41 s)")
    print(f"axial, fixed-fixed: {fixed.periods} s (MODEL.md §11: 0.78 s)")
    print(f"axial, drum + free bit: {free_bit.periods} s")
    # locks (printed 1.71661, 0.78273); the quarter-wave bound, MODEL.md §11's 0.78 s and the
    # lumped model below explain them
    assert drum.periods[0] == pytest.approx(1.7166, abs=5e-4)
    assert drum.periods[0] > 4.0 * 2000.0 / c_a
    assert fixed.periods[0] == pytest.approx(0.7827, abs=5e-4)
    assert fixed.periods[0] == pytest.approx(0.78, abs=0.01)
    secs = modal.string_sections(paper, "axial")
    dw = paper.model.scenario["drawworks"]
    m_w = dw["drum_inertia"] / dw["drum_radius"] ** 2
    assert _lumped_first_period(secs, m_w, "mass", "fixed") == pytest.approx(drum.periods[0], rel=2e-4)
    assert _lumped_first_period(secs, 0.0, "fixed", "fixed") == pytest.approx(fixed.periods[0], rel=2e-4)


def test_axial_with_bit_damper_decays(paper):
    """The bit law at fixed bit speed is a dashpot K_b = 2π a1/Ω ≈ 2.1e6 N·s/m: every axial mode
    must decay (a passive boundary)."""
    modes = modal.axial_modes(paper, 3, top="drum", bottom="bit")
    print(modes)
    assert np.all(modes.growth_rates < 0.0)
    # lock (printed 1.7147): the dashpot barely moves the clamped-bit period 1.7166 s above
    assert modes.periods[0] == pytest.approx(1.715, abs=0.01)


def test_fluid_line_matrix_and_low_frequency_limit(paper):
    sec = modal.FluidSection(2000.0, 9e-3, 1400.0, 1300.0, 0.0)
    w = 0.7
    p, q = modal.propagate_fluid(np.array([1j * w]), [sec], 1.0, 0.0)
    k = w / sec.speed
    z0 = sec.density * sec.speed / sec.area
    assert p[0] == pytest.approx(math.cos(k * sec.length), abs=1e-12)
    assert q[0] == pytest.approx(-1j * math.sin(k * sec.length) / z0, rel=1e-12)
    # lumped (low-frequency expansion) against the lines at a slow frequency
    for w in (0.01, 0.03):
        lam = np.array([1j * w])
        z_lines = modal.fluid_impedance(paper, lam, "lines")[0]
        z_lumped = modal.fluid_impedance(paper, lam, "lumped")[0]
        print(f"Z_f(i{w}): lines {z_lines:.5e}, lumped {z_lumped:.5e}")
        assert abs(z_lumped - z_lines) < 1e-3 * abs(z_lines)
        assert z_lumped.real == pytest.approx(z_lines.real, rel=3e-3)


def test_fluid_modes(paper):
    nozzle_modes = modal.fluid_modes(paper, 4, "nozzle")
    closed = modal.fluid_modes(paper, 4, "closed", friction=False)
    opened = modal.fluid_modes(paper, 4, "open", friction=False)
    for m in (nozzle_modes, closed, opened):
        print(m)
    # passive: motor + nozzle resistance and wall friction only dissipate
    assert np.all(nozzle_modes.growth_rates < 0.0)
    # closed bottom: the pipe closed–closed and the annulus open–closed, each the same chain as
    # a string with m = ρ/A, k = ρc²/A ((p, Q) ↔ (F, −v)): fixed–fixed and free–fixed
    pipe, ann = modal.fluid_sections(paper, friction=False)

    def as_string(secs):
        return [modal.Section(s.length, s.density / s.area, s.density * s.speed ** 2 / s.area) for s in secs]
    expected = np.sort(np.concatenate([modal.natural_modes(as_string(pipe), 4, "fixed", "fixed").periods,
                                       modal.natural_modes(as_string(ann), 4, "free", "fixed").periods]))[::-1]
    np.testing.assert_allclose(closed.periods, expected[:4], rtol=1e-9)
    # open bottom: one line closed at the pump, open at the wellhead (pipe, then annulus upward)
    loop = as_string(pipe) + as_string(ann[::-1])
    np.testing.assert_allclose(opened.periods, modal.natural_modes(loop, 4, "fixed", "free").periods, rtol=1e-9)


# ----------------------------------------------------------------------------- linearised boundary

def _laws(steady):
    par = steady.model.params
    p = steady.point
    co = modal.bottom_coefficients(steady)
    q = p["motor_flow_rel"]
    flow = q * par[L.P_QNOM]
    rho = co.extra["density_at_bit"]
    # the pumping branch's slope B_I/Ω_I (eq. 24); unused on the running branch
    slope = pdm.idle_torque(pdm.idle_pressure_drop(par[L.P_XI], rho, flow), par[L.P_VDISP]) / par[L.P_OMI]
    e = p["intrinsic_energy_Pa"]
    args_bit = (par[L.P_RB], e, par[L.P_ZETA], par[L.P_KAPPA], par[L.P_WEAR])
    z_a = co.bha_axial_impedance
    c_a = -p["wob_N"] - z_a * p["rop_m_per_s"]    # incoming axial invariant T_e − Z_a u at the bit

    def motor(rel, qq=q):
        return pdm.motor_torque(rel, qq, par[L.P_OMI], par[L.P_BMAX], par[L.P_BETA], slope)

    def bit_torque_invariant(om):
        h = bitlaw.depth_of_cut_against_string(c_a, z_a, om, *args_bit)
        return bitlaw.torque_on_bit(h, *args_bit, par[L.P_MUG])

    def bit_torque_rop(om):
        h = 2.0 * math.pi * p["rop_m_per_s"] / om
        return bitlaw.torque_on_bit(h, *args_bit, par[L.P_MUG])

    def motor_torque_at_stator(ws, bit_torque):
        om0 = p["bit_speed_rad_s"]
        om = optimize.brentq(lambda om: motor(om - ws) - bit_torque(om), om0 - 0.3, om0 + 0.3,
                             xtol=1e-15, rtol=1e-15)
        return motor(om - ws), om

    return co, motor, bit_torque_invariant, bit_torque_rop, motor_torque_at_stator, rho, flow


def test_steady_point_is_on_the_laws(paper):
    co, motor, bt_inv, bt_rop, at_stator, _rho, _flow = _laws(paper)
    bm, om = at_stator(paper.point["stator_speed_rad_s"], bt_inv)
    assert om == pytest.approx(paper.point["bit_speed_rad_s"], rel=1e-10)
    assert bm == pytest.approx(paper.point["tob_Nm"], rel=1e-10)


def test_motor_and_nozzle_slopes_against_finite_differences(paper):
    co, motor, *_rest, rho, flow = _laws(paper)
    par = paper.model.params
    rel = co.bit_speed - co.stator_speed
    d = 1e-4
    m_fd = (motor(rel + d) - motor(rel - d)) / (2 * d)
    dq = 1e-6
    q_fd = (motor(rel, co.relative_flow + dq) - motor(rel, co.relative_flow - dq)) / (2 * dq)
    print(f"dB_m/dΔω = {co.motor_speed_slope:.6f} (FD {m_fd:.6f}) N·m·s; dB_m/dQ̄ = {co.motor_flow_slope:.4f} (FD {q_fd:.4f}) N·m")
    assert co.motor_speed_slope == pytest.approx(m_fd, rel=1e-6)
    assert co.motor_flow_slope == pytest.approx(q_fd, rel=1e-6)
    dflow = 1e-7

    def jump(qv):
        return (pdm.idle_pressure_drop(par[L.P_XI], rho, qv)
                + nozzle.nozzle_pressure_drop(qv, rho, par[L.P_AN], par[L.P_CD]))
    r_fd = (jump(flow + dflow) - jump(flow - dflow)) / (2 * dflow)
    assert co.nozzle_motor_resistance == pytest.approx(r_fd, rel=1e-7)


@pytest.mark.parametrize("wob", [37e3, 52e3])
def test_quasi_static_boundary_damping_against_finite_differences(paper, points, wob):
    """Y(λ → 0) from the analytic linearisation against a central difference of the stator
    speed → motor torque map of the nonlinear laws (rotor and bit in balance, Q̄ fixed), with the
    incoming axial invariant held (the solver's bit closure) and with the ROP held."""
    st = paper if wob == 37e3 else points["52 kN, e 120 MPa"]
    co, motor, bt_inv, bt_rop, at_stator, *_ = _laws(st)
    ws = co.stator_speed
    d = 1e-5  # small: at 52 kN with the ROP held the map is near its fold (m − c ≈ −14 N·m·s)
    for axial, bt in (("invariant", bt_inv), ("rop", bt_rop)):
        y_fd = (at_stator(ws + d, bt)[0] - at_stator(ws - d, bt)[0]) / (2 * d)
        y = modal.bit_boundary_impedance(st, 0.0, axial=axial, fluid="none")
        print(f"WOB {wob / 1e3:.0f} kN, axial {axial}: Y(0) = {y.real:+.4f} N·m·s (FD {y_fd:+.4f}); "
              f"Z_BHA = {co.bha_torsional_impedance:.1f} N·m·s")
        assert abs(y.imag) < 1e-12 * abs(y.real)
        assert y.real == pytest.approx(y_fd, rel=1e-4)
        assert y.real < 0.0       # energy input at the stator
    # the axial string with the drum on top holds the WOB at λ → 0: no feedback at all
    assert abs(modal.bit_boundary_impedance(st, 1e-9, axial="string", fluid="none")) < 1e-3


@pytest.mark.parametrize("axial", ["string", "invariant", "rop", "wob"])
@pytest.mark.parametrize("fluid", ["none", "pressure", "lumped", "lines"])
def test_closed_form_admittance_equals_the_linear_system(paper, axial, fluid):
    lam = np.array([0.13 + 1.95j, -0.4 + 4.1j])
    y = modal.bit_boundary_impedance(paper, lam, axial=axial, fluid=fluid)
    a, b = modal.bottom_linear_system(paper, lam, axial=axial, fluid=fluid)
    x = np.linalg.solve(a, np.broadcast_to(b, (len(lam), 8))[..., None])[..., 0]
    np.testing.assert_allclose(x[:, 4], y, rtol=1e-9)


# ----------------------------------------------------------------------------- stability

OPTIONS = [("rop", "none"), ("invariant", "none"), ("invariant", "lines"), ("string", "none"),
           ("string", "lines")]


@pytest.fixture(scope="module")
def stability(points):
    return {(name, ax, fl): modal.torsional_stability(st, axial=ax, fluid=fl)
            for name, st in points.items() for ax, fl in OPTIONS}


def test_first_torsional_mode_stability(points, stability):
    print()
    print(f"{'operating point':18s} {'axial':10s} {'fluid':6s} {'T (s)':>9s} {'sigma (1/s)':>12s} "
          f"{'estimate':>9s} {'Re Y(iw0)':>10s}")
    for (name, ax, fl), r in stability.items():
        period = r.period if abs(r.eigenvalue.imag) > 1e-6 else float("inf")
        print(f"{name:18s} {ax:10s} {fl:6s} {period:9.4f} {r.growth_rate:+12.5f} "
              f"{r.sigma_estimate:+9.5f} {r.admittance_at_free.real:+10.2f}")
    print(f"solver's measured growth: sigma ≈ {SOLVER_SIGMA} 1/s, T ≈ 3.04 s (the coupled lines: "
          f"+0.0997 1/s, 3.043 s — test_paper_case_first_torsional_mode_grows_with_the_mud_forces)")
    for name in points:
        full = stability[(name, "string", "lines")]
        inv = stability[(name, "invariant", "none")]
        # the fixed-invariant closure (no axial reflections) makes the mode grow
        assert inv.growth_rate > 0.05
        # with the whole axial string (drum on top) the WOB barely responds at the torsional
        # frequency: the mode is nearly neutral, slightly unstable
        assert 0.0 < full.growth_rate < 0.005
        # lock (printed 3.1663, 3.1853, 3.1425 at the three points): near the free-bottom
        # torsional period 3.216 s of test_paper_torsional_periods
        assert full.period == pytest.approx(3.17, abs=0.03)
        # without the mud's force on the string the analysis misses the solver's σ ≈ 0.1 1/s by
        # more than 30×; the coupled lines below recover it
        assert full.growth_rate < SOLVER_SIGMA / 30.0


def test_energy_estimate_agrees_with_the_root(stability):
    """First-order perturbation σ ≈ −Re Y(iω0)/(2J*) against the root, where Y is small
    against the BHA's impedance (an independent check of the root finding)."""
    for key, r in stability.items():
        if abs(r.admittance_at_free) < 60.0:
            assert r.growth_rate == pytest.approx(r.sigma_estimate, rel=0.1, abs=5e-4), key


def test_torsional_modes_motor_bottom_and_coupled_determinant(paper, stability):
    modes = modal.torsional_modes(paper, 3, bottom="motor", axial="string", fluid="lines")
    # the third torsional mode (free bottom 0.583 s) sits next to the second axial mode (0.570 s):
    # through the bit (δh ↔ δΩ) the pair exchanges energy and the torsional one grows
    assert modes.growth_rates[2] > 0.02
    first = stability[("37 kN, e 120 MPa", "string", "lines")]
    assert modes.eigenvalues[0] == pytest.approx(first.eigenvalue, rel=1e-8)
    # the same root is a zero of the pole-free 9×9 determinant
    lam = first.eigenvalue
    d0 = abs(modal.coupled_determinant(paper, lam))
    d1 = abs(modal.coupled_determinant(paper, lam + 0.01))
    assert d0 < 1e-8 * d1
    print(modes)


def test_coupled_roots_in_the_torsional_band(paper, stability):
    """The grid search of the coupled determinant finds the continued root among all modes
    (torsion, axial, mud) between 2 and 10 s."""
    roots = modal.coupled_roots(paper, (-1.0, 0.5), (2 * math.pi / 10.0, 2 * math.pi / 2.0),
                                n_sigma=61, n_omega=241)
    for z in roots:
        print(f"  T = {2 * math.pi / z.imag:.4f} s, sigma = {z.real:+.5f} 1/s")
    first = stability[("37 kN, e 120 MPa", "string", "lines")].eigenvalue
    assert np.min(np.abs(roots - first)) < 1e-6


# ----------------------------------------------------------------------------- the coupled lines
#
# modal.coupled_line_system: mud (pipe, annulus), axial string with the mud's pressure forces
# (Poisson force 2ν(A_pi ∂p_i/∂s − A_po ∂p_o/∂s), shoulder and end forces from the pressure part
# of T_e, fluid wall shear) and the strain in the conduit areas, torsion, bit/PDM/drum, on a
# staggered energy-conserving grid.

# The solver's spectrum at the paper's point, measured (matrix pencil of the stator speed, WOB and
# PDM pressure drop over 2–35 s after a kick δω = 1e-4 rad/s of the whole string; period s, σ 1/s).
# A regression lock of the solver: `.venv/bin/python scripts/solver_pencil.py` measures it again
# (periods to 0.002 s, σ to 1e-3 1/s: the fit's own spread); the slow
# test_solver_growth_matches_the_coupled_lines re-measures the MUSCL Δs = 10 m pair.
SOLVER_PENCIL = {
    ("muscl", 10.0): [(3.044, +0.0990), (3.270, -0.1033), (1.505, +0.2003), (0.569, +0.2471)],
    ("muscl", 5.0): [(3.044, +0.0990), (3.270, -0.1036), (1.505, +0.2010), (0.569, +0.2544)],
    ("first_order", 10.0): [(3.041, +0.0884), (3.270, -0.1119), (1.504, +0.1510)],
    ("first_order", 5.0): [(3.042, +0.0937), (3.269, -0.1083), (1.505, +0.1762)],
}
DECOUPLED = dict(poisson=False, shoulders=False, wall_shear=False, cross_compliance=False)
LOSSLESS = dict(friction=False, top_axial="fixed", bottom="passive")
FIRST_TORSION_BAND = (1.5, 2.5)   # rad/s: periods 2.5–4.2 s
TWO_PI = 2.0 * math.pi


def _band(st, h, omega_range=FIRST_TORSION_BAND, **options):
    return modal.line_modes_in_band(modal.coupled_line_system(st, h, **options), omega_range,
                                    sigma_min=-0.6)


def _first_pair(st, h=10.0, **options):
    """The first torsional mode(s) of the coupled lines: the torsion-dominated roots in the band,
    sorted by growth rate (largest first)."""
    md = _band(st, h, **options)
    idx = [i for i in range(len(md.eigenvalues)) if md.kind(i) == "torsion"]
    return sorted(md.eigenvalues[idx], key=lambda z: -z.real)


@pytest.fixture(scope="module")
def nu_zero():
    return steady_state(load_scenario("paper", overrides=("steel.poisson_ratio=0.0",)))


@pytest.fixture(scope="module")
def uniform():
    """The paper's well with the BHA given the drill pipe's section: no shoulder on the string."""
    return steady_state(load_scenario("paper", overrides=("string.sections.1.outer_diameter=0.127",
                                                          "string.sections.1.inner_diameter=0.107")))


@pytest.mark.parametrize("name", ["37 kN, e 120 MPa", "52 kN, e 120 MPa"])
def test_coupled_lines_without_couplings_reproduce_the_transfer_matrices(points, stability, name):
    """With the mud's forces on the string, the strain in the areas and the wall's pipe–annulus
    compliance all off, the discretised lines are the transfer-matrix model: the first torsional
    root agrees with torsional_stability. Tolerance 2e-5 1/s on λ: the scheme's error is
    ω(ωh/c)²/24 ≈ 1e-6 at h = 10 m, and the friction slope is per cell here, averaged per section
    in the transfer matrices (measured difference 4e-6)."""
    st = points[name]
    ref = stability[(name, "string", "lines")].eigenvalue
    for h in (10.0, 5.0):
        lam, frac = modal.line_torsional_mode(modal.coupled_line_system(st, h, **DECOUPLED), ref)
        print(f"{name}, h = {h}: {lam:.6f} (transfer matrices {ref:.6f}), torsion share {frac[2]:.3f}")
        assert abs(lam - ref) < 2e-5
        assert frac[2] > 0.99


def test_poisson_ratio_zero_removes_the_poisson_coupling(paper, nu_zero):
    """ν = 0: (a) the Poisson terms vanish identically (poisson on/off give the same matrices);
    (b) without the shoulder and end forces the coupled model is the existing decoupled one
    (same tolerance as above, its own G = E/2 and Lamé compliances); (c) MODEL.md's pressure part
    of T_e, (1 − 2ν)(A_po p_o − A_pi p_i) → A_po p_o − A_pi p_i, still loads the BHA shoulder, the
    bit and the top at ν = 0: the first torsional mode still grows (2.76 s, σ ≈ +0.077 1/s; the
    solver, measured: 2.764 s, +0.076 MUSCL; 2.759 s, +0.068 first order). ν = 0 does NOT reduce
    the model to the decoupled result unless those forces are dropped too."""
    on = modal.coupled_line_system(nu_zero, 10.0, poisson=True)
    off = modal.coupled_line_system(nu_zero, 10.0, poisson=False)
    assert abs(on.A - off.A).max() == 0.0 and abs(on.E - off.E).max() == 0.0
    ref = modal.torsional_stability(nu_zero).eigenvalue
    lam, _f = modal.line_torsional_mode(modal.coupled_line_system(nu_zero, 10.0, **DECOUPLED), ref)
    print(f"nu = 0, decoupled: {lam:.6f} (torsional_stability {ref:.6f})")
    assert abs(lam - ref) < 2e-5
    # wall shear and wall compliance kept, no pressure force on the string: still nearly neutral
    lam_ns = _first_pair(nu_zero, shoulders=False)[0]
    print(f"nu = 0, no shoulder/end forces: T = {TWO_PI / lam_ns.imag:.4f} s, sigma = {lam_ns.real:+.5f}")
    assert abs(lam_ns.real) < 0.01
    full = _first_pair(nu_zero)
    for z in full:
        print(f"nu = 0, MODEL.md (shoulder + end forces): T = {TWO_PI / z.imag:.4f} s, sigma = {z.real:+.5f}")
    # locks (printed +0.07664, 2.7639 s); the solver's 2.764 s, +0.076 (docstring) explain them
    assert full[0].real == pytest.approx(0.0766, abs=0.003)
    assert TWO_PI / full[0].imag == pytest.approx(2.763, abs=0.005)


@pytest.mark.parametrize("h", [10.0, 5.0])
def test_lossless_coupled_lines_conserve_energy(paper, uniform, h):
    """No friction, no bit, motor or nozzle: ends that do no work (top δu = 0 or the drum, pump
    δQ_i = 0, wellhead δp_o = 0, table δω = 0; bottom clamped, open δp_i = δp_o, free in
    torsion). The energy ½xᵀEx must then be constant: with S = E^(−1/2) A E^(−1/2), every
    eigenvalue has |Re λ| ≤ ‖(S + Sᵀ)/2‖ (energy_bounds), and that is round-off on every grid
    when the couplings are reciprocal — the Poisson force against ∂A/∂ε on a string without
    shoulders (MODEL.md's terms), and every pressure force against its displaced volume
    (displacement=True) on the paper's string. A 1 % mismatch of ∂A/∂ε, or MODEL.md's one-way
    shoulder force at the BHA joint, breaks it (the bound is then O(1) to O(10³) 1/s; dense
    eigenvalues at h = 10 m: ∂A/∂ε with the wrong sign grows at +0.089 1/s, the one-way shoulder
    at +0.020 1/s near an axial–mud crossing, T = 0.156 s)."""
    cases = [("uniform string, MODEL.md terms", uniform, dict()),
             ("uniform string, MODEL.md terms, drum on top", uniform, dict(top_axial="drum")),
             ("paper's string, reciprocal (displacement)", paper, dict(displacement=True)),
             ("paper's string, reciprocal, drum on top", paper, dict(displacement=True, top_axial="drum"))]
    for what, st, opts in cases:
        o = dict(LOSSLESS)
        o.update(opts)
        sy = modal.coupled_line_system(st, h, **o)
        bound, rel = modal.energy_bounds(sy)
        md = modal.line_modes(sy, sigma=2.0j, k=12)
        print(f"h = {h}: {what}: |Re λ| ≤ {bound:.2e} 1/s (‖H‖/‖S‖ = {rel:.1e}); "
              f"max |Re λ| of 12 near 2i: {np.abs(md.growth_rates).max():.1e}")
        if what.endswith("drum on top") and what.startswith("uniform"):
            # the drum moves the top: MODEL.md's pump fixes the absolute flow while the bore
            # pressure loads the string's top (T_e(0) carries it): one-way there
            assert rel > 1e-5
            continue
        assert rel < 1e-14
        assert bound < 1e-9
        assert np.all(np.abs(md.growth_rates) <= bound + 1e-12)
    # not reciprocal: the test must see it
    for what, st, opts in [("∂A/∂ε × 1.01", uniform, dict(strain_area_scale=1.01)),
                           ("∂A/∂ε × (−1)", uniform, dict(strain_area_scale=-1.0)),
                           ("MODEL.md terms with the BHA shoulder", paper, dict())]:
        o = dict(LOSSLESS)
        o.update(opts)
        bound, rel = modal.energy_bounds(modal.coupled_line_system(st, h, **o))
        print(f"h = {h}: {what}: bound {bound:.2e} 1/s, ‖H‖/‖S‖ = {rel:.1e}")
        assert bound > 1.0 and rel > 1e-4


def test_paper_case_first_torsional_mode_grows_with_the_mud_forces(paper, stability):
    """MODEL.md with every coupling, at the paper's point (37 kN, e 120 MPa): the nearly neutral
    first torsional root of the transfer matrices (σ = +0.002) and the damped mud mode of the pipe
    (2.7 s, σ ≈ −0.7) coalesce through the mud's force on the string into a growing and a decaying
    branch. The continuous model is unstable; the solver's growth is its physics: MUSCL agrees
    to 1e-3 1/s on both grids, first order converges to it at first order."""
    res = modal.coupled_line_stability(paper, FIRST_TORSION_BAND, hs=(10.0, 5.0))
    print(res)
    tors = [res.modes.eigenvalues[i] for i in res.torsional]
    grow = max(tors, key=lambda z: z.real)
    decay = min(tors, key=lambda z: z.real)
    for name, z in (("growing", grow), ("decaying", decay)):
        print(f"first torsional pair, {name}: T = {TWO_PI / z.imag:.4f} s, sigma = {z.real:+.5f} 1/s")
    print(f"transfer matrices without the mud's force: {stability[('37 kN, e 120 MPa', 'string', 'lines')]}")
    assert grow.real > 0.05                      # the sign: unstable
    # locks (printed +0.09965, 3.0428 s, −0.10207, 3.2699 s); the solver's spectrum below
    # (SOLVER_PENCIL) is the physics check
    assert grow.real == pytest.approx(0.0996, abs=0.002)
    assert TWO_PI / grow.imag == pytest.approx(3.043, abs=0.005)
    assert decay.real == pytest.approx(-0.102, abs=0.003)
    assert TWO_PI / decay.imag == pytest.approx(3.270, abs=0.005)
    for (scheme, ds), meas in SOLVER_PENCIL.items():
        t_s, s_s = meas[0]
        print(f"solver {scheme:11s} Δs = {ds:4.1f} m: T = {t_s:.3f} s, sigma = {s_s:+.4f} "
              f"(coupled lines {grow.real:+.4f}, difference {s_s - grow.real:+.4f})")
        assert t_s == pytest.approx(TWO_PI / grow.imag, abs=0.005)
    for ds in (10.0, 5.0):
        assert SOLVER_PENCIL[("muscl", ds)][0][1] == pytest.approx(grow.real, abs=0.002)
        assert SOLVER_PENCIL[("muscl", ds)][1][1] == pytest.approx(decay.real, abs=0.003)
    # first order: the error halves with Δs
    e10 = grow.real - SOLVER_PENCIL[("first_order", 10.0)][0][1]
    e5 = grow.real - SOLVER_PENCIL[("first_order", 5.0)][0][1]
    assert 0.0 < e5 < 0.65 * e10


def test_growth_with_and_without_the_poisson_coupling(points):
    """The first torsional pair (growing branch first) for the variants asked about, at the three
    operating points, h = 10 m (the Richardson correction is below 1e-4 1/s). What drives the
    growth is the mud's pressure on the string's shoulder, bit and top (present for any ν); the
    Poisson force alone leaves the mode stable; rigid walls (the Poisson coupling one way, the
    mud at c instead of the Korteweg speed) grow faster."""
    variants = {
        "decoupled (transfer-matrix model)": DECOUPLED,
        "MODEL.md, elastic walls": dict(),
        "MODEL.md, rigid walls": dict(elastic_walls=False),
        "no Poisson coupling, elastic": dict(poisson=False),
        "no Poisson coupling, rigid": dict(poisson=False, elastic_walls=False),
        "Poisson only (no shoulder/end forces), elastic": dict(shoulders=False),
    }
    table = {}
    print()
    for name, st in points.items():
        for vname, opts in variants.items():
            pair = _first_pair(st, **opts)
            table[(name, vname)] = pair
            txt = "   ".join(f"T = {TWO_PI / z.imag:.3f} s, sigma = {z.real:+.4f}" for z in pair)
            print(f"{name:17s} {vname:47s} {txt}")
    for name in points:
        assert abs(table[(name, "decoupled (transfer-matrix model)")][0].real) < 0.005
        full = table[(name, "MODEL.md, elastic walls")][0].real
        assert full > 0.05
        assert table[(name, "MODEL.md, rigid walls")][0].real > full
        assert table[(name, "no Poisson coupling, elastic")][0].real > 0.04
        assert table[(name, "Poisson only (no shoulder/end forces), elastic")][0].real < 0.0
    # locks (printed +0.1269, +0.0733); the orderings above are the physics
    assert table[("52 kN, e 120 MPa", "MODEL.md, elastic walls")][0].real == pytest.approx(0.1267, abs=0.002)
    assert table[("37 kN, e 180 MPa", "MODEL.md, elastic walls")][0].real == pytest.approx(0.0732, abs=0.002)


def test_other_growing_modes_at_the_paper_point(paper):
    """Besides the first torsional pair the coupled lines have two more growing modes with
    periods above 0.5 s: a mud–torsion mode at 1.504 s (σ ≈ +0.20; decoupled it is the 1.74 s
    mode, σ = −0.09) and the third torsional mode with the second axial one at 0.569 s
    (σ ≈ +0.26, grid-sensitive: +0.265 extrapolated; the solver, measured: 1.505 s, +0.200 and
    0.569 s, +0.247 at Δs = 10 m, +0.254 at 5 m)."""
    md = _band(paper, 5.0, (1.0, 12.0))
    grow = [(TWO_PI / z.imag, z.real) for z in md.eigenvalues if z.real > 0.001]
    for t, s in grow:
        print(f"growing: T = {t:.4f} s, sigma = {s:+.4f} 1/s")
    periods = [t for t, _s in grow]
    # locks (printed 3.0430/+0.0997, 1.504/+0.200, 0.5690/+0.2600); SOLVER_PENCIL's 1.505 s and
    # 0.569 s modes are the physics check
    for t_exp, s_exp, tol in ((3.043, 0.0997, 0.002), (1.504, 0.200, 0.004), (0.569, 0.262, 0.01)):
        i = int(np.argmin(np.abs(np.array(periods) - t_exp)))
        assert periods[i] == pytest.approx(t_exp, abs=0.005)
        assert grow[i][1] == pytest.approx(s_exp, abs=tol)


@pytest.mark.slow
def test_solver_growth_matches_the_coupled_lines(paper):
    """Run the finite-volume solver (MUSCL, Δs = 10 m) 20 s from the steady state with the
    string's ω kicked by 1e-4 rad/s, fit the stator speed by a matrix pencil, and find the coupled
    lines' first torsional pair in it (σ within 3e-3 1/s, periods within 0.03 s)."""
    from drillsim.monolithic import Simulation
    sim = Simulation(load_scenario("paper"), steady=paper)
    sim.U[L.OMEGA] += 1e-4
    out = sim.advance(int(round(20.0 / sim.dt)))
    t, ws = out[:, 0], out[:, 1 + L.D_STATOR]
    poles = [(lam, a) for lam, a in matrix_pencil(t, ws) if 2.5 < TWO_PI / lam.imag < 4.0]
    poles = sorted(poles, key=lambda p: -p[1])[:2]
    for lam, a in poles:
        print(f"solver: T = {TWO_PI / lam.imag:.4f} s, sigma = {lam.real:+.4f} 1/s, amplitude {a:.2e}")
    pair = _first_pair(paper)
    for z in pair:
        near = min(poles, key=lambda p: abs(p[0] - z))[0]
        print(f"coupled lines: T = {TWO_PI / z.imag:.4f} s, sigma = {z.real:+.4f}; solver {near:.4f}")
        assert near.real == pytest.approx(z.real, abs=3e-3 if z.real > 0 else 6e-3)
        assert TWO_PI / near.imag == pytest.approx(TWO_PI / z.imag, abs=0.03)
