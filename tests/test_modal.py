"""Modal analysis (drillsim.modal), independent of the finite-volume solver: closed forms for
uniform bars, the paper's string, the linearised bit/motor boundary against finite differences
of the nonlinear laws, and the linear stability of the first torsional mode."""

import math

import numpy as np
import pytest
from scipy import linalg, optimize

from drillsim import modal
from drillsim.physics import bit as bitlaw
from drillsim.physics import nozzle, pdm
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.steady import steady_state

# the solver's measured growth of the first torsional mode (docs/validation.md, Fig. 9, MUSCL)
SOLVER_SIGMA = 0.17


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
    print(f"solver's measured growth (docs/validation.md): sigma ≈ {SOLVER_SIGMA} 1/s, T ≈ 3.33 s")
    for name in points:
        full = stability[(name, "string", "lines")]
        inv = stability[(name, "invariant", "none")]
        # the fixed-invariant closure (no axial reflections) makes the mode grow
        assert inv.growth_rate > 0.05
        # with the whole axial string (drum on top) the WOB barely responds at the torsional
        # frequency: the mode is nearly neutral, slightly unstable
        assert 0.0 < full.growth_rate < 0.005
        assert full.period == pytest.approx(3.17, abs=0.03)
        # the solver's σ ≈ 0.17 1/s is not what the linear analysis gives: more than 30× larger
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
