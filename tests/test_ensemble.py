"""Ensembles (solver.ensemble): K runs on one grid, the run index innermost, each run's results
its single run's — the same kernels and laws on the same numbers."""

import re

import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.results import row_from_output
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.solver.ensemble import CELL_PARAMS, Ensemble, EnsembleMismatch, from_lanes, to_lanes

# a streak of rock ten times harder than fig9's from 0.3 s: the bit stalls on bottom
STALLING_ROCK = {"time": [0.0, 0.3, 0.3, 5.0], "value": [120e6, 120e6, 2000e6, 2000e6]}
ROCK_STREAK = {"time": [0.0, 0.2, 0.2, 0.3, 0.3], "value": [120e6, 120e6, 130e6, 130e6, 120e6]}


def _variants(courant=None):
    """16 runs of fig9: WOB × rotary speed, two with their own rock schedules, one stalling."""
    runs = []
    for k in range(16):
        v = {"bit.wob_initial": 30e3 + 5e3 * (k % 4), "surface.rotary_speed": 6.0 + 2.0 * (k // 4)}
        if k == 5:
            v["formation.intrinsic_energy"] = ROCK_STREAK
        if k == 15:
            v.update({"bit.wob_initial": 80e3, "surface.rotary_speed": 6.0,
                      "formation.intrinsic_energy": STALLING_ROCK})
        if courant is not None:
            v["numerics.courant"] = courant
        runs.append(load_scenario("fig9", overrides=v))
    return runs


def _results(rows):
    return np.array([row_from_output(r) for r in rows])


def _stalled(rows):
    return bool(np.any((rows[:, 1 + L.D_ON_BOTTOM] != 0.0) & (rows[:, 1 + L.D_BIT_SPEED] <= 0.0)))


def _check_against_single_runs(scenarios, t_end):
    sims = [Simulation(sc) for sc in scenarios]
    n_steps = int(round(t_end / sims[0].dt))
    ensemble = Ensemble([Simulation(sc) for sc in scenarios])
    lanes = ensemble.advance(n_steps)
    stalled = []
    for k, (sim, rows) in enumerate(zip(sims, lanes)):
        single = sim.advance(n_steps)
        assert rows.shape == single.shape, f"run {k}: {rows.shape} rows against {single.shape}"
        assert np.all(np.isfinite(rows)), f"run {k} left the finite numbers"
        a, b = _results(single), _results(rows)
        span = np.ptp(a, axis=0)
        span[span == 0.0] = 1.0
        worst = float(np.max(np.abs(a - b) / span))
        assert worst <= 1e-12, f"run {k}: results differ by {worst:.3g} of a column's range"
        # the state the ensemble hands back is the single run's
        np.testing.assert_array_equal(ensemble.sims[k].U, sim.U)
        np.testing.assert_array_equal(ensemble.sims[k].bstate, sim.bstate)
        assert ensemble.sims[k].step_index == sim.step_index
        stalled.append(_stalled(single))
    return stalled


def test_sixteen_runs_are_their_single_runs_over_fig9s_first_0_9_s():
    stalled = _check_against_single_runs(_variants(), 0.9)
    assert not any(stalled[:15])


@pytest.mark.slow
def test_sixteen_runs_are_their_single_runs_over_5_s_at_courant_0_7_one_of_them_stalling():
    stalled = _check_against_single_runs(_variants(courant=0.7), 5.0)
    assert stalled[15], "the run on rock ten times harder should stall"
    assert sum(stalled) == 1, "only that run should stall"


def test_one_run_is_the_single_run_to_the_bit():
    sc = load_scenario("fig9")
    single = Simulation(sc)
    ensemble = Ensemble([Simulation(sc)])
    a = single.advance(200)
    b, = ensemble.advance(200)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(single.U, ensemble.sims[0].U)
    np.testing.assert_array_equal(single.ws.totals, ensemble.sims[0].ws.totals)


def test_advancing_in_chunks_gives_the_rows_of_one_call():
    scs = _variants()[:3]
    whole = Ensemble([Simulation(sc) for sc in scs]).advance(120)
    parts = Ensemble([Simulation(sc) for sc in scs])
    first, second = parts.advance(50), parts.advance(70)
    for k in range(3):
        np.testing.assert_array_equal(whole[k], np.vstack([first[k], second[k]]))


def test_a_run_that_leaves_the_finite_numbers_stops_and_the_others_go_on():
    scs = _variants()[:3]
    ensemble = Ensemble([Simulation(sc) for sc in scs])
    ensemble.U[L.V_I, 1::3] = np.nan       # run 1's pipe velocities (columns j·3 + 1)
    lanes = ensemble.advance(100)
    assert ensemble.failed_at[1] is not None and ensemble.failed_at[0] is None
    assert len(lanes[1]) == 0 and not ensemble.alive[1]
    clean = Simulation(scs[2]).advance(100)
    np.testing.assert_array_equal(lanes[2], clean)


def test_runs_on_different_grids_are_refused_with_what_differs():
    with pytest.raises(EnsembleMismatch, match="grid"):
        Ensemble([Simulation(load_scenario("fig9")),
                  Simulation(load_scenario("fig9", overrides={"numerics.cell_length": 20.0}))])
    with pytest.raises(EnsembleMismatch, match="grid"):
        Ensemble([Simulation(load_scenario("fig9")),
                  Simulation(load_scenario("fig9", overrides={"numerics.limiter": "minmod"}))])


def test_lanes_put_the_run_index_innermost():
    blocks = [np.arange(6.0).reshape(2, 3) + 100 * k for k in range(4)]
    packed = to_lanes(blocks)
    assert packed.shape == (2, 12)
    assert packed[1, 2 * 4 + 3] == blocks[3][1, 2]
    for k in range(4):
        np.testing.assert_array_equal(from_lanes(packed, 4, k), blocks[k])


def test_the_cell_kernels_read_no_parameter_the_runs_may_not_share():
    """Every parameter the cell kernels (the reconstruction, the interior Riemann solutions, the
    cell rates and what they call) read is one the runs of an ensemble share."""
    import inspect

    from drillsim.solver import kernels as K
    cell_kernels = (K.reconstruct, K._densities_of_cells, K._fluid_cell_quantities, K._momentum_fluxes,
                    K._pressures_from_exponents, K._face_pressures_of_cells, K._slopes_and_faces,
                    K._string_loads, K.effective_tension, K.buoyed_weight, K.interior_fluxes,
                    K.pressure_part, K.cell_rates)
    read = set()
    for f in cell_kernels:
        read |= {getattr(L, name) for name in re.findall(r"params\[(P_[A-Z0-9_]+)\]",
                                                          inspect.getsource(f.py_func))}
    assert read, "the pattern found no parameter read"
    assert read <= set(CELL_PARAMS), sorted(read - set(CELL_PARAMS))
    # and the parameters the runs may each have are read from the cells
    source = "".join(inspect.getsource(f.py_func) for f in cell_kernels)
    for name in ("P_RHO0", "P_C", "P_P0", "P_K", "P_N", "P_HB_A", "P_HB_B", "P_HB_REC"):
        assert f"params[{name}]" not in source


def test_runs_with_different_port_laws_and_controllers_share_an_ensemble():
    """The rotary table, the top drive's PI loop and the autodriller side by side: each run's
    closures are its own, so each is its single run."""
    scenarios = [load_scenario("fig13"), load_scenario("fig13-autodriller"),
                 load_scenario("fig13", overrides={"top_drive.mode": "pi"})]
    ensemble = Ensemble([Simulation(sc) for sc in scenarios])
    assert len({tuple(p) for p in ensemble.ports}) == 2
    lanes = ensemble.advance(900)
    offsets = []
    for sc, rows in zip(scenarios, lanes):
        single = Simulation(sc).advance(900)
        np.testing.assert_array_equal(rows, single)
        offsets.append(np.ptp(single[:, 1 + L.N_DIAG + L.B_AD_OUTPUT]))
    assert offsets[0] == 0.0 and offsets[1] > 0.0   # the autodriller acted in its run alone


def test_runs_with_the_friction_table_are_their_single_runs_and_do_not_mix_with_exact_ones():
    table = [load_scenario("fig9", overrides={"numerics.friction": "table", "bit.wob_initial": w})
             for w in (30e3, 40e3)]
    ensemble = Ensemble([Simulation(sc) for sc in table])
    for sc, rows in zip(table, ensemble.advance(300)):
        np.testing.assert_array_equal(rows, Simulation(sc).advance(300))
    with pytest.raises(EnsembleMismatch, match="grid"):
        Ensemble([Simulation(table[0]), Simulation(load_scenario("fig9"))])


def test_runs_with_their_own_cell_constants_share_an_ensemble():
    """The mud (density, sound speed, yield stress, consistency, flow index) and the friction
    factors are per cell (each run's own columns): runs that differ in them are their single runs
    side by side."""
    scenarios = [load_scenario("fig9"),
                 load_scenario("fig9", overrides={"mud.yield_stress": 4.0}),
                 load_scenario("fig9", overrides={"hole.sections[1].friction_factor": 0.3}),
                 load_scenario("fig9", overrides={"mud.density": 1250.0}),
                 load_scenario("fig9", overrides={"mud.sound_speed": 1300.0}),
                 load_scenario("fig9", overrides={"mud.consistency": 0.5}),
                 load_scenario("fig9", overrides={"mud.flow_index": 0.7})]
    ensemble = Ensemble([Simulation(sc) for sc in scenarios])
    lanes = len(scenarios)
    assert not np.array_equal(from_lanes(ensemble.cells, lanes, 0), from_lanes(ensemble.cells, lanes, 1))
    for sc, rows in zip(scenarios, ensemble.advance(300)):
        np.testing.assert_array_equal(rows, Simulation(sc).advance(300))
