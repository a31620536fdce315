"""The paper point's first torsional pair with this model switched towards the simplifications of
an independent implementation of the same model, one at a time and combined
(docs/validation.md, "The first torsional pair against an independent implementation";
scripts/growth_reconciliation.py prints the whole table).

Each switch is an option of drillsim.modal.coupled_line_system. The growth rates below are those
of the table's last column (h = 10 m); a switch must move σ of the growing branch as the table
says, within 10 %."""

import math

import numpy as np
import pytest

from drillsim import modal
from drillsim.modal.pencil import matrix_pencil
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.steady import steady_state

TWO_PI = 2.0 * math.pi
FIRST_TORSION_BAND = (1.5, 2.5)        # rad/s: periods 2.5–4.2 s
H = 10.0
COMBINED = dict(elastic_walls=False, strain_law="effective", mud_density="reference")

# σ (1/s) and period (s) of the growing branch of the 3 s pair at h = 10 m, as tabulated
MODEL_MD = (+0.0997, 3.044)
SWITCHED = {
    "rigid conduits": (dict(elastic_walls=False), +0.1182, 2.915),
    "strain law T_e = EA*eps": (dict(strain_law="effective"), +0.1025, 3.062),
    "constant density rho0": (dict(mud_density="reference"), +0.0981, 3.042),
    "secant friction slope": (dict(friction_slope="secant"), +0.1394, 3.083),
    "no shoulder/end forces": (dict(shoulders=False), -0.0029, 3.085),
    "no force at the joint": (dict(shoulders={"top", "bit"}), +0.0797, 3.028),
    "no force at the bit": (dict(shoulders={"top", "joints"}), +0.0730, 3.061),
    "no force at the top": (dict(shoulders={"joints", "bit"}), +0.0277, 3.028),
    "displaced volume added": (dict(displacement=True), +0.1140, 3.127),
    "motor torque lagged by dt": ("lag", +0.0996, 3.045),
    "combined": ("combined", +0.1229, 2.942),
}
# switches the table lists as leaving σ where it is (|Δσ| < 0.005 1/s)
NEUTRAL = {"strain law T_e = EA*eps", "constant density rho0", "motor torque lagged by dt"}


@pytest.fixture(scope="module")
def paper():
    return steady_state(load_scenario("paper"))


def _options(paper, opts):
    if opts == "lag":
        return dict(motor_torque_lag=paper.model.dt)
    if opts == "combined":
        return dict(COMBINED, motor_torque_lag=paper.model.dt)
    return dict(opts)


def _first_pair(st, h=H, **options):
    """The torsion-dominated roots of the first torsional band, growing branch first."""
    md = modal.line_modes_in_band(modal.coupled_line_system(st, h, **options), FIRST_TORSION_BAND,
                                  sigma_min=-0.6)
    idx = [i for i in range(len(md.eigenvalues)) if md.kind(i) == "torsion"]
    return sorted(md.eigenvalues[idx], key=lambda z: -z.real)


def test_default_options_are_the_existing_model(paper):
    """Every new option at its default assembles the same matrices as leaving it out."""
    base = modal.coupled_line_system(paper, H)
    same = modal.coupled_line_system(paper, H, strain_law="lame", friction_slope="tangent",
                                     mud_density="local", motor_torque_lag=0.0)
    assert abs(base.A - same.A).max() == 0.0 and abs(base.E - same.E).max() == 0.0
    assert np.array_equal(base.scale, same.scale)
    grow = _first_pair(paper)[0]
    assert grow.real == pytest.approx(MODEL_MD[0], rel=0.01)
    assert TWO_PI / grow.imag == pytest.approx(MODEL_MD[1], abs=0.005)


@pytest.mark.parametrize("name", list(SWITCHED))
def test_switch_moves_the_first_torsional_pair_as_tabulated(paper, name):
    opts, sigma_tab, period_tab = SWITCHED[name]
    grow = _first_pair(paper, **_options(paper, opts))[0]
    period = TWO_PI / grow.imag
    print(f"{name}: T = {period:.4f} s, sigma = {grow.real:+.5f} 1/s "
          f"(table {period_tab:.3f} s, {sigma_tab:+.4f}; MODEL.md {MODEL_MD[0]:+.4f})")
    assert grow.real == pytest.approx(sigma_tab, rel=0.10, abs=1e-4)
    assert period == pytest.approx(period_tab, abs=0.01)
    shift, shift_tab = grow.real - MODEL_MD[0], sigma_tab - MODEL_MD[0]
    if name in NEUTRAL:
        assert abs(shift) < 0.005
    else:
        assert shift == pytest.approx(shift_tab, rel=0.10)


def test_no_listed_simplification_halves_the_growth(paper):
    """The independent implementation's σ = +0.047 1/s is half of this model's. None of its
    simplifications, alone or together, moves this model's σ below 0.095 1/s: the factor of two
    is not in them."""
    simplifications = ("rigid conduits", "strain law T_e = EA*eps", "constant density rho0",
                       "secant friction slope", "motor torque lagged by dt", "combined")
    sigmas = {name: _first_pair(paper, **_options(paper, SWITCHED[name][0]))[0].real
              for name in simplifications}
    for name, s in sigmas.items():
        print(f"{name}: sigma = {s:+.4f}")
    assert min(sigmas.values()) > 0.095
    assert sigmas["combined"] > MODEL_MD[0]


def test_paper_point_verdict_and_margin(paper):
    """The paper's point is unstable: extrapolated to h → 0 the first torsional pair's growing
    branch has σ = +0.0997 1/s (the amplitude ×e in 10.0 s, ×1.35 per 3.04 s period), and stays
    unstable with every simplification of the independent implementation (σ ≥ +0.098)."""
    res = modal.coupled_line_stability(paper, FIRST_TORSION_BAND, hs=(10.0, 5.0))
    tors = [res.modes.eigenvalues[i] for i in res.torsional]
    grow = max(tors, key=lambda z: z.real)
    period = TWO_PI / grow.imag
    per_cycle = math.exp(grow.real * period)
    print(f"paper point: T = {period:.4f} s, sigma = {grow.real:+.5f} 1/s, e-folding "
          f"{1.0 / grow.real:.2f} s, growth per period x{per_cycle:.3f}")
    assert grow.real == pytest.approx(0.0997, abs=0.001)
    assert 1.0 / grow.real == pytest.approx(10.03, abs=0.1)
    assert per_cycle == pytest.approx(1.354, abs=0.005)


# ------------------------------------------------------------------ the solver, same switches

def _solver_run(paper, monkeypatch, variant, t_end=40.0, numerics=()):
    """The finite-volume solver (MUSCL, Δs = 10 m unless numerics overrides say otherwise) kicked
    by δω = 1e-4 rad/s along the string. 'rigid+effective': numerics.elastic_areas off and ν = ½
    in the pressure part of T_e only ((1 − 2ν) = 0: T_e = EA*ε), the steady state recomputed for
    it (not through the cache)."""
    from drillsim import steady as steady_mod
    from drillsim.monolithic import Simulation
    if variant == "default" and not numerics:
        st = paper
        sc = load_scenario("paper")
    elif variant == "default":
        sc = load_scenario("paper", overrides=tuple(numerics))
        st = steady_mod._computed_steady_state(sc)
    else:
        sc = load_scenario("paper", overrides=("numerics.elastic_areas=false",) + tuple(numerics))
        build = steady_mod.build_model

        def build_effective(*a, **k):
            m = build(*a, **k)
            m.params[L.P_NU] = 0.5
            return m
        monkeypatch.setattr(steady_mod, "build_model", build_effective)
        st = steady_mod._computed_steady_state(sc)
        monkeypatch.setattr(steady_mod, "build_model", build)
    sim = Simulation(sc, steady=st)
    sim.U[L.OMEGA] += 1e-4
    out = sim.advance(int(round(t_end / sim.dt)))
    return out[:, 0], out[:, 1 + L.D_STATOR]


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["default", "rigid+effective"])
def test_solver_agrees_with_the_linear_analysis_on_the_first_pair(paper, monkeypatch, variant):
    """Both branches of the 3 s pair: the solver's σ within 5 % of the coupled lines' (h = 10 m),
    for this model and for it with the independent implementation's two structural
    simplifications (rigid conduits, T_e = EA*ε) made in the solver itself."""
    t, ws = _solver_run(paper, monkeypatch, variant)
    poles = [p for p in matrix_pencil(t, ws) if 2.5 < TWO_PI / p[0].imag < 4.0]
    poles = sorted(poles, key=lambda p: -p[1])[:2]
    opts = {} if variant == "default" else dict(elastic_walls=False, strain_law="effective")
    pair = _first_pair(paper, **opts)
    assert len(pair) == 2 and len(poles) == 2
    for z in pair:
        near = min((p[0] for p in poles), key=lambda q: abs(q - z))
        print(f"{variant}: coupled lines T = {TWO_PI / z.imag:.4f} s, sigma = {z.real:+.4f}; "
              f"solver T = {TWO_PI / near.imag:.4f} s, sigma = {near.real:+.4f}")
        assert near.real == pytest.approx(z.real, rel=0.05)
        assert TWO_PI / near.imag == pytest.approx(TWO_PI / z.imag, abs=0.03)


@pytest.mark.slow
def test_first_order_scheme_converges_to_the_same_growth(paper, monkeypatch):
    """The independent implementation's scheme is first-order Godunov. This solver at first
    order, with its two structural simplifications (rigid conduits, T_e = EA*ε), approaches the
    coupled lines' σ from below at first order: measured +0.1132 (Δs 10 m), +0.1193 (5 m),
    +0.1223 (2.5 m) against +0.1257. A first-order scheme does not halve the growth."""
    target = _first_pair(paper, elastic_walls=False, strain_law="effective")[0].real
    sigma = {}
    for ds in (10.0, 5.0):
        t, ws = _solver_run(paper, monkeypatch, "rigid+effective", numerics=(
            "numerics.reconstruction=first_order", f"numerics.cell_length={ds}"))
        poles = [p for p in matrix_pencil(t, ws) if 2.5 < TWO_PI / p[0].imag < 4.0]
        grow = max((p[0] for p in sorted(poles, key=lambda p: -p[1])[:2]), key=lambda z: z.real)
        sigma[ds] = grow.real
        print(f"first order, Δs = {ds} m: T = {TWO_PI / grow.imag:.4f} s, sigma = {grow.real:+.4f} "
              f"(coupled lines {target:+.4f})")
    e10, e5 = target - sigma[10.0], target - sigma[5.0]
    assert 0.0 < e5 < 0.65 * e10
    assert e10 < 0.15 * target


@pytest.mark.slow
def test_one_mode_fit_of_the_unresolved_pair_underestimates_the_growth(paper, monkeypatch):
    """The 3 s line of a run is the sum of the growing and the damped branch (3.04 s, +0.10 and
    3.27 s, −0.10) one beat apart. One damped sinusoid fitted to the band-passed stator speed over
    3–16 s (or 3–14 s) does not resolve them and returns σ ≈ +0.063 … +0.069, two thirds of the
    growing branch's; the matrix pencil over 2–40 s resolves both (+0.099)."""
    from scipy import optimize, signal
    t, ws = _solver_run(paper, monkeypatch, "default")
    step = t[1] - t[0]
    b, a = signal.butter(2, [2.0 * step / 4.5, 2.0 * step / 2.2], btype="band")
    y = signal.filtfilt(b, a, ws - ws.mean())
    fits = {}
    for t0, t1 in ((3.0, 16.0), (3.0, 14.0)):
        m = (t >= t0) & (t <= t1)

        def resid(p):
            return p[0] * np.exp(p[1] * t[m]) * np.cos(TWO_PI / p[2] * t[m] + p[3]) - y[m]
        best = min((optimize.least_squares(resid, [0.5 * np.abs(y[m]).max(), 0.05, t_guess, ph])
                    for t_guess in (2.9, 3.1, 3.3) for ph in (0.0, 1.5, 3.0, 4.5)),
                   key=lambda r: r.cost)
        fits[(t0, t1)] = best.x
        print(f"one damped sinusoid {t0}-{t1} s: T = {best.x[2]:.3f} s, sigma = {best.x[1]:+.4f}")
    grow = _first_pair(paper)[0].real
    for (t0, t1), x in fits.items():
        assert 0.55 * grow < x[1] < 0.75 * grow
