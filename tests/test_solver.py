"""Verification of the dynamic scheme: well balance, conservation, wave speeds, the Joukowsky
pressure rise and the order of convergence on a smooth wave."""

import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import kernels as K
from drillsim.solver import layout as L
from drillsim.solver.model import CourantError, build_model


@pytest.fixture(scope="module")
def paper_after_10s():
    sim = Simulation(load_scenario("paper"))
    U0, rho0 = sim.U.copy(), sim.rho.copy()
    rows = sim.advance(int(round(10.0 / sim.dt)))
    return sim, U0, rho0, rows


def test_well_balanced_pressures_after_10s(paper_after_10s):
    """No disturbance: after 10 s every cell pressure has moved by less than 3e-5 Pa (measured
    3.1e-6 Pa, ≈ 1e-13 of the pressures: round-off accumulated over the steps; 10x that; the
    paper reached 0.8 kPa)."""
    sim, U0, rho0, _rows = paper_after_10s
    c2 = sim.model.params[L.P_C] ** 2
    drift = np.max(np.abs(c2 * (sim.rho - rho0)))
    print(f"max pressure drift after 10 s: {drift:.3e} Pa")
    assert drift < 3e-5


def test_well_balanced_velocities_after_10s(paper_after_10s):
    sim, U0, _rho0, _rows = paper_after_10s
    for field in (L.V_I, L.V_O, L.U_AX, L.OMEGA):
        rel = np.max(np.abs(sim.U[field] - U0[field])) / np.max(np.abs(U0[field]))
        print(f"field {field}: relative velocity drift {rel:.3e}")
        # measured ≤ 3.7e-11 (the axial velocity; the others ≤ 3e-12); 10x that
        assert rel < 4e-10


def test_well_balanced_outputs_after_10s(paper_after_10s):
    sim, _U0, _rho0, rows = paper_after_10s
    p = sim.steady.point
    last = rows[-1, 1:1 + L.N_DIAG]
    # measured: the pressures exactly the steady ones, hook load 7e-14 and WOB 1.8e-12 off;
    # a few ulps of the pressures, and 10x the measured for the loads
    assert abs(last[L.D_SPP] - p["standpipe_pressure_Pa"]) <= 4 * np.spacing(p["standpipe_pressure_Pa"])
    assert abs(last[L.D_BHP] - p["bottomhole_pressure_Pa"]) <= 4 * np.spacing(p["bottomhole_pressure_Pa"])
    assert abs(last[L.D_HOOK] - p["hook_load_N"]) < 1e-12 * p["hook_load_N"]
    assert abs(last[L.D_WOB] - p["wob_N"]) < 2e-11 * p["wob_N"]


def test_well_balanced_with_the_friction_table_after_10s():
    """numerics.friction = "table": the steady state marched with the tabulated law's scalar
    form is the fixed point of the scheme that reconstructs with its row form, so 10 s without
    a disturbance leave the standpipe and bottom-hole pressures within 1 Pa of the steady ones at
    every output (measured 1.8e-6 and 2.2e-6 Pa; the exact law's 1.3e-6 and 1.8e-6) and every
    cell pressure within 3e-5 Pa (measured 4.9e-6 Pa), as the exact law's test above."""
    sim = Simulation(load_scenario("paper", overrides=['numerics.friction="table"']))
    rho0 = sim.rho.copy()
    rows = sim.advance(int(round(10.0 / sim.dt)))
    p = sim.steady.point
    diag = rows[:, 1:1 + L.N_DIAG]
    spp = np.max(np.abs(diag[:, L.D_SPP] - p["standpipe_pressure_Pa"]))
    bhp = np.max(np.abs(diag[:, L.D_BHP] - p["bottomhole_pressure_Pa"]))
    cells = np.max(np.abs(sim.model.params[L.P_C] ** 2 * (sim.rho - rho0)))
    print(f"drift after 10 s with the table: SPP {spp:.2e} Pa, BHP {bhp:.2e} Pa, cells {cells:.2e} Pa")
    assert spp < 1.0 and bhp < 1.0
    assert cells < 3e-5


def test_fluid_mass_balance_fig9():
    """Through the hardening transient the mud mass in pipe + annulus changes exactly by the mass
    the surface boundary let in minus what it let out (bottom exchange is internal)."""
    sim = Simulation(load_scenario("fig9"))
    m_start = sim.fluid_mass()
    sim.advance(int(round(10.0 / sim.dt)))
    change = sim.fluid_mass() - m_start
    pumped = sim.pumped_mass
    print(f"mass change {change:.12e} kg, net inflow {pumped:.12e} kg, of {m_start:.6e} kg")
    assert abs(pumped) > 1e-3  # the transient really moved mass
    # summing 2 × 211 cell masses of ~300 kg rounds at ~n ulp ≈ 2.4e-11 kg per sum, ~5e-11 kg
    # for the two; measured 2.1e-11 kg; 1e-15 of the mud mass (1e-10 kg) is 2x that floor
    assert abs(change - pumped) <= 1e-15 * m_start


def _right_going_axial_pulse(sim, centre, width, amplitude=1e-3):
    """Add a right-going axial wave δu = f(s), δT_e = −Z δu to the state."""
    m = sim.model
    s = m.well.md
    du = amplitude * np.exp(-((s - centre) / width) ** 2)
    sim.U[L.U_AX] += du
    sim.U[L.EPS] += -m.cells[L.C_ZA] * du / m.cells[L.C_EA]
    return du


def test_axial_pulse_reaches_bit_after_travel_time():
    """A velocity pulse started near the surface loads the bit (its WOB peaks) after
    (L − s0)/c_a, within one cell's travel time."""
    sc = load_scenario("paper", overrides=["numerics.elastic_areas=false"])
    dt = 0.25 * build_model(sc).dt_max
    sim = Simulation(sc, dt=dt)
    centre = 150.0
    _right_going_axial_pulse(sim, centre, 40.0)
    c_a = sim.model.axial_wave_speed
    expected = (sim.model.well.bit_depth - centre) / c_a
    rows = sim.advance(int(round(1.3 * expected / dt)), out_every=1)
    wob = rows[:, 1 + L.D_WOB] - sim.steady.point["wob_N"]
    arrival = rows[np.argmax(wob), 0]
    one_cell = sim.model.well.cell_length[-1] / c_a
    print(f"arrival {arrival:.5f} s, expected {expected:.5f} s, one cell {one_cell:.5f} s")
    assert wob.max() > 0.0
    assert abs(arrival - expected) <= one_cell


def test_joukowsky_pressure_rise():
    """A pump-rate step ΔQ raises the standpipe pressure by ρ c_eff ΔQ / A_i before the first
    reflection returns (2L/c ≈ 3 s). A near-inviscid mud keeps friction out of the comparison;
    c_eff is the pipe's Korteweg wave speed."""
    dq = 0.001
    sc = load_scenario("paper", overrides=[
        "mud.yield_stress=0", "mud.consistency=1e-6", "mud.flow_index=1.0",
        f"surface.pump_rate={{time=[0, 0.1, 0.1], value=[0.025, 0.025, {0.025 + dq}]}}",
        "numerics.output_interval=0.005"])
    sim = Simulation(sc)
    rows = sim.advance(int(round(0.6 / sim.dt)))
    c = sim.model.cells
    p0 = sim.steady.point["standpipe_pressure_Pa"]
    rho = sc["mud"]["density"] + p0 / sc["mud"]["sound_speed"] ** 2
    joukowsky = rho * c[L.C_CI, 0] * dq / c[L.C_AI0, 0]
    after = rows[rows[:, 0] > 0.1 + 1e-9]
    ratio = (after[:, 1 + L.D_SPP] - p0) / joukowsky
    print(f"Joukowsky {joukowsky:.1f} Pa; measured/expected from {ratio.min():.4f} to {ratio.max():.4f}")
    assert np.all(np.abs(ratio - 1.0) < 0.02)


def _pulse_error(cell_length, reconstruction):
    sc = load_scenario("paper", overrides=[
        f"numerics.cell_length={cell_length}", "numerics.elastic_areas=false",
        f'numerics.reconstruction="{reconstruction}"', "numerics.output_interval=1.0"])
    c_a = build_model(sc).axial_wave_speed
    dt = 0.8 * cell_length / c_a  # the same Courant number on every grid
    sim = Simulation(sc, dt=dt)
    s = sim.model.well.md
    f = lambda x: 1e-3 * np.exp(-((x - 600.0) / 100.0) ** 2)  # noqa: E731
    base = sim.U[L.U_AX].copy()
    _right_going_axial_pulse(sim, 600.0, 100.0)
    n = int(round(0.1 / dt))
    sim.advance(n, out_every=10 ** 9)
    t = n * dt
    err = (sim.U[L.U_AX] - base) - f(s - c_a * t)
    ds = sim.model.cells[L.C_DS]
    return np.sum(np.abs(err) * ds) / np.sum(f(s) * ds)


@pytest.mark.parametrize("reconstruction, claimed", [("muscl", 2.0), ("first_order", 1.0)])
def test_convergence_order_smooth_wave(reconstruction, claimed):
    """L1 error of a smooth right-going axial wave against d'Alembert's solution, Δs = 10, 5, 2.5 m
    at Courant 0.8. The order of the finest pair is asserted ≥ claimed − 0.2 (docs/validation.md
    gives the numbers; the MC limiter clips the pulse's peak, so MUSCL approaches 2 from below)."""
    errors = [_pulse_error(ds, reconstruction) for ds in (10.0, 5.0, 2.5)]
    orders = [np.log2(errors[i] / errors[i + 1]) for i in range(2)]
    print(f"{reconstruction}: L1 errors {errors}, orders {orders}")
    assert errors[2] < errors[1] < errors[0]
    assert orders[-1] >= claimed - 0.2


def test_time_step_over_courant_limit_is_refused():
    sc = load_scenario("paper")
    limit = build_model(sc).dt_max
    with pytest.raises(CourantError, match="Courant"):
        build_model(sc, dt=1.5 * limit)


def test_muscl_keeps_a_fluid_pulse_that_first_order_smears():
    """The fluid runs at Courant ≈ 0.23 when Δt is set by the axial wave. Over 0.5 s (≈ 700 m,
    70 cells) the first-order scheme flattens a 60 m acoustic pulse to under 50 % of its peak;
    the limited second-order reconstruction keeps over 85 % (docs/validation.md)."""
    kept = {}
    for rec in ("first_order", "muscl"):
        sc = load_scenario("paper", overrides=[
            "numerics.elastic_areas=false", f'numerics.reconstruction="{rec}"',
            "mud.yield_stress=0", "mud.consistency=1e-6", "mud.flow_index=1.0"])
        sim = Simulation(sc)
        s = sim.model.well.md
        c_eff = sim.model.cells[L.C_CI]
        f = 0.05 * np.exp(-((s - 400.0) / 60.0) ** 2)
        sim.U[L.V_I] += f
        sim.U[L.M_I] *= 1.0 + f / c_eff  # right-going: δm/m = δv/c
        sim.advance(int(round(0.5 / sim.dt)), out_every=10 ** 9)
        dv = sim.U[L.V_I] - sim.steady.U[L.V_I]
        kept[rec] = dv.max() / 0.05
    print(f"peak kept after 0.5 s: {kept}")
    assert kept["first_order"] < 0.5
    assert kept["muscl"] > 0.85


def test_the_densities_in_passes_are_the_one_cell_newton_to_the_bit():
    """kernels._densities_of_cells (the reconstruction's Newton, as passes over all cells that
    LLVM vectorises) gives every cell exactly the iterate of the one-cell law
    densities_from_masses, from guesses that take one pass and guesses that take several (the
    steady densities moved by up to 5 %, and a state with its masses pulsed)."""
    sim = Simulation(load_scenario("fig12"))
    m = sim.model
    n = m.n_cells
    rng = np.random.default_rng(3)
    U = sim.U.copy()
    U[L.M_I] *= 1.0 + 1e-3 * rng.standard_normal(n)
    U[L.M_O] *= 1.0 + 1e-3 * rng.standard_normal(n)
    guesses = [sim.rho.copy(), sim.rho * (1.0 + 0.05 * rng.uniform(-1.0, 1.0, sim.rho.shape))]
    moved = []
    for guess in guesses:
        rho = guess.copy()
        aux = np.zeros((K.N_AUX, n))
        K._densities_of_cells(U, rho, m.cells, m.params, aux, K.A_WORK0)
        for j in range(n):
            want = K.densities_from_masses(j, U[L.M_I, j], U[L.M_O, j], U[L.EPS, j], guess[0, j],
                                           guess[1, j], m.cells, m.params)
            assert (rho[0, j], rho[1, j]) == want, j
            assert (aux[K.A_RHOI, j], aux[K.A_RHOO, j]) == want, j
        moved.append(float(np.max(np.abs(rho - guess) / guess)))
    assert moved[0] > 0.0 and moved[1] > 1e-3   # both kinds of guess were iterated


@pytest.mark.parametrize("name", ["fig9", "fig13"])
def test_end_contexts_are_the_whole_strings_at_its_ends_and_leave_it_untouched(name):
    """end_contexts (what a co-simulated string publishes, from its two end cells alone, both
    through one set of one-cell arrays) equals boundary_contexts over the whole string to the
    bit, at a running state, and changes none of the solver's arrays."""
    from drillsim.solver.stepper import boundary_contexts, end_contexts
    sim = Simulation(load_scenario(name))
    sim.advance(int(round(0.5 / sim.model.dt)), last_only=True)
    m, ws = sim.model, sim.ws
    before = [a.copy() for a in (sim.U, sim.rho)]
    top, bottom = np.full(L.N_CONTEXT, np.nan), np.full(L.N_CONTEXT, np.nan)
    end_contexts(sim.U, sim.rho, m.cells, m.faces, m.params, top, bottom)
    assert all(np.array_equal(a, b) for a, b in zip(before, (sim.U, sim.rho)))
    boundary_contexts(sim.U, sim.rho.copy(), m.cells, m.faces, m.params, ws.aux, ws.q, ws.slope, ws.sigma,
                      ws.q_left, ws.q_right, ws.ctx_top, ws.ctx_bottom)
    end = L.N_END_CONTEXT   # the slots after are the top closure's (the element's view)
    assert np.array_equal(top[:end], ws.ctx_top[:end]) and np.array_equal(bottom[:end], ws.ctx_bottom[:end])
