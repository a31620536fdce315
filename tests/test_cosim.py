"""The co-simulation of the four subsystem FMUs: SSP system, coordinator algorithms, convergence
in the communication step, failure handling."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd  # noqa: E402

from drillsim import compare as cmp  # noqa: E402
from drillsim.cosim import coordinator as co  # noqa: E402
from drillsim.cosim.system import CONNECTIONS, COMPONENTS, read_ssd  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

EPS = np.finfo(float).eps  # a time or step that measures exact (or 1 ulp off) is held at 2 ulps


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    out = tmp_path_factory.mktemp("system")
    for name in ("StringHydraulics", "Pdm", "Bit", "Drawworks", "Autodriller", "TopDrive"):
        build_fmu.build(name, out)
    build_fmu.write_system(out, "DrillingSystemControlled")
    return build_fmu.write_system(out)


def test_ssp_is_read_by_fmpy_and_names_existing_variables(system):
    ssp = fmpy_read_ssd(str(system.parent / "DrillingSystem.ssp"))
    assert {e.name for e in ssp.system.elements} == set(COMPONENTS)
    assert len(ssp.system.connections) == len(CONNECTIONS)
    components, connections, params = read_ssd(system)
    from fmpy import read_model_description
    variables = {name: {v.name: v.causality for v in read_model_description(str(system.parent / src)).modelVariables}
                 for name, src in components.items()}
    for a, av, b, bv in connections:
        assert variables[a][av] == "output", (a, av)
        assert variables[b][bv] == "input", (b, bv)
    assert all(p["scenario"] == "paper" for p in params.values())


def test_steady_state_holds_without_start_up_transient(system):
    rows = []
    co.cosimulate(system, scenario="paper", t_end=0.5, on_rows=rows.extend)
    rows = np.array(rows)
    # measured 3.4e-12 (WOB) and 1.7e-12 (bit rpm) relative over the 0.5 s; 10x each
    assert np.max(np.abs(rows[:, 4] - 37.0)) < 4e-11 * 37.0  # WOB, kN
    assert np.max(np.abs(rows[:, 5] - rows[0, 5])) < 2e-11 * rows[0, 5]  # bit rpm


@pytest.fixture(scope="module")
def fig9_study(system):
    sc = load_scenario("fig9")
    dt = 1.0 / 600.0
    return cmp.compare("fig9", sc, ssd_path=system, t_end=2.0, steps=[dt, 2 * dt, 3 * dt],
                       roundoff=False)


def test_cosimulation_converges_with_the_communication_step(fig9_study):
    """The partners close their laws against the string's waves extrapolated to the end of the
    step (the default, with Gauss–Seidel): the error against the monolithic run falls with the
    step at an order ≥ 2 (measured 2.38; 2 is the scheme's own order, what the extrapolation
    must keep), on the median nRMS of the key outputs."""
    _mono, _runs, results = fig9_study
    errors = [cmp.summary_error(r) for r in results]
    order = cmp.observed_order([r["step_s"] for r in results], errors)
    print(f"median nRMS per step: {errors}, observed order {order:.3f}")
    assert errors[0] < errors[1] < errors[2]
    assert order >= 2.0


def test_cosimulation_stays_bounded_and_close(fig9_study):
    """Fig. 9 over 2 s at the solver step, defaults (Gauss–Seidel, one pass): median nRMS of the
    key outputs below 1.2 % (measured 0.55 %), every key output below 2 % (WOB, TOB 0.79 %)."""
    mono, runs, results = fig9_study
    best = results[0]["outputs"]
    print({k: round(v["nrms"], 4) for k, v in best.items() if v["nrms"] is not None})
    assert np.all(np.isfinite(runs[0]))
    assert cmp.summary_error(results[0]) < 0.012
    assert best["rop_m_per_h"]["nrms"] < 0.001
    for key in cmp.KEY_OUTPUTS:
        assert best[key]["nrms"] < 0.02, key


def _step_by_step(system, name, n_steps, overrides=()):
    """Monolithic and iterative co-simulated rows after every solver step."""
    from drillsim.monolithic import Simulation
    from drillsim.results import row_from_output

    sim = Simulation(load_scenario(name, overrides=list(overrides)))
    mono = np.array([row_from_output(sim.last_row)] + [row_from_output(r) for r in sim.advance(n_steps, out_every=1)])
    rows = []
    co.cosimulate(system, scenario=name, t_end=n_steps * sim.dt, algorithm="iterative", output_interval=sim.dt,
                  parameters=cmp.fmu_parameters(overrides), on_rows=rows.extend)
    return mono, np.array(rows)


def test_iterative_step_is_the_monolithic_scheme(system):
    """At the solver step the iterative algorithm solves the monolithic scheme's own equations:
    both Heun stages of every partner see the string's waves of that stage (the string's predicted
    state from a first pass), the motor–bit loop is converged in each. Fig. 9 step by step up to
    just past the hardening front (1.1 s): every output equal to 7e-10 of its largest value
    (measured ≤ 6.3e-11, ROP, on an earlier revision, 5.2e-11 now: 10x the larger)."""
    mono, rows = _step_by_step(system, "fig9", 660)
    assert rows.shape == mono.shape
    scale = np.abs(mono).max(axis=0) + 1e-300
    worst = (np.abs(rows - mono) / scale).max(axis=0)
    print(dict(zip(("t",) + tuple(cmp.KEY_OUTPUTS), worst)))
    assert np.all(worst[1:] <= 7e-10)


def test_iterative_step_stays_the_monolithic_scheme_at_courant_0_7(system):
    """Past fig. 9's front the scheme at the default Courant number 0.9 amplifies round-off
    (docs/validation.md); at 0.7 it does not, and the co-simulation stays on the monolithic run to
    3.5e-9 nRMS over 5 s (measured ≤ 3.5e-10: 10x that; ≤ 1.7e-8 over 20 s)."""
    sc = load_scenario("fig9", overrides=["numerics.courant=0.7"])
    _mono, _runs, results = cmp.compare("fig9", sc, ssd_path=system, t_end=5.0, steps=[None],
                                        algorithm="iterative", overrides=["numerics.courant=0.7"],
                                        roundoff=False)
    out = results[0]["outputs"]
    print({k: out[k]["nrms"] for k in cmp.KEY_OUTPUTS})
    assert abs(results[0]["step_s"] - 1.0 / 800.0) <= 2 * EPS / 800.0  # measured 0
    for key in cmp.KEY_OUTPUTS:
        assert out[key]["nrms"] <= 3.5e-9, key


# 10x the largest key output's nRMS as measured (fig9 7.5e-4, fig10 1.4e-4, fig13 1.55e-7)
@pytest.mark.parametrize("name,t_end,limit", [("fig9", 20.0, 7.5e-3), ("fig10", 20.0, 1.5e-3), ("fig13", 10.0, 2e-6)])
def test_cosimulation_matches_the_monolithic_run(system, name, t_end, limit):
    """At communication step = solver step, iterative algorithm: fig. 9 and fig. 10 over 20 s,
    fig. 13 over 10 s, every key output within 10x the largest nRMS measured (the first targets
    were 1 %, 1 % and 3 %) — or, where the monolithic run's own round-off floor (its difference
    from itself started 1e-14 apart) is larger than that, within twice the floor. Fig. 9 enters
    stick-slip at ≈ 16 s, where round-off grows a thousandfold in 3 s: its floor over 20 s is
    0.02–1.1 % (seeds, code revisions), and the co-simulation's nRMS is of its order (measured: TOB 1.10e-2 against 1.10e-2 on one revision
    of the solver's round-off, hook load 7.5e-4 against 4.3e-3 on the next). Over fig. 9's first
    15 s, before the stick-slip, the difference stays within 0.1 % or twice that span's own floor
    (measured: hook load 6.8e-4 against a floor of 4.3e-4, after its hardening at 1 s; 1.1e-3
    and 4.1e-4 on earlier revisions); fig. 10 ≤ 1.4e-4 (its floor 4.3e-4), fig. 13 ≤ 1.55e-7
    (its floor 1.3e-8: the co-simulation is ~12x the floor there, a real difference, held at 10x
    what it is)."""
    sc = load_scenario(name)
    mono, runs, results = cmp.compare(name, sc, ssd_path=system, t_end=t_end, steps=[None],
                                      algorithm="iterative")
    out = results[0]["outputs"]
    floor = results[0]["roundoff_floor"]
    print(name, {k: f"{out[k]['nrms']:.2e} (floor {floor[k]['nrms']:.2e})" for k in cmp.KEY_OUTPUTS})
    assert np.all(np.isfinite(runs[0]))
    for key in cmp.KEY_OUTPUTS:
        assert out[key]["nrms"] <= max(limit, 2.0 * floor[key]["nrms"]), key
    if name == "fig9":
        # before the stick-slip the floor is small, and so must be the difference: a coupling
        # error of a few tenths of a percent would hide under the 20 s floor, not under this one
        early = mono[:, 0] <= 15.0 + 1e-9
        head = cmp.differences(mono[early], runs[0][runs[0][:, 0] <= 15.0 + 1e-9])
        head_floor = cmp.roundoff_floor(sc, 15.0, mono[early])
        print("first 15 s", {k: f"{head[k]['nrms']:.2e} (floor {head_floor[k]['nrms']:.2e})"
                             for k in cmp.KEY_OUTPUTS})
        for key in cmp.KEY_OUTPUTS:
            assert head[key]["nrms"] <= max(1e-3, 2.0 * head_floor[key]["nrms"]), key


def test_extrapolating_the_waves_beats_holding_them(system):
    """The partners' corrector stage needs the string's waves at its predicted state: held (the
    previous step's) they lag by one step; extrapolated to the step's end they do not. Over the
    hardening at 1 s of Fig. 9 the WOB error drops by more than half (measured: to a fifth)."""
    sc = load_scenario("fig9")
    dt = 1.0 / 600.0
    err = {}
    for extrapolation in ("none", "linear"):
        _mono, _runs, results = cmp.compare("fig9", sc, ssd_path=system, t_end=1.5, steps=[dt],
                                            algorithm="gauss-seidel", extrapolation=extrapolation,
                                            roundoff=False)
        err[extrapolation] = results[0]["outputs"]["wob_kN"]["nrms"]
    print(err)
    assert err["linear"] < 0.5 * err["none"]


def test_roundoff_floor_is_zero_for_the_run_itself_and_small_for_a_perturbed_one():
    """The floor a comparison is judged against: the monolithic run repeated without perturbation
    is bit-identical (floor exactly 0: the solver is deterministic), and started 1e-14 apart it
    moves by round-off only while nothing amplifies it (fig. 13's first 2 s: every key output
    changes, by less than 1e-8 nRMS)."""
    sc = load_scenario("fig13")
    mono, _wall, _dt = cmp.monolithic_rows(sc, 2.0)
    same = cmp.roundoff_floor(sc, 2.0, mono, relative=0.0, seeds=(1,))
    assert all(v["nrms"] in (None, 0.0) and v["max_abs"] == 0.0 for v in same.values())
    floor = cmp.roundoff_floor(sc, 2.0, mono)
    print({k: floor[k]["nrms"] for k in cmp.KEY_OUTPUTS})
    for key in cmp.KEY_OUTPUTS:
        assert 0.0 < floor[key]["nrms"] < 1e-8, key


@pytest.mark.parametrize("algorithm,extrapolation", [("jacobi", "linear"), ("iterative", "none")])
def test_other_algorithms_run(system, algorithm, extrapolation):
    rows = []
    summary = co.cosimulate(system, scenario="fig9", t_end=1.2, algorithm=algorithm, extrapolation=extrapolation,
                            on_rows=rows.extend)
    rows = np.array(rows)
    assert summary["algorithm"] == algorithm and summary["extrapolation"] == extrapolation
    assert np.all(np.isfinite(rows)) and abs(rows[-1, 0] - 1.2) <= 2 * EPS * 1.2  # measured 1 ulp


def test_unknown_algorithm_or_extrapolation_is_refused(system):
    with pytest.raises(co.CosimError, match="unknown algorithm"):
        co.Coordinator(system, algorithm="newton-raphson")
    with pytest.raises(co.CosimError, match="unknown extrapolation"):
        co.Coordinator(system, extrapolation="cubic")


def test_a_failing_fmu_stops_the_run_naming_it_and_frees_every_instance(system, monkeypatch):
    created = []
    original_init = co.Coordinator.__init__

    def spy(self, *args, **kwargs):
        original_init(self, *args, **kwargs)
        created.append(self)
    monkeypatch.setattr(co.Coordinator, "__init__", spy)
    original_call = co.Instance.call
    calls = {"n": 0}

    def poisoned(self, t, function, *args):
        result = original_call(self, t, function, *args)
        if self.name == "bit" and function == "fmi2GetReal":
            calls["n"] += 1
            if calls["n"] > 20:  # the bit FMU starts answering NaN for its WOB
                _component, vrs, n, values = args
                for i in range(n):
                    if vrs[i] == self.vr["wob"]:
                        values[i] = math.nan
        return result
    monkeypatch.setattr(co.Instance, "call", poisoned)
    with pytest.raises(co.CosimError, match=r"bit: output wob = nan"):
        co.cosimulate(system, scenario="paper", t_end=0.2)
    assert created and all(not inst.instantiated for inst in created[0].instances.values())


def test_fmus_that_disagree_on_the_solver_step_are_refused(system, monkeypatch):
    """The communication step comes from the FMUs' calculated `solver_step`; an SSP that binds
    a different Courant number on one of them is refused at set-up, naming the steps, and every
    instance is freed."""
    import drillsim.cosim.master as master
    real = master.read_system
    created = []
    original_free = co.Coordinator.free

    def one_differs(path):
        desc = real(path)
        desc.components["bit"].parameters["numerics.courant"] = 0.7
        return desc

    def spy_free(self):
        created.append(self)
        original_free(self)
    monkeypatch.setattr(master, "read_system", one_differs)
    monkeypatch.setattr(co.Coordinator, "free", spy_free)
    with pytest.raises(co.CosimError, match=r"disagree on the solver step: .*bit 0\.00125 s"):
        co.Coordinator(system, scenario="fig9")
    assert created and all(not inst.instantiated for inst in created[0].instances.values())


def test_cosim_profile_script_sees_the_slaves_inside_the_fmus(system):
    """scripts/profile_cosim.py (docs/performance.md) line-profiles a co-simulated step: the
    coordinator, pythonfmu's calls into each slave and each unit's step are all traced (the FMUs
    run in the host's interpreter), and the string's solver is found as one line of its step.
    The times are measurements, not asserted; only that each is a positive finite number."""
    import json
    import subprocess
    pytest.importorskip("line_profiler")
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "profile_cosim.py"), "--models",
                           str(system.parent), "--t", "0.05", "--warm", "0.02", "--repeat", "1", "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout)
    assert res["scenario"] == "fig9" and res["algorithm"] == "gauss-seidel" and res["steps"] == 30
    traced = res["traced_us_per_step"]
    for name in ("Coordinator.step", "slave.set_real", "slave.get_real", "slave.do_step",
                 "StringHydraulicsUnit.step", "DrawworksUnit.step", "PdmUnit.step", "BitUnit.step",
                 "Simulation.advance"):
        assert name in traced and math.isfinite(traced[name]) and traced[name] > 0.0, name
    assert 0.0 < res["traced_string_solver_us"] < traced["StringHydraulicsUnit.step"]
    assert 0.0 < res["string_solver_us"] and math.isfinite(res["step_us"])


BENCH_KEYS = ("cell_steps_per_s", "cell_steps_per_s_table", "friction_table_speedup",
              "friction_table_max_rel_error", "realtime_factor", "jit_cold_s", "jit_warm_s", "cosim_wall_ratio",
              "cosim_realtime_factor", "fmu_instantiate_cold_s", "fmu_instantiate_warm_s",
              "scaling_exponent", "numpy_speedup")


@pytest.mark.slow
def test_bench_json_has_every_key_measured(system):
    """`drillsim bench --quick --json` on the built system: one JSON object with every key the
    benchmark promises, each measured (a finite positive number, none left out because the FMUs
    were not found), and its table prints a value for each. ≈ 1 min: it measures a cold JIT and
    a cold FMU start in fresh processes. The numbers are not asserted: speed is the benchmark's
    to report (docs/performance.md), not a unit test's to judge."""
    import json
    import subprocess
    from drillsim.bench import format_table
    cli = str(Path(sys.executable).parent / "drillsim")
    proc = subprocess.run([cli, "bench", "--quick", "--json", "--models", str(system.parent)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout)
    for key in BENCH_KEYS + ("cosim_iterative_wall_ratio", "fmu_instantiate_warm_max_s", "controlled_cosim_wall_ratio",
                             "controlled_monolithic_wall_ratio", "ensemble_cell_steps_per_s", "sweep_speedup",
                             "sweep_wall_ensembles_s", "sweep_wall_single_s"):
        assert isinstance(res[key], float) and math.isfinite(res[key]) and res[key] > 0.0, (key, res[key])
    assert "note" not in res  # the FMUs were found
    assert res["scaling"]["cell_length_m"] == [10.0, 5.0]
    assert set(res["fmu_instantiate_warm_by_fmu_s"]) == {"Bit", "Pdm", "StringHydraulics"}
    assert res["ensemble_best_k"] in (1, 8, 16, 32, 64)
    assert set(res["ensemble_cell_steps_per_s_by_k"]) == {"1", "8", "16", "32", "64"}
    assert res["sweep_runs"] == 16
    rows = format_table(res).splitlines()
    assert len(rows) == 18 + 9 and rows[18] == "  targets:"
    assert not [row for row in rows[:18] if " — " in row], rows  # "—" stands for a value not measured
    # a --quick run is neither fig9's 60 s nor the 256-run sweep: those two targets are not measured
    assert [row.rsplit("  ", 1)[-1] in ("met", "not met") for row in rows[19:]] == [
        True, False, True, True, True, True, True, False]
    assert res["targets"]["monolithic_wall_s"]["met"] is None
    assert all(isinstance(res["targets"][k]["met"], bool) for k in
               ("cell_steps_per_s", "cosim_wall_ratio", "controlled_cosim_wall_ratio", "fmu_instantiate_warm_max_s"))


def test_targets_are_judged_by_their_bounds():
    """bench.against_targets: a bound reached exactly is met, one missed by a hair is not, a value
    not measured is neither, and the 60 s wall time is judged only on a 60 s run."""
    from drillsim.bench import TARGETS, against_targets
    res = {"cell_steps_per_s": 15e6, "monolithic_wall_s": 0.6, "monolithic_simulated_s": 60.0,
           "cosim_wall_ratio": 4.0, "controlled_cosim_wall_ratio": 1.2, "fmu_instantiate_warm_max_s": 0.5,
           "cell_steps_per_s_table": 7e6, "ensemble_cell_steps_per_s": 25e6, "sweep_speedup": 3.0,
           "sweep_runs": 256}
    assert {k: v["met"] for k, v in against_targets(res).items()} == {k: True for k in TARGETS}
    missed = {"cell_steps_per_s": 15e6 * (1 - 1e-12), "monolithic_wall_s": 0.6 * (1 + 1e-12),
              "monolithic_simulated_s": 60.0, "cosim_wall_ratio": 4.0 * (1 + 1e-12),
              "controlled_cosim_wall_ratio": 1.2 * (1 + 1e-12),
              "fmu_instantiate_warm_max_s": 0.5 * (1 + 1e-12),
              "cell_steps_per_s_table": 7e6 * (1 - 1e-12),
              "ensemble_cell_steps_per_s": 25e6 * (1 - 1e-12), "sweep_speedup": 3.0 * (1 - 1e-12),
              "sweep_runs": 256}
    assert {k: v["met"] for k, v in against_targets(missed).items()} == {k: False for k in TARGETS}
    judged = against_targets({**res, "monolithic_simulated_s": 5.0, "cosim_wall_ratio": None})
    assert judged["monolithic_wall_s"] == {"target": "<= 0.6", "value": None, "met": None}
    assert judged["cosim_wall_ratio"]["met"] is None and judged["cell_steps_per_s"]["met"] is True
    assert against_targets({**res, "sweep_runs": 16})["sweep_speedup"]["met"] is None
