"""numerics.friction = "table": the Herschel–Bulkley loss with the laminar ratio φ = f Re_G/16
tabulated per mud against ln Re_G (physics.rheology.laminar_ratio_table), against the exact law
(API RP 13D's blend, rheology.hb_loss) on the flows a run can reach in every conduit section of
the shipped scenarios; its scalar law (the steady state's) against its row law (the solver's);
the steady state as the scheme's fixed point with it; a transient with it against the exact
law; and the default, exact, unchanged."""

import math

import numpy as np
import pytest

from drillsim import vector_math as VM
from drillsim.monolithic import Simulation
from drillsim.physics import rheology as R
from drillsim.scenario import ScenarioError, load_scenario, shipped_scenarios
from drillsim.solver import kernels as K
from drillsim.solver import layout as L
from drillsim.solver import vectorised as V
from drillsim.solver.model import build_model
from drillsim.solver.stepper import Workspace
from drillsim.steady import steady_state

TABLE = ['numerics.friction="table"']

# the contract: relative error of the loss gradient
MAX_REL_ERROR = 1e-6

# the dense sample of flows: |v| from 1e-6 to 20 m/s (creeping flow to far beyond any pump rate),
# both signs, at the mud's reference density and at ±3 % (the compression of a run: P ≤ 40 MPa
# over c² ≈ 2e6 m²/s² is 1.5 %)
SPEEDS = np.geomspace(1e-6, 20.0, 4001)
DENSITY_FACTORS = (0.97, 1.0, 1.03)


def _sections(m):
    """The distinct conduit sections of a model: (yield term, shear factor, D_hyd) of every
    pipe and annulus cell, deduplicated."""
    out = set()
    for rows in ((L.C_HBI_YIELD, L.C_HBI_SHEAR, L.C_HBI_DHYD), (L.C_HBO_YIELD, L.C_HBO_SHEAR, L.C_HBO_DHYD)):
        out.update(zip(*(m.cells[r] for r in rows)))
    return sorted(out)


def _table_row(v, rho, section, params):
    """The kernel path: hb_loss_tabulated_row over a row of cells of one section."""
    yt, sf, d = section
    n = v.size
    cells = np.array([np.full(n, x) for x in (yt, sf, d, params[L.P_K], params[L.P_N])])
    work = np.zeros((4, n))
    R.hb_loss_tabulated_row(v.reshape(1, n), 0, rho.reshape(1, n), 0, cells, 0, 1, 2, 3, 4, params, L.P_TABLE,
                            work, 1, 2, 3, 0)
    return work[0], work[1]  # the losses, and each cell's position t on the table's grid


def _exact(v, rho, section, params):
    yt, sf, d = section
    return np.array([R.hb_loss(x, r, yt, sf, params[L.P_K], params[L.P_N], d, params[L.P_HB_A],
                               params[L.P_HB_B], params[L.P_HB_REC]) for x, r in zip(v, rho)])


def _reynolds(v, rho, section, params):
    yt, sf, _d = section
    return 8.0 * rho * v * v / (yt + params[L.P_K] * (sf * np.abs(v)) ** params[L.P_N])


def _sample(sc):
    v = np.concatenate([SPEEDS, -SPEEDS])
    rho0 = sc["mud"]["density"]
    v = np.tile(v, len(DENSITY_FACTORS))
    rho = np.repeat([f * rho0 for f in DENSITY_FACTORS], 2 * SPEEDS.size)
    return v, rho


@pytest.fixture(scope="module", params=shipped_scenarios())
def table_model(request):
    sc = load_scenario(request.param, overrides=TABLE)
    return sc, build_model(sc)


def test_the_table_is_the_exact_law_to_1e_6_in_every_section(table_model):
    """Every conduit section of every shipped scenario, |v| from 1e-6 to 20 m/s at the mud's
    densities: the tabulated loss within 1e-6 of the exact law (measured 2.6e-8, where the blend
    turns over at Re_c). The sample spans creeping flow (Re_G < 1), the transition (Re_G within
    2 % of Re_c) and turbulent flow (Re_G > 10 Re_c); the signs and v = 0 are the exact law's."""
    sc, m = table_model
    p = m.params
    v, rho = _sample(sc)
    re_c = p[L.P_HB_REC]
    worst = 0.0
    for section in _sections(m):
        got, _t = _table_row(v, rho, section, p)
        want = _exact(v, rho, section, p)
        re = _reynolds(v, rho, section, p)
        assert re.min() < 1.0 and np.any(np.abs(re / re_c - 1.0) < 0.02) and re.max() > 10.0 * re_c
        assert np.array_equal(np.sign(got), np.sign(want))
        rel = np.abs(got - want) / np.abs(want)
        worst = max(worst, float(rel.max()))
    print(f"{sc['meta']['name']}: {len(_sections(m))} sections, max relative error {worst:.2e}")
    assert worst <= MAX_REL_ERROR
    zero = _table_row(np.array([0.0, -0.0]), np.full(2, sc["mud"]["density"]), _sections(m)[0], p)[0]
    assert np.all(zero == 0.0)


def test_the_error_check_can_fail():
    """A table with one coefficient off by 1e-5 (the interval at Re_c, where the blend turns)
    misses the 1e-6: the check above sees the table, not only the law."""
    sc = load_scenario("paper", overrides=TABLE)
    m = build_model(sc)
    p = m.params.copy()
    k = int((math.log(p[L.P_HB_REC]) - p[L.P_TABLE]) * p[L.P_TABLE + 1])
    p[L.P_TABLE + R.TABLE_HEADER + 4 * k] *= 1.0 + 1e-5
    v, rho = _sample(sc)
    section = _sections(m)[0]
    rel = np.abs(_table_row(v, rho, section, p)[0] / _exact(v, rho, section, p) - 1.0)
    assert rel.max() > 5 * MAX_REL_ERROR


@pytest.mark.parametrize("flow_index", [0.35, 0.6, 1.0])
def test_the_table_nodes_are_the_laminar_ratio(flow_index):
    """At every node the table's value is the exact law's φ (_laminar_ratio) to round-off, and
    at its first node, 0.2 Re_c, φ is exactly 1 (the bound φ − 1 ≤ (Re/Re_c)^24/12 ≤ 1.4e-18)."""
    table = R.laminar_ratio_table(flow_index)
    s0, inv_h, intervals = table[0], table[1], int(table[2])
    assert inv_h == R.TABLE_STEPS_PER_UNIT
    assert s0 + intervals / inv_h >= math.log(R.TABLE_HIGH_REYNOLDS)
    phi = table[R.TABLE_HEADER::4]
    assert phi[0] == 1.0
    exact = np.array([R._laminar_ratio(math.exp(s0 + i / inv_h), flow_index) for i in range(intervals)])
    assert np.max(np.abs(phi / exact - 1.0)) <= 1e-14
    assert R._laminar_ratio(R.TABLE_LOW_FRACTION * R._critical_reynolds(flow_index), flow_index) == 1.0


def test_outside_the_table_the_law_is_the_exact_one():
    """Below the table (Re_G < 0.2 Re_c) φ = 1, and past it (Re_G > 1e8, here a thin mud at
    high speed) the row law takes the exact φ in its loop over those cells: both the exact law
    to 1e-14 (the same law arranged as 4 τ_w φ/D_hyd rather than 2 f ρ V²/D_hyd; measured
    4.4e-16 below, 1.2e-15 past)."""
    for tau_y, k, n, speeds in ((5.0, 0.3, 0.6, np.geomspace(1e-9, 0.4, 300)),
                                (0.0, 1e-6, 1.0, np.geomspace(50.0, 500.0, 300))):
        p = np.zeros(L.N_PARAM)
        p[L.P_K], p[L.P_N] = k, n
        d = 0.1
        yt, sf, a, b, rec = R.hb_constants(tau_y, n, d, 0.0)
        p[L.P_HB_A], p[L.P_HB_B], p[L.P_HB_REC] = a, b, rec
        p = np.concatenate([p, R.laminar_ratio_table(n)])
        v = np.concatenate([speeds, -speeds])
        rho = np.full(v.size, 1200.0)
        section = (yt, sf, d)
        got, t = _table_row(v, rho, section, p)
        want = _exact(v, rho, section, p)
        re = _reynolds(v, rho, section, p)
        below = re < R.TABLE_LOW_FRACTION * rec
        past = t >= p[L.P_TABLE + 2]
        assert np.all(below) or np.all(past)
        assert np.array_equal(past, re > R.TABLE_HIGH_REYNOLDS)
        assert np.max(np.abs(got / want - 1.0)) <= 1e-14
        scalar = np.array([R.hb_loss_tabulated(x, r, yt, sf, k, n, d, p, L.P_TABLE) for x, r in zip(v, rho)])
        assert np.max(np.abs(scalar / want - 1.0)) <= 1e-14


def test_the_scalar_law_is_the_row_law():
    """hb_loss_tabulated (the steady state's, through kernels.pipe_loss / annulus_loss) against
    hb_loss_tabulated_row (the solver's) cell by cell: the same arithmetic, so equal to the last
    bit without libmvec; with it, the rows' exp and log differ from the C library's by ≤ 4 ulp,
    which moves ln Re_G (≤ 18.4 on the table) by ≤ 1.4e-14 and φ by dφ/ds/φ ≤ 2 times that:
    1e-13 bounds it (measured 3.0e-15). The numpy twin of the solver (solver.vectorised) with the
    kernels' exp and log is the row law to the last bit."""
    sc = load_scenario("fig12", overrides=TABLE)
    m = build_model(sc)
    p = m.params
    v, rho = _sample(sc)
    worst = 0.0
    for section in _sections(m):
        yt, sf, d = section
        row, _t = _table_row(v, rho, section, p)
        scalar = np.array([R.hb_loss_tabulated(x, r, yt, sf, p[L.P_K], p[L.P_N], d, p, L.P_TABLE)
                           for x, r in zip(v, rho)])
        rel = np.abs(row - scalar) / np.where(scalar != 0.0, np.abs(scalar), 1.0)
        worst = max(worst, float(rel.max()))
        if VM.LANES:
            assert rel.max() <= 1e-13
        else:
            assert rel.max() == 0.0
        with V.kernel_functions():
            twin = V._hb_loss_tabulated(v, rho, yt, sf, p[L.P_K], p[L.P_N], d, p, L.P_TABLE)
        assert np.array_equal(twin, row)
    print(f"scalar against row: {worst:.2e}")
    # the kernels' per-cell scalar laws dispatch on the option
    j = 3
    assert K.pipe_loss(j, 1.3, 1377.0, m.cells, p) == R.hb_loss_tabulated(
        1.3, 1377.0, m.cells[L.C_HBI_YIELD, j], m.cells[L.C_HBI_SHEAR, j], p[L.P_K], p[L.P_N],
        m.cells[L.C_HBI_DHYD, j], p, L.P_TABLE)
    assert K.annulus_loss(j, 0.4, 1377.0, m.cells, p) == R.hb_loss_tabulated(
        0.4, 1377.0, m.cells[L.C_HBO_YIELD, j], m.cells[L.C_HBO_SHEAR, j], p[L.P_K], p[L.P_N],
        m.cells[L.C_HBO_DHYD, j], p, L.P_TABLE)


def test_the_vectorised_solver_takes_the_table():
    """solver.vectorised.reconstruct with the table's params, the kernels' exp and log: the
    compiled reconstruct to the last bit (a perturbed state: both conduits flowing both ways)."""
    sim = Simulation(load_scenario("fig12", overrides=TABLE))
    m = sim.model
    U = sim.U.copy()
    n = U.shape[1]
    U[L.V_I] *= np.linspace(-2.0, 3.0, n)
    U[L.V_O] *= np.linspace(4.0, -1.0, n)
    ws = Workspace(n)
    rho_k, rho_v = sim.rho.copy(), sim.rho.copy()
    K.reconstruct(U, rho_k, m.cells, m.faces, m.params, ws.aux, ws.q, ws.slope, ws.sigma,
                  ws.q_left, ws.q_right)
    with V.kernel_functions():
        aux, q, slope, _sigma, _ql, _qr = V.reconstruct(U, rho_v, m.cells, m.faces, m.params)
    for row in (K.A_LOSSI, K.A_LOSSO, K.A_PHII, K.A_PHIO):
        assert np.array_equal(aux[row], ws.aux[row])
    assert np.array_equal(slope, ws.slope)
    # and the exact law would have given other losses
    exact = m.params[:L.N_PARAM].copy()
    exact[L.P_FRICTION] = L.FRICTION_EXACT
    aux_e = V.reconstruct(U, sim.rho.copy(), m.cells, m.faces, exact)[0]
    assert not np.array_equal(aux_e[K.A_LOSSI], aux[K.A_LOSSI])


# the scaled residual of one evaluation of the scheme at the steady state with the table
# (tests/test_steady.py measures the exact law's): measured 4.2e-11 (paper), 4.1e-11 (fig11),
# 6.4e-11 (fig12); the contract's 1e-10
FIXED_POINT = 1e-10


@pytest.mark.parametrize("name", ["paper", "fig11", "fig12"])
def test_the_steady_state_is_the_scheme_s_fixed_point_with_the_table(name):
    """The steady state marches with the scalar tabulated law and the scheme reconstructs with
    the row law: the same law, so its state is the scheme's fixed point (scaled max |dU/dt|), and
    its operating point is the exact law's to within the table's error (standpipe pressure:
    measured 3e-11 relative)."""
    st = steady_state(load_scenario(name, overrides=TABLE))
    assert st.residual <= FIXED_POINT, st.residual
    exact = steady_state(load_scenario(name))
    spp, spp_exact = st.point["standpipe_pressure_Pa"], exact.point["standpipe_pressure_Pa"]
    assert abs(spp - spp_exact) <= MAX_REL_ERROR * spp_exact


# fig9 with the table against the exact law over its first 0.9 s (before the rock hardens at
# 1 s), the pump rate stepped from 25 to 32 l/s at 0.1–0.2 s so that the flows, losses and
# pressures move (without it the window is the steady state). The table moves every loss by
# ≤ 2.6e-8 of itself (measured above), the contract allows 1e-6; over a short span the scheme
# carries a relative change of its losses into its outputs without amplifying it, so every
# output column is bounded by 1e-6 of its magnitude (measured ≤ 2.6e-9, the rate of
# penetration) and a column that moves by 1e-6 of its range (measured ≤ 7.8e-9, the bottom-hole
# pressure; a column moves when its range exceeds 1e-6 of its magnitude).
PUMP_STEP = "surface.pump_rate={time=[0.0, 0.1, 0.2], value=[0.025, 0.025, 0.032]}"


def test_a_transient_with_the_table_stays_with_the_exact_law():
    """fig9, 0.9 s from the steady state with a pump-rate step: every output column (time,
    diagnostics, boundary state) with the table within 1e-6 of its magnitude from the exact
    law's, and within 1e-6 of its range where it moves."""
    runs = {}
    for law in ("exact", "table"):
        sim = Simulation(load_scenario("fig9", overrides=[f'numerics.friction="{law}"', PUMP_STEP]))
        runs[law] = sim.advance(int(round(0.9 / sim.dt)))
    a, b = runs["exact"], runs["table"]
    assert a.shape == b.shape
    diff = np.abs(a - b).max(axis=0)
    size = np.abs(a).max(axis=0)
    span = a.max(axis=0) - a.min(axis=0)
    moving = span > MAX_REL_ERROR * size
    assert moving[1 + L.D_SPP] and moving[1 + L.D_BHP] and moving[1 + L.D_WOB]
    assert np.all(diff <= MAX_REL_ERROR * size)
    assert np.all(diff[moving] <= MAX_REL_ERROR * span[moving])
    print(f"largest difference over magnitude {np.max(diff / np.where(size > 0, size, 1)):.2e}, "
          f"over range where moving {np.max(diff[moving] / span[moving]):.2e}")


def test_the_default_is_the_exact_law_unchanged():
    """Without numerics.friction the scenario is friction = "exact": the same params (N_PARAM of
    them, P_FRICTION = 0), and 50 steps give identical arrays."""
    plain = load_scenario("fig12")
    assert plain["numerics"]["friction"] == "exact"
    explicit = load_scenario("fig12", overrides=['numerics.friction="exact"'])
    a, b = Simulation(plain), Simulation(explicit)
    assert a.model.params.size == L.N_PARAM and a.model.params[L.P_FRICTION] == L.FRICTION_EXACT
    assert np.array_equal(a.model.params, b.model.params)
    assert np.array_equal(a.advance(50), b.advance(50))
    assert np.array_equal(a.U, b.U) and np.array_equal(a.rho, b.rho)
    table = build_model(load_scenario("fig12", overrides=TABLE)).params
    assert table[L.P_FRICTION] == L.FRICTION_TABLE and table.size > L.N_PARAM
    assert np.array_equal(table[:L.P_FRICTION], a.model.params[:L.P_FRICTION])


def test_an_unknown_friction_law_is_refused():
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper", overrides=['numerics.friction="lookup"'])
    text = str(info.value)
    assert "numerics.friction" in text and "must be one of" in text and "table" in text
